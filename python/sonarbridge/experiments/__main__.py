"""python -m sonarbridge.experiments: the paper's experiment, regenerated.

Records logs with firmware_sim for each world x seed x sonar condition,
tunes both methods on world A only (random search, same budget, whole-map
MSE over the sonar conditions; a real log, if given, picks among the best:
objective.py), freezes them, scores every method on every log (and the real
log) and writes RESULTS.md, results.json and one Fig. 4-style PNG per world
to --out.
"""
from __future__ import annotations

from .._quiet_start import quiet_until_loaded

_loaded = quiet_until_loaded("sonarbridge.experiments")

import argparse  # noqa: E402  (the imports the handler covers)
import dataclasses
import multiprocessing
import signal
import subprocess
import sys
import tempfile
import time
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import USER_ERRORS, InputError, OneLineParser, UsageError, one_line, positive_int
from ..mapper import default_params
from ..outputs import refuses_new_files
from ..sources import find_firmware_sim
from .configs import EVAL_WORLDS, Config, defaults, json_load, json_text, search_samples
from .figure import write_figure
from .jobs import HELD_OUT_EVERY, eval_job, real_job, real_rig_log, tune_job
from .logs import SONAR_CONDITIONS, record
from .metrics import FILTERS
from .objective import CLEAN_F1_KEEP, FALLOFFS_PER_M, TOP_K, pick
from .reallog import (FRONTIER_SAMPLES, NOT_TUNED, calibrated, check_mappable, check_params, evaluate, frontier,
                      load_real_log, loo_front, random_settings, read_params_file, side_wall_reference,
                      side_wall_sensors, split_setting, tuned_config)
from .reallog import load_inputs as load_real_log_inputs, score as score_real_log
from .report import write_results
from .truth import load_truth

_loaded()

WORLDS = {"A": "tune_a", "B": "test_b", "doorway": "doorway"}
TUNE_WORLD = "A"
TUNE_SEEDS = (101, 102)           # never used for testing
QUICK_FRAMES = 300
FULL_OUT = "experiments"
QUICK_OUT = "build/experiments-quick"
NAME = "sonarbridge.experiments"


# Options some modes do not read, refused there rather than ignored:
# option -> (dest, its default once the mode is known).
MODE_OPTIONS = {"--quick": ("quick", False), "--worlds": ("worlds", None), "--seeds": ("seeds", 5),
                "--budget": ("budget", 24), "--jobs": ("jobs", 2), "--eval-worlds": ("eval_worlds", False),
                "--tune-real-log": ("tune_real_log", None), "--rig": ("rig", None)}


def ignored_options(args: argparse.Namespace) -> list[tuple[str, str]]:
    """The options given that this run would not read, each with why."""
    if args.real_log:
        unread = {o: "--real-log scores that log only" for o in MODE_OPTIONS if o != "--rig"}
    else:
        quick = "--quick maps seed 1 with frozen parameters: no tuning, no real log"
        unread = {"--rig": "only --real-log reads a rig (the worlds are recorded with paper12)"}
        if args.quick:
            unread.update({"--seeds": quick, "--budget": quick, "--tune-real-log": quick})
        elif args.params:
            unread["--budget"] = "--params freezes the parameters: no tuning"
    return [(o, why) for o, why in unread.items() if getattr(args, MODE_OPTIONS[o][0]) not in (None, False)]


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    ap = OneLineParser(prog="python -m sonarbridge.experiments", name=NAME, description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       epilog="A mistake (an option, path or file that cannot be right, or one this "
                              "mode would ignore) is one line on stderr and exit 1, found before "
                              "anything is recorded; Ctrl-C exits 130 saying what was written.")
    ap.add_argument("--out", help="folder for RESULTS.md, results.json, figures [default "
                                  f"{FULL_OUT}; with --quick {QUICK_OUT}, so that a quick look "
                                  "never overwrites the committed results]")
    ap.add_argument("--worlds", help="folder of tune_a, test_b, doorway (.yaml) [default: the shipped worlds]")
    ap.add_argument("--seeds", type=positive_int, help="test seeds 1..N per world and condition [default 5; not with --quick]")
    ap.add_argument("--budget", type=positive_int,
                    help="random-search samples per method [default 24; not with --params or --quick]")
    ap.add_argument("--jobs", type=positive_int, help="worker processes [default 2]")
    ap.add_argument("--params", help="tuned.json to use instead of tuning")
    ap.add_argument("--eval-worlds", action="store_true",
                    help=f"also score on {', '.join(EVAL_WORLDS.values())} (never used for tuning)")
    ap.add_argument("--tune-real-log", metavar="DIR",
                    help="a real RoboND log folder: picks among the best on A (objective.py), then "
                         "scored (with --params: scored only); not with --quick")
    ap.add_argument("--quick", action="store_true",
                    help=f"seed 1, first {QUICK_FRAMES} frames, paper sonar, no tuning"
                         f" (uses --params or {FULL_OUT}/tuned.json, if there, or the library defaults)")
    real = ap.add_argument_group("a real log, no ground truth (docs/evaluation.md, Real logs)")
    real.add_argument("--real-log", metavar="DIR",
                      help="RoboND folder or native LOG: score it, nothing else (with --rig, --params, --out)")
    real.add_argument("--rig", help="its rig [robond8 for a folder; for a LOG, LOG.meta.json's rig "
                                    "(as --replay LOG takes it), else LOG's .rig.toml, else paper12]")
    args = ap.parse_args(argv)
    for option, why in ignored_options(args)[:1]:
        ap.error(f"{option} does nothing here: {why}")
    for dest, default in MODE_OPTIONS.values():
        if getattr(args, dest) is None:
            setattr(args, dest, default)
    if args.worlds is None:
        args.worlds = str(resources.files("sonarbridge") / "worlds")
    if args.out is None:
        args.out = QUICK_OUT if args.quick else FULL_OUT
    return args


class OutFolder:
    """--out, made (with any missing parents) when the run starts so that a
    folder that cannot be is found before any map; on failure or interrupt
    the folders this run made are removed again if they are still empty,
    and written() says which files the run wrote."""

    def __init__(self, path: str) -> None:
        self.path = Path(path)
        if self.path.exists() and not self.path.is_dir():
            raise UsageError(f"--out {path}: is a file, not a folder")
        self.made = [p for p in (self.path, *self.path.parents) if not p.exists()]
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise UsageError(f"--out {path}: cannot make the folder: {exc.strerror}") from None
        if refuses_new_files(self.path) is not None:
            raise UsageError(f"--out {path}: the folder is not writable")
        self.before = self._files()

    def _files(self) -> dict[Path, int]:
        return {p: p.stat().st_mtime_ns for p in self.path.iterdir() if p.is_file()}

    def written(self) -> list[Path]:
        """Files new or changed since the run started."""
        before = self.before
        return sorted(p for p, t in self._files().items() if before.get(p) != t)

    def clean_up(self) -> None:
        for p in self.made:             # deepest first
            try:
                p.rmdir()
            except OSError:
                return


def check_worlds(worlds_dir: Path, stems: Any) -> dict[str, str]:
    """The world files, each read once here so that a missing or broken one
    stops the run before firmware_sim records anything."""
    yamls = {}
    for w, stem in stems.items():
        path = worlds_dir / f"{stem}.yaml"
        if not path.is_file():
            raise UsageError(f"--worlds {worlds_dir}: no {path.name} (the folder must hold "
                             f"{', '.join(s + '.yaml' for s in stems.values())})")
        try:
            load_truth(path)
        except USER_ERRORS as exc:
            raise UsageError(f"--worlds {worlds_dir}: {one_line(exc)}") from None
        yamls[w] = str(path)
    return yamls


def _quiet_worker() -> None:
    """A worker's start (quiet_pool): SIGINT ignored, then unblocked. The
    pool's SIGTERM keeps its default: a worker unwinding on it could block
    on the pool's queues."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def quiet_pool(jobs: int) -> Any:
    """A fork pool whose workers ignore SIGINT: Ctrl-C reaches the main
    process only, which ends the pool (no worker tracebacks, no orphans).
    SIGINT is blocked, not ignored, while the workers fork: a Ctrl-C then
    waits and reaches the main process once the pool is up (ignoring it
    there lost it, and the run went on to the end)."""
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        pool = multiprocessing.get_context("fork").Pool(jobs, initializer=_quiet_worker)
        if signal.SIGINT in signal.sigpending():
            # Said here, not left to arrive as the mask lifts: a KeyboardInterrupt
            # between this return and the caller's `with` would leave the pool up.
            pool.terminate()
            pool.join()
            signal.sigwait({signal.SIGINT})
            raise KeyboardInterrupt
        return pool
    finally:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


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
    d = read_params_file(path)
    tuned = {}
    for m in ("fm", "ism"):
        entry = tuned_config(path, d, m)
        try:
            tuned[m] = Config.from_json(entry)
        except TypeError:
            known = [f.name for f in dataclasses.fields(Config)]
            bad = next((k for k in entry if k not in known), None)
            raise InputError(f"--params {path}: {NOT_TUNED}: tuning.{m}.config " +
                             (f"has an unknown entry {bad!r}" if bad else "lacks "
                              + ", ".join(k for k in ("label", "method") if k not in entry))) from None
    for m, cfg in tuned.items():
        if not isinstance(cfg.params, dict):
            raise InputError(f"--params {path}: {NOT_TUNED}: tuning.{m}.config.params is "
                             f"not an object")
    check_params(path, {m: cfg.params for m, cfg in tuned.items()})
    return tuned, d


def run(args: argparse.Namespace, argv: list[str] | None, out_folder: OutFolder, yamls: dict[str, str],
        frozen: tuple[dict[str, Config], dict[str, Any]] | None, t0: float) -> str:
    """The experiment itself, every input checked; returns the last line to say."""
    out = out_folder.path
    fwsim = find_firmware_sim()
    worlds = {**WORLDS, **(EVAL_WORLDS if args.eval_worlds else {})}
    seeds = [1] if args.quick else list(range(1, args.seeds + 1))
    conditions = ["paper"] if args.quick else list(SONAR_CONDITIONS)
    frames = QUICK_FRAMES if args.quick else None
    with tempfile.TemporaryDirectory() as tmp, quiet_pool(args.jobs) as pool:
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
        if args.tune_real_log:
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
    return f"{len(runs)} maps in {elapsed:.0f} s; wrote {out}"


def main(argv: list[str] | None = None) -> int:
    """Every input (paths, files, worlds, logs, rigs) checked before anything
    is recorded or mapped; a mistake is one line and exit 1, Ctrl-C one line
    and exit 130."""
    args = parse_args(argv)
    t0 = time.monotonic()
    out_folder: OutFolder | None = None
    try:
        if args.real_log:
            log, params = load_real_log_inputs(
                args, lambda line: print(f"{NAME}: warning: {line}", file=sys.stderr))
            out_folder = OutFolder(args.out)
            score_real_log(log, params, out_folder.path)
            return 0
        frozen = load_tuned(Path(args.params) if args.params else Path(FULL_OUT) / "tuned.json",
                            required=bool(args.params)) if args.quick or args.params else None
        yamls = check_worlds(Path(args.worlds), {**WORLDS, **(EVAL_WORLDS if args.eval_worlds else {})})
        if args.tune_real_log:
            try:
                tune_log = load_real_log(args.tune_real_log, None)
                side_wall_sensors(tune_log.rig)
                check_mappable(tune_log, {"fm": {}, "ism": {}}, args.tune_real_log)   # the defaults' gate
            except InputError as exc:
                raise UsageError(f"--tune-real-log: {exc}") from None
        out_folder = OutFolder(args.out)
        said = run(args, argv, out_folder, yamls, frozen, t0)
    except KeyboardInterrupt:
        return stopped(out_folder, "interrupted", 130)
    except subprocess.CalledProcessError as exc:
        if exc.returncode in (-signal.SIGINT, 128 + signal.SIGINT):   # Ctrl-C reached firmware_sim first
            return stopped(out_folder, "interrupted", 130)
        tail = (exc.stderr or b"").decode(errors="replace").strip().splitlines()
        return stopped(out_folder, f"firmware_sim failed (exit {exc.returncode}): "
                                   f"{tail[-1] if tail else ' '.join(map(str, exc.cmd))}", 1)
    except USER_ERRORS as exc:
        return stopped(out_folder, one_line(exc), 1)
    print(f"{NAME}: {said}")
    return 0


def stopped(out_folder: OutFolder | None, why: str, code: int) -> int:
    """One line for a run that ended early, naming what it wrote, if
    anything; the --out folders it made are removed if still empty. A
    second Ctrl-C does not cut this short."""
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        written = out_folder.written() if out_folder is not None else []
        if out_folder is not None and not written:
            out_folder.clean_up()
        tail = f"; wrote {', '.join(map(str, written))}" if written else \
            ("; nothing written" if code == 130 else "")
        print(f"{NAME}: {why}{tail}", file=sys.stderr)
    finally:
        signal.signal(signal.SIGINT, old)
    return code


if __name__ == "__main__":
    sys.exit(main())
