"""How many twelve-sensor frames per second the ARCOS and MAVLink readers
take on one core, from the streams sonarbridge.vehicles sends (one SIP per
frame; LOCAL_POSITION_NED + ATTITUDE + 12 DISTANCE_SENSOR per frame), in
4096-byte reads. Run: .venv/bin/python bench/robots_decode_speed.py"""
from __future__ import annotations

from decode_speed import frames_per_s   # bench/, beside this script
from sonarbridge.protocol import FLAG_POSE_VALID, Frame, decoder_for
from sonarbridge.rig import Rig
from sonarbridge.vehicles import Autopilot, Pioneer


def stream(robot, n_frames: int) -> bytes:
    out = []
    for _ in range(n_frames):
        out += robot.next_frame(0.0)
    return b"".join(out)


def main(n_frames: int = 5_000, repeats: int = 7, chunk: int = 4096) -> None:
    rig = Rig.paper12()
    frames = [Frame(k, k * 100_000, 1000 + k, 2000 - k, (k * 1000) % 3_000_000, FLAG_POSE_VALID,
                    tuple(100 + (k * 7 + j * 131) % 2800 for j in range(12))) for k in range(n_frames)]
    pioneer = Pioneer(rig, frames)
    pioneer.state, pioneer.sonar_on = "open", True
    autopilot = Autopilot(rig, frames)
    autopilot.intervals = {132: 1e5, 32: 1e5, 30: 1e5}
    for name, data in (("arcos", stream(pioneer, n_frames)), ("mavlink", stream(autopilot, n_frames))):
        line = frames_per_s(lambda: decoder_for(name, rig), data, n_frames, repeats, chunk)
        print(f"{name} reader, 12 sensors, {len(data) / n_frames:.0f} bytes a frame, "
              f"{chunk}-byte reads: {line}")

if __name__ == "__main__":
    main()
