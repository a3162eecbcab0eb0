"""The true world of an experiment: occupancy, doorways, and the cells a
beam could have reached on a drive."""
from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from ..mapio import load_map
from ..mapper import Mapper
from ..rig import Rig

Pose = tuple[float, float, float]


@dataclass(frozen=True)
class Door:
    """A doorway's cells, and its passage: the cells not next to a jamb,
    which a cell of range noise cannot reach from the wall."""

    cells: tuple[slice, slice]      # (rows, cols)
    passage: tuple[slice, slice]


@dataclass(frozen=True)
class Truth:
    name: str
    yaml_path: Path
    occupied: np.ndarray            # bool (rows, cols), row 0 at the lowest y
    resolution_m: float
    origin_m: tuple[float, float]
    doors: tuple[Door, ...]

    @property
    def size_m(self) -> tuple[float, float]:
        rows, cols = self.occupied.shape
        return cols * self.resolution_m, rows * self.resolution_m


def _door(box: Sequence[float], res: float) -> Door:
    c0, r0, c1, r1 = (round(v / res) for v in box)
    cells = (slice(r0, r1), slice(c0, c1))
    if c1 - c0 >= r1 - r0:       # opening along x
        passage = (cells[0], slice(c0 + 1, c1 - 1))
    else:
        passage = (slice(r0 + 1, r1 - 1), cells[1])
    return Door(cells, passage)


def load_truth(yaml_path: str | Path) -> Truth:
    """A world pair plus its <stem>_doors.csv (boxes x0,y0,x1,y1, metres), if any."""
    path = Path(yaml_path)
    world = load_map(path)
    doors_csv = path.with_name(path.stem + "_doors.csv")
    boxes = []
    if doors_csv.is_file():
        rows = [r for r in csv.reader(doors_csv.read_text().splitlines()) if r and not r[0].startswith("#")]
        boxes = [[float(v) for v in r] for r in rows[1:]]
    return Truth(path.stem, path, world.occupied, world.resolution, world.origin,
                 tuple(_door(b, world.resolution) for b in boxes))


def reachable_cells(truth: Truth, poses: Sequence[Pose], rig: Rig | None = None,
                    every: int = 2) -> np.ndarray:
    """Cells some cone of the drive (every `every`-th frame) contains, up
    to and including its first occupied cell: what any sonar could have
    told a mapper about. The library's rasteriser on the true world."""
    width, height = truth.size_m
    m = Mapper(width, height, truth.resolution_m, truth.origin_m, rig or Rig.paper12())
    flat = truth.occupied.ravel()
    seen = np.zeros(flat.size, bool)
    for pose in poses[::every]:
        for k in range(len(m.rig)):
            cells, dist, _ = m.cone_cells(pose, k)
            occ = flat[cells]
            first = dist[np.argmax(occ)] if occ.any() else np.inf
            seen[cells[dist <= first]] = True
    return seen.reshape(truth.occupied.shape)
