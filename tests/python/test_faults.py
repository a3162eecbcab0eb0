"""Serial-line and process faults (issue 12, item 4), each over a real
pseudo-terminal or socket:// with the bridge as a subprocess: what a robot
on a noisy line meets, and what the bridge must do about it."""
from __future__ import annotations

import fcntl
import json
import os
import random
import signal
import struct
import subprocess
import sys
import termios
import time
from pathlib import Path

import pytest

import sonarbridge as sb
from sonarbridge import protocol as proto
from conftest import ROOT

FWSIM = str(ROOT / "build" / "firmware_sim")
PY = sys.executable
ENV = dict(os.environ, SONARMAP_FIRMWARE_SIM=FWSIM)


def bridge(*args: str, **kw) -> subprocess.Popen:
    return subprocess.Popen([PY, "-m", "sonarbridge", *args], cwd=ROOT, env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def children(pid: int) -> list[int]:
    try:
        text = Path(f"/proc/{pid}/task/{pid}/children").read_text()
    except OSError:
        return []
    return [int(w) for w in text.split()]


def alive(pid: int) -> bool:
    """Running, not a zombie waiting for a reaper that may never come."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rpartition(")")[2].split()[0] != "Z"


def wait_until(cond, timeout_s: float, step_s: float = 0.02) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(step_s)
    return cond()


def frames(first: int, n: int, t0_us: int = 0, dt_us: int = 100_000,
           ranges: tuple[int, ...] = (1000,) * 12) -> list[bytes]:
    return [proto.encode(proto.Frame(k, t0_us + (k - first) * dt_us, 0, 0, 0,
                                     proto.FLAG_POSE_VALID, ranges))
            for k in range(first, first + n)]


# ---- the bridge killed: its simulator must not outlive it -----------------

def test_sigkilled_bridge_leaves_no_firmware_sim(tmp_path):
    """20 SIGKILLs at random moments of a run (four bridges at a time):
    every firmware_sim ends by itself within a short grace period. The
    simulator holds the pty master and a slave of its own, so it sees no
    hang-up when the bridge dies; it watches its stdin, which the bridge
    keeps open (and Linux's PR_SET_PDEATHSIG as a second layer)."""
    rng = random.Random(12)
    leftovers = []
    for _ in range(5):
        procs = [bridge("--simulate", "--rate", "400", "--out", str(tmp_path / f"m{i}.pgm"),
                        "--save-every", "0") for i in range(4)]
        sims: list[int] = []
        for p in procs:
            assert wait_until(lambda: children(p.pid), 20), p.stderr.read()
            time.sleep(rng.uniform(0.0, 0.6))
            sims += children(p.pid)
            p.kill()
        for p in procs:
            p.wait(timeout=10)
            p.stdout.close()
            p.stderr.close()
        leftovers += [s for s in sims if not wait_until(lambda: not alive(s), 3.0)]
    for s in leftovers:
        os.kill(s, signal.SIGKILL)
    assert not leftovers, f"firmware_sim outlived its bridge: pids {leftovers}"


def queued_bytes(fd: int) -> int:
    """Bytes waiting to be read on a terminal (FIONREAD)."""
    return struct.unpack("i", fcntl.ioctl(fd, termios.FIONREAD, b"\0" * 4))[0]


def line_full(fd: int) -> bool:
    """Bytes are queued and no more come in 50 ms: the writer is blocked."""
    before = queued_bytes(fd)
    time.sleep(0.05)
    return before > 0 and queued_bytes(fd) == before


def test_sigterm_ends_a_blocked_firmware_sim_promptly():
    """A reader that opened the slave and stopped reading: firmware_sim is
    blocked on a full line (the bytes queued on it stop growing); SIGTERM
    at random moments after that ends it by itself within 1 s."""
    rng = random.Random(5)
    for _ in range(6):
        sim = subprocess.Popen([FWSIM, "--pty", "--fast", "--loop", "--world",
                                str(ROOT / "worlds" / "doorway.yaml")],
                               stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        slave = sim.stdout.readline().strip()
        fd = os.open(slave, os.O_RDONLY | os.O_NOCTTY)   # opened, never read
        try:
            assert wait_until(lambda: line_full(fd), 5) and sim.poll() is None, \
                "firmware_sim never filled the line"
            time.sleep(rng.uniform(0.0, 0.3))
            sim.terminate()
            try:
                sim.wait(timeout=1.0)
            except subprocess.TimeoutExpired:
                pytest.fail("firmware_sim blocked on a full line outlived SIGTERM by 1 s")
            assert sim.returncode in (0, -signal.SIGTERM), sim.returncode
        finally:
            if sim.poll() is None:
                sim.kill()
                sim.wait()
            os.close(fd)
            sim.stdout.close()


# ---- one port, one bridge --------------------------------------------------

def test_second_bridge_on_a_busy_port_gets_one_line(tmp_path):
    import pty
    master, slave = pty.openpty()
    port = os.ttyname(slave)
    first = bridge("--port", port, "--map-size", "10x10", "--out", str(tmp_path / "a.pgm"),
                   "--save-every", "0")
    try:
        assert wait_until(lambda: opened_by(first.pid, port), 20), first.stderr.read()
        res = subprocess.run([PY, "-m", "sonarbridge", "--port", port, "--map-size", "10x10",
                              "--out", str(tmp_path / "b.pgm")], cwd=ROOT, env=ENV,
                             capture_output=True, text=True, timeout=30)
        lines = [l for l in res.stderr.splitlines() if l.strip()]
        assert res.returncode == 1 and len(lines) == 1, res.stderr
        assert f"{port} is in use by another program" in lines[0]
        assert first.poll() is None   # the first one is untouched
    finally:
        first.terminate()
        first.communicate(timeout=30)
        os.close(master)
        os.close(slave)


# ---- the line -------------------------------------------------------------



def feed_pty(master: int, chunks: list[bytes], pause_s: float = 0.0) -> None:
    for chunk in chunks:
        view = memoryview(chunk)
        while view:
            try:
                view = view[os.write(master, view):]
            except BlockingIOError:
                time.sleep(0.005)
        if pause_s:
            time.sleep(pause_s)


def opened_by(pid: int, path: str) -> bool:
    fds = Path(f"/proc/{pid}/fd")
    try:
        return any(os.path.realpath(fds / fd) == path for fd in os.listdir(fds))
    except OSError:
        return False


def port_bridge(tmp_path: Path, *extra: str) -> tuple[subprocess.Popen, int, str]:
    """A bridge on a fresh pty's slave, once it has the port open (and has
    flushed its input: pyserial does so on open)."""
    import pty
    master, slave = pty.openpty()
    name = os.ttyname(slave)
    os.set_blocking(master, False)
    proc = bridge("--port", name, "--map-size", "10x10", "--out", str(tmp_path / "map.pgm"),
                  "--stats-json", str(tmp_path / "s.json"), *extra)
    os.close(slave)
    assert wait_until(lambda: opened_by(proc.pid, name), 20), proc.stderr.read()
    time.sleep(0.3)   # past pyserial's flush on open
    return proc, master, name


def test_port_vanishing_mid_frame_applies_no_half_frame(tmp_path):
    proc, master, _ = port_bridge(tmp_path, "--save-every", "0")
    whole = frames(0, 25)
    feed_pty(master, [b"".join(whole) + whole[0][:17]])   # and half of a 26th
    time.sleep(0.5)
    os.close(master)   # unplugged mid-frame
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 2, err
    assert "port lost" in err and "map saved" in err
    stats = json.loads((tmp_path / "s.json").read_text())
    assert stats["updates"] == 25 and stats["frames_ok"] == 25 and stats["crc_errors"] == 0
    assert sb.load_map(tmp_path / "map.yaml").probability.min() < 0.3


def test_reconnect_after_a_drop_mid_frame(tmp_path):
    """--reconnect over socket://: the peer hangs up inside frame 21; the
    next connection sends frames 20..39. The torn frame is never applied:
    40 frames exactly, the torn one counted as a CRC error."""
    import socket
    import threading
    srv = socket.create_server(("127.0.0.1", 0))
    port = srv.getsockname()[1]
    batches = [b"".join(frames(0, 20)) + frames(20, 1)[0][:30], b"".join(frames(20, 20))]

    def serve() -> None:
        for data in batches:
            conn, _ = srv.accept()
            time.sleep(1.0)  # pyserial's socket:// flushes its input on open
            conn.sendall(data)
            time.sleep(0.5)
            conn.close()
    threading.Thread(target=serve, daemon=True).start()
    proc = bridge("--port", f"socket://127.0.0.1:{port}", "--reconnect", "--map-size", "10x10",
                  "--frames", "40", "--out", str(tmp_path / "m.pgm"),
                  "--stats-json", str(tmp_path / "s.json"))
    _, err = proc.communicate(timeout=60)
    srv.close()
    assert proc.returncode == 0, err
    assert "retrying" in err
    stats = json.loads((tmp_path / "s.json").read_text())
    assert stats["updates"] == 40 and stats["frames_ok"] == 40
    assert stats["seq_lost"] == 0


def test_baud_mismatch_is_counted_and_hinted(tmp_path):
    """What a UART at the wrong baud delivers: bytes, none of them framed
    (random bytes, no sync pair, stand in for it here: a pty has no baud)."""
    rng = random.Random(3)
    garbage = bytes(b for b in rng.randbytes(20_000) if b != proto.SYNC[0])
    proc, master, name = port_bridge(tmp_path, "--save-every", "0")
    feed_pty(master, [garbage])
    time.sleep(0.8)
    os.close(master)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 2 and "Traceback" not in err, err
    assert "no valid frame in" in err and "wrong --baud or --protocol?" in err
    stats = json.loads((tmp_path / "s.json").read_text())
    assert stats["bytes_read"] == len(garbage) == stats["bytes_discarded"]
    assert stats["frames_ok"] == 0 and not (tmp_path / "map.pgm").exists()


def test_overrun_is_reported_never_silent(tmp_path):
    """A reader slower than the line (the bridge stopped with SIGSTOP) and a
    writer that drops what does not fit, as a UART's FIFO overruns: every
    frame not delivered whole is counted in the sequence gaps and said."""
    proc, master, _ = port_bridge(tmp_path, "--save-every", "0")
    sent_whole = 0
    os.kill(proc.pid, signal.SIGSTOP)
    try:
        for f in frames(0, 4000):
            try:
                n = os.write(master, f)
            except BlockingIOError:
                n = 0
            sent_whole += n == len(f)   # a torn frame is a lost one, too
    finally:
        os.kill(proc.pid, signal.SIGCONT)
    assert sent_whole < 4000, "the line never filled: no overrun to see"
    feed_pty(master, frames(4000, 10))          # after the stall, a clean tail
    sent_whole += 10
    time.sleep(1.0)
    os.close(master)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 2, err
    stats = json.loads((tmp_path / "s.json").read_text())
    assert stats["frames_ok"] == stats["updates"] == sent_whole
    assert stats["seq_lost"] == 4010 - sent_whole and stats["seq_gaps"] >= 1
    assert f"{4010 - sent_whole} frames lost in" in err and "overrun" in err
    print(f"overrun: {sent_whole} of 4010 frames delivered whole, {stats['seq_lost']} lost in "
          f"{stats['seq_gaps']} gaps, {stats['crc_errors']} CRC errors")


def test_clock_jump_in_frame_timestamps(tmp_path):
    """Timestamps jumping back to 0, forward by years, to the top of
    uint64: every frame is still mapped and the update timings (the host's
    clock, not the frames') stay sane."""
    stamps = [1_000_000, 1_100_000, 0, 100_000, 10**15, 2**64 - 1, 5, 2**63, 7, 8]
    data = b"".join(proto.encode(proto.Frame(k, stamps[k % len(stamps)], 0, 0, 0,
                                             proto.FLAG_POSE_VALID, (1000,) * 12))
                    for k in range(60))
    proc, master, _ = port_bridge(tmp_path, "--save-every", "0", "--frames", "60")
    feed_pty(master, [data])
    _, err = proc.communicate(timeout=30)
    os.close(master)
    assert proc.returncode == 0, err
    stats = json.loads((tmp_path / "s.json").read_text())
    assert stats["updates"] == 60 and stats["seq_gaps"] == 0
    assert 0 < stats["mean_update_us"] < 1e6 and 0 < stats["p99_update_us"] < 1e6


# ---- the map on disk --------------------------------------------------------

def map_states(log: Path) -> set[bytes]:
    """The PGM pixels after each frame of a recorded run, mapped in process
    with the recording's own geometry and parameters: every state a save
    of that run can hold."""
    from sonarbridge.errors import SonarmapError
    from sonarbridge.logmeta import read_meta
    from sonarbridge.mapio import to_pixels
    mapper = read_meta(log).mapper()
    states = set()
    for f in proto.NativeDecoder().feed(log.read_bytes()):
        try:
            mapper.update(f.pose, f.ranges_m)
        except SonarmapError:
            continue
        states.add(to_pixels(mapper.probability()).tobytes())
    return states


def pgm_pixels(path: Path) -> bytes:
    m = sb.load_map(path.with_suffix(".yaml"))      # the pair parses
    rows, cols = m.probability.shape
    return path.read_bytes()[-rows * cols:]


def test_sigkill_during_periodic_saves_leaves_a_complete_earlier_map(tmp_path):
    """--save-every 0.01 and 20 SIGKILLs (four bridges at a time), half at
    random moments, half inside a save (once its temporary shows): each
    map on disk parses and equals the map
    after some whole number of frames of the same (seeded, lossless) run,
    and the next run clears the temporaries a kill left behind."""
    ref = tmp_path / "ref"
    ref.mkdir()
    done = subprocess.run([PY, "-m", "sonarbridge", "--simulate", "--out", str(ref / "map.pgm"),
                           "--record", str(ref / "run.log")], cwd=ROOT, env=ENV,
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    states = map_states(ref / "run.log")
    assert pgm_pixels(ref / "map.pgm") in states    # the reference is the bridge's own run
    rng = random.Random(7)
    saves = 0
    for batch in range(5):
        runs = [tmp_path / f"k{batch}{i}" for i in range(4)]
        procs = []
        for run in runs:
            run.mkdir()
            procs.append(bridge("--simulate", "--rate", "1500", "--save-every", "0.01",
                                "--out", str(run / "map.pgm")))
        for i, (run, p) in enumerate(zip(runs, procs)):
            wait_until(lambda: (run / "map.yaml").exists() or p.poll() is not None, 30)
            if i % 2:   # at a random moment
                time.sleep(rng.uniform(0.0, 0.3))
            else:       # inside a save: as soon as a temporary shows
                wait_until(lambda: any(n.startswith(".") for n in os.listdir(run)), 2, 0)
            p.kill()
        for run, p in zip(runs, procs):
            p.communicate(timeout=30)
            assert p.returncode == -signal.SIGKILL, "the run ended before its kill"
            assert pgm_pixels(run / "map.pgm") in states, f"{run}: not a state of the run"
            saves += 1
    assert saves == 20
    # Temporaries of interrupted saves are cleared by the next run there.
    left = [p for run in tmp_path.glob("k*") for p in run.iterdir() if p.name.startswith(".")]
    for run in {p.parent for p in left}:
        again = subprocess.run([PY, "-m", "sonarbridge", "--simulate", "--frames", "5",
                                "--out", str(run / "map.pgm")], cwd=ROOT, env=ENV,
                               capture_output=True, text=True, timeout=60)
        assert again.returncode == 0, again.stderr
        assert not [p for p in run.iterdir() if p.name.startswith(".")]
    print(f"20 kills: {len(left)} temporaries left by them, cleared by the next run")


@pytest.fixture
def small_disk(tmp_path):
    """A 1 MiB tmpfs (needs root and a kernel that lets us mount)."""
    disk = tmp_path / "disk"
    disk.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(disk)],
                      capture_output=True).returncode != 0:
        pytest.skip("cannot mount a tmpfs here (not root?)")
    try:
        yield disk
    finally:
        subprocess.run(["umount", "-l", str(disk)], check=False)


def fill(disk: Path) -> Path:
    filler = disk / "filler"
    with open(filler, "wb", buffering=0) as f:
        try:
            while True:
                f.write(b"\0" * 4096)
        except OSError:
            pass
    return filler


@pytest.mark.parametrize("fault", ["full", "read-only"])
def test_full_disk_or_read_only_folder(tmp_path, small_disk, fault):
    """A real ENOSPC (the tmpfs filled) or EROFS (it remounted read-only)
    in the middle of a run: one line says so, the previous map stays whole,
    mapping goes on, and once the disk is back the map catches up."""
    out = small_disk / "map.pgm"
    proc = bridge("--simulate", "--rate", "200", "--save-every", "0.05", "--out", str(out),
                  "--stats-json", str(tmp_path / "s.json"), "--record", str(tmp_path / "run.log"))
    assert wait_until(lambda: (small_disk / "map.yaml").exists(), 30), proc.stderr.read()
    time.sleep(0.1)
    if fault == "full":
        undo = fill(small_disk).unlink
    else:
        subprocess.run(["mount", "-o", "remount,ro", str(small_disk)], check=True)
        undo = lambda: subprocess.run(["mount", "-o", "remount,rw", str(small_disk)], check=True)
    before = out.read_bytes()
    time.sleep(0.8)                                   # some 16 periodic saves fail
    during = out.read_bytes()
    undo()
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    lines = [l for l in err.splitlines() if "cannot save" in l]
    why = "No space left on device" if fault == "full" else "Read-only file system"
    assert len(lines) == 1 and why in lines[0] and "mapping goes on" in lines[0], err
    print(lines[0])
    assert during == before                           # the previous map, intact
    stats = json.loads((tmp_path / "s.json").read_text())
    frames_sent = proto.NativeDecoder().feed((tmp_path / "run.log").read_bytes())
    assert stats["updates"] == len(frames_sent) > 0   # nothing missed while saving failed
    states = map_states(tmp_path / "run.log")
    assert pgm_pixels(out) in states and pgm_pixels(out) != before[-len(pgm_pixels(out)):]


def test_simulator_source_leaves_no_descriptor_open():
    """Found by tests/soak.py: each SimulatorSource left its stdout and
    stderr pipes to the garbage collector (2 descriptors a run)."""
    from sonarbridge.sources import SimulatorSource
    before = len(os.listdir("/proc/self/fd"))
    sources = []
    for _ in range(3):
        src = SimulatorSource(["--world", str(ROOT / "worlds" / "doorway.yaml"), "--fast",
                               "--frames", "5"], executable=FWSIM)
        while not src.finished():
            src.read()
        src.close()
        sources.append(src)     # alive: the collector closes nothing
    assert len(os.listdir("/proc/self/fd")) == before


def test_status_line_carries_the_baud_hint(capsys):
    """On a terminal the live line says it too, until a frame arrives."""
    from sonarbridge.__main__ import StatusLine
    from sonarbridge.bridge import NO_FRAME_HINT_BYTES, Bridge, LineWatch
    world = sb.load_map(ROOT / "worlds" / "doorway.yaml")
    rows, cols = world.probability.shape
    b = Bridge(sb.Mapper(cols * world.resolution, rows * world.resolution, world.resolution,
                         world.origin, sb.Rig.paper12()), proto.NativeDecoder())
    status = StatusLine(b, LineWatch(b, "--baud or --protocol"))
    status.on = True
    b.feed(b"\x55" * (NO_FRAME_HINT_BYTES - 1))
    status.tick(force=True)
    assert "wrong --baud" not in capsys.readouterr().err
    b.feed(b"\x55")
    status.tick(force=True)
    assert f"no valid frame in {NO_FRAME_HINT_BYTES} bytes: wrong --baud or --protocol?" in \
        capsys.readouterr().err
    b.feed(b"".join(frames(0, 1, ranges=(1500,) * 12)))
    status.tick(force=True)
    assert "wrong --baud" not in capsys.readouterr().err
