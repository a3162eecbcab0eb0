"""End-to-end speed of the bridge on a real pseudo-terminal:
1. --simulate --fast: firmware_sim as fast as the pty takes, the bridge
   decoding and mapping in this process; frames per second end to end.
2. A 115200-baud ring: firmware_sim paced at the line's frame rate for 12
   sensors (11520 B/s / 56 B = 205 frames/s); the bridge's CPU share of
   one core (process CPU time / wall time; the simulator is another
   process). A pty has no baud rate, so the pacing stands in for it.
Run: .venv/bin/python bench/bridge_speed.py   (from the repository root)"""
from __future__ import annotations

import time

from sonarbridge import protocol as proto
from sonarbridge.bridge import Bridge
from sonarbridge.mapper import Mapper
from sonarbridge.rig import Rig
from sonarbridge.sources import SimulatorSource

WORLD = "worlds/office.yaml"
LINE_FPS = 115200 / 10 / 56


def run(sim_args: list[str], seconds: float | None = None) -> tuple[int, float, float]:
    src = SimulatorSource(["--world", WORLD, "--loop", *sim_args], executable="build/firmware_sim")
    bridge = Bridge(Mapper(20.0, 14.0, 0.1, (0.0, 0.0), Rig.paper12()), proto.NativeDecoder())
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        while not src.finished():
            bridge.feed(src.read())
            if seconds is not None and time.perf_counter() - t0 >= seconds:
                break
    finally:
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        src.close()
    return bridge.stats.updates, wall, cpu


def main() -> None:
    n, wall, cpu = run(["--fast", "--frames", "5000"])
    print(f"--simulate --fast: {n} frames in {wall:.2f} s = {n / wall:,.0f} frames/s end to end "
          f"(decode + update), bridge CPU {100 * cpu / wall:.0f}% of a core")
    n, wall, cpu = run(["--rate", f"{LINE_FPS:.1f}"], seconds=10.0)
    print(f"115200-baud line ({LINE_FPS:.0f} frames/s of 12 sensors): {n} frames in {wall:.1f} s, "
          f"bridge CPU {100 * cpu / wall:.1f}% of one core")


if __name__ == "__main__":
    main()
