"""Shared by the ARCOS and MAVLink hardware-in-the-loop tests: a robot of
sonarbridge.vehicles on a real pseudo-terminal (its own process), read
through pyserial by an in-process bridge that talks back."""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

import sonarbridge as sb
from sonarbridge.bridge import Bridge
from sonarbridge.protocol import Frame, Talker, decoder_for
from sonarbridge.sources import SimulatorSource
from conftest import ROOT

FWSIM = str(ROOT / "build" / "firmware_sim")
DOORWAY = str(ROOT / "worlds" / "doorway.yaml")
VEHICLE = str(Path(sys.executable).parent / "sonarbridge-vehicle")


def slanted_route(folder: Path) -> str:
    """A route through the doorway world on slanted legs (21.6, -15.7 and
    169.8 degrees), so headings fall between the units a wire carries."""
    path = folder / "slanted_route.csv"
    path.write_text("x,y\n1.0,1.2\n5.3,2.9\n10.9,1.3\n5.9,2.2\n")
    return str(path)


def doorway_mapper(rig: sb.Rig) -> sb.Mapper:
    world = sb.load_map(DOORWAY)
    rows, cols = world.probability.shape
    return sb.Mapper(cols * world.resolution, rows * world.resolution, world.resolution,
                     world.origin, rig, method="fm")


def run_robot(protocol: str, rig_name: str, seed: int, *extra: str,
              timeout_s: float = 120) -> tuple[Bridge, SimulatorSource, Talker]:
    """The robot on a pty, the bridge on its slave, until every byte the
    robot sent has been read; the bridge says goodbye before closing."""
    import os
    os.environ.setdefault("SONARMAP_FIRMWARE_SIM", FWSIM)
    rig = sb.Rig.named(rig_name)
    src = SimulatorSource(["--protocol", protocol, "--world", DOORWAY, "--rig", rig_name,
                           "--seed", str(seed), *extra], executable=VEHICLE)
    bridge = Bridge(doorway_mapper(rig), decoder_for(protocol, rig))
    bridge.frames = []  # every frame the decoder delivered, for the tests
    feed = bridge.decoder.feed
    bridge.decoder.feed = lambda data: _keep(bridge.frames, feed(data))
    talker = Talker(bridge.decoder, src.serial.ser.write)
    try:
        deadline = time.monotonic() + timeout_s
        while not src.finished() and time.monotonic() < deadline:
            talker.poll(time.monotonic())
            bridge.feed(src.read())
        assert src.finished(), "the robot did not finish in time"
        talker.close()
    finally:
        src.close()
    return bridge, src, talker


def packet_report(src: SimulatorSource) -> tuple[int, int, int]:
    """(packets of the frames, damaged packets, replies to the client)."""
    line = [l for l in src.stderr_lines if l.startswith("vehicle: packets")][-1].split()
    return int(line[2]), int(line[4]), int(line[6])


def _keep(into: list[Frame], frames: list[Frame]) -> list[Frame]:
    into += frames
    return frames


def vehicle_report(src: SimulatorSource) -> tuple[int, int]:
    """(frames, damaged) from the robot's last stderr line."""
    line = [l for l in src.stderr_lines if l.startswith("vehicle:")][-1].split()
    return int(line[1]), int(line[3])


def reference_map(rig: sb.Rig, frames: list[Frame]) -> sb.Mapper:
    """The native frames applied directly (each already quantised by the caller)."""
    m = doorway_mapper(rig)
    for f in frames:
        m.update(f.pose, f.ranges_m)
    return m


def agreement(a: sb.Mapper, b: sb.Mapper, thresh: float = 0.7) -> tuple[float, float]:
    """(share of touched cells classified alike (occupied / free / unknown
    at 0.7 / 0.3), largest probability difference)."""
    pa, pb = a.probability(), b.probability()
    prior = a.params["prior_logit"]
    touched = (a.logits() != prior) | (b.logits() != prior)
    cls_a = np.where(pa >= thresh, 2, np.where(pa <= 1 - thresh, 0, 1))
    cls_b = np.where(pb >= thresh, 2, np.where(pb <= 1 - thresh, 0, 1))
    same = float(np.mean(cls_a[touched] == cls_b[touched]))
    return same, float(np.max(np.abs(pa - pb)))


class PtyRobot:
    """A robot written by a test: the master side of a raw pty, read and
    written from a thread; the bridge CLI opens the slave."""

    def __init__(self) -> None:
        import os
        import tty
        self.master, self.slave_fd = os.openpty()
        tty.setraw(self.slave_fd)
        self.slave = os.ttyname(self.slave_fd)
        self.heard = bytearray()

    def read(self, timeout_s: float = 0.05) -> bytes:
        import os
        import select
        r, _, _ = select.select([self.master], [], [], timeout_s)
        if not r:
            return b""
        try:
            data = os.read(self.master, 4096)
        except OSError:
            return b""
        self.heard += data
        return data

    def write(self, data: bytes) -> None:
        import os
        view = memoryview(data)
        while view:
            n = os.write(self.master, view)
            view = view[n:]

    def close(self) -> None:
        import os
        os.close(self.master)
        os.close(self.slave_fd)


def bridge_cli(*args: str, timeout: float = 120) -> "subprocess.Popen[str]":
    import os
    import subprocess
    env = dict(os.environ, SONARMAP_FIRMWARE_SIM=FWSIM)
    return subprocess.Popen([sys.executable, "-m", "sonarbridge", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, cwd=ROOT)


def live_and_replay(protocol: str, rig: str, folder: Path) -> tuple[bytes, bytes, dict]:
    """The CLI on the simulated robot with --record, then --replay of that
    log: (live map bytes, replayed map bytes, live stats)."""
    import json
    import subprocess
    env = dict(__import__("os").environ, SONARMAP_FIRMWARE_SIM=FWSIM)
    common = ["--protocol", protocol, "--rig", rig, "--map-size", "12x7", "--origin", "0,0"]
    live = subprocess.run([sys.executable, "-m", "sonarbridge", "--simulate", *common,
                           "--record", str(folder / "rec.log"), "--out", str(folder / "live.pgm"),
                           "--stats-json", str(folder / "live.json")],
                          capture_output=True, text=True, env=env, cwd=ROOT, timeout=120)
    assert live.returncode == 0, live.stderr
    replay = subprocess.run([sys.executable, "-m", "sonarbridge", "--replay", str(folder / "rec.log"),
                             *common, "--out", str(folder / "replay.pgm")],
                            capture_output=True, text=True, env=env, cwd=ROOT, timeout=120)
    assert replay.returncode == 0, replay.stderr
    return ((folder / "live.pgm").read_bytes(), (folder / "replay.pgm").read_bytes(),
            json.loads((folder / "live.json").read_text()))
