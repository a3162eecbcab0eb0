"""ROS bags, read with the rosbags package: ROS 1 ``.bag`` files, ROS 2
bag folders (sqlite3 or MCAP) and bare ``.mcap`` / ``.db3`` files.

Sonar comes as ``sensor_msgs/Range`` (one sensor per header.frame_id, its
cone, min and max range from the message, its mount from /tf_static) or as
RosAria's ``sensor_msgs/PointCloud`` (one echo point per sonar in ring
order, in the robot frame; the mounts from --rig). The robot pose comes
from ``nav_msgs/Odometry`` or, without one, from /tf, interpolated to each
reading's header stamp. REP-117: +inf is no echo, -inf closer than
min_range, NaN an invalid reading (left out). Range readings are grouped
into ring cycles (a cycle ends when a sensor repeats or after --window
seconds); a frame takes the cycle's middle stamp for its pose.
"""
from __future__ import annotations

import argparse
import math
import os
import re
from pathlib import Path
from typing import Any, Iterator

from ..rig import Rig, Sensor
from . import ImportFailed, Record, Recording, load_rig
from .poses import PoseTrack, yaw_of

HELP = "ROS 1/2 bag or MCAP: sensor_msgs/Range or RosAria PointCloud, Odometry or /tf"
RANGE, CLOUD = "sensor_msgs/msg/Range", "sensor_msgs/msg/PointCloud"
ODOM, TF = "nav_msgs/msg/Odometry", "tf2_msgs/msg/TFMessage"
P_MAX = 0.9                 # p_hit model of a sensor known only from its Range messages,
SIGMA_PER_CONE = 0.3        # as the shipped real rigs (robond8, pioneer-p3dx)
NO_ECHO_TOLERANCE_M = 1e-3  # RosAria puts no-echo points at max range, in float32

Planar = tuple[float, float, float]      # x_m, y_m, yaw_rad


def add_arguments(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("bag", metavar="BAG", help="ROS 1 .bag, ROS 2 bag folder, or .mcap / .db3 file")
    ap.add_argument("--topic", action="append", metavar="T",
                    help="sonar topic, repeatable [every Range topic, else the one PointCloud topic]")
    ap.add_argument("--odom-topic", metavar="T",
                    help="nav_msgs/Odometry topic [the one nearest the sonar topic's name; none: /tf]")
    ap.add_argument("--base-frame", metavar="F", help="the robot's frame [the odometry's child frame]")
    ap.add_argument("--rig", default="pioneer-p3dx",
                    help="mounts of a PointCloud sonar, in point order [pioneer-p3dx]")
    ap.add_argument("--window", type=float, default=0.5, metavar="S",
                    help="longest ring cycle of Range readings, seconds [0.5]")


def _natural(name: str) -> list[Any]:
    return [int(p) if p.isdigit() else p for p in re.split(r"(\d+)", name)]


def _common_prefix(a: str, b: str) -> int:
    return len(os.path.commonprefix([a, b]))


def _stamp(header: Any, t_ns: int) -> float:
    s = header.stamp.sec + header.stamp.nanosec * 1e-9
    return s if s > 0 else t_ns * 1e-9


def _compose(a: Planar, b: Planar) -> Planar:
    ax, ay, ath = a
    return (ax + math.cos(ath) * b[0] - math.sin(ath) * b[1],
            ay + math.sin(ath) * b[0] + math.cos(ath) * b[1], ath + b[2])


def _planar(tf: Any) -> Planar:
    t, q = tf.translation, tf.rotation
    return float(t.x), float(t.y), yaw_of(q.x, q.y, q.z, q.w)


def _strip(frame: str) -> str:
    return frame.lstrip("/")


class Bag:
    """An open bag: its connections and a message stream that turns any
    reader failure into one ImportFailed line naming the bag."""

    def __init__(self, path: Path) -> None:
        try:
            from rosbags.highlevel import AnyReader
        except ImportError:
            raise ImportFailed("the rosbag importer needs the rosbags package: pip install 'sonarbridge[rosbag]'") from None
        self.path = path
        if not path.exists():
            raise ImportFailed(f"{path}: no such bag")
        try:
            self.reader = AnyReader([path])
            self.reader.open()
        except Exception as exc:  # noqa: BLE001 - any parser failure on untrusted bytes
            raise ImportFailed(f"{path}: not a readable bag ({_why(exc)})") from None
        self.connections = self.reader.connections

    def of_type(self, msgtype: str) -> list[Any]:
        return [c for c in self.connections if c.msgtype == msgtype]

    def messages(self, conns: list[Any]) -> Iterator[tuple[Any, int, Any]]:
        from tqdm import tqdm
        if not conns:       # rosbags reads every message for an empty list
            return
        n = 0
        it = iter(tqdm(self.reader.messages(connections=conns), total=sum(c.msgcount for c in conns),
                       unit="msg", desc="read", leave=False, disable=None))
        while True:
            try:
                item = next(it, None)
                if item is None:
                    return
                conn, t_ns, raw = item
                msg = self.reader.deserialize(raw, conn.msgtype)
            except Exception as exc:  # noqa: BLE001
                raise ImportFailed(f"{self.path}: message {n + 1} of {sum(c.msgcount for c in conns)} "
                                   f"on {', '.join(sorted({c.topic for c in conns}))}: {_why(exc)}: "
                                   "truncated or garbled") from None
            n += 1
            yield conn, t_ns, msg

    def close(self) -> None:
        self.reader.close()


def _why(exc: Exception) -> str:
    text = str(exc).splitlines()[0] if str(exc) else ""
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def open(args: argparse.Namespace) -> Recording:  # noqa: A001 - the plug-in's verb
    if not (math.isfinite(args.window) and args.window > 0):
        raise ImportFailed(f"--window needs a positive number of seconds, not {args.window:g}")
    bag = Bag(Path(args.bag))
    try:
        return _open(bag, args)
    finally:
        bag.close()


def _open(bag: Bag, args: argparse.Namespace) -> Recording:
    ranges, clouds = bag.of_type(RANGE), bag.of_type(CLOUD)
    if args.topic:
        wanted = set(args.topic)
        missing = wanted - {c.topic for c in ranges + clouds}
        if missing:
            raise ImportFailed(f"{bag.path}: no Range or PointCloud topic {', '.join(sorted(missing))}")
        ranges = [c for c in ranges if c.topic in wanted]
        clouds = [c for c in clouds if c.topic in wanted]
    if ranges and clouds:
        raise ImportFailed(f"{bag.path}: both Range and PointCloud sonar topics: choose with --topic")
    if not ranges and len({c.topic for c in clouds}) != 1:
        found = sorted({c.topic for c in clouds})
        raise ImportFailed(f"{bag.path}: " + ("no sensor_msgs/Range or PointCloud topic" if not found else
                                              f"several PointCloud topics ({', '.join(found)}): choose one with --topic"))
    sonar = ranges or clouds
    static = _static_tf(bag)
    track, base = _poses(bag, args, sonar[0].topic, static)
    rec = (_range_recording(bag, ranges, static, track, base, args.window) if ranges else
           _cloud_recording(bag, clouds, static, track, base, load_rig(args.rig)))
    if track.not_finite:
        rec.dropped["odometry poses not finite"] = track.not_finite
    return rec


def _static_tf(bag: Bag) -> dict[str, tuple[str, Planar]]:
    """child frame -> (parent frame, planar transform) from /tf_static."""
    out: dict[str, tuple[str, Planar]] = {}
    conns = [c for c in bag.of_type(TF) if c.topic.endswith("tf_static")]
    for _, _, msg in bag.messages(conns):
        for t in msg.transforms:
            out[_strip(t.child_frame_id)] = (_strip(t.header.frame_id), _planar(t.transform))
    return out


def _mount(static: dict[str, tuple[str, Planar]], base: str, frame: str) -> Planar | None:
    """The pose of `frame` in `base` through /tf_static, None if no path."""
    pose: Planar = (0.0, 0.0, 0.0)
    cur, hops = frame, 0
    while cur != base:
        if cur not in static or hops > 64:
            return None
        parent, tf = static[cur]
        pose = _compose(tf, pose)
        cur, hops = parent, hops + 1
    return pose


def _tf_frames(bag: Bag) -> set[str]:
    """Every frame the bag's /tf names, as child or parent."""
    out: set[str] = set()
    for _, _, m in bag.messages([c for c in bag.of_type(TF) if not c.topic.endswith("tf_static")]):
        out |= {_strip(f) for t in m.transforms for f in (t.child_frame_id, t.header.frame_id)}
    return out


def _check_base_frame(bag: Bag, base: str | None, frames: set[str]) -> None:
    """A --base-frame the bag never names would map nothing, or place every
    sensor at the robot's centre: refused, naming the frames it has."""
    if base is None or base in frames:
        return
    known = ", ".join(sorted(frames, key=_natural)) or "none"
    raise ImportFailed(f"{bag.path}: --base-frame {base} is no frame of the bag's tf tree "
                       f"(its frames: {known})")


def _poses(bag: Bag, args: argparse.Namespace, sonar_topic: str,
           static: dict[str, tuple[str, Planar]]) -> tuple[PoseTrack, str]:
    """The odometry track and the robot's frame: from an Odometry topic
    (--odom-topic, or the one whose name shares most with the sonar's),
    else from /tf transforms to --base-frame."""
    odoms = bag.of_type(ODOM)
    base_frame = _strip(args.base_frame) if args.base_frame else None
    frames = set(static) | {parent for parent, _ in static.values()}   # the tf tree's, for --base-frame
    if args.odom_topic:
        odoms = [c for c in odoms if c.topic == args.odom_topic]
        if not odoms:
            raise ImportFailed(f"{bag.path}: no nav_msgs/Odometry topic {args.odom_topic}")
    if odoms:
        best = max(odoms, key=lambda c: _common_prefix(c.topic, sonar_topic)).topic
        samples, child = [], base_frame
        for _, t_ns, m in bag.messages([c for c in odoms if c.topic == best]):
            p, q = m.pose.pose.position, m.pose.pose.orientation
            samples.append((_stamp(m.header, t_ns), float(p.x), float(p.y), yaw_of(q.x, q.y, q.z, q.w)))
            child = child or _strip(m.child_frame_id)
            frames |= {_strip(m.child_frame_id), _strip(m.header.frame_id)}
        if base_frame and base_frame not in frames:
            frames |= _tf_frames(bag)
        _check_base_frame(bag, base_frame, frames)
        return _track(bag, samples, best), child or "base_link"
    dyn = [c for c in bag.of_type(TF) if not c.topic.endswith("tf_static")]
    by_child: dict[str, list[tuple[float, float, float, float]]] = {}
    for _, t_ns, m in bag.messages(dyn):
        for t in m.transforms:
            x, y, th = _planar(t.transform)
            by_child.setdefault(_strip(t.child_frame_id), []).append((_stamp(t.header, t_ns), x, y, th))
            frames |= {_strip(t.child_frame_id), _strip(t.header.frame_id)}
    _check_base_frame(bag, base_frame, frames)
    base = base_frame or next((f for f in sorted(by_child, key=lambda f: -_common_prefix(f, sonar_topic))
                                    if f.endswith(("base_link", "base_footprint"))), None)
    if base is None or base not in by_child:
        raise ImportFailed(f"{bag.path}: no nav_msgs/Odometry and no /tf pose of "
                           f"{base or 'a base_link'}: give --odom-topic or --base-frame")
    return _track(bag, by_child[base], f"/tf {base}"), base


def _track(bag: Bag, samples: list[tuple[float, float, float, float]], what: str) -> PoseTrack:
    track = PoseTrack(samples)
    if len(track) < 2:
        bad = f" ({track.not_finite} not finite)" if track.not_finite else ""
        raise ImportFailed(f"{bag.path}: {len(track)} poses on {what}{bad}: nothing to interpolate")
    return track


def _count(dropped: dict[str, int], why: str) -> None:
    dropped[why] = dropped.get(why, 0) + 1


def _range_recording(bag: Bag, conns: list[Any], static: dict[str, tuple[str, Planar]],
                     track: PoseTrack, base: str, window_s: float) -> Recording:
    readings: list[tuple[float, str, float]] = []
    beams: dict[str, Any] = {}
    for _, t_ns, m in bag.messages(conns):
        frame = _strip(m.header.frame_id)
        beams.setdefault(frame, m)
        readings.append((_stamp(m.header, t_ns), frame, float(m.range)))
    frames = sorted(beams, key=_natural)
    sensors = []
    for f in frames:
        mount = _mount(static, base, f)
        if mount is None:
            raise ImportFailed(f"{bag.path}: no /tf_static path from {base} to sonar frame {f}")
        b = beams[f]
        cone = float(b.field_of_view)
        sensors.append(Sensor(*mount, cone_rad=cone, z_min_m=float(b.min_range), z_max_m=float(b.max_range),
                              p_max=P_MAX, sigma_phi_rad=SIGMA_PER_CONE * cone))
    rig = Rig(tuple(sensors), "rosbag")
    readings.sort(key=lambda r: r[0])
    rec = Recording(rig, [], None, geometry_from_source=True,
                    note="sensors in the order of frame ids " + ", ".join(frames))
    rec.records = _cycles(bag, readings, {f: k for k, f in enumerate(frames)}, track, window_s, rec.dropped)
    return rec


def _cycles(bag: Bag, readings: list[tuple[float, str, float]], index: dict[str, int], track: PoseTrack,
            window_s: float, dropped: dict[str, int]) -> Iterator[Record]:
    n = len(index)
    pending: dict[int, tuple[float, float]] = {}
    count = 0

    def close() -> Record | None:
        if len(pending) < n:
            _count(dropped, "ring cycles missing a sensor")
            return None
        stamps = sorted(t for t, _ in pending.values())
        t = stamps[(n - 1) // 2]
        pose = track.at(t)
        if pose is None:
            _count(dropped, "ring cycles outside the odometry's time span")
            return None
        return Record(t, pose, tuple(pending[k][1] for k in range(n)), f"{bag.path}: cycle {count}")

    for t, frame, r in readings:
        if math.isnan(r):
            _count(dropped, "NaN readings (REP-117: invalid)")
            continue
        k = index[frame]
        if pending and (k in pending or t - min(v[0] for v in pending.values()) > window_s):
            count += 1
            if (out := close()) is not None:
                yield out
            pending = {}
        pending[k] = (t, r)
    if pending and (out := close()) is not None:
        yield out


def _cloud_recording(bag: Bag, conns: list[Any], static: dict[str, tuple[str, Planar]],
                     track: PoseTrack, base: str, rig: Rig) -> Recording:
    clouds: list[tuple[float, list[tuple[float, float]]]] = []
    for i, (_, t_ns, m) in enumerate(bag.messages(conns)):
        if len(m.points) != len(rig):
            raise ImportFailed(f"{bag.path}: message {i + 1} on {conns[0].topic}: {len(m.points)} points "
                               f"for the {len(rig)}-sensor rig {rig.name} (choose it with --rig)")
        to_base = _mount(static, base, _strip(m.header.frame_id)) or (0.0, 0.0, 0.0)
        clouds.append((_stamp(m.header, t_ns), [_compose(to_base, (p.x, p.y, 0.0))[:2]
                                                if (p.x, p.y) != (0.0, 0.0) else (0.0, 0.0) for p in m.points]))
    # RosAria sends (0, 0) for a sonar without a reading: keep the sonars that ever read.
    used = [k for k in range(len(rig)) if any(pts[k] != (0.0, 0.0) for _, pts in clouds)]
    if not used:
        raise ImportFailed(f"{bag.path}: every sonar point is (0, 0): no reading at all")
    sub = Rig(tuple(rig.sensors[k] for k in used), rig.name)
    rec = Recording(sub, [], len(clouds), note=f"sonars {used} of {rig.name}, the ones with readings")
    rec.records = _cloud_records(bag, clouds, used, rig, track, rec.dropped)
    return rec


def _cloud_records(bag: Bag, clouds: list[tuple[float, list[tuple[float, float]]]], used: list[int],
                   rig: Rig, track: PoseTrack, dropped: dict[str, int]) -> Iterator[Record]:
    for i, (t, pts) in enumerate(clouds):
        if any(pts[k] == (0.0, 0.0) for k in used):
            _count(dropped, "clouds missing a sonar's point")
            continue
        pose = track.at(t)
        if pose is None:
            _count(dropped, "clouds outside the odometry's time span")
            continue
        ranges = []
        for k in used:
            s = rig.sensors[k]
            r = math.hypot(pts[k][0] - s.x_m, pts[k][1] - s.y_m)
            ranges.append(math.inf if r >= s.z_max_m - NO_ECHO_TOLERANCE_M else r)
        yield Record(t, pose, tuple(ranges), f"{bag.path}: message {i + 1}")
