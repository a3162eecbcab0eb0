"""MAVLink (ArduPilot, PX4): range sensors and pose into frames.

Framing and resynchronisation are ours (a false start costs one byte, as
in the native reader; pymavlink's own parser skips a bad message's whole
claimed length and would swallow the good one that follows); pymavlink
checks each candidate's CRC with its message's CRC_EXTRA and unpacks it,
v1 (``FE``) and v2 (``FD``, zero-truncated payloads, signed or not).

Ranges: DISTANCE_SENSOR (cm; beyond ``max_distance`` is no echo) and
OBSTACLE_DISTANCE sectors in a body frame (cm; UINT16_MAX unknown, skipped;
``max_distance + 1`` no obstacle). Pose: ODOMETRY, else LOCAL_POSITION_NED
with ATTITUDE. MAVLink is NED/FRD; frames are ENU/FLU:

    x_east = y_ned,  y_north = x_ned,  theta = pi/2 - yaw_ned   (NED frames)
    x = x_frd,       y = -y_frd,       theta = -yaw_frd         (LOCAL_FRD)

and a sensor yawed clockwise by ``psi`` in FRD faces ``-psi`` in FLU.
Readings gather into one frame per ring firing: a frame is complete when
every rig sensor has reported, or is sent partial when a sensor reports
twice or ``window_ms`` passes; it carries the pose that was current when
its first reading came, if that pose is younger than ``pose_max_age_ms``
(one stream period by default; else the readings are dropped and counted).

Which rig sensor a reading belongs to comes from the rig's ``[mavlink]``
table, ``sensors = [{id = 0, orientation = 0}, ...]`` in rig order (for
OBSTACLE_DISTANCE, ``{sector = 12}``), or, without one, DISTANCE_SENSOR
id k is rig sensor k. Without any rig, ``derive_rig`` builds one from what
the vehicle sends.

We talk as a companion computer (MAV_COMP_ID_ONBOARD_COMPUTER): HEARTBEAT
at 1 Hz, and MAV_CMD_SET_MESSAGE_INTERVAL for the streams we use at the
rig's ``rate_hz`` once the autopilot's HEARTBEAT names it, repeated every
2 s (three tries at most) while the stream does not flow.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable, ClassVar

from pymavlink.dialects.v20 import ardupilotmega as mav

from .errors import InputError
from .protocol import (BAD_CHECK, BAD_HEADER, FLAG_ODOM_RESET, FLAG_POSE_VALID, NO_ECHO_MM, TAKEN,
                       WAIT, DecoderStats, Frame, scan_packets)
from .rig import MAX_SENSORS, Rig, Sensor

if TYPE_CHECKING:
    from .sources import Source

STX_V1, STX_V2 = mav.PROTOCOL_MARKER_V1, mav.PROTOCOL_MARKER_V2
V1_OVERHEAD, V2_OVERHEAD, SIGNATURE_BYTES = 8, 12, mav.MAVLINK_SIGNATURE_BLOCK_LEN
UNKNOWN_CM = 0xFFFF                   # OBSTACLE_DISTANCE: no reading for the sector
HEARTBEAT_PERIOD_S = 1.0
REQUEST_RETRY_S = 2.0
REQUEST_TRIES = 3
DEFAULT_RATE_HZ = 10.0
DEFAULT_CONE_DEG = 30.0               # when a sensor sends no horizontal_fov
# LOCAL_NED, and the deprecated MOCAP/VISION/ESTIM_NED (14, 16, 18) older PX4 sends.
NED_FRAMES = {mav.MAV_FRAME_LOCAL_NED, 14, 16, 18}
BODY_FRAMES = {mav.MAV_FRAME_BODY_FRD}
# MAV_SENSOR_ORIENTATION values that lie in the horizontal plane: yaw 45 k degrees clockwise.
YAW_ORIENTATIONS = {getattr(mav, f"MAV_SENSOR_ROTATION_{n}"): 45.0 * k for k, n in
                    enumerate(["NONE", "YAW_45", "YAW_90", "YAW_135", "YAW_180", "YAW_225",
                               "YAW_270", "YAW_315"])}
CUSTOM = mav.MAV_SENSOR_ROTATION_CUSTOM
MESSAGES = mav.mavlink_map          # id -> message class (CRC_EXTRA, payload size)
POSE_IDS = (mav.MAVLINK_MSG_ID_ODOMETRY, mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
            mav.MAVLINK_MSG_ID_ATTITUDE)

_STARTS = (bytes((STX_V1,)), bytes((STX_V2,)))
_STARTS_SET = (STX_V1, STX_V2)


def _measure(buf: bytearray, pos: int, end: int) -> int | None:
    """A v1 or v2 message's size from its header; 0 for a header no
    message of ours has (unknown incompat flags, a known id longer than
    its message: a false start now, not after waiting for bytes that
    would only fail the CRC)."""
    if end - pos < 3:
        return None
    mlen = buf[pos + 1]
    if buf[pos] == STX_V1:
        size, id_at, id_bytes = V1_OVERHEAD + mlen, 5, 1
    else:
        incompat = buf[pos + 2]
        if incompat & ~mav.MAVLINK_IFLAG_SIGNED:
            return 0
        size, id_at, id_bytes = V2_OVERHEAD + mlen + (SIGNATURE_BYTES if incompat else 0), 7, 3
    if end - pos >= id_at + id_bytes:
        msgtype = MESSAGES.get(int.from_bytes(buf[pos + id_at:pos + id_at + id_bytes], "little"))
        if msgtype is not None and mlen > msgtype.unpacker.size:
            return 0
    return size


@dataclass
class MavlinkStats(DecoderStats):
    """``frames_ok``: frames delivered; ``crc_errors``: candidates whose
    CRC failed (a corrupted message, or a false start inside one);
    ``bad_headers``: impossible lengths or flags, unverifiable false starts;
    ``seq_gaps``/``seq_lost``: per sending component."""
    messages_ok: int = 0
    v1_messages: int = 0
    unknown_messages: int = 0     # well framed, but an id this dialect lacks
    ignored_messages: int = 0     # known, not used for mapping
    range_readings: int = 0
    unmapped_readings: int = 0    # a sensor the rig does not name
    no_pose_readings: int = 0     # before any pose arrived
    partial_frames: int = 0
    unsupported_frames: int = 0   # poses or sectors in a frame we cannot place
    bad_poses: int = 0            # NaN or huge: the readings wait for a good one
    stale_pose_readings: int = 0  # the last pose older than pose_max_age_ms: dropped
    heartbeats_heard: int = 0
    stream_acks: int = 0
    stream_refusals: int = 0
    heartbeats_sent: int = 0


@dataclass(frozen=True)
class SensorKey:
    """How a reading names its sensor: DISTANCE_SENSOR id (+ orientation),
    or an OBSTACLE_DISTANCE sector."""
    id: int | None = None
    orientation: int | None = None
    sector: int | None = None


def _keys_from_table(table: dict[str, Any], n: int, where: str) -> list[SensorKey]:
    entries = table.get("sensors")
    if entries is None:
        return [SensorKey(id=k) for k in range(n)]
    if not isinstance(entries, list) or len(entries) != n:
        raise InputError(f"{where} [mavlink] sensors: one entry per rig sensor ({n}) expected")
    keys = []
    for k, e in enumerate(entries):
        if not isinstance(e, dict) or not set(e) <= {"id", "orientation", "sector"} or \
                ("id" in e) == ("sector" in e) or \
                not all(isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= 255 for v in e.values()):
            raise InputError(f"{where} [mavlink] sensors[{k}]: give id (and orientation) or sector, 0..255")
        keys.append(SensorKey(e.get("id"), e.get("orientation"), e.get("sector")))
    return keys


def _number(table: dict[str, Any], key: str, default: float, rig: str) -> float:
    value = table.get(key, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(f"rig {rig} [mavlink] {key} must be a number, not {value!r}")
    return float(value)


def ned_to_enu(x_ned: float, y_ned: float, yaw_ned: float) -> tuple[float, float, float]:
    """(x_east, y_north, theta CCW from east) of a NED position and yaw."""
    return y_ned, x_ned, _wrap(math.pi / 2 - yaw_ned)


def _wrap(a: float) -> float:
    if not math.isfinite(a):
        return math.nan     # fmod raises on inf; _pose_ints refuses NaN
    a = math.fmod(a, 2 * math.pi)
    if a > math.pi:
        a -= 2 * math.pi
    elif a <= -math.pi:
        a += 2 * math.pi
    return a


def _flu_deg(frd_deg: float) -> float:
    """A yaw clockwise in FRD as anticlockwise in FLU, in (-180, 180]."""
    a = -frd_deg % 360.0
    return a - 360.0 if a > 180.0 else a


def quaternion_yaw(q: Any) -> float:
    """Yaw (about z) of a (w, x, y, z) quaternion."""
    w, x, y, z = (float(v) for v in q)
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def range_mm(cm: int, max_cm: int) -> int:
    """A reading in cm as frame millimetres; past max_distance, no echo."""
    if cm > max_cm or cm * 10 >= NO_ECHO_MM:
        return NO_ECHO_MM
    return cm * 10


@dataclass
class _Pending:
    pose: tuple[int, int, int, int]           # x_mm, y_mm, theta_urad, flags
    t_ms: int
    sensors: list[int] = field(default_factory=list)
    ranges: list[int] = field(default_factory=list)


@dataclass
class MavlinkDecoder:
    """MAVLink bytes in, frames out, and our HEARTBEAT and stream requests.
    ``keys`` name the rig's sensors in order; ``keys=None`` collects what
    the vehicle sends for ``derive_rig`` and delivers no frames."""

    name: ClassVar[str] = "mavlink"
    keys: list[SensorKey] | None = None
    rate_hz: float = DEFAULT_RATE_HZ
    window_ms: float = 50.0
    pose_max_age_ms: float = 100.0      # 0: any age
    stats: MavlinkStats = field(default_factory=MavlinkStats)
    seen: dict[SensorKey, dict[str, float]] = field(default_factory=dict)   # for derive_rig
    _buf: bytearray = field(default_factory=bytearray, repr=False)
    _frames: list[Frame] = field(default_factory=list, repr=False)   # taken by this feed
    _mav: Any = field(default=None, repr=False)
    _out: Any = field(default=None, repr=False)
    _seq: dict[tuple[int, int], int] = field(default_factory=dict, repr=False)
    _odom: tuple[int, int, int] | None = field(default=None, repr=False)
    _odom_ms: int = field(default=0, repr=False)
    _lpos: tuple[float, float, int] | None = field(default=None, repr=False)   # north, east, t_ms
    _att: tuple[float, int] | None = field(default=None, repr=False)           # yaw, t_ms
    _reset_counter: int | None = field(default=None, repr=False)
    _reset_flag: int = field(default=0, repr=False)
    _pending: _Pending | None = field(default=None, repr=False)
    _n_frames: int = field(default=0, repr=False)
    _v1_only: bool = field(default=True, repr=False)
    _vehicle: tuple[int, int] | None = field(default=None, repr=False)
    _last_heartbeat_s: float | None = field(default=None, repr=False)
    _requests: dict[int, list[float]] = field(default_factory=dict, repr=False)  # msg id -> [tries, last_s]
    _arrived: set[int] = field(default_factory=set, repr=False)

    def __post_init__(self) -> None:
        self._mav = mav.MAVLink(None)   # for decode(): CRC_EXTRA, unpacking
        self._out = mav.MAVLink(None, srcSystem=1, srcComponent=mav.MAV_COMP_ID_ONBOARD_COMPUTER)
        # Rig index of each key; a key without orientation takes any.
        self._index: dict[SensorKey, int] = {}
        for k, key in reversed(list(enumerate(self.keys or []))):
            self._index[key] = k

    @classmethod
    def for_rig(cls, rig: Rig | None) -> "MavlinkDecoder":
        if rig is None:
            return cls(keys=None)
        table = dict(rig.protocols.get("mavlink", {}))
        unknown = set(table) - {"sensors", "rate_hz", "window_ms", "pose_max_age_ms"}
        if unknown:
            raise InputError(f"rig {rig.name} [mavlink]: unknown key(s) {', '.join(sorted(unknown))}")
        rate = _number(table, "rate_hz", DEFAULT_RATE_HZ, rig.name)
        if not 0 < rate <= 1000:
            raise InputError(f"rig {rig.name} [mavlink] rate_hz must be in (0, 1000], not {rate}")
        window = _number(table, "window_ms", 500.0 / rate, rig.name)
        max_age = _number(table, "pose_max_age_ms", 1000.0 / rate, rig.name)
        if window < 0 or max_age < 0:
            raise InputError(f"rig {rig.name} [mavlink]: window_ms and pose_max_age_ms are >= 0")
        return cls(keys=_keys_from_table(table, len(rig), f"rig {rig.name}"), rate_hz=rate,
                   window_ms=window, pose_max_age_ms=max_age)

    # ---- vehicle to us ----------------------------------------------------

    def feed(self, data: bytes) -> list[Frame]:
        self._buf += data
        scan_packets(self._buf, self.stats, _STARTS, _measure, self._check)
        out, self._frames = self._frames, []
        return out

    def _check(self, buf: bytearray, pos: int, size: int, end: int) -> int:
        try:
            msg = self._mav.decode(bytearray(buf[pos:pos + size]))
        except mav.MAVError as exc:
            return BAD_CHECK if "CRC" in str(exc) else BAD_HEADER
        if isinstance(msg, mav.MAVLink_unknown):
            # No CRC_EXTRA to check it by: believed only if another
            # message starts right after it and no message we can check
            # starts inside it (a false start must not swallow real ones).
            if end - pos == size:
                return WAIT
            if buf[pos + size] not in _STARTS_SET:
                return BAD_HEADER
            inside = self._checked_inside(buf, pos, size, end)
            if inside != TAKEN:
                return inside
            self.stats.unknown_messages += 1
        else:
            self._count(msg, buf[pos])
            self._frames += self._message(msg)
        return TAKEN

    def _checked_inside(self, buf: bytearray, pos: int, size: int, end: int) -> int:
        """For an unknown message at pos: BAD_HEADER if a known message
        with a good CRC starts inside it, WAIT if one may but is not all in
        yet, else TAKEN (nothing inside contradicts it)."""
        for q in range(pos + 1, pos + size):
            if buf[q] not in _STARTS_SET:
                continue
            n = _measure(buf, q, end)
            if n is None or (n and end - q < n):
                return WAIT
            if not n:
                continue
            try:
                inner = self._mav.decode(bytearray(buf[q:q + n]))
            except mav.MAVError:
                continue
            if not isinstance(inner, mav.MAVLink_unknown):
                return BAD_HEADER
        return TAKEN

    def _count(self, msg: Any, stx: int) -> None:
        stats = self.stats
        stats.messages_ok += 1
        if stx == STX_V1:
            stats.v1_messages += 1
        else:
            self._v1_only = False
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        seq = msg.get_seq()
        last = self._seq.get(src)
        if last is not None and seq != (last + 1) & 0xFF:
            stats.seq_gaps += 1
            stats.seq_lost += (seq - last - 1) & 0xFF
        self._seq[src] = seq

    def _message(self, msg: Any) -> list[Frame]:
        mid = msg.get_msgId()
        self._arrived.add(mid)
        if mid == mav.MAVLINK_MSG_ID_DISTANCE_SENSOR:
            return self._distance(msg)
        if mid == mav.MAVLINK_MSG_ID_OBSTACLE_DISTANCE:
            return self._obstacles(msg)
        if mid in POSE_IDS:
            self._pose_message(msg)
        elif mid == mav.MAVLINK_MSG_ID_HEARTBEAT:
            self.stats.heartbeats_heard += 1
            if msg.autopilot != mav.MAV_AUTOPILOT_INVALID and self._vehicle is None:
                self._vehicle = (msg.get_srcSystem(), msg.get_srcComponent())
        elif mid == mav.MAVLINK_MSG_ID_COMMAND_ACK and msg.command == mav.MAV_CMD_SET_MESSAGE_INTERVAL:
            accepted = msg.result == mav.MAV_RESULT_ACCEPTED
            self.stats.stream_acks += accepted
            self.stats.stream_refusals += not accepted
        else:
            self.stats.ignored_messages += 1
        return []

    def _pose_message(self, msg: Any) -> None:
        mid = msg.get_msgId()
        if mid == mav.MAVLINK_MSG_ID_ODOMETRY:
            yaw = quaternion_yaw(msg.q)
            if msg.frame_id in NED_FRAMES:
                pose = ned_to_enu(msg.x, msg.y, yaw)
            elif msg.frame_id == mav.MAV_FRAME_LOCAL_FRD:
                pose = (msg.x, -msg.y, _wrap(-yaw))
            elif msg.frame_id == mav.MAV_FRAME_LOCAL_FLU:
                pose = (msg.x, msg.y, _wrap(yaw))
            else:
                self.stats.unsupported_frames += 1
                return
            if self._reset_counter is not None and msg.reset_counter != self._reset_counter:
                self._reset_flag = FLAG_ODOM_RESET
            self._reset_counter = msg.reset_counter
            self._odom = _pose_ints(pose)
            self._odom_ms = msg.time_usec // 1000
            self.stats.bad_poses += self._odom is None
        elif mid == mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED:
            self._lpos = (msg.x, msg.y, msg.time_boot_ms)
            self.stats.bad_poses += not (math.isfinite(msg.x) and math.isfinite(msg.y))
        else:
            self._att = (msg.yaw, msg.time_boot_ms)
            self.stats.bad_poses += not math.isfinite(msg.yaw)

    def _current_pose(self, t_ms: int) -> tuple[int, int, int, int] | None:
        """The latest pose, if it is younger than pose_max_age_ms at t_ms: a
        lost pose message must not pin a firing on the one before."""
        if self._odom is not None:
            pose, pose_ms = self._odom, self._odom_ms
        elif self._lpos is not None and self._att is not None:
            pose = _pose_ints(ned_to_enu(self._lpos[0], self._lpos[1], self._att[0]))
            pose_ms = min(self._lpos[2], self._att[1])
        else:
            return None
        if pose is None:
            return None
        if self.pose_max_age_ms > 0 and abs(t_ms - pose_ms) >= self.pose_max_age_ms:
            self.stats.stale_pose_readings += 1
            return None
        flags = FLAG_POSE_VALID | self._reset_flag
        return pose[0], pose[1], pose[2], flags

    def _distance(self, msg: Any) -> list[Frame]:
        key = SensorKey(id=msg.id, orientation=msg.orientation)
        if self.keys is None:
            self._remember(key, msg)
            return []
        return self._reading(key, range_mm(msg.current_distance, msg.max_distance), msg.time_boot_ms)

    def _obstacles(self, msg: Any) -> list[Frame]:
        if msg.frame not in BODY_FRAMES:
            self.stats.unsupported_frames += 1   # earth-fixed sectors turn with the vehicle
            return []
        out: list[Frame] = []
        step = msg.increment_f if msg.increment_f > 0 else float(msg.increment)
        for k, cm in enumerate(msg.distances):
            if cm == UNKNOWN_CM:
                continue
            key = SensorKey(sector=k)
            if self.keys is None:
                self.seen.setdefault(key, {"yaw_deg": _flu_deg(msg.angle_offset + k * step),
                                           "cone_deg": step, "z_min_m": msg.min_distance / 100,
                                           "z_max_m": msg.max_distance / 100})
                continue
            out += self._reading(key, range_mm(cm, msg.max_distance), msg.time_usec // 1000)
        return out

    def _remember(self, key: SensorKey, msg: Any) -> None:
        if msg.orientation in YAW_ORIENTATIONS:
            yaw = _flu_deg(YAW_ORIENTATIONS[msg.orientation])
        elif msg.orientation == CUSTOM and any(msg.quaternion):
            yaw = _flu_deg(math.degrees(quaternion_yaw(msg.quaternion)))
        else:
            return   # looking up or down: not a mapping sonar
        fov = math.degrees(msg.horizontal_fov) if msg.horizontal_fov > 0 else DEFAULT_CONE_DEG
        self.seen.setdefault(key, {"yaw_deg": yaw, "cone_deg": fov, "z_min_m": msg.min_distance / 100,
                                   "z_max_m": msg.max_distance / 100})

    def _reading(self, key: SensorKey, mm: int, t_ms: int) -> list[Frame]:
        assert self.keys is not None
        self.stats.range_readings += 1
        index = self._index.get(key)
        if index is None and key.sector is None:
            index = self._index.get(SensorKey(id=key.id))
        if index is None:
            self.stats.unmapped_readings += 1
            return []
        out: list[Frame] = []
        p = self._pending
        if p is not None and (index in p.sensors or abs(t_ms - p.t_ms) > self.window_ms):
            out.append(self._flush())
            p = None
        if p is None:
            stale = self.stats.stale_pose_readings
            pose = self._current_pose(t_ms)
            if pose is None:
                self.stats.no_pose_readings += self.stats.stale_pose_readings == stale
                return out
            p = self._pending = _Pending(pose, t_ms)
            self._reset_flag = 0
        p.sensors.append(index)
        p.ranges.append(mm)
        if len(p.sensors) == len(self.keys):
            out.append(self._flush())
        return out

    def _flush(self) -> Frame:
        p = self._pending
        assert p is not None
        self._pending = None
        x, y, th, flags = p.pose
        seq = self._n_frames
        self._n_frames += 1
        self.stats.frames_ok += 1
        if len(p.sensors) == len(self.keys or ()):   # every sensor, once: rig order
            ranges = tuple(r for _, r in sorted(zip(p.sensors, p.ranges)))
            return Frame(seq & 0xFFFFFFFF, p.t_ms * 1000, x, y, th, flags, ranges)
        self.stats.partial_frames += 1
        return Frame(seq & 0xFFFFFFFF, p.t_ms * 1000, x, y, th, flags, tuple(p.ranges),
                     tuple(p.sensors))

    # ---- us to vehicle ----------------------------------------------------

    def wanted_streams(self) -> list[int]:
        ids = [mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED, mav.MAVLINK_MSG_ID_ATTITUDE]
        keys = self.keys or list(self.seen) or [SensorKey(id=0)]
        if any(k.sector is None for k in keys):
            ids.insert(0, mav.MAVLINK_MSG_ID_DISTANCE_SENSOR)
        if any(k.sector is not None for k in keys):
            ids.insert(0, mav.MAVLINK_MSG_ID_OBSTACLE_DISTANCE)
        return ids

    def _pack(self, msg: Any) -> bytes:
        """v1 to a vehicle that speaks only v1, else v2."""
        data = bytes(msg.pack(self._out, force_mavlink1=self._v1_only and self.stats.v1_messages > 0))
        self._out.seq = (self._out.seq + 1) % 256
        return data

    def poll(self, now_s: float) -> bytes:
        """Our HEARTBEAT each second; stream requests once the autopilot is known."""
        out = b""
        if self._last_heartbeat_s is None or now_s - self._last_heartbeat_s >= HEARTBEAT_PERIOD_S:
            if self._vehicle is not None:
                self._out.srcSystem = self._vehicle[0]   # a companion shares its vehicle's id
            out += self._pack(self._out.heartbeat_encode(
                mav.MAV_TYPE_ONBOARD_CONTROLLER, mav.MAV_AUTOPILOT_INVALID, 0, 0, mav.MAV_STATE_ACTIVE))
            self._last_heartbeat_s = now_s
            self.stats.heartbeats_sent += 1
        if self._vehicle is None:
            return out
        interval_us = 1e6 / self.rate_hz
        for mid in self.wanted_streams():
            req = self._requests.setdefault(mid, [0, -math.inf])
            # Asked once at least; again only while the stream is not
            # flowing (an ack does not say which request it answers).
            if req[0] >= REQUEST_TRIES or now_s - req[1] < REQUEST_RETRY_S or \
                    (req[0] > 0 and mid in self._arrived):
                continue
            out += self._pack(self._out.command_long_encode(
                self._vehicle[0], self._vehicle[1], mav.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                float(mid), interval_us, 0, 0, 0, 0, 0))
            req[0] += 1
            req[1] = now_s
        return out

    def restart(self) -> None:
        """After a reconnect: find the autopilot and ask for streams again."""
        self._vehicle = None
        self._requests.clear()
        self._arrived.clear()
        self._last_heartbeat_s = None
        self._buf.clear()
        self._pending = None

    def close(self) -> bytes:
        return b""   # MAVLink has no session to end


def _pose_ints(pose: tuple[float, float, float]) -> tuple[int, int, int] | None:
    """Frame units (mm, urad); None for a pose no frame can hold (NaN while
    an EKF initialises, or beyond +-2147 km)."""
    x, y, th = pose
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(th)) or max(abs(x), abs(y)) > 2.1e6:
        return None
    return round(x * 1000), round(y * 1000), round(th * 1e6)


def derived_rig(decoder: MavlinkDecoder, name: str = "mavlink-derived") -> Rig:
    """The rig a vehicle described (DISTANCE_SENSOR orientation, FOV and
    limits; OBSTACLE_DISTANCE sectors), sensors at the vehicle's centre,
    ordered by id then sector, with the ``[mavlink]`` table naming them."""
    keys = sorted(decoder.seen, key=lambda k: (k.sector is not None, k.id or 0, k.sector or 0))
    if not keys:
        raise InputError("the vehicle sent no horizontal DISTANCE_SENSOR or body-frame OBSTACLE_DISTANCE")
    if len(keys) > MAX_SENSORS:
        raise InputError(f"the vehicle reports {len(keys)} range sensors; a rig holds {MAX_SENSORS}: give --rig")
    sensors = []
    for k in keys:
        d = decoder.seen[k]
        sensors.append(Sensor(0.0, 0.0, math.radians(d["yaw_deg"]), cone_rad=math.radians(d["cone_deg"]),
                              z_min_m=d["z_min_m"], z_max_m=d["z_max_m"]))
    table = {"sensors": [({"id": k.id, "orientation": k.orientation} if k.sector is None else
                          {"sector": k.sector}) for k in keys], "rate_hz": decoder.rate_hz}
    return Rig(tuple(sensors), name, {"mavlink": table})


def rig_toml(rig: Rig) -> str:
    """A rig file ``Rig.from_toml`` reads back, [mavlink] table included."""
    lines = [f'name = "{rig.name}"', ""]
    for s in rig.sensors:
        lines += ["[[sensor]]", f"x_m = {s.x_m:.6g}", f"y_m = {s.y_m:.6g}",
                  f"yaw_deg = {math.degrees(s.yaw_rad) + 0.0:.6g}", f"cone_deg = {math.degrees(s.cone_rad):.6g}",
                  f"z_min_m = {s.z_min_m:.6g}", f"z_max_m = {s.z_max_m:.6g}", ""]
    table = rig.protocols.get("mavlink")
    if table:
        lines.append("[mavlink]")
        if "rate_hz" in table:
            lines.append(f"rate_hz = {float(table['rate_hz']):.6g}")
        entries = ", ".join("{ " + ", ".join(f"{k} = {v}" for k, v in e.items() if v is not None) + " }"
                            for e in table["sensors"])
        lines.append(f"sensors = [{entries}]")
    return "\n".join(lines) + "\n"


def derive_rig(source: "Source", write: Callable[[bytes], object] | None, quiet_s: float = 2.0,
               timeout_s: float = 20.0, clock: Callable[[], float] = time.monotonic) -> tuple[Rig, bytes]:
    """Listens to a vehicle (talking to it, so it starts its streams) until
    no new range sensor has appeared for ``quiet_s``; returns the rig and
    every byte read, for the real decoder to map from the start."""
    probe = MavlinkDecoder(keys=None)
    seen: list[bytes] = []
    t0 = clock()
    t_new = None
    n_seen = 0
    while True:
        now = clock()
        out = probe.poll(now)
        if out and write is not None:
            write(out)
        data = source.read()
        seen.append(data)
        probe.feed(data)
        if len(probe.seen) != n_seen:
            n_seen, t_new = len(probe.seen), now
        if t_new is not None and now - t_new >= quiet_s:
            break
        if now - t0 >= timeout_s or source.finished():
            break
    return derived_rig(probe), b"".join(seen)
