"""python -m sonarbridge.experiments: the paper's experiment, regenerated.

Records logs with firmware_sim for each world x seed x sonar condition,
tunes both methods on world A only (random search, same budget, whole-map
MSE over the sonar conditions; a real log, if given, picks among the best:
objective.py), freezes them, scores every method on every log (and the real
log) and writes RESULTS.md, results.json and one Fig. 4-style PNG per world
to --out.
"""
from __future__ import annotations

import argparse
import dataclasses
import multiprocessing
import sys
import tempfile
import time
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import USER_ERRORS, InputError, one_line
from ..mapper import default_params
from ..sources import find_firmware_sim
from .configs import EVAL_WORLDS, Config, defaults, json_load, json_text, search_samples
from .figure import write_figure
from .jobs import HELD_OUT_EVERY, eval_job, real_job, real_rig_log, tune_job
from .logs import SONAR_CONDITIONS, record
from .metrics import FILTERS
from .objective import CLEAN_F1_KEEP, FALLOFFS_PER_M, TOP_K, pick
from .reallog import (FRONTIER_SAMPLES, calibrated, check_params, evaluate, frontier, load_real_log,
                      loo_front, random_settings, side_wall_reference, split_setting)
from .report import write_results
from .truth import load_truth

WORLDS = {"A": "tune_a", "B": "test_b", "doorway": "doorway"}
TUNE_WORLD = "A"
TUNE_SEEDS = (101, 102)           # never used for testing
QUICK_FRAMES = 300
FULL_OUT = "experiments"
QUICK_OUT = "build/experiments-quick"


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="python -m sonarbridge.experiments", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", help="folder for RESULTS.md, results.json, figures [default "
                                  f"{FULL_OUT}; with --quick {QUICK_OUT}, so that a quick look "
                                  "never overwrites the committed results]")
    ap.add_argument("--worlds", default=str(resources.files("sonarbridge") / "worlds"),
                    help="folder of tune_a, test_b, doorway (.yaml) [default: the shipped worlds]")
    ap.add_argument("--seeds", type=int, default=5, help="test seeds 1..N per world and condition")
    ap.add_argument("--budget", type=int, default=24, help="random-search samples per method")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes")
    ap.add_argument("--params", help="tuned.json to use instead of tuning")
    ap.add_argument("--eval-worlds", action="store_true",
                    help=f"also score on {', '.join(EVAL_WORLDS.values())} (never used for tuning)")
    ap.add_argument("--tune-real-log", metavar="DIR",
                    help="a real RoboND log folder: picks among the best on A (objective.py), then scored")
    ap.add_argument("--quick", action="store_true",
                    help=f"seed 1, first {QUICK_FRAMES} frames, paper sonar, no tuning"
                         " (uses --params or <out>/tuned.json or the library defaults)")
    real = ap.add_argument_group("a real log, no ground truth (docs/evaluation.md, Real logs)")
    real.add_argument("--real-log", metavar="DIR", help="RoboND folder or native LOG: score it, nothing else")
    real.add_argument("--rig", help="its rig [robond8, or LOG's .rig.toml]")
    args = ap.parse_args(argv)
    if args.out is None:
        args.out = QUICK_OUT if args.quick else FULL_OUT
    return args


def tune(pool: Any, logs: dict[str, list[str]], yaml_path: str, budget: int,
         real: str | None) -> tuple[dict[str, Config], dict[str, Any]]:
    """Random search per method with one budget (objective.py): `logs`
    are world A's tuning logs per sonar condition, `real` a real log
    folder or None. Returns the frozen configs and a record of the search."""
    best: dict[str, Config] = {}
    record_: dict[str, Any] = {}
    flat = [(cond, log) for cond, ls in logs.items() for log in ls]
    for k, method in enumerate(("fm", "ism")):
        samples = search_samples(method, budget, seed=1000 + k)
        mse = pool.map(tune_job, [(log, yaml_path, c.to_json()) for c in samples for _, log in flat])
        rows = []
        for i, cfg in enumerate(samples):
            runs = mse[i * len(flat):(i + 1) * len(flat)]
            filt = min(FILTERS, key=lambda f: float(np.mean([m["mse"][f] for m in runs])))

            def per_cond(key: str) -> dict[str, float]:
                return {c: float(np.mean([m[key][filt] for (cc, _), m in zip(flat, runs) if cc == c]))
                        for c in logs}
            by_cond = per_cond("mse")
            rows.append({"mse": float(np.mean(list(by_cond.values()))), "per_condition": by_cond,
                         "f1_per_condition": per_cond("f1"), "config": dataclasses.replace(cfg, filt=filt)})
        keep = CLEAN_F1_KEEP * rows[0]["f1_per_condition"]["paper"]
        top = sorted((i for i, r in enumerate(rows) if r["f1_per_condition"]["paper"] >= keep),
                     key=lambda i: rows[i]["mse"])[:TOP_K]
        chosen, candidates, default_real = top[0], [], None
        if real:
            scores = pool.map(real_job, [(real, rows[i]["config"].to_json(), {}) for i in [*top, 0]])
            chosen = top[pick(scores[:-1])]
            candidates = [{"sample": i, "mse_on_A": rows[i]["mse"], "real": r} for i, r in zip(top, scores)]
            default_real = scores[-1]
        cfg = dataclasses.replace(rows[chosen]["config"], label=f"{method} (tuned)")
        best[method] = cfg
        record_[method] = {"best_mse": rows[chosen]["mse"], "default_mse": rows[0]["mse"],
                           "per_condition": rows[chosen]["per_condition"],
                           "default_per_condition": rows[0]["per_condition"],
                           "f1_per_condition": rows[chosen]["f1_per_condition"],
                           "default_f1_per_condition": rows[0]["f1_per_condition"],
                           "clean_f1_floor": keep, "admissible": len([r for r in rows
                                                                     if r["f1_per_condition"]["paper"] >= keep]),
                           "budget": budget,
                           "samples": [{"mse": r["mse"], "clean_f1": r["f1_per_condition"]["paper"]}
                                       for r in rows],
                           "sample": chosen, "candidates": candidates, "default_real": default_real,
                           "config": cfg.to_json()}
    if real:
        scores = pool.map(real_job, [(real, best["fm"].to_json(), {"falloff_per_m": v}) for v in FALLOFFS_PER_M])
        i = pick(scores)
        record_["real_rig"] = {"falloff_per_m": FALLOFFS_PER_M[i], "tried": list(FALLOFFS_PER_M),
                               "real": scores}
    return best, record_


def trade_off(pool: Any, folder: str, tuned: dict[str, Config],
              samples: int = FRONTIER_SAMPLES) -> list[dict[str, Any]]:
    """The frontier's random forward-model settings (reallog.random_settings)
    on the real log, each by real_job's headline (side-wall recall, free
    interiors, the cast's leave-one-out error), and the inverse model on
    the rig of each one on the front (reallog.loo_front; of a rig it reads
    only sigma_phi): how much recall a setting gives for the other."""
    settings = random_settings(samples)
    jobs = []
    for s in settings:
        rig, kw, _ = split_setting(s)
        cfg = dataclasses.replace(tuned["fm"], params={**tuned["fm"].params, **kw})
        jobs.append((folder, cfg.to_json(), rig))
    rows = [{"method": "fm", "setting": s, "random": True, **h}
            for s, h in zip(settings, pool.map(real_job, jobs))]
    front = loo_front(rows)
    for r, h in zip(front, pool.map(real_job, [(folder, tuned["ism"].to_json(), split_setting(r["setting"])[0])
                                               for r in front])):
        r["ism"] = h
    return rows


def robust_ism(ism: Config) -> list[Config]:
    """The inverse model with range_sensor_layer's clear_on_max_reading
    off, the rest as tuned: a hand-set row for the hard-sonar comparison
    when the search kept clearing on no-echo."""
    if not ism.params.get("clear_on_no_echo", default_params("ism")["clear_on_no_echo"]):
        return []
    return [dataclasses.replace(ism, label="ism, no clearing on no-echo (hand-set)",
                                params={**ism.params, "clear_on_no_echo": 0})]


def load_tuned(path: Path | None, required: bool) -> tuple[dict[str, Config], dict[str, Any]]:
    """The frozen configurations of a tuned.json; the library defaults when
    there is none and none was asked for. A file that is not one is an
    InputError naming it, found before any map is built."""
    if path is None or (not required and not path.is_file()):
        return {m: defaults(m) for m in ("fm", "ism")}, {}
    try:
        d = json_load(path.read_text())
        tuned = {m: Config.from_json(d["tuning"][m]["config"]) for m in ("fm", "ism")}
    except OSError as exc:
        raise InputError(f"--params {path}: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise InputError(f"--params {path}: not a tuned.json (experiments/tuned.json is one): "
                         "not text") from None
    except (ValueError, KeyError, TypeError, AttributeError) as exc:
        raise InputError(f"--params {path}: not a tuned.json (experiments/tuned.json is one): "
                         f"{type(exc).__name__} {exc}") from None
    check_params(path, {m: cfg.params for m, cfg in tuned.items()})
    return tuned, d


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.real_log:
        from .reallog import main as real_log_main
        return real_log_main(args)
    t0 = time.monotonic()
    try:
        frozen = load_tuned(Path(args.params) if args.params else Path(FULL_OUT) / "tuned.json",
                            required=bool(args.params)) if args.quick or args.params else None
    except USER_ERRORS as exc:
        print(f"sonarbridge.experiments: {one_line(exc)}", file=sys.stderr)
        return 1
    out, worlds_dir = Path(args.out), Path(args.worlds)
    out.mkdir(parents=True, exist_ok=True)
    fwsim = find_firmware_sim()
    worlds = {**WORLDS, **(EVAL_WORLDS if args.eval_worlds else {})}
    yamls = {w: str(worlds_dir / f"{stem}.yaml") for w, stem in worlds.items()}
    seeds = [1] if args.quick else list(range(1, args.seeds + 1))
    conditions = ["paper"] if args.quick else list(SONAR_CONDITIONS)
    frames = QUICK_FRAMES if args.quick else None
    with tempfile.TemporaryDirectory() as tmp, multiprocessing.get_context("fork").Pool(args.jobs) as pool:
        def log_path(world: str, seed: int, cond: str) -> str:
            return str(record(fwsim, Path(yamls[world]), seed, cond,
                              Path(tmp) / f"{world}_{cond}_{seed}.log", frames))
        logs = {(w, s, c): log_path(w, s, c) for w in worlds for s in seeds for c in conditions}
        if frozen is not None:
            tuned, saved = frozen
            tuning = saved.get("tuning", {})
        else:
            tune_logs = {c: [log_path(TUNE_WORLD, s, c) for s in TUNE_SEEDS] for c in SONAR_CONDITIONS}
            tuned, tuning = tune(pool, tune_logs, yamls[TUNE_WORLD], args.budget, args.tune_real_log)
            (out / "tuned.json").write_text(json_text({"tuning": tuning}))
        configs = [tuned["fm"], tuned["ism"], *robust_ism(tuned["ism"])]
        # The held-out forward model: the tuned one's sensor model and sigma_m.
        scorer = dataclasses.replace(tuned["fm"], label="scorer", filt="none",
                                     params={"sigma_m": tuned["fm"].params.get("sigma_m", 0.1)})
        keys = [(w, s, c, cfg) for (w, s, c) in logs for cfg in configs]
        runs = pool.map(eval_job, [(logs[w, s, c], yamls[w], cfg.to_json(), scorer.to_json(),
                                    s == seeds[0] and c == "paper" and cfg in configs[:2])
                                   for (w, s, c, cfg) in keys])
        real = None
        if args.tune_real_log and not args.quick:
            log = real_rig_log(load_real_log(args.tune_real_log, None), tuned["fm"],
                               {"falloff_per_m": tuning.get("real_rig", {}).get("falloff_per_m", 0.0)})
            params = {m: tuned[m].params for m in ("fm", "ism")}
            ref = side_wall_reference(log)
            real = evaluate(log, params, out, ref=ref)
            real["calibrated"] = calibrated(log, params, out)
            real["frontier"] = (frontier(log, params, ref)
                                + trade_off(pool, args.tune_real_log, tuned))
    scores: dict[str, dict[str, dict[str, list[dict[str, Any]]]]] = {}
    maps: dict[str, dict[str, Any]] = {}
    for (w, s, c, cfg), r in zip(keys, runs):
        if "probability" in r:
            maps.setdefault(w, {})[cfg.method] = r.pop("probability")
            maps[w]["route"] = r.pop("route")
        scores.setdefault(c, {}).setdefault(w, {}).setdefault(cfg.label, []).append(r)
    figures = {w: write_figure(out / f"fig4_{worlds[w]}.png", load_truth(yamls[w]), m["route"],
                               m["fm"], m["ism"]) for w, m in maps.items()}
    elapsed = time.monotonic() - t0
    (out / "results.json").write_text(json_text(
        {"scores": scores, "tuning": tuning, "seeds": seeds,
         "held_out_every": HELD_OUT_EVERY, "elapsed_s": elapsed, "real": real,
         "configs": [c.to_json() for c in configs]}))
    if not args.quick:
        write_results(out / "RESULTS.md", scores, tuning, configs, seeds,
                      figures, real, elapsed, " ".join(["python -m sonarbridge.experiments", *(argv or sys.argv[1:])]))
    print(f"sonarbridge.experiments: {len(runs)} maps in {elapsed:.0f} s; wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
