"""CARMEN logs (.log, .clf, optionally gzipped): one message per line,
``SONAR cone_angle num_sonars r1..rn (x y theta)*n timestamp host
logger_timestamp`` for the ring and ``ODOM x y theta tv rv accel timestamp
host logger_timestamp`` for the pose, metres and radians. Each SONAR line
becomes a frame, its pose interpolated between the ODOM lines around its
timestamp; the rig comes from the line itself (cone angle, mount offsets)
with --z-min / --z-max, which CARMEN does not log. Other messages are
skipped."""
from __future__ import annotations

import argparse
import math
from typing import Iterator

from ..errors import non_negative_float, positive_float
from ..rig import Rig, Sensor
from . import ImportFailed, Record, Recording
from .poses import PoseTrack
from .text import number, read_lines

HELP = "CARMEN log: SONAR lines, poses interpolated from ODOM"


def add_arguments(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("log", metavar="LOG", help="CARMEN log (.log, .clf, .gz)")
    ap.add_argument("--z-min", type=non_negative_float, default=0.1, help="shortest range, metres [0.1]")
    ap.add_argument("--z-max", type=positive_float, default=5.0, help="longest range, metres; longer is no echo [5.0]")


def _geometry(f: list[str], where: str) -> tuple[float, int, list[tuple[float, float, float]]]:
    if len(f) < 3:
        raise ImportFailed(f"{where}: SONAR line cut short")
    cone = number(f[1], where, "cone_angle")
    count = number(f[2], where, "num_sonars")
    if not count.is_integer():      # 1.9 sonars is garbled, not 1
        raise ImportFailed(f"{where}: num_sonars {f[2]!r} is not a whole number")
    n = int(count)
    if not 1 <= n <= 32 or len(f) != 6 + 4 * n:
        raise ImportFailed(f"{where}: SONAR line with {len(f)} fields for {f[2]} sonars "
                           f"(expected {6 + 4 * n}): truncated or garbled")
    offs = [tuple(number(v, where, "sonar offset") for v in f[3 + n + 3 * k:6 + n + 3 * k]) for k in range(n)]
    return cone, n, offs  # type: ignore[return-value]


def open(args: argparse.Namespace) -> Recording:  # noqa: A001 - the plug-in's verb
    lines = read_lines(args.log)
    odom, sonar = [], []
    for where, f in lines:
        if f[0] == "ODOM":
            if len(f) != 10:
                raise ImportFailed(f"{where}: ODOM line with {len(f)} fields, expected 10: truncated or garbled")
            odom.append((number(f[7], where, "timestamp"), *(number(v, where, "pose") for v in f[1:4])))
        elif f[0] == "SONAR":
            sonar.append((where, f))
    if not sonar:
        raise ImportFailed(f"{args.log}: no SONAR line")
    if len(odom) < 2:
        raise ImportFailed(f"{args.log}: {len(odom)} ODOM lines: no poses to interpolate")
    cone, n, offs = _geometry(sonar[0][1], sonar[0][0])
    rig = Rig(tuple(Sensor(x, y, th, cone_rad=cone, z_min_m=args.z_min, z_max_m=args.z_max)
                    for x, y, th in offs), "carmen")
    rec = Recording(rig, [], len(sonar), geometry_from_source=True)
    rec.records = _records(sonar, PoseTrack(odom), (cone, n, offs), rec.dropped)
    return rec


def _records(sonar: list[tuple[str, list[str]]], track: PoseTrack,
             geometry: tuple[float, int, list[tuple[float, float, float]]],
             dropped: dict[str, int]) -> Iterator[Record]:
    n = geometry[1]
    for where, f in sonar:
        if _geometry(f, where) != geometry:
            raise ImportFailed(f"{where}: the sonar geometry changed from the first SONAR line's")
        t = number(f[3 + 4 * n], where, "timestamp")
        pose = track.at(t)
        if pose is None:    # before the first or after the last ODOM
            dropped["SONAR lines outside the odometry's time span"] = \
                dropped.get("SONAR lines outside the odometry's time span", 0) + 1
            continue
        yield Record(t, pose, tuple(number(v, where, f"range {k + 1}") for k, v in enumerate(f[3:3 + n])),
                     where)
