"""Where frames come from: a serial port (anything pyserial's
serial_for_url opens), firmware_sim on a pseudo-terminal read through
pyserial, or a recorded log file."""
from __future__ import annotations

import errno
import os
import shutil
import subprocess
import threading
from pathlib import Path
from typing import Protocol

import serial

# How long one read waits for bytes; the main loop's tick.
READ_TIMEOUT_S = 0.05
READ_CHUNK = 4096


class SourceError(Exception):
    """A source could not be opened or used; the message is for people."""


class PortGone(Exception):
    """A port that was open has vanished (unplugged, reset)."""


class Source(Protocol):
    def read(self) -> bytes: ...
    def finished(self) -> bool: ...
    def close(self) -> None: ...


def _open_error(port: str, exc: Exception) -> SourceError:
    err = getattr(exc, "errno", None)
    text = str(exc)
    if err == errno.EACCES or "Permission denied" in text:
        return SourceError(f"permission denied on {port}: add yourself to the dialout group "
                           f"(sudo usermod -aG dialout $USER, then log in again)")
    if err == errno.ENOENT or "No such file" in text or "could not open port" in text:
        return SourceError(f"no such port {port}: is the robot connected? (ls /dev/ttyUSB* /dev/ttyACM*)")
    return SourceError(f"cannot open {port}: {text}")


class SerialSource:
    """Any pyserial URL: /dev/ttyUSB0, loop://, socket://host:port, rfc2217://, spy://."""

    def __init__(self, port: str, baud: int = 115200) -> None:
        self.port = port
        try:
            self.ser = serial.serial_for_url(port, baudrate=baud, timeout=READ_TIMEOUT_S)
        except (serial.SerialException, OSError, ValueError) as exc:
            raise _open_error(port, exc) from None

    def read(self) -> bytes:
        try:
            return self.ser.read(max(1, min(self.ser.in_waiting, READ_CHUNK)))
        except (serial.SerialException, OSError) as exc:
            raise PortGone(f"{self.port}: {exc}") from None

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


def find_firmware_sim() -> str:
    """$SONARMAP_FIRMWARE_SIM, ./build/firmware_sim, or firmware_sim on PATH."""
    env = os.environ.get("SONARMAP_FIRMWARE_SIM")
    for candidate in (env, "build/firmware_sim", shutil.which("firmware_sim")):
        if candidate and Path(candidate).is_file() and os.access(candidate, os.X_OK):
            return candidate
    raise SourceError("firmware_sim not found: run `make`, or set SONARMAP_FIRMWARE_SIM")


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
        self.proc.stdin.write("go\n")
        self.proc.stdin.close()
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
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self._stderr_reader.join(timeout=5)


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
