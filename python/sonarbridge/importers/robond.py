"""RoboND's two-file sonar log: poses.txt (t_ms x_mm y_mm theta_decideg)
and measurement.txt (t_ms r1_mm .. rn_mm), one frame per line, same
timestamps in the same order. Ranges >= 5000 mm mean no echo. The files
carry no geometry: the rig comes from --rig (shipped: robond8)."""
from __future__ import annotations

import argparse
import math
from typing import Iterator

from . import ImportFailed, Record, Recording, load_rig
from .text import check_rig_width, need_fields, number, read_lines

HELP = "RoboND poses.txt + measurement.txt (mm, tenths of a degree)"
NO_ECHO_MM = 5000.0     # the log writes 5010..5110 for no echo


def add_arguments(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("poses", metavar="POSES", help="poses.txt: t_ms x_mm y_mm theta (0.1 degree)")
    ap.add_argument("measurements", metavar="MEASUREMENTS", help="measurement.txt: t_ms r1 .. rn (mm)")
    ap.add_argument("--rig", default="robond8", help="rig name or RIG.toml [robond8]")


def open(args: argparse.Namespace) -> Recording:  # noqa: A001 - the plug-in's verb
    rig = load_rig(args.rig)
    poses, meas = read_lines(args.poses), read_lines(args.measurements)
    if len(poses) != len(meas):
        short, name = (poses, args.poses) if len(poses) < len(meas) else (meas, args.measurements)
        after = short[-1][0].rsplit(":", 1)[1] if short else "0"
        raise ImportFailed(f"{name}:{after}: ends after {len(short)} frames, the other file has "
                           f"{max(len(poses), len(meas))}: truncated?")
    widths = ({len(f) for _, f in poses}, {len(f) for _, f in meas})
    if widths == ({len(rig) + 1}, {4}):
        raise ImportFailed(f"{args.poses} has {len(rig) + 1} fields a line and {args.measurements} 4: "
                           "the two files swapped? (POSES first, then MEASUREMENTS)")
    check_rig_width(args.measurements, meas, 1, rig)
    return Recording(rig, _records(poses, meas, len(rig)), len(poses))


def _records(poses: list[tuple[str, list[str]]], meas: list[tuple[str, list[str]]],
             n: int) -> Iterator[Record]:
    t_prev = -math.inf
    for (wp, p), (wm, m) in zip(poses, meas):
        need_fields(p, 4, wp, "t_ms x_mm y_mm theta")
        need_fields(m, n + 1, wm, f"t_ms and {n} ranges in mm for the rig")
        t_ms = number(p[0], wp, "timestamp")
        if number(m[0], wm, "timestamp") != t_ms:
            raise ImportFailed(f"{wm}: timestamp {m[0]} differs from the pose's {p[0]}: "
                               "the files are out of step")
        if t_ms < t_prev:
            raise ImportFailed(f"{wp}: timestamp {p[0]} goes back in time")
        t_prev = t_ms
        x, y = number(p[1], wp, "x_mm") * 1e-3, number(p[2], wp, "y_mm") * 1e-3
        theta = math.radians(number(p[3], wp, "theta") / 10.0)
        ranges = []
        for k, tok in enumerate(m[1:]):
            r = number(tok, wm, f"range {k + 1}")
            if r < 0:
                raise ImportFailed(f"{wm}: range {k + 1} is negative ({tok})")
            ranges.append(math.inf if r >= NO_ECHO_MM else r * 1e-3)
        yield Record(t_ms * 1e-3, (x, y, theta), tuple(ranges), wm)
