"""Doorway variants on tuning data only (docs/model.md section 7).

For each variant (a JSON object of Mapper keywords over tuned.json's forward
model): world A's forward-model F1 on seeds 101-110 (clean, hard, realistic)
and doors open of 30 clean, 10 hard, 10 realistic seeds; with --corridor, the
real corridor's side-wall recall, free interiors and leave-one-out error.
Logs are recorded once into --logs and reused.

    python experiments/doors_tune.py --logs /tmp/doorlogs '{}' '{"shadow_logit": 5}'
"""
from __future__ import annotations

import argparse
import json
import multiprocessing
import time
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from sonarbridge.experiments.configs import Config
from sonarbridge.experiments.jobs import _frames, _reachable, _truth, real_rig_log
from sonarbridge.experiments.logs import record, replay
from sonarbridge.experiments.metrics import map_scores
from sonarbridge.experiments.reallog import (blank_map, build_map, leave_one_out, load_real_log,
                                             side_wall_reference, side_wall_scores)
from sonarbridge.sources import find_firmware_sim

YAML = str(resources.files("sonarbridge") / "worlds" / "tune_a.yaml")
TUNED = Path(__file__).with_name("tuned.json")
RUNS = [(s, "paper") for s in range(101, 131)] + [(s, c) for c in ("hard", "realistic") for s in range(101, 111)]


def _fm() -> dict[str, Any]:
    return json.loads(TUNED.read_text())["tuning"]["fm"]


def _job(job: tuple[str, dict[str, Any]]) -> tuple[float, bool]:
    log, extra = job
    cfg = Config.from_json(_fm()["config"])
    cfg.params = {**cfg.params, **extra}
    truth = _truth(YAML)
    m = replay(cfg.mapper(truth), _frames(log))
    s = map_scores(m.probability(), truth, _reachable(log, YAML), cfg.filt)
    return s["f1"], bool(s["door_open"])


def world_a(variants: list[dict[str, Any]], logs: Path, jobs: int) -> None:
    logs.mkdir(parents=True, exist_ok=True)
    paths = {}
    for seed, cond in RUNS:
        p = logs / f"A_{cond}_{seed}.log"
        if not p.exists():
            record(find_firmware_sim(), Path(YAML), seed, cond, p)
        paths[seed, cond] = str(p)
    print("variant | A clean | A hard | A realistic | doors clean | hard | realistic | closed clean seeds")
    with multiprocessing.get_context("fork").Pool(jobs) as pool:
        for v in variants:
            t0 = time.time()
            r = dict(zip(RUNS, pool.map(_job, [(paths[k], v) for k in RUNS])))
            f1 = [f"{np.mean([r[s, c][0] for s in range(101, 111)]):.3f}" for c in ("paper", "hard", "realistic")]
            doors = [f"{sum(r[s, c][1] for s in range(101, 101 + n))}/{n}"
                     for c, n in (("paper", 30), ("hard", 10), ("realistic", 10))]
            closed = [s for s in range(101, 131) if not r[s, "paper"][1]]
            print(" | ".join([json.dumps(v), *f1, *doors, str(closed)]), f"({time.time() - t0:.0f} s)", flush=True)


def corridor(variants: list[dict[str, Any]], folder: str) -> None:
    tuned = json.loads(TUNED.read_text())["tuning"]
    fm = Config.from_json(tuned["fm"]["config"])
    log = real_rig_log(load_real_log(folder, None), fm,
                       {"falloff_per_m": tuned.get("real_rig", {}).get("falloff_per_m", 0.0)})
    ref = side_wall_reference(log, blank_map(log, "fm", {}))
    for v in variants:
        params = {**fm.params, **v}
        sw = side_wall_scores(ref, build_map(log, "fm", params, ref.others).probability())
        loo = leave_one_out(log, "fm", params)
        print(json.dumps(v), f"corridor recall {sw['wall_recall']:.3f}, {100 * sw['interior_free']:.2f} % free,"
              f" LOO mean {loo['mean_m']:.2f} m, median {loo['median_m']:.2f} m", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("variants", nargs="+", help="JSON objects of Mapper keywords, e.g. '{}'")
    ap.add_argument("--logs", type=Path, required=True, help="folder for world A's logs (recorded once)")
    ap.add_argument("--corridor", help="a real log folder (robond-corridor1) to score too")
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args()
    variants = [json.loads(v) for v in a.variants]
    world_a(variants, a.logs, a.jobs)
    if a.corridor:
        corridor(variants, a.corridor)


if __name__ == "__main__":
    main()
