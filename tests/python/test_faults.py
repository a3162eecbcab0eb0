"""Serial-line and process faults (issue 12, item 4), each over a real
pseudo-terminal or socket:// with the bridge as a subprocess: what a robot
on a noisy line meets, and what the bridge must do about it."""
from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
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

def test_sigkilled_bridge_leaves_no_firmware_sim():
    """20 SIGKILLs at random moments of a run (four bridges at a time):
    every firmware_sim ends by itself within a short grace period. The
    simulator holds the pty master and a slave of its own, so it sees no
    hang-up when the bridge dies; it watches its stdin, which the bridge
    keeps open (and Linux's PR_SET_PDEATHSIG as a second layer)."""
    rng = random.Random(12)
    leftovers = []
    for _ in range(5):
        procs = [bridge("--simulate", "--rate", "400", "--out", os.devnull + ".pgm",
                        "--save-every", "0") for _ in range(4)]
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


def test_sigterm_ends_a_blocked_firmware_sim_promptly():
    """A reader that opened the slave and stopped reading: firmware_sim is
    blocked on a full line; SIGTERM at random moments ends it within 1 s."""
    rng = random.Random(5)
    for _ in range(6):
        sim = subprocess.Popen([FWSIM, "--pty", "--fast", "--loop", "--world",
                                str(ROOT / "worlds" / "doorway.yaml")],
                               stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        slave = sim.stdout.readline().strip()
        fd = os.open(slave, os.O_RDONLY | os.O_NOCTTY)   # opened, never read
        try:
            time.sleep(rng.uniform(0.0, 0.3))
            sim.terminate()
            sim.wait(timeout=1.0)
        finally:
            if sim.poll() is None:
                sim.kill()
                sim.wait()
            os.close(fd)
            sim.stdout.close()
