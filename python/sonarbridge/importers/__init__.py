"""python -m sonarbridge import FORMAT ... -o LOG: recorded sonar data in,
a native byte log out (the frames of docs/protocol.md, the bytes
``--replay`` reads), plus the rig beside it as LOG's stem + ``.rig.toml``.

Each format is a plug-in module (``PLUGINS``, the one registry) that parses
its files and yields ``Record``s; this module validates, encodes, counts,
shows progress and turns malformed input into one line naming the file and
the line or byte offset. docs/importers.md describes every format.
"""
from __future__ import annotations

import argparse
import importlib
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO, Callable, Iterable, Iterator, Protocol, Sequence

import numpy as np

from ..errors import USER_ERRORS, ImportFailed, OneLineParser, RigError, SonarmapError, one_line, plural
from ..logmeta import Grid, LogMeta, meta_bytes, meta_path, refuse_non_log
from ..mapper import rig_model, route_extent, too_large
from ..outputs import check_outputs, file_inputs, write_atomically
from ..protocol import FLAG_POSE_VALID, NO_ECHO_MM, Frame, encode
from ..rig import Rig

# Format name -> plug-in module (imported on use: rosbags loads only for bags).
PLUGINS: dict[str, str] = {
    "robond": ".robond",
    "csv": ".csvlog",
    "carmen": ".carmen",
    "rosbag": ".rosbag",
}

MAX_RANGE_MM = NO_ECHO_MM - 1      # longest range a frame carries
GRID_RESOLUTION_M = 0.1            # the sidecar's map: the bridge's default cell
_INT32 = 2 ** 31 - 1


@dataclass(frozen=True, slots=True)
class Record:
    """One ring firing: seconds on the source's clock, the robot pose
    (x_m, y_m, theta_rad) in the odometry frame, one range per rig sensor
    in metres (+inf: no echo, REP-117; -inf: closer than z_min), and where
    it came from (``FILE:LINE``) for error messages."""

    t_s: float
    pose: tuple[float, float, float]
    ranges_m: tuple[float, ...]
    where: str


@dataclass
class Recording:
    """What a plug-in hands over: the rig the ranges follow, the records
    (a lazy iterator), their count if known (for the progress bar), and
    whether the rig's geometry came from the source itself; `dropped`
    counts what the plug-in left out (filled as the records are read)."""

    rig: Rig
    records: Iterable[Record]
    total: int | None = None
    geometry_from_source: bool = False
    dropped: dict[str, int] = field(default_factory=dict)   # what was left out, and why
    note: str = ""          # for the rig file's header (e.g. which source id is which sensor)


class Plugin(Protocol):
    HELP: str

    def add_arguments(self, ap: argparse.ArgumentParser) -> None: ...
    def open(self, args: argparse.Namespace) -> Recording: ...


def plugin(name: str) -> Plugin:
    try:
        return importlib.import_module(PLUGINS[name], __name__)  # type: ignore[return-value]
    except KeyError:
        raise ImportFailed(f"unknown format {name!r}; known: {', '.join(PLUGINS)}") from None


def rig_path(log: str | Path) -> Path:
    """Where the rig of a log goes: corridor.log -> corridor.rig.toml."""
    log = Path(log)
    return log.with_name(log.stem + ".rig.toml")


def load_rig(name: str) -> Rig:
    """--rig: a shipped rig name or a TOML path; a bad file is an ImportFailed."""
    try:
        return Rig.named(name)
    except SonarmapError as exc:
        raise ImportFailed(f"--rig {name}: {exc}") from None


def to_frame(seq: int, rec: Record, rig: Rig) -> Frame:
    """The native frame of a record: millimetres, microradians in
    [-pi, pi), microseconds; no echo (+inf or >= the sensor's z_max) as
    0xFFFF. Raises ImportFailed naming rec.where on a value a frame cannot
    carry or the mapper would refuse."""
    if len(rec.ranges_m) != len(rig):
        raise ImportFailed(f"{rec.where}: {len(rec.ranges_m)} ranges for a {len(rig)}-sensor rig")
    if not (math.isfinite(rec.t_s) and 0 <= rec.t_s < 1.8e13):
        raise ImportFailed(f"{rec.where}: timestamp {rec.t_s!r} s is not a time")
    x, y, th = rec.pose
    if not all(math.isfinite(v) for v in rec.pose):
        raise ImportFailed(f"{rec.where}: pose {rec.pose} is not finite")
    x_mm, y_mm = round(x * 1e3), round(y * 1e3)
    if max(abs(x_mm), abs(y_mm)) > _INT32:
        raise ImportFailed(f"{rec.where}: pose {x:.6g}, {y:.6g} m is beyond a frame's +-2147 km")
    th_urad = round((th + math.pi) % (2 * math.pi) * 1e6 - math.pi * 1e6)
    mm = []
    for k, (r, s) in enumerate(zip(rec.ranges_m, rig.sensors)):
        if math.isnan(r) or (r < 0 and r != -math.inf):
            raise ImportFailed(f"{rec.where}: sensor {k} range {r!r} m is not a reading")
        if r >= s.z_max_m:
            mm.append(NO_ECHO_MM)
        elif r == -math.inf:
            mm.append(round(s.z_min_m * 1e3))        # REP-117: too close to measure
        else:
            mm.append(min(round(r * 1e3), MAX_RANGE_MM))
    return Frame(seq, round(rec.t_s * 1e6), x_mm, y_mm, th_urad, FLAG_POSE_VALID, tuple(mm))


@dataclass
class Summary:
    frames: int = 0
    readings: int = 0
    no_echo: int = 0
    below_z_min: int = 0          # echoes shorter than their sensor can measure
    t_first_s: float = math.nan
    t_last_s: float = math.nan
    xy_lo_m: tuple[float, float] = (math.inf, math.inf)     # the robot's positions' box
    xy_hi_m: tuple[float, float] = (-math.inf, -math.inf)
    note: str = ""                # for the last line


def no_evidence(summary: Summary) -> str | None:
    """Why a log whose every echo is below z_min is no sonar log in the unit
    it was read in (no sensor measures there); None otherwise."""
    echoes = summary.readings - summary.no_echo
    if echoes and summary.below_z_min == echoes:
        return (f"every one of the {echoes} echoes is shorter than its sensor's z_min: ranges in "
                "another unit than the format's? (csv: metres given with --millimetres?)")
    return None


def only_no_echo(summary: Summary) -> str | None:
    """A warning for a log of no echoes at all: a drive through open space
    is that too (free space, evidence still), but so are ranges read in too
    small a unit."""
    if summary.readings and summary.no_echo == summary.readings:
        return (f"warning: every one of the {summary.readings} readings is no echo (at or beyond z_max): "
                "open space, or ranges in another unit than the format's? (csv: --millimetres)")
    return None


def encoder(rec: Recording, summary: Summary, progress: bool | None = None,
            desc: str = "import") -> Callable[[BinaryIO], None]:
    """What streams every record into the log file, counting into
    ``summary``; it refuses a recording with no frame. progress: None = a
    tqdm bar on a terminal only."""
    def write(f: BinaryIO) -> None:
        from tqdm import tqdm
        with tqdm(rec.records, total=rec.total, unit="frame", desc=desc, leave=False,
                  file=sys.stderr, disable=None if progress is None else not progress) as bar:
            z_min_mm = [round(s.z_min_m * 1e3) for s in rec.rig.sensors]   # as to_frame rounds
            for r in bar:
                frame = to_frame(summary.frames, r, rec.rig)
                f.write(encode(frame))
                if summary.frames == 0:
                    summary.t_first_s = r.t_s
                summary.t_last_s = r.t_s
                summary.frames += 1
                summary.readings += len(frame.range_mm)
                summary.no_echo += frame.range_mm.count(NO_ECHO_MM)
                summary.below_z_min += sum(mm < lo for mm, lo in zip(frame.range_mm, z_min_mm))
                summary.xy_lo_m = (min(summary.xy_lo_m[0], r.pose[0]), min(summary.xy_lo_m[1], r.pose[1]))
                summary.xy_hi_m = (max(summary.xy_hi_m[0], r.pose[0]), max(summary.xy_hi_m[1], r.pose[1]))
        if summary.frames == 0:
            raise ImportFailed("the input holds no complete frame: nothing imported")
        why = no_evidence(summary)
        if why is not None:
            raise ImportFailed(why + "; nothing imported")
    return write


def write_log(rec: Recording, out: Path, progress: bool | None = None, desc: str = "import") -> Summary:
    """Encodes every record into `out` (atomically: a failed import leaves
    no partial log) and returns the counts."""
    summary = Summary()
    check_outputs([(f"-o {out}", out)], [])
    write_atomically({out: encoder(rec, summary, progress, desc)})
    return summary


def outputs_of(args: argparse.Namespace) -> list[tuple[str, Path]]:
    """-o LOG and the files beside it: its rig and its sidecar."""
    out = Path(args.out)
    return [(f"-o {out}", out), (f"-o {out}: its rig", rig_path(out)),
            (f"-o {out}: its sidecar", meta_path(out))]


def inputs_of(args: argparse.Namespace) -> list[tuple[str, Path]]:
    """Every option of the plug-in that names an existing file (the
    recording, a --rig file); -o is the output."""
    return file_inputs([(f"{k} {v}", v) for k, v in vars(args).items()
                        if isinstance(v, str) and k not in ("out", "format")])


def import_to(name: str, args: argparse.Namespace) -> tuple[Summary, Path, dict[str, int]]:
    """Runs plug-in `name` on parsed arguments; writes args.out, its rig and
    its sidecar as one atomic write (all three or none)."""
    check_outputs(outputs_of(args), inputs_of(args))
    refuse_non_log(f"-o {args.out}", args.out)
    rec = plugin(name).open(args)
    try:
        # Geometry and sensor model only: at sonarmap.h's coarsest cell
        # (SM_RESOLUTION_MAX_M) no cone is too big, which depends on the
        # replay's --resolution.
        rec.rig.check(100.0)
    except RigError as exc:
        raise ImportFailed(f"the input's rig is a rig the mapper refuses, nothing imported: {exc}") from None
    out = Path(args.out)
    rp = rig_path(out)
    origin = "geometry from the source" if rec.geometry_from_source else "the --rig given"
    summary = Summary()
    toml = rec.rig.to_toml(comment=f"written by `sonarbridge import {name}` for {out.name}; "
                                   f"{origin}{'; ' + rec.note if rec.note else ''}")
    # The rig's [model] (a calibrated sigma_m): checked before anything is written.
    params = rig_model(rec.rig, "fm", f"--rig {getattr(args, 'rig', rec.rig.name)}") if rec.rig.model else {}

    def sidecar(f: BinaryIO) -> None:
        # Written after the log (write_atomically's order), when the route is known.
        f.write(meta_bytes(LogMeta(rec.rig, "fm" if params else None, params, route_grid(rec.rig, summary),
                                   source=f"import {name}")))
    # The log's sidecar, as --record writes it: `--replay LOG` then takes this
    # rig, a map that holds the route, and the rig's [model] with no flags.
    write_atomically({out: encoder(rec, summary, desc=name), rp: toml.encode(), meta_path(out): sidecar})
    return summary, rp, rec.dropped


def route_grid(rig: Rig, summary: Summary) -> Grid | None:
    """A grid of the replay's default cell that holds every cone of the
    route; None (the replay's default map) if that is too large."""
    w, h, origin = route_extent(np.array([summary.xy_lo_m, summary.xy_hi_m]), rig, GRID_RESOLUTION_M)
    why = too_large(w, h, GRID_RESOLUTION_M)
    if why is not None:
        summary.note = (f"the route spans {summary.xy_hi_m[0] - summary.xy_lo_m[0]:.0f} m x "
                        f"{summary.xy_hi_m[1] - summary.xy_lo_m[1]:.0f} m ({why}): give --replay "
                        "--map-size and --origin")
        return None
    return Grid(GRID_RESOLUTION_M, round(w / GRID_RESOLUTION_M), round(h / GRID_RESOLUTION_M), origin)


def parser() -> argparse.ArgumentParser:
    ap = OneLineParser(prog="sonarbridge import", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--traceback", action="store_true", help="show tracebacks (for developers)")
    sub = ap.add_subparsers(dest="format", required=True, metavar="FORMAT")
    for name in PLUGINS:
        p = plugin(name)
        sp = sub.add_parser(name, help=p.HELP, description=p.HELP)
        p.add_arguments(sp)
        sp.add_argument("-o", "--out", required=True, metavar="LOG",
                        help="native byte log to write (its rig goes to LOG's stem + .rig.toml)")
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        summary, rp, dropped = import_to(args.format, args)
    except USER_ERRORS as exc:
        if args.traceback:
            raise
        print(f"sonarbridge import: {one_line(exc)}", file=sys.stderr)
        return 1
    share = 100 * summary.no_echo / max(summary.readings, 1)
    print(f"sonarbridge import: {plural(summary.frames, 'frame')} over "
          f"{summary.t_last_s - summary.t_first_s:.1f} s, {plural(summary.readings, 'reading')}, "
          f"{summary.no_echo} no echo ({share:.0f} %) -> {args.out}, rig {rp}")
    for why, count in dropped.items():
        print(f"sonarbridge import: left out {count}: {why}")
    for line in (summary.note, only_no_echo(summary)):
        if line:
            print(f"sonarbridge import: {line}", file=sys.stderr)
    return 0


__all__ = ["ImportFailed", "PLUGINS", "Record", "Recording", "import_to", "main", "rig_path",
           "to_frame", "write_log"]
