"""``python -m sonarbridge.demo``: maps a small built-in room with both
methods, in process, and writes the forward-model map (and the inverse
model's beside it). The end-to-end demo over a pseudo-terminal is
``python -m sonarbridge --simulate``."""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from .mapio import GridMap
from .mapper import Mapper
from .rig import Rig
from .sim import SonarSimulator, route_poses


def room_world(resolution: float = 0.1) -> tuple[GridMap, list[tuple[float, float]]]:
    """An 8 m x 6 m room split by a wall with a 0.8 m doorway, and a loop."""
    cols, rows = round(8.0 / resolution), round(6.0 / resolution)
    occ = np.zeros((rows, cols), np.float32)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = 1.0
    wall_row = round(3.0 / resolution)
    occ[wall_row, :] = 1.0
    door = slice(round(3.6 / resolution), round(4.4 / resolution))
    occ[wall_row, door] = 0.0
    route = [(1.2, 1.2), (6.8, 1.2), (6.8, 2.0), (4.0, 2.0), (4.0, 4.2),
             (6.8, 4.2), (6.8, 4.8), (1.2, 4.8), (1.2, 4.0), (4.0, 4.0), (4.0, 1.2)]
    return GridMap(occ, resolution, (0.0, 0.0)), route


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sonarbridge.demo", description=__doc__)
    ap.add_argument("--out", default="map.pgm", help="forward-model map (+ .yaml, .png)")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    world, route = room_world()
    rig = Rig.paper12()
    sim = SonarSimulator(world, rig, seed=args.seed)
    frames = [(pose, sim.sample(pose)) for pose in route_poses(route, 0.05)]
    out = Path(args.out)
    for method, path in (("fm", out), ("ism", out.with_name(out.stem + "_ism.pgm"))):
        m = Mapper(8.0, 6.0, world.resolution, world.origin, rig, method=method)
        for pose, ranges in frames:
            m.update(pose, ranges)
        written = m.save(path)
        print(f"{method}: {len(frames)} frames -> {', '.join(str(p) for p in written)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
