"""CSV: one frame per row, ``t,x,y,theta,r1,...,rn`` in seconds, metres,
radians and metres (--degrees, --millimetres to change units), ranges in
rig order; ``inf``, an empty field or >= z_max mean no echo, ``-inf``
closer than z_min (REP-117). An optional first row of column names is
skipped. The file carries no geometry: the rig comes from --rig."""
from __future__ import annotations

import argparse
import math
from typing import Iterator

from . import ImportFailed, Record, Recording, load_rig
from .text import check_rig_width, need_fields, read_lines

HELP = "CSV rows t,x,y,theta,r1..rn (s, m, rad, m) with a rig"


def add_arguments(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("csv", metavar="CSV", help="t,x,y,theta,r1..rn per row")
    ap.add_argument("--rig", required=True, help="rig name or RIG.toml (its sensor order is the column order)")
    ap.add_argument("--degrees", action="store_true", help="theta in degrees")
    ap.add_argument("--millimetres", action="store_true", help="x, y and ranges in millimetres")


def open(args: argparse.Namespace) -> Recording:  # noqa: A001 - the plug-in's verb
    rig = load_rig(args.rig)
    rows = read_lines(args.csv, sep=",")
    if rows and rows[0][1] and rows[0][1][0].strip().lower() in ("t", "t_s", "time", "timestamp"):
        rows = rows[1:]
    check_rig_width(args.csv, rows, 4, rig)
    return Recording(rig, _records(rows, len(rig), math.radians(1) if args.degrees else 1.0,
                                   1e-3 if args.millimetres else 1.0), len(rows))


def _value(token: str, where: str, what: str) -> float:
    if token == "":
        return math.inf
    try:
        return float(token)
    except ValueError:
        raise ImportFailed(f"{where}: {what} {token!r} is not a number") from None


def _records(rows: list[tuple[str, list[str]]], n: int, rad: float, metre: float) -> Iterator[Record]:
    t_prev = -math.inf
    for where, f in rows:
        need_fields(f, n + 4, where, f"t,x,y,theta and {n} ranges for the rig")
        t, x, y, th = (_value(tok, where, name) for tok, name in zip(f[:4], ("t", "x", "y", "theta")))
        if not all(math.isfinite(v) for v in (t, x, y, th)):
            raise ImportFailed(f"{where}: t, x, y, theta must be finite numbers")
        if t < t_prev:
            raise ImportFailed(f"{where}: t {f[0]} goes back in time")
        t_prev = t
        ranges = [_value(tok, where, f"range {k + 1}") for k, tok in enumerate(f[4:])]
        yield Record(t, (x * metre, y * metre, th * rad),
                     tuple(r * metre if math.isfinite(r) else r for r in ranges), where)
