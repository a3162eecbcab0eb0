"""Pioneer ARCOS: the client side of the robot's serial protocol.

Packets both ways are ``FA FB``, a byte count (the bytes that follow,
checksum included; at most 200), the payload, and a 16-bit checksum sent
high byte first: the payload summed as big-endian words, modulo 2^16, an
odd last byte XORed in. The robot sends a standard server information
packet (SIP, type 0x32 stopped / 0x33 moving) every cycle (100 ms) with
the odometry pose and the sonar readings new since the last SIP as
(number, range) pairs. Each SIP with readings becomes one partial
``Frame`` (``sensors`` names the rig sonars that fired).

The client handshake (``poll``): SYNC0, SYNC1, SYNC2, each echoed by the
robot (SYNC2's reply carries its name, class and subclass), then OPEN,
ENABLE 1 and SONAR 1; afterwards a PULSE every 0.5 s keeps the robot's
watchdog fed; ``close()`` says CLOSE. Decoding does not depend on the
handshake, so a recorded stream replays to the same frames.
"""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

from .errors import InputError
from .protocol import (BAD_CHECK, FLAG_ODOM_RESET, FLAG_POSE_VALID, NO_ECHO_MM, TAKEN,
                       DecoderStats, Frame, scan_packets)

if TYPE_CHECKING:
    from .rig import Rig

HEADER = b"\xfa\xfb"
MAX_COUNT = 200                      # ARCOS's largest byte count
SYNC0, SYNC1, SYNC2 = 0, 1, 2        # handshake; after it the same numbers mean:
PULSE, OPEN, CLOSE = 0, 1, 2
ENABLE, SONAR = 4, 28
ARG_INT, ARG_NINT = 0x3B, 0x1B       # argument types: positive / negative integer
SIP_STOPPED, SIP_MOVING = 0x32, 0x33
SIP_FIXED_BYTES = 20                 # type .. sonar count; the pairs follow
POS_WRAP = 1 << 15                   # XPOS and YPOS carry 15 bits
HEADING_UNITS = 4096                 # THPOS: 4096ths of a turn
SIP_CYCLE_US = 100_000               # ARCOS's default SIP period
PULSE_PERIOD_S = 0.5                 # the watchdog trips after 2 s without a command
SYNC_RETRY_S = 0.5

_SIP_HEAD = struct.Struct("<BHHhhhBBBhHBB")  # type x y th lvel rvel batt stallL stallR ctl flags compass n


def checksum(payload: bytes | bytearray | memoryview) -> int:
    """ARCOS's checksum of a payload (the bytes between count and checksum)."""
    n = len(payload)
    c = 0
    for i in range(0, n - 1, 2):
        c = (c + ((payload[i] << 8) | payload[i + 1])) & 0xFFFF
    if n % 2:
        c ^= payload[n - 1]
    return c


def packet(payload: bytes) -> bytes:
    """A whole packet around a payload."""
    if not 1 <= len(payload) <= MAX_COUNT - 2:
        raise ValueError(f"an ARCOS payload holds 1..{MAX_COUNT - 2} bytes, not {len(payload)}")
    return HEADER + bytes((len(payload) + 2,)) + payload + checksum(payload).to_bytes(2, "big")


def command(number: int, arg: int | None = None) -> bytes:
    """A client command packet, with an optional integer argument."""
    if arg is None:
        return packet(bytes((number,)))
    if not -0xFFFF <= arg <= 0xFFFF:
        raise ValueError(f"ARCOS integer argument {arg} out of range")
    return packet(bytes((number, ARG_INT if arg >= 0 else ARG_NINT)) + struct.pack("<H", abs(arg)))


def _measure(buf: bytearray, pos: int, end: int) -> int | None:
    """A packet's size from its byte count (3..MAX_COUNT)."""
    if end - pos < 3:
        return None
    count = buf[pos + 2]
    return 3 + count if 3 <= count <= MAX_COUNT else 0


@dataclass
class ArcosStats(DecoderStats):
    """``frames_ok``: SIPs delivered as frames; ``crc_errors``: checksum
    failures; ``bad_headers``: a byte count outside 3..200."""
    sips: int = 0                # standard SIPs with a good checksum
    sips_short: int = 0          # ... too short for their sonar count: dropped
    sonar_readings: int = 0
    unknown_sonar: int = 0       # sonar numbers the rig does not have: dropped
    repeated_sonar: int = 0      # a sonar twice in one SIP: the later reading kept
    other_packets: int = 0       # good packets of other types (config, encoder, IO)
    sync_replies: int = 0
    handshake_restarts: int = 0
    commands_sent: int = 0


@dataclass
class ArcosDecoder:
    """SIPs in, partial frames out, and the client's half of the talk.

    ``n_sensors`` is the rig's size (sonar numbers at or above it are
    counted and dropped); ``dist_conv`` and ``range_conv`` are ARIA's
    DistConvFactor and RangeConvFactor (mm per robot unit: 1 on ARCOS
    robots, e.g. 0.485 on an AROS-era P3-DX); ``enable_motors`` sends
    ENABLE 1 after OPEN, as ARIA does."""

    name: ClassVar[str] = "arcos"
    n_sensors: int = 16
    dist_conv: float = 1.0
    range_conv: float = 1.0
    enable_motors: bool = True
    stats: ArcosStats = field(default_factory=ArcosStats)
    robot_name: str | None = None                # from the SYNC2 reply
    state: str = "sync0"                         # sync0, sync1, sync2, open, closed
    _buf: bytearray = field(default_factory=bytearray, repr=False)
    _frames: list[Frame] = field(default_factory=list, repr=False)   # taken by this feed
    _out: bytearray = field(default_factory=bytearray, repr=False)
    _last_sent_s: float | None = field(default=None, repr=False)
    _raw_xy: tuple[int, int] | None = field(default=None, repr=False)
    _xy: list[int] = field(default_factory=lambda: [0, 0], repr=False)
    _reset: bool = field(default=True, repr=False)

    @classmethod
    def for_rig(cls, rig: "Rig | None") -> "ArcosDecoder":
        table: dict[str, Any] = dict(rig.protocols.get("arcos", {})) if rig is not None else {}
        known = {"dist_conv_factor", "range_conv_factor", "enable_motors"}
        unknown = set(table) - known
        if unknown:
            raise InputError(f"rig {rig.name if rig else ''} [arcos]: unknown key(s) {', '.join(sorted(unknown))}")
        factors = {}
        for key in ("dist_conv_factor", "range_conv_factor"):
            v = table.get(key, 1.0)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 < v < 1e3:
                raise InputError(f"rig {rig.name if rig else ''} [arcos] {key} must be a positive number, not {v!r}")
            factors[key] = float(v)
        enable = table.get("enable_motors", True)
        if not isinstance(enable, bool):
            raise InputError(f"rig {rig.name if rig else ''} [arcos] enable_motors must be true or false")
        return cls(n_sensors=len(rig) if rig is not None else 16, dist_conv=factors["dist_conv_factor"],
                   range_conv=factors["range_conv_factor"], enable_motors=enable)

    # ---- robot to us ------------------------------------------------------

    def feed(self, data: bytes) -> list[Frame]:
        self._buf += data
        scan_packets(self._buf, self.stats, (HEADER,), _measure, self._check)
        out, self._frames = self._frames, []
        return out

    def _check(self, buf: bytearray, pos: int, size: int, end: int) -> int:
        payload = bytes(buf[pos + 3:pos + size - 2])
        if checksum(payload) != (buf[pos + size - 2] << 8) | buf[pos + size - 1]:
            return BAD_CHECK
        frame = self._packet(payload)
        if frame is not None:
            self._frames.append(frame)
        return TAKEN

    def _packet(self, payload: bytes) -> Frame | None:
        kind = payload[0]
        if kind in (SIP_STOPPED, SIP_MOVING):
            return self._sip(payload)
        if (kind in (SYNC0, SYNC1) and len(payload) == 1) or kind == SYNC2:
            self._sync_reply(kind, payload)
        else:
            self.stats.other_packets += 1
        return None

    def _sip(self, payload: bytes) -> Frame | None:
        stats = self.stats
        if len(payload) < SIP_FIXED_BYTES:
            stats.sips_short += 1
            return None
        _, rx, ry, th, _, _, _, _, _, _, _, _, n = _SIP_HEAD.unpack_from(payload)
        if len(payload) < SIP_FIXED_BYTES + 3 * n:
            stats.sips_short += 1
            return None
        stats.sips += 1
        rx, ry = rx & (POS_WRAP - 1), ry & (POS_WRAP - 1)
        flags = FLAG_POSE_VALID
        if self._raw_xy is None or self._reset:
            # The first pose after (re)connecting is taken as sent, 0..32767.
            self._xy = [rx, ry]
            flags |= FLAG_ODOM_RESET if self._raw_xy is not None else 0
            self._reset = False
        else:
            for k, (new, old) in enumerate(zip((rx, ry), self._raw_xy)):
                step = (new - old) & (POS_WRAP - 1)
                self._xy[k] += step - POS_WRAP if step >= POS_WRAP // 2 else step
        self._raw_xy = (rx, ry)
        # th may be sent signed or as 0..4095; mod 4096 both mean the same.
        theta = (th % HEADING_UNITS) * (2 * math.pi / HEADING_UNITS)
        if theta > math.pi:
            theta -= 2 * math.pi
        # A frame names each sensor once (as MAVLink's and native frames
        # do); a sonar listed twice in one SIP keeps its later reading.
        readings: dict[int, int] = {}
        for k in range(n):
            number, rng = struct.unpack_from("<BH", payload, SIP_FIXED_BYTES + 3 * k)
            stats.sonar_readings += 1
            if number >= self.n_sensors:
                stats.unknown_sonar += 1
                continue
            if number in readings:
                stats.repeated_sonar += 1
                del readings[number]
            readings[number] = min(round(rng * self.range_conv), NO_ECHO_MM)
        if not readings:
            return None
        sensors, ranges = list(readings), list(readings.values())
        seq = stats.sips - 1
        stats.frames_ok += 1
        return Frame(seq & 0xFFFFFFFF, seq * SIP_CYCLE_US, round(self._xy[0] * self.dist_conv),
                     round(self._xy[1] * self.dist_conv), round(theta * 1e6), flags,
                     tuple(ranges), tuple(sensors))

    def _sync_reply(self, kind: int, payload: bytes) -> None:
        self.stats.sync_replies += 1
        if kind == SYNC2 and len(payload) > 1:
            words = payload[1:].split(b"\0")
            self.robot_name = " ".join(w.decode("latin-1") for w in words[:3] if w)
            self._reset = True  # OPEN restarts the robot's odometry
        step = {"sync0": SYNC0, "sync1": SYNC1, "sync2": SYNC2}.get(self.state)
        if step is None or kind != step:
            return
        if kind == SYNC0:
            self._send(command(SYNC1))
            self.state = "sync1"
        elif kind == SYNC1:
            self._send(command(SYNC2))
            self.state = "sync2"
        else:
            self._send(command(OPEN))
            if self.enable_motors:
                self._send(command(ENABLE, 1))
            self._send(command(SONAR, 1))
            self.state = "open"

    # ---- us to robot ------------------------------------------------------

    def _send(self, data: bytes) -> None:
        self._out += data
        self.stats.commands_sent += 1

    def poll(self, now_s: float) -> bytes:
        """Bytes to send now: the next handshake step, a retry, or a PULSE."""
        due = self._last_sent_s is None
        if self.state.startswith("sync"):
            if not due and now_s - self._last_sent_s >= SYNC_RETRY_S:  # type: ignore[operator]
                # No echo in time (or a robot still open from a last
                # session, sending SIPs): start over, as ARIA does.
                if self.state != "sync0" or self.stats.sips:
                    self.stats.handshake_restarts += 1
                    self._send(command(CLOSE))
                self.state = "sync0"
                due = True
            if due:
                self._send(command(SYNC0))
        elif self.state == "open" and (due or now_s - self._last_sent_s >= PULSE_PERIOD_S):  # type: ignore[operator]
            self._send(command(PULSE))
        if self._out:
            self._last_sent_s = now_s
        data = bytes(self._out)
        self._out.clear()
        return data

    def restart(self) -> None:
        """After a reconnect: handshake again; odometry restarts with OPEN."""
        self.state = "sync0"
        self._last_sent_s = None
        self._out.clear()
        self._buf.clear()

    def close(self) -> bytes:
        """CLOSE, if a handshake was begun; the decoder talks no more."""
        started = self._last_sent_s is not None and self.state != "closed"
        self.state = "closed"
        self._out.clear()
        if not started:
            return b""
        self.stats.commands_sent += 1
        return command(CLOSE)
