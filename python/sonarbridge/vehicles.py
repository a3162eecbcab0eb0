"""Robots for tests and demos: a Pioneer speaking ARCOS and an autopilot
speaking MAVLink, each on a real pseudo-terminal.

Neither samples sonar itself. firmware_sim drives the route through the
world and writes its native frames to a file; the robot here sends each
of those frames in its own protocol, so the same world, rig and seed give
the same readings on every wire, and a map can be compared with the
native path's. What each protocol cannot carry exactly is quantised as
the protocol does: ARCOS headings to 4096ths of a turn, MAVLink ranges to
centimetres (and poses to float32).

    python -m sonarbridge.vehicles --protocol arcos --world worlds/doorway.yaml \\
        --rig pioneer-p3dx [--seed N] [--pty] [--flip P] [--drop P] [--garbage P]
        [--truncate P] [--truth FILE]
        [firmware_sim options, e.g. --dropout 0.05]

With --pty the slave device is the first line of stdout; after the last
frame a line "sent F frames B bytes" follows, as firmware_sim prints.
The robot waits for its client: a Pioneer sends SIPs once SYNC0/1/2 and
OPEN came (sonar readings once SONAR 1 came), an autopilot streams once
SET_MESSAGE_INTERVAL asked for ranges and a pose (and acknowledges it).
"""
from __future__ import annotations

import argparse
import math
import os
import random
import select
import subprocess
import sys
import tempfile
import time
import tty
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO, Protocol

from pymavlink.dialects.v20 import common as mavc

from . import arcos
from .errors import USER_ERRORS, SourceError, one_line
from .protocol import NO_ECHO_MM, Frame, NativeDecoder
from .rig import Rig
from .sources import find_firmware_sim

LINGER_S = 30.0


def vehicle_executable() -> str:
    """The sonarbridge-vehicle script beside this Python, or on PATH."""
    import shutil
    beside = Path(sys.executable).parent / "sonarbridge-vehicle"
    found = str(beside) if beside.is_file() else shutil.which("sonarbridge-vehicle")
    if found is None:
        raise OSError("sonarbridge-vehicle not found: install sonarbridge (pip install ./python)")
    return found


def native_frames(world: str, rig: str, seed: int, route: str | None = None,
                  frames: int | None = None, sim_args: tuple[str, ...] = (),
                  executable: str | None = None) -> list[Frame]:
    """firmware_sim's clean frames for a world, rig and seed."""
    exe = executable or find_firmware_sim()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "native.log"
        cmd = [exe, "--world", world, "--rig", Rig.file_of(rig), "--seed", str(seed), "--fast",
               "--out", str(out), *sim_args]
        if route:
            cmd += ["--route", route]
        if frames:
            cmd += ["--frames", str(frames)]
        run = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        if run.returncode != 0:
            raise SourceError(run.stderr.strip() or f"firmware_sim exit {run.returncode}")
        dec = NativeDecoder()
        got = dec.feed(out.read_bytes())
    if dec.stats.bytes_discarded or not got:
        raise SourceError("firmware_sim wrote no clean frames")
    return got


class Robot(Protocol):
    """One side of a protocol: hears the client and answers (packets),
    sends each frame as packets; faults hit the frames' packets only."""
    def hear(self, data: bytes, now_s: float) -> list[bytes]: ...
    def next_frame(self, now_s: float) -> list[bytes] | None: ...
    def done(self) -> bool: ...


# ---- Pioneer ----------------------------------------------------------------

def arcos_heading(theta_rad: float) -> int:
    """THPOS of a heading: the nearest 4096th of a turn, 0..4095."""
    return round(theta_rad * arcos.HEADING_UNITS / (2 * math.pi)) % arcos.HEADING_UNITS


class Pioneer:
    """The robot's half of ARCOS: echoes the sync packets, opens, and sends
    one standard SIP per native frame (every sonar of the ring)."""

    def __init__(self, rig: Rig, frames: list[Frame]) -> None:
        self.frames = frames
        self.k = 0
        self.state = "sync0"
        self.sonar_on = False
        self.commands: list[int] = []
        self.last_command_s = 0.0
        self.watchdog_trips = 0
        self._buf = bytearray()
        # A reading of "nothing" is the sonar's longest range, as on the robot.
        self.max_mm = [min(math.ceil(s.z_max_m * 1000), 0xFFFF) for s in rig.sensors]

    def hear(self, data: bytes, now_s: float) -> list[bytes]:
        self._buf += data
        reply: list[bytes] = []
        while True:
            start = self._buf.find(arcos.HEADER)
            if start < 0 or len(self._buf) - start < 3:
                break
            size = 3 + self._buf[start + 2]
            if len(self._buf) - start < size:
                break
            pkt = bytes(self._buf[start:start + size])
            del self._buf[:start + size]
            payload = pkt[3:-2]
            if not payload or arcos.checksum(payload) != int.from_bytes(pkt[-2:], "big"):
                continue
            answer = self._command(payload, now_s)
            if answer:
                reply.append(answer)
        return reply

    def _command(self, payload: bytes, now_s: float) -> bytes:
        cmd = payload[0]
        self.commands.append(cmd)
        self.last_command_s = now_s
        if self.state == "sync0" and cmd == arcos.SYNC0:
            self.state = "sync1"
            return arcos.command(arcos.SYNC0)
        if self.state == "sync1" and cmd == arcos.SYNC1:
            self.state = "sync2"
            return arcos.command(arcos.SYNC1)
        if self.state == "sync2" and cmd == arcos.SYNC2:
            self.state = "wait_open"
            return arcos.packet(b"\x02sim\0Pioneer\0p3dx-sh\0")
        if self.state == "wait_open" and cmd == arcos.OPEN:
            self.state = "open"
        elif self.state == "open" and cmd == arcos.CLOSE:
            self.state = "sync0"
            self.sonar_on = False
        elif self.state == "open" and cmd == arcos.SONAR:
            self.sonar_on = len(payload) >= 4 and payload[2] != 0
        elif self.state.startswith("sync") and cmd != arcos.SYNC0:
            self.state = "sync0"   # out of step: the client starts over
        return b""

    def next_frame(self, now_s: float) -> list[bytes] | None:
        if self.state != "open" or not self.sonar_on or self.done():
            return None
        if now_s - self.last_command_s > 2.0:
            self.watchdog_trips += 1   # ARCOS would stop the motors, not the SIPs
            self.last_command_s = now_s
        f = self.frames[self.k]
        moved = self.k > 0 and (f.x_mm, f.y_mm) != (self.frames[self.k - 1].x_mm, self.frames[self.k - 1].y_mm)
        self.k += 1
        body = bytes((arcos.SIP_MOVING if moved else arcos.SIP_STOPPED,))
        body += (f.x_mm % arcos.POS_WRAP).to_bytes(2, "little")
        body += (f.y_mm % arcos.POS_WRAP).to_bytes(2, "little")
        body += arcos_heading(f.theta_urad * 1e-6).to_bytes(2, "little")
        body += bytes(4) + bytes((121, 0, 0)) + bytes(4) + bytes((0, len(f.range_mm)))
        for k, mm in enumerate(f.range_mm):
            body += bytes((k,)) + (self.max_mm[k] if mm == NO_ECHO_MM else mm).to_bytes(2, "little")
        return [arcos.packet(body + bytes(10))]   # ARCOS's later fields, zero

    def done(self) -> bool:
        return self.k >= len(self.frames)


# ---- autopilot ----------------------------------------------------------------

def mavlink_orientation(yaw_flu_rad: float) -> tuple[int, list[float]]:
    """MAV_SENSOR_ORIENTATION of a sensor facing yaw (FLU, anticlockwise):
    YAW_0..YAW_315 where it is a multiple of 45 degrees, else CUSTOM with
    the FRD quaternion."""
    yaw_frd_deg = -math.degrees(yaw_flu_rad) % 360.0
    step = yaw_frd_deg / 45.0
    if abs(step - round(step)) < 1e-6:
        return round(step) % 8, [0.0, 0.0, 0.0, 0.0]
    half = math.radians(yaw_frd_deg) / 2
    return mavc.MAV_SENSOR_ROTATION_CUSTOM, [math.cos(half), 0.0, 0.0, math.sin(half)]


def centimetres(mm: int) -> int:
    return (mm + 5) // 10


class Autopilot:
    """An ArduPilot-like autopilot (system 1, component 1): HEARTBEAT at
    1 Hz, COMMAND_ACK to SET_MESSAGE_INTERVAL, and once ranges and a pose
    are asked for, per native frame LOCAL_POSITION_NED + ATTITUDE (or
    ODOMETRY) and one DISTANCE_SENSOR per sonar."""

    def __init__(self, rig: Rig, frames: list[Frame], v1: bool = False, odometry: bool = False) -> None:
        self.frames = frames
        self.k = 0
        self.v1 = v1
        self.odometry = odometry
        self.mav = mavc.MAVLink(None, srcSystem=1, srcComponent=1)
        self.parser = mavc.MAVLink(None)
        self.parser.robust_parsing = True
        self.intervals: dict[int, float] = {}
        self.heard_heartbeat = False
        self.last_heartbeat_s: float | None = None
        self.sensors = []
        for s in rig.sensors:
            orientation, q = mavlink_orientation(s.yaw_rad)
            self.sensors.append((round(s.z_min_m * 100), round(s.z_max_m * 100), orientation, q, s.cone_rad))

    def _pack(self, msg) -> bytes:
        data = bytes(msg.pack(self.mav, force_mavlink1=self.v1))
        self.mav.seq = (self.mav.seq + 1) % 256
        return data

    def hear(self, data: bytes, now_s: float) -> list[bytes]:
        reply: list[bytes] = []
        for msg in self.parser.parse_buffer(data) or []:
            kind = msg.get_type()
            if kind == "HEARTBEAT":
                self.heard_heartbeat = True
            elif kind == "COMMAND_LONG" and msg.command == mavc.MAV_CMD_SET_MESSAGE_INTERVAL:
                self.intervals[int(msg.param1)] = msg.param2
                reply.append(self._pack(self.mav.command_ack_encode(msg.command, mavc.MAV_RESULT_ACCEPTED)))
        if self.last_heartbeat_s is None or now_s - self.last_heartbeat_s >= 1.0:
            self.last_heartbeat_s = now_s
            reply.append(self._heartbeat())
        return reply

    def _heartbeat(self) -> bytes:
        return self._pack(self.mav.heartbeat_encode(mavc.MAV_TYPE_GROUND_ROVER, mavc.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                                    0, 0, mavc.MAV_STATE_ACTIVE))

    def streaming(self) -> bool:
        pose = mavc.MAVLINK_MSG_ID_ODOMETRY if self.odometry else mavc.MAVLINK_MSG_ID_LOCAL_POSITION_NED
        return mavc.MAVLINK_MSG_ID_DISTANCE_SENSOR in self.intervals and \
            (pose in self.intervals or mavc.MAVLINK_MSG_ID_LOCAL_POSITION_NED in self.intervals)

    def next_frame(self, now_s: float) -> list[bytes] | None:
        if not self.streaming() or self.done():
            return None
        f = self.frames[self.k]
        self.k += 1
        t_ms = f.timestamp_us // 1000
        x, y, theta = f.pose
        yaw_ned = math.remainder(math.pi / 2 - theta, 2 * math.pi)
        if self.odometry:
            q = [math.cos(yaw_ned / 2), 0.0, 0.0, math.sin(yaw_ned / 2)]
            out = [self._pack(self.mav.odometry_encode(f.timestamp_us, mavc.MAV_FRAME_LOCAL_NED,
                                                       mavc.MAV_FRAME_BODY_FRD, y, x, 0.0, q, 0, 0, 0, 0, 0, 0,
                                                       [math.nan] * 21, [math.nan] * 21))]
        else:
            out = [self._pack(self.mav.local_position_ned_encode(t_ms, y, x, 0.0, 0, 0, 0)),
                   self._pack(self.mav.attitude_encode(t_ms, 0.0, 0.0, yaw_ned, 0, 0, 0))]
        for k, mm in enumerate(f.range_mm):
            lo, hi, orientation, q, fov = self.sensors[k]
            cm = hi + 1 if mm == NO_ECHO_MM else centimetres(mm)
            out.append(self._pack(self.mav.distance_sensor_encode(
                t_ms, lo, hi, min(cm, 0xFFFF), mavc.MAV_DISTANCE_SENSOR_ULTRASOUND, k, orientation, 0,
                horizontal_fov=fov, quaternion=q)))
        return out

    def done(self) -> bool:
        return self.k >= len(self.frames)


# ---- the line ------------------------------------------------------------

class Faults:
    """firmware_sim's faults, from their own seeded stream: per packet,
    1-40 garbage bytes before it (the packet itself intact) or a cut
    after a random length; per byte, one bit flipped or the byte dropped."""

    def __init__(self, flip: float = 0.0, drop: float = 0.0, garbage: float = 0.0,
                 truncate: float = 0.0, seed: int = 1) -> None:
        self.flip, self.drop, self.garbage, self.truncate = flip, drop, garbage, truncate
        self.rng = random.Random(seed * 0x9E3779B1 + 17)

    def apply(self, data: bytes) -> tuple[bytes, bool]:
        """The packet as the line delivers it, and whether it was damaged."""
        if not (self.flip or self.drop or self.garbage or self.truncate):
            return data, False
        out = bytearray()
        damaged = False
        if self.garbage and self.rng.random() < self.garbage:
            out += self.rng.randbytes(self.rng.randint(1, 40))
        if self.truncate and self.rng.random() < self.truncate:
            data = data[:self.rng.randrange(len(data))]
            damaged = True
        for b in data:
            if self.drop and self.rng.random() < self.drop:
                damaged = True
                continue
            if self.flip and self.rng.random() < self.flip:
                b ^= 1 << self.rng.randrange(8)
                damaged = True
            out.append(b)
        return bytes(out), damaged


@dataclass
class LineCount:
    frames: int = 0
    damaged_frames: int = 0
    packets: int = 0            # of the frames
    damaged_packets: int = 0
    replies: int = 0            # answers to the client, never faulted
    bytes_sent: int = 0


def serve(robot: Robot, faults: Faults, go_on_stdin: bool, rate_hz: float | None,
          truth: BinaryIO | None, linger_s: float = LINGER_S) -> LineCount:
    """Runs the robot on a new pseudo-terminal until its frames are sent and
    the reader has gone (or ``linger_s``)."""
    master, slave = os.openpty()
    tty.setraw(slave)  # no echo, no line editing: a serial line
    print(os.ttyname(slave), flush=True)
    if go_on_stdin and not sys.stdin.readline():
        raise SystemExit("vehicle: stdin closed before go")
    if go_on_stdin:
        os.close(slave)   # the reader has it open: when it closes, reads fail
        slave = -1
    os.set_blocking(master, False)
    pending = bytearray()
    n = LineCount()
    t0 = time.monotonic()
    t_done: float | None = None
    reported = False
    busy = False   # a frame went out last time: do not wait for the client
    while True:
        now = time.monotonic() - t0
        wait = 0.0 if busy and len(pending) < 4096 else 0.01
        ready_r, ready_w, _ = select.select([master], [master] if pending else [], [], wait)
        if ready_r:
            try:
                heard = os.read(master, 4096)
            except OSError:
                break   # the reader closed its end
        else:
            heard = b""
        for reply in robot.hear(heard, now):
            pending += reply
            n.replies += 1
        due = rate_hz is None or now >= n.frames / rate_hz
        busy = False
        if len(pending) < 4096 and due:
            packets = robot.next_frame(now)
            busy = packets is not None
            if packets is not None:
                hit_frame = False
                for data in packets:
                    if truth is not None:
                        truth.write(data)
                    data, hit = faults.apply(data)
                    pending += data
                    n.packets += 1
                    n.damaged_packets += hit
                    hit_frame |= hit
                n.frames += 1
                n.damaged_frames += hit_frame
        if pending and (ready_w or not ready_r):
            try:
                wrote = os.write(master, pending)
            except BlockingIOError:
                wrote = 0
            except OSError:
                break
            n.bytes_sent += wrote
            del pending[:wrote]
        if robot.done() and not pending:
            if not reported:
                print(f"sent {n.frames} frames {n.bytes_sent} bytes", flush=True)
                reported = True
                t_done = now
            if now - (t_done or now) > linger_s:
                break
    os.close(master)
    if slave >= 0:
        os.close(slave)
    return n


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sonarbridge.vehicles", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--protocol", required=True, choices=["arcos", "mavlink"])
    ap.add_argument("--world", required=True)
    ap.add_argument("--rig", default="paper12")
    ap.add_argument("--route")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--frames", type=int)
    ap.add_argument("--rate", type=float, help="frames per second (default: as fast as the line takes)")
    ap.add_argument("--fast", action="store_true", help="as fast as the line takes (the default)")
    ap.add_argument("--pty", action="store_true", help="a pseudo-terminal (the only line there is)")
    ap.add_argument("--go-on-stdin", action="store_true", help="send nothing before a line on stdin")
    ap.add_argument("--flip", type=float, default=0.0, help="chance per byte of one flipped bit")
    ap.add_argument("--drop", type=float, default=0.0, help="chance per byte of being dropped")
    ap.add_argument("--garbage", type=float, default=0.0, help="chance per packet of 1-40 random bytes before it")
    ap.add_argument("--truncate", type=float, default=0.0, help="chance per packet of being cut short")
    ap.add_argument("--truth", help="file for the clean bytes")
    ap.add_argument("--v1", action="store_true", help="MAVLink 1 messages")
    ap.add_argument("--odometry", action="store_true", help="ODOMETRY instead of LOCAL_POSITION_NED + ATTITUDE")
    ap.add_argument("--linger", type=float, default=LINGER_S)
    args, sim_args = ap.parse_known_args(argv)   # the rest is firmware_sim's
    for name in ("flip", "drop", "garbage", "truncate"):
        if not 0.0 <= getattr(args, name) <= 1.0:
            ap.error(f"--{name} needs a probability in [0, 1]")
    try:
        rig = Rig.named(args.rig)
        frames = native_frames(args.world, args.rig, args.seed, args.route, args.frames, tuple(sim_args))
    except USER_ERRORS as exc:
        print(f"vehicle: {one_line(exc)}", file=sys.stderr)
        return 1
    robot: Robot = Pioneer(rig, frames) if args.protocol == "arcos" else \
        Autopilot(rig, frames, v1=args.v1, odometry=args.odometry)
    truth = open(args.truth, "wb") if args.truth else None
    try:
        faults = Faults(args.flip, args.drop, args.garbage, args.truncate, args.seed)
        n = serve(robot, faults, args.go_on_stdin, args.rate, truth, args.linger)
    finally:
        if truth is not None:
            truth.close()
    print(f"vehicle: packets {n.packets} damaged {n.damaged_packets} replies {n.replies}", file=sys.stderr)
    print(f"vehicle: {n.frames} frames, {n.damaged_frames} damaged by faults, {n.bytes_sent} bytes",
          file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
