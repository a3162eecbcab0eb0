"""Doorway variants on tuning data only (docs/model.md section 7).

For each variant (a JSON object of Mapper keywords, or of the rig fields in
RIG_FIELDS: p_hit model and failure terms, over tuned.json's forward
model): a tuning world's forward-model F1 on seeds 101-110 (clean, hard,
realistic) and maps with every door open of 30 clean, 10 hard (--hard-seeds:
more), 10 realistic seeds, and how often each door closed; with --corridor, the real corridor's
side-wall recall, free interiors and leave-one-out error. Tuning worlds
only: A (tune_a, one doorway) and C (tune_c, four doorways whose jambs are
seen from few places). Logs are recorded once into --logs and reused.
With --rig, the maps take that rig instead of tuned.json's paper12 one,
and its [model] keys (a calibrated sigma_m) over tuned.json's, as the
bridge's CLI does: what a calibrated rig (`sonarbridge calibrate`) buys.

    python experiments/doors_tune.py --logs /tmp/doorlogs '{}' '{"shadow_logit": 5}'
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import multiprocessing
import time
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from sonarbridge.experiments.configs import Config, json_load
from sonarbridge.experiments.jobs import _frames, _reachable, _truth, real_rig_log
from sonarbridge.experiments.logs import record, replay
from sonarbridge.experiments.metrics import THRESHOLD, map_scores
from sonarbridge.experiments.reallog import (build_map, leave_one_out, load_real_log,
                                             side_wall_reference, side_wall_scores)
from sonarbridge.rig import Rig
from sonarbridge.sources import find_firmware_sim

TUNING_WORLDS = {"A": "tune_a", "C": "tune_c"}   # never an evaluation world
TUNED = Path(__file__).with_name("tuned.json")
# Variant keys that set the mapper rig's p_hit model or failure terms (Config
# fields) rather than Mapper keywords.
RIG_FIELDS = ("p_max", "sigma_phi_rad", "falloff_per_m", "p_miss", "p_random")


def runs(hard_seeds: int = 10) -> list[tuple[int, str]]:
    return ([(s, "paper") for s in range(101, 131)] + [(s, "hard") for s in range(101, 101 + hard_seeds)]
            + [(s, "realistic") for s in range(101, 111)])


def _fm() -> dict[str, Any]:
    return json_load(TUNED.read_text())["tuning"]["fm"]


def _yaml(world: str) -> str:
    return str(resources.files("sonarbridge") / "worlds" / f"{TUNING_WORLDS[world]}.yaml")


def _job(job: tuple[str, str, dict[str, Any], str | None]) -> tuple[float, list[bool]]:
    """F1 and, per door, whether it stayed open (map_scores' door_open)."""
    log, world, extra, rig_file = job
    cfg = Config.from_json(_fm()["config"])
    truth = _truth(_yaml(world))
    rig = Rig.from_toml(rig_file) if rig_file is not None else None
    rig_keys = {k: v for k, v in extra.items() if k in RIG_FIELDS}
    cfg = dataclasses.replace(cfg, **rig_keys)
    cfg.params = {**cfg.params, **(rig.model if rig is not None else {}),
                  **{k: v for k, v in extra.items() if k not in RIG_FIELDS}}
    m = replay(cfg.mapper(truth, rig), _frames(log))
    reach = _reachable(log, _yaml(world))
    s = map_scores(m.probability(), truth, reach, cfg.filt)
    pred = m.probability() > THRESHOLD
    return s["f1"], [not pred[d.cells].any() for d in truth.doors]


def tuning_world(world: str, variants: list[dict[str, Any]], logs: Path, jobs: int,
                 hard_seeds: int = 10, rig_file: str | None = None) -> None:
    RUNS = runs(hard_seeds)
    logs.mkdir(parents=True, exist_ok=True)
    paths = {}
    for seed, cond in RUNS:
        p = logs / f"{world}_{cond}_{seed}.log"
        if not p.exists():
            record(find_firmware_sim(), Path(_yaml(world)), seed, cond, p)
        paths[seed, cond] = str(p)
    print(f"variant | {world} clean | {world} hard | {world} realistic | doors clean | hard | realistic"
          " | closed clean and hard maps | closes per door, clean/hard/realistic")
    with multiprocessing.get_context("fork").Pool(jobs) as pool:
        for v in variants:
            t0 = time.time()
            r = dict(zip(RUNS, pool.map(_job, [(paths[k], world, v, rig_file) for k in RUNS])))
            f1 = [f"{np.mean([r[s, c][0] for s in range(101, 111)]):.3f}" for c in ("paper", "hard", "realistic")]
            doors = [f"{sum(all(r[s, c][1]) for s in range(101, 101 + n))}/{n}"
                     for c, n in (("paper", 30), ("hard", hard_seeds), ("realistic", 10))]
            closed = [k for k in RUNS if k[1] != "realistic" and not all(r[k][1])]
            per_door = " / ".join(",".join(str(sum(not r[k][1][d] for k in RUNS if k[1] == c))
                                           for d in range(len(r[101, c][1])))
                                  for c in ("paper", "hard", "realistic"))
            print(" | ".join([json.dumps(v), *f1, *doors, str(closed), per_door]),
                  f"({time.time() - t0:.0f} s)", flush=True)


def corridor(variants: list[dict[str, Any]], folder: str) -> None:
    tuned = json_load(TUNED.read_text())["tuning"]
    fm = Config.from_json(tuned["fm"]["config"])
    log = real_rig_log(load_real_log(folder, None), fm,
                       {"falloff_per_m": tuned.get("real_rig", {}).get("falloff_per_m", 0.0)})
    ref = side_wall_reference(log)
    for v in variants:
        params = {**fm.params, **v}
        sw = side_wall_scores(ref, build_map(log, "fm", params, ref.others).probability())
        loo = leave_one_out(log, "fm", params)
        print(json.dumps(v), f"corridor recall {sw['wall_recall']:.3f}, {100 * sw['interior_free']:.2f} % free,"
              f" LOO mean {loo['mean_m']:.2f} m, median {loo['median_m']:.2f} m", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("variants", nargs="+", help="JSON objects of Mapper keywords or RIG_FIELDS, e.g. '{}'")
    ap.add_argument("--logs", type=Path, required=True, help="folder for the worlds' logs (recorded once)")
    ap.add_argument("--world", action="append", choices=sorted(TUNING_WORLDS),
                    help="tuning world(s) to score [default: A]")
    ap.add_argument("--corridor", help="a real log folder (robond-corridor1) to score too")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--hard-seeds", type=int, default=10, help="hard-sonar seeds from 101 [default: 10]")
    ap.add_argument("--rig", help="a rig TOML to map with (e.g. sonarbridge calibrate's) [tuned.json's]")
    a = ap.parse_args()
    if a.rig and a.corridor:
        ap.error("--rig maps the tuning worlds only; the corridor keeps its own rig (robond8)")
    variants = [json.loads(v) for v in a.variants]
    if (a.rig or a.corridor) and any(k in RIG_FIELDS for v in variants for k in v):
        ap.error(f"variant keys {', '.join(RIG_FIELDS)} set tuned.json's paper12 rig: not with --rig "
                 "(its own rig) or --corridor (robond8's)")
    for world in a.world or ["A"]:
        tuning_world(world, variants, a.logs, a.jobs, a.hard_seeds, a.rig)
    if a.corridor:
        corridor(variants, a.corridor)


if __name__ == "__main__":
    main()
