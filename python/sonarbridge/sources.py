"""Where frames come from: a serial port (anything pyserial's
serial_for_url opens), firmware_sim on a pseudo-terminal read through
pyserial, or a recorded log file."""
from __future__ import annotations

import errno
import os
import shutil
import subprocess
import threading
from importlib import resources
from pathlib import Path
from typing import Protocol

import serial

from .errors import PortGone, SonarbridgeError, SourceError
from .rig import rig_source

# How long one read waits for bytes; the main loop's tick.
READ_TIMEOUT_S = 0.05
READ_CHUNK = 4096


class Source(Protocol):
    def read(self) -> bytes: ...
    def finished(self) -> bool: ...
    def close(self) -> None: ...


def _open_error(port: str, exc: Exception) -> SourceError:
    err = getattr(exc, "errno", None)
    text = str(exc)
    if err in (errno.EAGAIN, errno.EWOULDBLOCK) or "exclusively lock" in text:
        return SourceError(f"{port} is in use by another program (another sonarbridge?); "
                           f"stop it first (fuser -v {port})")
    if err == errno.EACCES or "Permission denied" in text:
        return SourceError(f"permission denied on {port}: add yourself to the dialout group "
                           f"(sudo usermod -aG dialout $USER, then log in again)")
    if err == errno.ENOENT or "No such file" in text or "could not open port" in text:
        return SourceError(f"no such port {port}: is the robot connected? (ls /dev/ttyUSB* /dev/ttyACM*)")
    return SourceError(f"cannot open {port}: {text}")


def _gone_reason(exc: Exception) -> str:
    """What happened to a port that was open, in words: pyserial reports a
    hang-up (the far end of a pty closed, a USB adapter went away) as a
    read that is ready but empty."""
    err = getattr(exc, "errno", None)
    text = str(exc)
    if "returned no data" in text:
        return "the other end closed the line"
    if err in (errno.EIO, errno.ENXIO, errno.ENODEV) or "Input/output error" in text:
        return "the device went away (unplugged or reset?)"
    return text


class SerialSource:
    """Any pyserial URL: /dev/ttyUSB0, loop://, socket://host:port, rfc2217://, spy://."""

    def __init__(self, port: str, baud: int = 115200) -> None:
        self.port = port
        try:
            # exclusive: an flock on the device (POSIX; URLs ignore it), so a
            # second bridge on a busy port fails instead of splitting its bytes.
            self.ser = serial.serial_for_url(port, baudrate=baud, timeout=READ_TIMEOUT_S,
                                             exclusive=True)
        except (serial.SerialException, OSError, ValueError) as exc:
            raise _open_error(port, exc) from None

    def read(self) -> bytes:
        try:
            return self.ser.read(max(1, min(self.ser.in_waiting, READ_CHUNK)))
        except (serial.SerialException, OSError) as exc:
            raise PortGone(f"{self.port}: {_gone_reason(exc)}") from None

    def finished(self) -> bool:
        return False

    def write(self, data: bytes) -> None:
        """For protocols that talk back (ARCOS, MAVLink)."""
        try:
            self.ser.write(data)
        except (serial.SerialException, OSError) as exc:
            raise PortGone(f"{self.port}: {exc}") from None

    def close(self) -> None:
        self.ser.close()


FIRMWARE_SIM_ENV = "SONARBRIDGE_FIRMWARE_SIM"
FIRMWARE_SIM_ENV_OLD = "SONARMAP_FIRMWARE_SIM"   # its first name, still honoured


def find_firmware_sim() -> str:
    """$SONARBRIDGE_FIRMWARE_SIM, else the simulator built into the
    package, else firmware_sim on PATH."""
    env = os.environ.get(FIRMWARE_SIM_ENV) or os.environ.get(FIRMWARE_SIM_ENV_OLD)
    if env:
        if Path(env).is_file() and os.access(env, os.X_OK):
            return env
        raise SourceError(f"${FIRMWARE_SIM_ENV}={env} is not an executable file")
    shipped = resources.files("sonarbridge") / "firmware_sim"
    for candidate in (str(shipped), shutil.which("firmware_sim")):
        if candidate and Path(candidate).is_file() and os.access(candidate, os.X_OK):
            return candidate
    raise SourceError(f"firmware_sim not found: reinstall sonarbridge (it builds the simulator), "
                      f"or set ${FIRMWARE_SIM_ENV} to build/firmware_sim (make)")


def simulator_arguments(argv: list[str]) -> list[str]:
    """firmware_sim's arguments with --world and --rig (also as --world=W)
    resolved as the bridge resolves them (world_file, rig_source): a
    shipped name becomes the package's file, since the C program knows
    only paths. Raises SourceError or InputError for a world that is not one."""
    resolve = {"--world": world_file, "--rig": rig_source}
    out: list[str] = []
    args = iter(argv)
    for arg in args:
        option, eq, value = arg.partition("=")
        if option in resolve and eq:
            out.append(f"{option}={resolve[option](value)}")
        elif arg in resolve:
            value = next(args, None)
            out += [arg] if value is None else [arg, resolve[arg](value)]
        else:
            out.append(arg)
    return out


def firmware_sim_main() -> None:
    """The console script ``sonarbridge-sim``: the packaged firmware_sim
    with the arguments given (pip users have no build/firmware_sim), the
    shipped worlds and rigs known by name as in the bridge."""
    import sys
    try:
        exe = find_firmware_sim()
        args = simulator_arguments(sys.argv[1:])
    except SonarbridgeError as exc:
        sys.exit(f"sonarbridge-sim: {exc}")
    os.execv(exe, [exe, *args])


def shipped_worlds() -> list[str]:
    """Names of the worlds that come with the package."""
    folder = resources.files("sonarbridge") / "worlds"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".yaml")) \
        if folder.is_dir() else []


def world_file(name: str) -> str:
    """A world given as a path (YAML, or PGM with its YAML beside it) or by
    the name of a shipped one (doorway, office, ...), as a path that exists."""
    path = Path(name)
    if path.suffix in (".yaml", ".yml", ".pgm"):
        if not path.is_file():
            raise SourceError(f"world {name} not found")
        yaml_path = path.with_suffix(".yaml") if path.suffix == ".pgm" else path
        if not yaml_path.is_file():
            raise SourceError(f"world {name}: no {yaml_path.name} beside it (a map_server world "
                              f"needs its YAML for the resolution and origin)")
        return str(yaml_path)
    shipped = resources.files("sonarbridge") / "worlds" / f"{name}.yaml"
    if "/" not in name and shipped.is_file():
        return str(shipped)
    if path.is_file():
        raise SourceError(f"world {name}: not a map_server world (give its .yaml, or a .pgm "
                          f"with the .yaml beside it)")
    names = ", ".join(shipped_worlds()) or "none installed"
    raise SourceError(f"world {name} not found (shipped worlds: {names}; or a path to W.yaml)")


class SimulatorSource:
    """Starts firmware_sim --pty and reads its slave through pyserial, the
    same serial stack a robot's USB adapter uses. After its last frame the
    simulator reports the bytes it put on the line; the source is finished
    once it has read that many (exact, no timing), or the simulator died."""

    def __init__(self, args: list[str], executable: str | None = None) -> None:
        exe = executable or find_firmware_sim()
        # --go-on-stdin: pyserial flushes the input queue as it opens the
        # port, so the simulator must not send before we say so.
        self.proc = subprocess.Popen([exe, "--pty", "--go-on-stdin", *args], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        assert self.proc.stdout is not None and self.proc.stderr is not None
        line = self.proc.stdout.readline().strip()
        if not line.startswith("/dev/"):
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
            msg = self.proc.stderr.read().strip()
            raise SourceError(msg.removeprefix("firmware_sim: ") or
                              f"firmware_sim did not start (exit {self.proc.returncode})")
        # Its stderr is read all along, or a chatty simulator would fill the
        # pipe and block; the last lines are kept for the logs.
        self.stderr_lines: list[str] = []
        self._stderr_reader = threading.Thread(target=self._read_stderr, daemon=True)
        self._stderr_reader.start()
        self.slave = line
        try:
            self.serial = SerialSource(line)
        except SourceError:
            self.proc.kill()
            self.proc.wait()
            raise
        assert self.proc.stdin is not None
        # stdin stays open: it is the simulator's lifeline. Its end closing,
        # however this process ends (SIGKILL too), stops the simulator.
        self.proc.stdin.write("go\n")
        self.proc.stdin.flush()
        self.bytes_read = 0
        self.bytes_sent: int | None = None
        self._reporter = threading.Thread(target=self._read_report, daemon=True)
        self._reporter.start()

    def _read_stderr(self) -> None:
        assert self.proc.stderr is not None
        for line in self.proc.stderr:
            self.stderr_lines = (self.stderr_lines + [line])[-20:]

    def _read_report(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            words = line.split()
            if len(words) == 5 and words[0] == "sent" and words[4] == "bytes":
                self.bytes_sent = int(words[3])

    def read(self) -> bytes:
        try:
            data = self.serial.read()
        except PortGone:
            if self.proc.poll() is None:
                raise
            data = b""
        self.bytes_read += len(data)
        return data

    def write(self, data: bytes) -> None:
        self.serial.write(data)

    def finished(self) -> bool:
        if self.bytes_sent is not None:
            return self.bytes_read >= self.bytes_sent
        # No report: the simulator died before its last frame.
        return self.proc.poll() is not None and not self._reporter.is_alive()

    def close(self) -> None:
        if not self.finished():
            self.proc.terminate()  # stopped early: the simulator stops too
        self.serial.close()
        try:
            self.proc.stdin.close()    # type: ignore[union-attr]
        except OSError:
            pass                       # it is gone already (EPIPE)
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self._stderr_reader.join(timeout=5)
        self._reporter.join(timeout=5)
        # Closed here, not by the garbage collector: a long-lived process
        # opening many simulators must not collect their pipes.
        for pipe in (self.proc.stdout, self.proc.stderr):
            if pipe is not None:
                pipe.close()


class ReplaySource:
    """A recorded byte stream (firmware_sim --out, or the bridge's --record)."""

    def __init__(self, path: str) -> None:
        try:
            self.f = open(path, "rb")
        except OSError as exc:
            raise SourceError(f"cannot read log {path}: {exc.strerror}") from None
        self._done = False

    def read(self) -> bytes:
        data = self.f.read(READ_CHUNK)
        self._done = not data
        return data

    def finished(self) -> bool:
        return self._done

    def close(self) -> None:
        self.f.close()
