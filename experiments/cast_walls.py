"""Where the leave-one-out cone ray cast's error comes from on a real log.

The cast (docs/evaluation.md) predicts a held-out sonar's range as the
distance of the first cone cell the map holds occupied, whatever its
bearing. A sonar meeting a smooth wall at a slant does not echo from it
(specular), so a map that holds that wall is blamed for it whenever the
held-out cone grazes it. This sorts every prediction of the forward sonars
(all but the side ones, each left out in turn on the map of the other
sensors, tuned.json's parameters, as RESULTS.md) by what the cast found:

- early: the cast ends more than 0.3 m (three cells, the side-wall test's
  interior margin) before the reading,
  or finds a wall where the reading had no echo; split by whether its cell
  is on the wall the side sonars see (within one cell of one of their own
  echoes: the side-wall test's reference points);
- late / none: the cast ends more than 0.3 m beyond the reading, or finds
  nothing where the reading had an echo;
- right: within 0.3 m.

For each class: readings, and its share of the mean error per reading.

    python experiments/cast_walls.py ../shared/data/robond-corridor1
"""
from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sonarbridge.errors import USER_ERRORS, OneLineParser, one_line
from sonarbridge.experiments.heldout import first_occupied
from sonarbridge.experiments.metrics import THRESHOLD
from sonarbridge.experiments.reallog import INTERIOR_MARGIN_M as TOLERANCE_M
from sonarbridge.experiments.reallog import RealLog, SideWall, build_map, near, side_wall_inputs

TUNED = Path(__file__).with_name("tuned.json")
CLASSES = ("early, on the side sonars' wall", "early, elsewhere", "late or none", "right")


def wall_mask(ref: SideWall) -> np.ndarray:
    """Flat bool: cells within one cell (8-neighbourhood, reallog.near, as
    the side-wall test's recall) of a side echo."""
    echoes = np.zeros(ref.shape, bool)
    echoes[ref.points_rc[:, 0], ref.points_rc[:, 1]] = True
    return near(echoes, np.argwhere(np.ones(ref.shape, bool)))


def sort_cast(probability: np.ndarray, wall: np.ndarray, cells: np.ndarray, dist: np.ndarray,
              z_m: float, z_max_m: float) -> tuple[int, float]:
    """(index into CLASSES, |error| in metres) of one reading's cast; a
    no-echo reading and a cast that finds nothing both count as z_max."""
    z = min(z_m, z_max_m)
    pred = min(first_occupied(probability, cells, dist), z_max_m)
    err = abs(pred - z)
    if pred < z - TOLERANCE_M:
        first = cells[np.argmax(probability[cells] > THRESHOLD)]
        return (0 if wall[first] else 1), err
    return (2 if pred > z + TOLERANCE_M else 3), err


@dataclass
class Tally:
    readings: np.ndarray      # per class
    error_m: np.ndarray       # per class, summed
    early_m: list[float]      # how early each early cast is

    def rows(self) -> list[tuple[str, int, float]]:
        n = int(self.readings.sum())
        return [(c, int(k), float(e) / n) for c, k, e in zip(CLASSES, self.readings, self.error_m)]


def tally(log: RealLog, ref: SideWall, method: str, params: dict[str, float]) -> Tally:
    wall = wall_mask(ref)
    readings, error = np.zeros(len(CLASSES), np.int64), np.zeros(len(CLASSES))
    early: list[float] = []
    n = len(log.rig)
    for k in ref.others:
        m = build_map(log, method, params, [j for j in range(n) if j != k])
        p = m.probability().ravel()
        z_max = log.rig.sensors[k].z_max_m
        for f in log.frames:
            cells, dist, _ = m.cone_cells(f.pose, k)
            c, err = sort_cast(p, wall, cells, dist, f.ranges_m[k], z_max)
            readings[c] += 1
            error[c] += err
            if c < 2:
                early.append(err)
    return Tally(readings, error, early)


def main(argv: list[str] | None = None) -> int:
    ap = OneLineParser(prog="cast_walls", description=__doc__.splitlines()[0])
    ap.add_argument("folder", help="a real log folder (robond-corridor1) or native log")
    a = ap.parse_args(argv)
    try:
        log, params, ref = side_wall_inputs(a.folder, TUNED)
    except USER_ERRORS as exc:
        print(f"cast_walls: {one_line(exc)}", file=sys.stderr)
        return 1
    print(f"{log.name}: sonars {ref.others} held out in turn (side sonars {ref.side} stay in the maps)")
    print("| method | cast | readings | error per reading (m) |\n| --- | --- | --- | --- |")
    for method in ("fm", "ism"):
        t = tally(log, ref, method, params[method])
        for cls, k, e in t.rows():
            print(f"| {method} | {cls} | {k} | {e:.3f} |")
        print(f"| {method} | all | {int(t.readings.sum())} | {t.error_m.sum() / t.readings.sum():.3f} |")
        share = t.readings[0] / max(t.readings[0] + t.readings[1], 1)
        print(f"| {method} | early casts: {100 * share:.0f} % on the wall, median "
              f"{np.median(t.early_m) if t.early_m else 0:.2f} m early | | |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
