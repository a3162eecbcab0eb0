"""A real Pioneer's sonar against its own laser (rosaria-p3dx/lab1-moving.bag).

The bag holds a P3-DX at rest with its front sonars (RosAria PointCloud) and
a Hokuyo LaserScan of the same scene. For each sonar this compares its range
with what the laser says a sonar should hear first: the nearest laser return
inside the sonar's cone, from the sonar's mount (and the return on its axis).
A sonar that reads well beyond the nearest surface in its cone, or no echo
with one in range, is the failure the forward model's p_miss and long
readings stand for. Then both mappers (library defaults) map the sonar
frames, and the laser returns each sonar should hear first (the nearest in
its cone, within one cell) score the maps: held (a cell within one cell
above 0.7) or seen through (every cell within one cell below 0.3), with
the motion gate on (the default: at rest, one reading per sonar) and off.

The laser's mount is not in the bag (no /tf_static): it is taken on the
robot's axis, `--laser-x-m` ahead of its centre (each value a table).

    python experiments/laser_check.py ../shared/data/rosaria-p3dx/lab1-moving.bag [--robot PIONIER1]
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from sonarbridge.errors import USER_ERRORS, OneLineParser, one_line
from sonarbridge.importers import ImportFailed, plugin
from sonarbridge.importers.rosbag import Bag
from sonarbridge.mapper import Mapper

SCAN = "sensor_msgs/msg/LaserScan"
AGREE_M = 0.1        # one cell: a sonar range this near the laser's is the same surface
AXIS_RAD = math.radians(1.0)
AT_REST_M = 0.05     # the check wants one viewpoint: the laser median is over the whole bag


def sonar_frames(bag: str, robot: str):
    """The rig and records of the robot's sonar, through the project's importer."""
    ap = argparse.ArgumentParser()
    plugin("rosbag").add_arguments(ap)
    rec = plugin("rosbag").open(ap.parse_args([bag, "--topic", f"/{robot}/RosAria/sonar"]))
    records = list(rec.records)
    if not records:
        raise ImportFailed(f"{bag}: no sonar frame of {robot}")
    return rec.rig, records


def laser_points(bag_path: str, topic: str, dx_m: float) -> np.ndarray:
    """Median range of each beam over the bag, as (x, y) in the robot frame."""
    bag = Bag(Path(bag_path))
    try:
        conns = [c for c in bag.of_type(SCAN) if c.topic == topic]
        if not conns:
            raise ImportFailed(f"{bag_path}: no LaserScan topic {topic}")
        scans = [(np.asarray(m.ranges, np.float64), m.angle_min, m.angle_increment, m.range_min, m.range_max)
                 for _, _, m in bag.messages(conns)]
    finally:
        bag.close()
    r = np.median(np.stack([s[0] for s in scans]), axis=0)
    _, a0, da, r_min, r_max = scans[0]
    a = a0 + da * np.arange(r.size)
    ok = np.isfinite(r) & (r >= r_min) & (r < r_max)
    return np.column_stack([dx_m + r[ok] * np.cos(a[ok]), r[ok] * np.sin(a[ok])])


def in_cone(points: np.ndarray, s, half_rad: float) -> tuple[np.ndarray, np.ndarray]:
    """Distance from the sonar's mount and |bearing| off its axis of each point."""
    v = points - (s.x_m, s.y_m)
    bearing = (np.arctan2(v[:, 1], v[:, 0]) - s.yaw_rad + math.pi) % (2 * math.pi) - math.pi
    return np.hypot(v[:, 0], v[:, 1]), np.abs(bearing)


def verdict(z: float, first: float, z_max: float) -> str:
    if not math.isfinite(first):
        return "no laser return in the cone"
    if z >= z_max:
        return "no echo" if first < z_max else "no echo, none in range"
    if abs(z - first) <= AGREE_M:
        return "agrees"
    return "long: missed the nearest" if z > first else "short"


def first_surfaces(rig, points: np.ndarray) -> np.ndarray:
    """The laser returns each sonar should hear first: those in its cone
    within AGREE_M of the nearest one in it (and within its z_max)."""
    first = np.zeros(len(points), bool)
    for s in rig.sensors:
        d, b = in_cone(points, s, s.cone_rad / 2)
        inside = (b <= s.cone_rad / 2) & (d < s.z_max_m)
        if inside.any():
            first |= inside & (d <= d[inside].min() + AGREE_M)
    return first


def map_scores(rig, records, points: np.ndarray, gate: bool) -> dict[str, tuple[int, int, int]]:
    """(held, seen through, of) the first-heard laser returns, in each
    method's map of the sonar frames (library defaults; gate False: the
    motion gate off, so every frame at rest is applied)."""
    x0, y0, th = records[0].pose
    c, s_ = math.cos(th), math.sin(th)
    pts = points[first_surfaces(rig, points)]
    world = np.column_stack([x0 + c * pts[:, 0] - s_ * pts[:, 1], y0 + s_ * pts[:, 0] + c * pts[:, 1]])
    reach = max(s.z_max_m for s in rig.sensors) + 1.0
    keywords = {} if gate else {"min_travel_m": 0.0, "min_turn_rad": 0.0}
    out = {}
    for method in ("fm", "ism"):
        m = Mapper(width=2 * reach, height=2 * reach, resolution=0.1, origin=(x0 - reach, y0 - reach),
                   rig=rig, method=method, **keywords)
        for r in records:
            m.update(r.pose, r.ranges_m)
        p = m.probability()
        held = through = 0
        for x, y in world:
            cell = m.world_to_cell(x, y)
            if cell is None:
                continue
            i, j = cell
            patch = p[max(i - 1, 0):i + 2, max(j - 1, 0):j + 2]
            held += bool((patch > 0.7).any())
            through += bool((patch < 0.3).all())
        out[method] = (held, through, len(world))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = OneLineParser(prog="laser_check", description=__doc__.splitlines()[0])
    ap.add_argument("bag", help="rosaria-p3dx/lab1-moving.bag")
    ap.add_argument("--robot", default="PIONIER1", help="namespace with a sonar and a scan [PIONIER1]")
    ap.add_argument("--laser-x-m", type=float, action="append",
                    help="laser mount ahead of the robot centre, metres (repeatable) [0, 0.1, 0.2]")
    a = ap.parse_args(argv)
    try:
        rig, records = sonar_frames(a.bag, a.robot)
        poses = np.array([r.pose for r in records])
        if np.ptp(poses[:, 0]) > AT_REST_M or np.ptp(poses[:, 1]) > AT_REST_M:
            raise ImportFailed(f"{a.bag}: {a.robot} moves; this check wants a robot at rest")
        ranges = np.array([r.ranges_m for r in records])
        shifts = a.laser_x_m or [0.0, 0.1, 0.2]
        clouds = [laser_points(a.bag, f"/{a.robot}/scan", dx) for dx in shifts]
    except USER_ERRORS as exc:
        print(f"laser_check: {one_line(exc)}", file=sys.stderr)
        return 1
    print(f"{a.robot}: {len(records)} sonar frames at rest, {len(rig)} sonars read, "
          f"{len(clouds[0])} laser returns (median of each beam)")
    for dx, pts in zip(shifts, clouds):
        print(f"\nlaser {dx:g} m ahead of the centre\n")
        print("| sonar | yaw | sonar range (sd) | laser: nearest in cone | on axis | verdict |")
        print("| --- | --- | --- | --- | --- | --- |")
        for k, s in enumerate(rig.sensors):
            z = ranges[:, k]
            zm = float(np.median(np.where(np.isfinite(z), z, s.z_max_m)))
            d, b = in_cone(pts, s, s.cone_rad / 2)
            inside, axis = d[b <= s.cone_rad / 2], d[b <= AXIS_RAD]
            first = float(inside.min()) if inside.size else math.inf
            ax = f"{axis.min():.2f} m" if axis.size else "none"
            sd = float(np.std(z[np.isfinite(z)])) if np.isfinite(z).any() else 0.0
            print(f"| {k} | {math.degrees(s.yaw_rad):+.0f}° | "
                  f"{'no echo' if zm >= s.z_max_m else f'{zm:.2f} m ({1000 * sd:.0f} mm)'} | "
                  f"{first:.2f} m | {ax} | {verdict(zm, first, s.z_max_m)} |")
        print("\n| method | motion gate | first-heard laser returns | held (> 0.7) | seen through (< 0.3) |")
        print("| --- | --- | --- | --- | --- |")
        for gate in (True, False):
            for method, (held, through, n) in map_scores(rig, records, pts, gate).items():
                print(f"| {method} | {'on (default)' if gate else 'off'} | {n} | {held} ({100 * held / max(n, 1):.0f} %) "
                      f"| {through} ({100 * through / max(n, 1):.0f} %) |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
