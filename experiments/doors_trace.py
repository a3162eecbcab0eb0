"""Why a doorway closes, on tuning data only (docs/model.md section 7).

Replays one tuning-world log sensor by sensor (update_subset in rig order,
which is what update does) with tuned.json's forward model plus a variant,
and for the doorway cells that end above 0.7 tallies every step they took
by reading kind, from the world's truth: "jamb echo" (an occupied cell next
to the door cell, within 2 sigma of z, in the cone), "other echo" (some
occupied cell of the cone within 2 sigma of z), "spike" (no occupied cell
of the cone near z: cross-talk or a random reading), "no echo". With each
step it records the logit the most confident occupied cell near z had
(the cell the shadow rules would take as owner) and prints the last steps.

    python experiments/doors_trace.py --logs /tmp/doorlogs --world C --cond hard --seed 104
"""
from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path

import numpy as np

from doors_tune import _fm, _yaml
from sonarbridge.experiments.configs import Config
from sonarbridge.experiments.jobs import _frames, _truth
from sonarbridge.experiments.logs import replay
from sonarbridge.experiments.metrics import THRESHOLD


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--logs", type=Path, required=True, help="doors_tune.py's log folder")
    ap.add_argument("--world", default="C", choices=("A", "C"))
    ap.add_argument("--cond", default="hard")
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--variant", default="{}", help="JSON Mapper keywords over tuned.json")
    ap.add_argument("--last", type=int, default=12, help="last steps to print per closed cell (0: none)")
    a = ap.parse_args()
    truth = _truth(_yaml(a.world))
    cfg = Config.from_json(_fm()["config"])
    cfg.params = {**cfg.params, **json.loads(a.variant)}
    sigma = cfg.params["sigma_m"]
    prior = cfg.mapper(truth).params["prior_logit"]
    log = a.logs / f"{a.world}_{a.cond}_{a.seed}.log"
    frames = _frames(str(log))

    # Pass 1: which door cells end closed.
    p = replay(cfg.mapper(truth), frames).probability()
    rows, cols = truth.occupied.shape
    watch = []
    for d, door in enumerate(truth.doors):
        r0, c0 = door.cells[0].start, door.cells[1].start
        for r, c in zip(*np.nonzero(p[door.cells] > THRESHOLD)):
            watch.append((d, int(r0 + r), int(c0 + c)))
    if not watch:
        print(f"{log.name}: every door open")
        return
    occ = truth.occupied.ravel()
    jambs = {}
    for d, r, c in watch:
        nb = [(r + dr) * cols + c + dc for dr in (-1, 0, 1) for dc in (-1, 0, 1)
              if 0 <= r + dr < rows and 0 <= c + dc < cols and occ[(r + dr) * cols + c + dc]]
        jambs[r, c] = set(nb)
        print(f"door {d} cell (row {r}, col {c}) ends at p {p[r, c]:.2f}; occupied neighbours "
              f"{[(j // cols, j % cols) for j in nb]}")

    # Pass 2: every step of the watched cells, sensor by sensor.
    m = cfg.mapper(truth)
    lg = m.logits()
    z_max = [s.z_max_m for s in m.rig.sensors]
    tally: dict[tuple[int, int], dict[str, list[float]]] = {k[1:]: defaultdict(list) for k in watch}
    steps: dict[tuple[int, int], list[str]] = {k[1:]: [] for k in watch}
    for fi, f in enumerate(frames):
        for k, z in enumerate(f.ranges_m):
            before = {rc: float(lg[rc]) for rc in tally}
            m.update_subset(f.pose, [k], [z])
            moved = {rc: float(lg[rc]) - v for rc, v in before.items() if float(lg[rc]) != v}
            if not moved:
                continue
            cells, dist, _ = m.cone_cells(f.pose, k)
            echo = z < z_max[k]
            near = echo & (np.abs(dist - z) < 2 * sigma) if echo else np.zeros(len(cells), bool)
            occ_near = near & occ[cells]
            owner = float(lg.ravel()[cells[occ_near]].max()) if occ_near.any() else float("nan")
            for rc, dv in moved.items():
                flat = rc[0] * cols + rc[1]
                d_n = float(dist[cells == flat][0]) if (cells == flat).any() else float("nan")
                if not echo:
                    kind = "no echo"
                elif any(j in jambs[rc] for j in cells[occ_near]):
                    kind = "jamb echo"
                elif occ_near.any():
                    kind = "other echo"
                else:
                    kind = "spike"
                held = "free" if before[rc] < prior else "held"
                tally[rc][f"{kind} ({held})"].append(dv)
                jl = max(float(lg.ravel()[j]) for j in jambs[rc]) if jambs[rc] else float("nan")
                steps[rc].append(f"  frame {fi} sensor {k} z {z:.2f} m, cell at {d_n:.2f} m: {kind}, "
                                 f"owner {owner:+.2f}, jamb {jl:+.2f}, step {dv:+.2f} -> {float(lg[rc]):+.2f}")
    for rc, t in tally.items():
        print(f"cell {rc}: " + "; ".join(f"{k}: {len(v)} steps, up {sum(x for x in v if x > 0):+.1f}, "
                                         f"down {sum(x for x in v if x < 0):+.1f}" for k, v in sorted(t.items())))
        print("\n".join(steps[rc][max(0, len(steps[rc]) - a.last):]))


if __name__ == "__main__":
    main()
