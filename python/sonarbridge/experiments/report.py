"""experiments/RESULTS.md from the scores: tables of mean +- std over seeds."""
from __future__ import annotations

from typing import Any

import numpy as np

from .configs import SONAR_TITLES

# Score key -> (column header, format).
COLUMNS: dict[str, tuple[str, str]] = {
    "mse": ("MSE (map)", ".4f"), "mse_reach": ("MSE (reachable)", ".4f"),
    "precision": ("precision", ".3f"), "recall": ("recall", ".3f"), "f1": ("F1", ".3f"),
    "loglik": ("held-out log-lik.", ".2f"), "range_err_m": ("held-out range err. m", ".3f"),
}
COUNTS = {"door_open": "doorway open", "passage_open": "passage open"}

Scores = dict[str, list[dict[str, Any]]]      # config label -> one dict per seed


def mean_std(values: list[float], fmt: str) -> str:
    a = np.asarray(values, float)
    sd = a.std(ddof=1) if a.size > 1 else 0.0
    return f"{a.mean():{fmt}} ± {sd:{fmt}}"


def table(scores: Scores) -> list[str]:
    labels = list(scores)
    keys = [k for k in COLUMNS if k in scores[labels[0]][0]]
    counts = [k for k in COUNTS if k in scores[labels[0]][0]]
    head = ["method"] + [COLUMNS[k][0] for k in keys] + [COUNTS[k] for k in counts]
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for label in labels:
        runs = scores[label]
        cells = [mean_std([r[k] for r in runs], COLUMNS[k][1]) for k in keys]
        cells += [f"{int(sum(r[k] for r in runs))}/{len(runs)}" for k in counts]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return lines


def mean(scores: Scores, label: str, key: str) -> float:
    return float(np.mean([r[key] for r in scores[label]]))


def params_line(cfg: dict[str, Any]) -> str:
    p = ", ".join(f"`{k}` {v:.4g}" for k, v in cfg["params"].items())
    rig = f"`p_max` {cfg['p_max']:.3g}, `sigma_phi_rad` {cfg['sigma_phi_rad']:.3g}"
    return f"{p or 'library defaults'}; mapper rig {rig}; filter `{cfg['filt']}`"


def verdicts(scores: dict[str, dict[str, Scores]], fm: str, ism: str) -> list[str]:
    """The issue's targets, each said plainly, on the paper-condition logs."""
    paper = scores["paper"]
    out = []
    for w in ("B", "doorway"):
        if w not in paper:
            continue
        a, b = mean(paper[w], fm, "f1"), mean(paper[w], ism, "f1")
        out.append(f"- F1 on {w}: forward {a:.3f} vs inverse {b:.3f} — "
                   f"{'met' if a >= b else 'NOT met'}.")
    if "doorway" in paper:
        d = paper["doorway"]
        n = len(d[fm])
        fo, io = int(sum(r["door_open"] for r in d[fm])), int(sum(r["door_open"] for r in d[ism]))
        out.append(f"- Doorway open in the forward-model map in {fo}/{n} seeds, in the inverse-model "
                   f"map in {io}/{n} — {'met' if fo == n and io < n else 'NOT met'} "
                   "(target: forward always open, inverse closed).")
    for w in paper:
        ll = mean(paper[w], fm, "loglik") > mean(paper[w], ism, "loglik")
        re = mean(paper[w], fm, "range_err_m") < mean(paper[w], ism, "range_err_m")
        out.append(f"- Held-out prediction on {w}: log-likelihood favours "
                   f"{'forward' if ll else 'inverse'}, range error favours {'forward' if re else 'inverse'}.")
    return out


# What the numbers mean, written after reading them (the verdicts above are computed).
DISCUSSION = """\
## Where we fall short, and why

- **Doorway closure.** The inverse model tuned for MSE on A keeps the doorway
  open: the search chose a weak hit (l_occ 0.28 against l_free -0.32) and
  a low clamp (p 0.87), which is also what keeps a doorway open. The
  library's previous ISM defaults (hit 0.5, clamp 3.5) closed it on the quick
  doorway run. So the paper's sensor-conflict claim holds against a
  hand-set inverse model, not against one tuned for MSE on our world A.
- **Harder sonar.** Both methods collapse (F1 0.2-0.3), and the cause is
  the 5 % dropped readings (each option alone on the
  doorway world, seed 1: dropout alone takes the forward model's F1 from
  0.95 to 0.43 and the inverse model's from 0.83 to 0.37; specular alone to
  0.87 / 0.73; cross-talk alone 0.95 / 0.83). Both treat no echo as proof of
  free space up to 3 m (eq. 11 has no dropout term), and one such reading
  through a wall at lr 18.7 x clip 0.16 removes 3 logits. The forward
  model stays ahead of the inverse model in F1 and held-out prediction
  even so. The fix is a robust likelihood P' = (1 - e) P + e (a dropout /
  spike term), computable in sm_fm_apply from log P without touching the
  cone passes: not done yet.
- **Optimiser variants.** None wins on both frozen test worlds: the joint
  per-frame step (eqs. 18-20) is within noise of Algorithm 1 (F1 B 0.840 vs
  0.841, doorway 0.951 vs 0.950); two steps per reading trade precision for
  recall (F1 B +0.008, doorway -0.002, MSE worse on both); the prior pull
  loses recall. All stay options, off by default.
"""


def write_results(path: Any, scores: dict[str, dict[str, Scores]], tuning: dict[str, Any],
                  variants: dict[str, Any], configs: list[Any], seeds: list[int],
                  figures: dict[str, Any], real: dict[str, Any] | None, elapsed_s: float,
                  command: str) -> None:
    fm, ism = configs[0].label, configs[1].label
    lines = ["# Results: forward model against inverse model (paper sec. IV, Fig. 4)", "",
             f"Regenerate with `{command}` from the repository root after `make all venv` "
             f"({elapsed_s / 60:.1f} min on this machine, 2 worker processes). Metrics: "
             "[docs/evaluation.md](../docs/evaluation.md). Each cell is mean ± std over seeds "
             f"{seeds[0]}..{seeds[-1]} (one firmware_sim log per world, seed and sonar; both methods "
             "replay the same log). Paper settings: 0.1 m cells, 0.1–3 m, 90° cones, paper12 rig, "
             "threshold 0.7; the simulator samples with δ 0.1 m, p_max 0.8, σ_φ 0.5 rad.", "",
             "## Targets", "", *verdicts(scores, fm, ism), "",
             "## Tuning (world A only, then frozen)", "",
             f"Random search, {tuning['fm']['budget']} samples per method (sample 0 = the library "
             "defaults), every filter tried on each, objective whole-map MSE averaged over the "
             "tuning seeds 101 and 102 (never used below).", "",
             "| method | MSE on A, defaults | MSE on A, tuned | frozen parameters |", "| --- | --- | --- | --- |"]
    for m in ("fm", "ism"):
        t = tuning[m]
        lines.append(f"| {m} | {t['default_mse']:.4f} | {t['best_mse']:.4f} | {params_line(t['config'])} |")
    for cond, title in SONAR_TITLES.items():
        if cond not in scores:
            continue
        lines += ["", f"## Frozen parameters, {title}", ""]
        for w, s in scores[cond].items():
            lines += [f"### World {w}", "", *table(s), ""]
    if variants:
        lines += ["## Past the paper: optimiser variants (each knob chosen on A)", ""]
        lines += [f"- {label}: `{v['knob']}` ∈ {v['tried']}, MSE on A {[round(x, 4) for x in v['mse_on_A']]}, "
                  f"chose {v['chosen']}." for label, v in variants.items()]
    lines += ["", DISCUSSION]
    lines += ["", "## Figures (seed 1, paper sonar): true world and route | forward model | inverse model", ""]
    lines += [f"![world {w}]({p.name})" for w, p in figures.items()]
    path.write_text("\n".join(lines) + "\n")
