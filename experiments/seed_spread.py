"""How often a criterion holds over many seeds, for the frozen parameters.

RESULTS.md scores each world on seeds 1..3; a count like "doorway open in
2 of 3 maps" says little about the rate. This records firmware_sim logs of
the given worlds under one sonar condition for a range of seeds, maps each
with both methods of a tuned.json, and prints per world and method the F1
(mean, minimum) and the maps with every doorway / every passage open.

Evaluation only: it changes nothing and must not be used to choose
parameters on the evaluation worlds (docs/evaluation.md).

    python experiments/seed_spread.py --world eval_office --cond hard --seeds 1-20
"""
from __future__ import annotations

import argparse
import multiprocessing
import sys
import tempfile
from pathlib import Path
from typing import Any

from sonarbridge.errors import USER_ERRORS, one_line
from sonarbridge.experiments.__main__ import load_tuned
from sonarbridge.experiments.configs import SONAR_CONDITIONS
from sonarbridge.experiments.jobs import _frames, _reachable, _truth
from sonarbridge.experiments.logs import record, replay
from sonarbridge.experiments.metrics import map_scores
from sonarbridge.sources import find_firmware_sim

ROOT = Path(__file__).resolve().parents[1]
METHODS = ("fm", "ism")


def _job(job: tuple[str, str, str, int, str, str]) -> tuple[str, int, dict[str, dict[str, float]]]:
    fwsim, params, world, seed, cond, tmp = job
    tuned, _ = load_tuned(Path(params), required=True)
    yaml = str(ROOT / "worlds" / f"{world}.yaml")
    log = str(record(fwsim, Path(yaml), seed, cond, Path(tmp) / f"{world}_{seed}.log"))
    truth = _truth(yaml)
    return world, seed, {m: map_scores(replay(tuned[m].mapper(truth), _frames(log)).probability(), truth,
                                       _reachable(log, yaml), tuned[m].filt) for m in METHODS}


def seed_range(text: str) -> list[int]:
    first, _, last = text.partition("-")
    lo, hi = int(first), int(last or first)
    if not 1 <= lo <= hi:
        raise ValueError(f"--seeds {text}: want FIRST-LAST with 1 <= FIRST <= LAST")
    return list(range(lo, hi + 1))


def table(rows: list[tuple[str, int, dict[str, dict[str, float]]]], worlds: list[str]) -> list[str]:
    lines = ["| world | method | F1 mean | F1 min | doorway open | passage open | seeds with a doorway closed |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for w in worlds:
        for m in METHODS:
            got = [(s, r[m]) for ww, s, r in rows if ww == w]
            f1 = [r["f1"] for _, r in got]
            if "door_open" not in got[0][1]:   # a world without doorways
                counts = ["no doorway"] * 3
            else:
                counts = [f"{sum(r[k] for _, r in got):.0f}/{len(got)}" for k in ("door_open", "passage_open")]
                counts.append(", ".join(str(s) for s, r in got if not r["door_open"]) or "none")
            lines.append(f"| {w} | {m} | {sum(f1) / len(f1):.3f} | {min(f1):.3f} | " + " | ".join(counts) + " |")
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", action="append", required=True, help="a world of worlds/ (repeatable)")
    ap.add_argument("--cond", choices=sorted(SONAR_CONDITIONS), default="hard")
    ap.add_argument("--seeds", default="1-20", help="FIRST-LAST [1-20]")
    ap.add_argument("--params", default=str(ROOT / "experiments" / "tuned.json"))
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args(argv)
    try:
        seeds = seed_range(a.seeds)
        load_tuned(Path(a.params), required=True)
        missing = [w for w in a.world if not (ROOT / "worlds" / f"{w}.yaml").is_file()]
        if missing:
            raise ValueError(f"no world {missing[0]!r} in {ROOT / 'worlds'}")
        fwsim = find_firmware_sim()
    except (*USER_ERRORS, ValueError) as exc:
        print(f"seed_spread: {one_line(exc)}", file=sys.stderr)
        return 1
    with tempfile.TemporaryDirectory() as tmp, multiprocessing.get_context("fork").Pool(a.jobs) as pool:
        rows = pool.map(_job, [(fwsim, a.params, w, s, a.cond, tmp) for w in a.world for s in seeds])
    print(f"{a.cond} sonar, seeds {seeds[0]}-{seeds[-1]}, {a.params}:")
    print("\n".join(table(rows, a.world)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
