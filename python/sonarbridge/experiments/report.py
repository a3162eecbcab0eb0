"""experiments/RESULTS.md from the scores: tables of mean +- std over seeds."""
from __future__ import annotations

from typing import Any, Callable

import numpy as np

from .configs import EVAL_WORLDS, SONAR_TITLES
from .objective import FREE_MIN, real_value
from .reallog import loo_front

FRONTIER_FREE = (0.995, 0.99, 0.98, 0.95)   # levels of free interiors the frontier table reads
TARGET_RECALL = 0.35                       # issue 9's side-wall recall on the real corridor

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
    rig = f"`sigma_phi_rad` {cfg['sigma_phi_rad']:.3g}"
    if cfg["method"] == "fm":   # the inverse model reads only sigma_phi of the rig
        rig = (f"`p_max` {cfg['p_max']:.3g}, {rig}, `p_miss` {cfg.get('p_miss', 0.1):.3g}, "
               f"`p_random` {cfg.get('p_random', 0.02):.3g}")
    return f"{p or 'library defaults'}; mapper rig {rig}; filter `{cfg['filt']}`"


def verdicts(scores: dict[str, dict[str, Scores]], fm: str, ism: str) -> list[str]:
    """The paper's claims, each said plainly, on the paper-condition logs."""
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


def _met(ok: bool) -> str:
    return "met" if ok else "NOT met"


def _doors(s: Scores, label: str) -> tuple[int, int]:
    return int(sum(r.get("door_open", 1.0) for r in s[label])), len(s[label])


def done_when(scores: dict[str, dict[str, Scores]], real: dict[str, Any] | None, fm: str,
              ism: str, eval_worlds: list[str]) -> list[str]:
    """Issue 9's "Done when", each target against our figures: on the
    worlds kept for evaluation (all must pass), the test worlds B and
    doorway shown alongside; the real corridor."""
    out, seeds = [], 0
    for cond, floor, what in (("hard", 0.70, "Harder sonar: forward F1 ≥ 0.70 and ≥ inverse + 0.05, "
                                             "every doorway open in the forward map"),
                              ("paper", None, "Clean sonar: forward F1 ≥ inverse + 0.05, every doorway "
                                              "open in the forward map")):
        if cond not in scores:
            continue
        rows, ok_all = [], True
        for w, s in scores[cond].items():
            a, b = mean(s, fm, "f1"), mean(s, ism, "f1")
            fo, n = _doors(s, fm)
            ok = a >= b + 0.05 and (floor is None or a >= floor) and fo == n
            if w in eval_worlds:
                ok_all &= ok
            rows.append(f"{w}{'' if w in eval_worlds else ' (test)'} {a:.3f} vs {b:.3f}, doors open "
                        f"{fo}/{n} {'✓' if ok else '✗'}")
        seeds = max((len(s[fm]) for s in scores[cond].values()), default=0)
        out.append(f"- **{what}** — {_met(ok_all and bool(eval_worlds))} on the evaluation worlds, "
                   f"{seeds} seeds each. Forward vs inverse F1: {'; '.join(rows)}.")
    if seeds:
        out.append(f"  - A door count of {seeds} is a small sample: over seeds 1–20 (`experiments/seed_spread.py`, "
                   "docs/evaluation.md \"More seeds\") some doorways close in a few maps, "
                   "under the clean sonar and the harder one: \"every doorway open\" is a rate, not a guarantee.")
    if "paper" in scores:
        p = scores["paper"]
        floors = [(w, f) for w, f in (("B", 0.84), ("doorway", 0.95)) if w in p]
        txt = "; ".join(f"{w} {mean(p[w], fm, 'f1'):.3f} (≥ {f})" for w, f in floors)
        out.append(f"- **Clean-sonar floors (item 9): forward F1 on B ≥ 0.84, on doorway ≥ 0.95** — "
                   f"{_met(all(mean(p[w], fm, 'f1') >= f for w, f in floors))}: {txt}.")
    if real is not None:
        f, i = real["methods"]["fm"], real["methods"]["ism"]
        fr, ir = f["side_wall"]["wall_recall"], i["side_wall"]["wall_recall"]
        ff = f["side_wall"]["interior_free"]
        fl, il = f["leave_one_out"]["mean_m"], i["leave_one_out"]["mean_m"]
        out.append(f"- **Real corridor: side-wall recall ≥ {TARGET_RECALL} with ≥ {100 * FREE_MIN:.0f} % of beam "
                   f"interiors free** — {_met(fr >= TARGET_RECALL and ff >= FREE_MIN)}: forward {fr:.3f} with "
                   f"{100 * ff:.1f} % free (evidence ceiling {real['ceiling']['points']:.3f}).")
        out.append(f"- **Real corridor: forward recall ≥ inverse recall** — {_met(fr >= ir)}: "
                   f"{fr:.3f} vs {ir:.3f}.")
        out.append(f"- **Real corridor: forward leave-one-out error ≤ inverse** (the issue's measure, cone "
                   f"ray cast) — {_met(fl <= il)}: "
                   f"mean {fl:.2f} m vs {il:.2f} m (median {f['leave_one_out']['median_m']:.2f} m vs "
                   f"{i['leave_one_out']['median_m']:.2f} m).")
        if fl > il:
            out.append("  - Where the forward map's error comes from: `python experiments/cast_walls.py "
                       "DIR` sorts its casts (below, \"The corridor's leave-one-out error\").")
        fo, io = f["leave_one_out"], i["leave_one_out"]
        if "loglik" in fo:
            out.append(f"  - Beside it, not replacing it: the beam-model judges (defined after the cast was "
                       f"first measured, docs/evaluation.md): held-out log-likelihood forward "
                       f"{fo['loglik']:.3f} vs inverse {io['loglik']:.3f} nats per reading "
                       f"({'forward' if fo['loglik'] > io['loglik'] else 'inverse'} better); first-echo "
                       f"median error forward {fo['model_mean_m']:.2f} m vs inverse {io['model_mean_m']:.2f} m "
                       f"({'forward' if fo['model_mean_m'] <= io['model_mean_m'] else 'inverse'} better).")
    return out


def tuning_lines(tuning: dict[str, Any]) -> list[str]:
    """The search: per method, A's MSE per condition, the real-log
    candidates and the choice; the real rig's falloff."""
    conds = list(tuning["fm"].get("per_condition", {}))
    head = ["method", "sample"] + [f"MSE A {c}" for c in conds] + ["MSE A mean"]
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for m in ("fm", "ism"):
        t = tuning[m]
        for name, pc, mse in (("library defaults (before)", t.get("default_per_condition", {}), t["default_mse"]),
                              (f"chosen (#{t.get('sample', '?')})", t.get("per_condition", {}), t["best_mse"])):
            lines.append(f"| {m} | {name} | " + " | ".join(f"{pc.get(c, float('nan')):.4f}" for c in conds)
                         + f" | {mse:.4f} |")
    if all("clean_f1_floor" in tuning[m] for m in ("fm", "ism")):
        lines += ["", "Admissible (clean-sonar F1 on A at least the defaults'): " + "; ".join(
            f"{m} {tuning[m]['admissible']} of {tuning[m]['budget']} samples (F1 ≥ {tuning[m]['clean_f1_floor']:.3f}; "
            f"chosen: clean / hard / realistic F1 on A "
            + " / ".join(f"{v:.3f}" for v in tuning[m]['f1_per_condition'].values()) + ", defaults "
            + " / ".join(f"{v:.3f}" for v in tuning[m]['default_f1_per_condition'].values()) + ")"
            for m in ("fm", "ism")) + "."]
    lines += ["", "Frozen: "] + [f"- {m}: {params_line(tuning[m]['config'])}" for m in ("fm", "ism")]
    if any(tuning[m].get("candidates") for m in ("fm", "ism")):
        lines += ["", "The best few on A, scored on the corridor (maps without the side sonars; "
                  "value = recall − 0.1 × LOO mean, only if ≥ 99 % free):", "",
                  "| method | sample | MSE A mean | wall recall | interiors free | LOO mean m | value |",
                  "| --- | --- | --- | --- | --- | --- | --- |"]
        for m in ("fm", "ism"):
            t = tuning[m]
            rows = [(f"#{c['sample']}" + (" ←" if c["sample"] == t["sample"] else ""), c["mse_on_A"], c["real"])
                    for c in t["candidates"]]
            if t.get("default_real"):
                rows.append(("library defaults (before)", t["default_mse"], t["default_real"]))
            for name, mse, r in rows:
                lines.append(f"| {m} | {name} | {mse:.4f} | {r['wall_recall']:.3f} | {r['interior_free']:.4f} | "
                             f"{r['loo_mean_m']:.2f} | {real_value(r):.3f} |")
    if "real_rig" in tuning:
        rr = tuning["real_rig"]
        lines += ["", f"The forward model's range falloff on the real rig (robond8), chosen by the same value: "
                  f"`falloff_per_m` {rr['falloff_per_m']}.", "",
                  "| falloff_per_m | wall recall | interiors free | LOO mean m | value |", "| --- | --- | --- | --- | --- |"]
        for v, r in zip(rr["tried"], rr["real"]):
            lines.append(f"| {v} | {r['wall_recall']:.3f} | {r['interior_free']:.4f} | {r['loo_mean_m']:.2f} | "
                         f"{real_value(r):.3f} |")
    return lines


def method_rows(methods: dict[str, Any], third: str) -> list[str]:
    """A real log's table per method: the cast's leave-one-out, then `third`
    (the cast on echoes only, or the beam model's log-likelihood), wall
    recall and free interiors."""
    title, fmt = {"echo_mean_m": ("LOO echoes only m", ".2f"), "loglik": ("log-lik.", ".3f")}[third]
    lines = [f"| method | LOO mean / median m | {title} | wall recall points / cells | interiors free |",
             "| --- | --- | --- | --- | --- |"]
    for m, s in methods.items():
        loo, sw = s["leave_one_out"], s["side_wall"]
        lines.append(f"| {m} | {loo['mean_m']:.2f} / {loo['median_m']:.2f} | {loo[third]:{fmt}} | "
                     f"{sw['wall_recall']:.3f} / {sw['wall_recall_cells']:.3f} | {100 * sw['interior_free']:.2f} % |")
    return lines


def real_lines(real: dict[str, Any]) -> list[str]:
    c = real["ceiling"]
    lines = [f"`{real['log']}`: {real['frames']} frames, rig {real['rig']} (failure terms and falloff as "
             f"frozen above), side sonars {real['side_sensors']}; {real['resolution_m']} m cells, "
             f"occupied p > {real['threshold']}. Evidence ceiling: {100 * c['points']:.0f} % of the side "
             f"echoes ({100 * c['cells']:.0f} % of their cells) lie on or next to an echo arc of the other "
             "six sonars.", "", *method_rows(real["methods"], "echo_mean_m")]
    if "blank" in real:
        lines += ["", *loo_judge_lines(real)]
    lines += ["", "Left: map of all eight sonars; right: without the side sonars, their echoes green where "
              "the map holds them, red where not; route blue.", "",
              "![corridor, forward model](reallog_fm.png)", "", "![corridor, inverse model](reallog_ism.png)"]
    return lines


def calibrated_lines(cal: dict[str, Any]) -> list[str]:
    """The corridor mapped with the rig ``sonarbridge calibrate`` fits to it."""
    c = cal["calibration"]
    fits = cal["calibration"]["sensors"]
    yaws = cal.get("yaws_deg") or [f"#{k}" for k in range(len(fits))]
    lines = [f"`sonarbridge calibrate` on this log (docs/calibration.md), then both methods on its rig, the "
             f"forward model with its σ {c['sigma_m']:.3g} m: what a user with this robot gets from "
             "`calibrate LOG` and `--replay LOG --rig CALIBRATED.toml`. In-sample (fitted and scored on the "
             f"same log). Held-out log-likelihood of the fit {c['held_out_loglik']:.3f} nats per reading; "
             "the judges below use the calibrated model, so their log-likelihoods do not compare with the "
             "frozen table's.", "",
             "| sensor (yaw) | " + " | ".join(f"{y}°" if isinstance(y, (int, float)) else str(y) for y in yaws) + " |",
             "| --- |" + " --- |" * len(fits),
             "| p_max | " + " | ".join(f"{f['p_max']:.2f}" for f in fits) + " |",
             "| σφ rad | " + " | ".join(f"{f['sigma_phi_rad']:.3g}" for f in fits) + " |",
             "| p_miss | " + " | ".join(f"{f['p_miss']:.3f}" for f in fits) + " |", "",
             *method_rows(cal["methods"], "loglik")]
    lines += ["", "![corridor, forward model, calibrated rig](reallog_cal_fm.png)", "",
              "![corridor, inverse model, calibrated rig](reallog_cal_ism.png)"]
    return lines


def frontier_lines(rows: list[dict[str, Any]]) -> list[str]:
    """The best side-wall recall found per level of free interiors: over
    every setting (with it), the forward model with the no-echoes left out,
    the inverse model."""
    def best(free: float, pred: Callable[[dict[str, Any]], bool] = lambda r: True) -> dict[str, Any] | None:
        ok = [r for r in rows if pred(r) and r["interior_free"] >= free]
        return max(ok, key=lambda r: r["wall_recall"]) if ok else None

    def recall(r: dict[str, Any] | None) -> str:
        return f"{r['wall_recall']:.3f}" if r else "–"

    n_random = sum(1 for r in rows if r.get("random"))
    n_fm = sum(1 for r in rows if r["method"] == "fm") - n_random
    n_ism = len(rows) - n_fm - n_random
    lines = [f"The best side-wall recall found on this log: the maps without the side sonars for {len(rows)} "
             f"settings (`reallog.frontier`, `trade_off`): a forward-model grid of {n_fm} (the rig's falloff "
             f"and p_miss, σ, and every no-echo reading used or left out), an inverse-model grid of {n_ism} "
             "(l_occ, l_free, hit width, clearing on no-echo and its cap, the free-space cap) and "
             f"{n_random} random forward-model rig settings (falloff, p_miss, p_max, σφ, p_random, σ). "
             "What was found, in-sample, not a bound; the inverse model was searched less (a grid, no "
             "random settings). Nothing here is adopted (below, \"The corridor's wall recall\").", "",
             "| interiors free ≥ | best recall | its setting | forward, no-echoes left out | inverse |",
             "| --- | --- | --- | --- | --- |"]
    for free in FRONTIER_FREE:
        b = best(free)
        setting = (f"{b['method']}: " + ", ".join(f"{k} {v:.3g}" for k, v in b["setting"].items())) if b else "–"
        lines.append(f"| {100 * free:.1f} % | {recall(b)} | {setting} | "
                     f"{recall(best(free, lambda r: r['setting'].get('echoes_only') == 1))} | "
                     f"{recall(best(free, lambda r: r['method'] == 'ism'))} |")
    far = [r for r in rows if r["wall_recall"] >= TARGET_RECALL]
    least = max(far, key=lambda r: r["interior_free"]) if far else None
    if least is None:
        reach = f"No setting reached recall {TARGET_RECALL}."
    else:
        reach = (f"Recall ≥ {TARGET_RECALL} came {'with' if least['interior_free'] >= FREE_MIN else 'only with'} "
                 f"{100 * (1 - least['interior_free']):.1f} % of the side beams' interiors occupied "
                 f"({least['wall_recall']:.3f} at {100 * least['interior_free']:.1f} % free).")
    lines += ["", f"With at least {100 * FREE_MIN:.0f} % of the interiors free the best found is "
              f"{recall(best(FREE_MIN, lambda r: r['method'] == 'fm'))} for the forward model and "
              f"{recall(best(FREE_MIN, lambda r: r['method'] == 'ism'))} for the inverse model. " + reach]
    return lines


def meets_cast(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The trade-off front's settings whose cast error is at most the
    inverse model's on the same rig (the issue's LOO criterion)."""
    return [r for r in loo_front([r for r in rows if "loo_mean_m" in r])
            if "ism" in r and r["loo_mean_m"] <= r["ism"]["loo_mean_m"]]


def trade_off_lines(rows: list[dict[str, Any]], frozen: dict[str, Any]) -> list[str]:
    """The (wall recall, cast LOO) front of the random forward-model rig
    settings, each beside the inverse model on the same rig."""
    scored = [r for r in rows if "loo_mean_m" in r]
    fm, ism = frozen["fm"], frozen["ism"]
    lines = [f"Wall recall against the cast's leave-one-out error: the {len(scored)} random forward-model "
             "settings, each also scored by leave-one-out (`trade_off`), and the inverse model on each front "
             "setting's rig (of a rig it reads only σφ). The front: settings with at least "
             f"{100 * FREE_MIN:.0f} % of the interiors free that no other matches on both and beats on one. "
             f"Frozen (the tables above): forward recall {fm['side_wall']['wall_recall']:.3f}, LOO "
             f"{fm['leave_one_out']['mean_m']:.2f} m; inverse {ism['side_wall']['wall_recall']:.3f}, "
             f"{ism['leave_one_out']['mean_m']:.2f} m.", "",
             "| forward recall | interiors free | forward LOO m | inverse recall / LOO m, same rig | setting |",
             "| --- | --- | --- | --- | --- |"]
    front = loo_front(scored)
    for r in front:
        i = r.get("ism")
        other = f"{i['wall_recall']:.3f} / {i['loo_mean_m']:.2f}" if i else "–"
        lines.append(f"| {r['wall_recall']:.3f} | {100 * r['interior_free']:.2f} % | {r['loo_mean_m']:.2f} | "
                     f"{other} | " + ", ".join(f"{k} {v:.3g}" for k, v in r["setting"].items()) + " |")
    beat = meets_cast(rows)
    quarter = [r["loo_mean_m"] for r in scored if r["wall_recall"] >= 0.25 and r["interior_free"] >= FREE_MIN]
    unscored = sum("ism" not in r for r in front)
    if not beat:
        said = ("On the front no setting meets the cast criterion (a forward error at most the inverse model's)"
                + (f"; {unscored} front setting(s) have no inverse-model score." if unscored else "."))
    else:
        fm_loo = ", ".join(f"{r['loo_mean_m']:.2f}" for r in beat)
        ism_loo = ", ".join(f"{r['ism']['loo_mean_m']:.2f}" for r in beat)
        recalls = ", ".join(f"{r['wall_recall']:.3f} against {r['ism']['wall_recall']:.3f}" for r in beat)
        fewer = all(r["wall_recall"] < r["ism"]["wall_recall"] for r in beat)
        said = (f"On the front, {len(beat)} of the settings meet the cast criterion, a forward error at most "
                f"the inverse model's on the same rig ({fm_loo} m against {ism_loo} m); there the forward model "
                f"holds {'fewer' if fewer else 'not always fewer'} of the walls than the inverse model on that "
                f"rig ({recalls}).")
    if quarter:
        said += (f" Holding a quarter of the walls (recall ≥ 0.25) with at least {100 * FREE_MIN:.0f} % free cost "
                 f"a cast error of {min(quarter):.2f} m or more.")
    lines += ["", said]
    return lines


def stale_claims(real: dict[str, Any]) -> list[str]:
    """The claims DISCUSSION makes of the corridor's frontier and trade-off,
    as text, that these results no longer bear out (a rerun on other
    data or code must not leave them standing unmarked)."""
    rows, frozen = real["frontier"], real["methods"]["fm"]["side_wall"]["wall_recall"]
    ok = [r for r in rows if r["interior_free"] >= FREE_MIN]
    echo_free = [r["wall_recall"] for r in ok if r["setting"].get("echoes_only") == 1]
    beat = meets_cast(rows)
    checks = {"no setting tried reaches the target": all(r["wall_recall"] < TARGET_RECALL for r in ok),
              "leaving out every no-echo does not help": max(echo_free, default=0.0) <= frozen,
              "an inverse model picked on this log holds more of the walls than the frozen forward model":
                  any(r["method"] == "ism" and r["wall_recall"] > frozen for r in ok),
              "the settings whose cast error reaches the inverse model's hold fewer walls than it":
                  all(r["wall_recall"] < r["ism"]["wall_recall"] for r in beat)}
    return [claim for claim, holds in checks.items() if not holds]


def loo_judge_lines(real: dict[str, Any]) -> list[str]:
    """Leave-one-sensor-out by all three judges, combined and per sensor:
    the cast first (the issue's measure), then the beam model's
    log-likelihood and first-echo median; a blank map for reference."""
    j = real["judge"]
    rows = [("blank map", real["blank"])] + [(m, s["leave_one_out"]) for m, s in real["methods"].items()]
    lines = [f"Leave-one-sensor-out by three judges (docs/evaluation.md): the cone ray cast (the issue's "
             f"measure), and the forward beam model with the rig's p_hit, falloff and failure terms and "
             f"σ {j['sigma_m']:.3g} m, the same for both maps: its mean log-likelihood of the held-out "
             "readings (nats per reading, higher is better) and the error of its first-echo median. "
             "The blank map (every cell at the prior) is what a map must beat.", "",
             "| map | cast mean / median m | log-lik. all / echoes / no-echoes | first-echo median err. "
             "mean / median m |", "| --- | --- | --- | --- |"]
    for name, r in rows:
        lines.append(f"| {name} | {r['mean_m']:.2f} / {r['median_m']:.2f} | {r['loglik']:.3f} / "
                     f"{r['loglik_echo']:.3f} / {r['loglik_no_echo']:.3f} | {r['model_mean_m']:.2f} / "
                     f"{r['model_median_m']:.2f} |")
    if "fm_minus_ism" in real:
        d = real["fm_minus_ism"]
        txt = "; ".join(f"{name} {d[k]['mean']:+.3f} (95 % [{d[k]['ci95'][0]:+.3f}, {d[k]['ci95'][1]:+.3f}], "
                        f"moving frames only {d[k]['moving_mean']:+.3f})"
                        for k, name in (("cast_err_m", "cast error m"), ("loglik", "log-likelihood"),
                                        ("model_err_m", "first-echo median error m")))
        lines += ["", f"Forward minus inverse, the same readings: {txt}. Intervals: moving-block bootstrap "
                  f"over frames (blocks of {d['block_frames']}); moving frames: the {d['moving_frames']} "
                  "whose pose is no repeat of the previous frame's."]
    yaws = real.get("yaws_deg") or [f"#{k}" for k in range(real["sensors"])]
    lines += ["", "Per held-out sensor (yaw): cast mean m, log-likelihood, first-echo median error mean m; "
              "forward | inverse | blank.", "",
              "| sensor | echoes | cast fm / ism | log-lik. fm / ism / blank | first-echo median fm / ism / blank |",
              "| --- | --- | --- | --- | --- |"]
    for k, yaw in enumerate(yaws):
        f, i = (real["methods"][m]["leave_one_out"]["per_sensor"][k] for m in ("fm", "ism"))
        b = real["blank"]["per_sensor"][k]
        lines.append(f"| {yaw}° | {b['echoes']} | {f['mean_m']:.2f} / {i['mean_m']:.2f} | {f['loglik']:.3f} / "
                     f"{i['loglik']:.3f} / {b['loglik']:.3f} | {f['model_mean_m']:.2f} / {i['model_mean_m']:.2f} / "
                     f"{b['model_mean_m']:.2f} |")
    return lines


# What the numbers mean, written after reading them (the verdicts above are computed).
DISCUSSION = """\
## Where we fall short, and why

- **The tuning kept the defaults; a line search then raised p_miss.** Under
  the clean-F1 guard only 2 of 32 forward-model samples and 1 of 32
  inverse-model samples were admissible. The forward model's winner (#1) is
  the previous defaults with p_miss 0.093 and p_random 0.012 instead of
  0.1 / 0.02, preferred by the corridor by 0.0004 m of leave-one-out error:
  a change at noise level. The search varies every knob at once; the samples
  best on mean MSE (fm #24: lr 49.9, grad_max 0.025, σ 0.195 m, p_miss 0.16)
  map hard and realistic sonar better on A but lose clean F1; the inverse
  model's samples that stop clearing on no-echo drew l_occ / l_free pairs
  that lose 0.15 of clean F1 on A. What the random search missed (it drew
  p_miss from [0.02, 0.4]), a line search along p_miss alone on tuning data
  found (docs/model.md section 6: world A's tuning seeds under all three
  sonars, and the corridor): 0.093 → clean / hard / realistic F1 on A
  0.934 / 0.881 / 0.375; 0.5 → 0.931 / 0.905 / 0.648 with every door of A
  open and the corridor's interiors 99.3 % free; 0.7 closes a door of A
  under realistic sonar. p_miss 0.5 is frozen (tuned.json's fm config; the
  scan is recorded beside it), and every figure in this file is with it.
- **Harder sonar.** The forward model now holds its walls: F1 0.82–0.93 on
  A, B and doorway, 0.90 / 0.75 / 0.80 on eval_corridor / eval_office /
  eval_hall, so ≥ 0.70 everywhere and far above the tuned inverse model
  (0.08–0.25), which clears on every dropout. Doors: eval_office closes its
  doorway in 1 of 3 maps, every other world opens it in every map (under
  clean sonar every world does, since `shadow_free_logit`, below). Against
  the hand-set inverse model that never clears on no-echo the forward model
  is ahead by ≥ 0.05 on A, B, doorway and eval_office, by 0.036 on
  eval_corridor (0.902 vs 0.866) and 0.031 on eval_hall (0.804 vs 0.773),
  and that model keeps every hard doorway open: "≥ inverse + 0.05" holds against
  the tuned baseline everywhere, against a robust one on four worlds of six.
- **Realistic sonar.** The forward model gets F1 0.25–0.71 (tuned inverse
  0.06–0.20, hand-set no-clear inverse 0.20–0.79): better than the hand-set
  inverse model on A only. The cause is the specular escape (50 % of pings
  lost past 20° incidence, fitted to the corridor's 20° beams): on world A,
  tuning seed 101, the forward model's F1 at the old p_miss is 0.362 with it
  and 0.917 with `--escape-deg 90 --escape-width-deg 0`. A 90° cone near a
  wall almost always meets it beyond 20° somewhere, so no-echoes are the
  common case. A rig calibrated on a realistic tuning log (`sonarbridge
  calibrate`, docs/calibration.md) does not help: it loses 0.06–0.15 of F1 on
  both tuning worlds under every sonar, opens more of world C's hard and
  realistic doorways and closes clean ones; with its p_miss put back to 0.5
  the hard and realistic F1 return (A realistic 0.638 against 0.628), the
  clean F1 does not. An incidence-aware p_hit from map normals was measured and does
  not pay (A realistic 0.630 → 0.600 at 40°, docs/model.md section 3): the
  walls the escape erases are cleared before the map holds a normal for them.
- **The corridor's wall recall.** 0.268 (forward) and 0.191 (inverse) against an
  evidence ceiling of 0.374: 0.35 would need 94 % of the points any map of the
  six sonars has an echo arc near. Without falloff 46 % of the reachable
  points are actively cleared (p < 0.3), mostly by no-echo readings of the near-forward sonars
  (their cone edges meet the side walls at grazing incidence and come back
  empty) and by echoes of the ±22.5° / −7.5° sonars passing the walls' cells.
  p_miss, p_random and σφ barely move it; the range falloff does (the
  corridor chose 1.0 for robond8: 0.173 → 0.256; p_miss 0.5 then 0.268), and 1.5 reaches 0.287 but
  clutters the side beams (98.7 % free). No setting tried reaches the target
  (the section "every setting tried" above: an in-sample search of both
  mappers, what it found, not a bound); leaving out every no-echo does not
  help either, so disbelieving no-echoes is not the way. Not met, not forced.
  Nothing found there is adopted: the best forward setting's gain over the
  frozen one is a few of 481 correlated points, the best of 200 draws scored
  on the log that would also judge it. It does show that "forward recall ≥
  inverse" holds against the tuned inverse model, not against every inverse
  model: one whose l_occ and hit band are picked on this log by looking holds
  more of the walls than the frozen forward model. A rig
  calibrated on the log itself (`sonarbridge calibrate`, in-sample, its own
  section above) does not lift it either: recall 0.245 (inverse 0.166) with
  98.97 % of the interiors free; the fit puts every p_max at 1 and the
  misses into p_miss (0.83 for the 7.5° sonar), and its σ of 0.025 m thins
  the forward model's walls.
- **The corridor's leave-one-out error.** Forward 1.41 m against inverse 1.03 m
  (median 0.87 vs 0.08). Not because the forward model concentrates an
  echo on few arc cells that the 0.7 cast misses: within 0.15 m of a held-out
  echo the forward map has p > 0.7 for 66 % of echoes (median 7 such cells),
  the inverse map for 60 % (3 cells); the cast finds nothing for 24 % vs 29 %.
  The forward model's error is early casts: for the six front sonars 995 of
  1620 readings meet an occupied cell more than 0.3 m before the measured
  range (inverse: 421), 93 % of them on a side-wall cell (within a cell of a
  side sonar's echo), a median 1.3 m early. Those casts make 1.03 m of its
  1.20 m mean over the front readings; the rest, 0.16 m, is below the
  inverse model's rest, 0.22 m (its own casts on the wall: 0.38 m;
  `python experiments/cast_walls.py ../shared/data/robond-corridor1`, whose
  test drives a corridor where only the side sonars echo: every early cast
  of the forward map ends on their wall). The forward model keeps the side
  walls that the oblique cones graze; the cone ray cast counts every cone
  cell alike, whatever the incidence, so it predicts the wall's echo that
  the real sonar, reflecting away, never returns. The inverse model erases
  those walls, and so predicts the no-echoes. Per sensor (mean / median, m):
  the side sonars are predicted better by the forward map (−90°: 1.50 / 0.17 vs
  1.78 / 0.30), the near-forward ones far better by the inverse (7.5°: 0.77 /
  0.92 vs 0.21 / 0.00). Side-wall recall and this LOO pull in opposite
  directions on a specular corridor, for the forward model at least (the
  trade-off table above, 200 random rig settings with σ): the settings whose
  cast error reaches the inverse model's hold fewer walls than it, so one
  criterion is met only by failing the other, and 0.35 is far off. A cast that passes surfaces the map shows
  met beyond 40° (measured, docs/model.md section 3) halves the forward model's
  median (0.87 → 0.41 m) but not its mean (1.38 m) and raises the inverse
  model's to 1.22 m: forward ≤ inverse holds for neither cast. **The issue's
  criterion, as first measured (the cone ray cast), is not met.**
- **The corridor's leave-one-out by a sensor model.** Beside the cast, not
  in its place: the forward beam model judges both maps alike (robond8's
  p_hit lobe and falloff, p_miss 0.5, p_random, σ 0.12 m, all frozen;
  defined and checked on simulated truth before this log was scored,
  docs/evaluation.md). It says the opposite of the cast: held-out
  log-likelihood −1.30 (forward) vs −1.46 (inverse) nats per reading,
  blank map −3.13; first-echo median error 1.17 vs 1.42 m, blank 2.90 m;
  the forward map ahead on 6 of 8 sensors by likelihood, 4 of 8 by the
  median. The margins are small: +0.17 nats (moving-block bootstrap 95 %
  [+0.001, +0.32]: its lower end is at zero, −0.001 with 275-frame
  resamples, so not clearly significant) and −0.25 m ([−0.52, −0.05]); on the frames where the
  robot moves, +0.07 nats and −0.13 m (the 46 frames that repeat its rest
  pose weigh for the forward map). Where the two verdicts part: a wall the
  map holds in a cone whose sonar returns nothing costs the likelihood at
  most −log(p_miss + …) ≤ 0.69 nats, while an echo the map does not explain
  costs up to 6; the cast charges the first as a full range error. The
  likelihood's ordering does not hinge on p_miss: with the judge's p_miss
  at 0.1, 0.3 or 0.7 (maps unchanged) the forward map stays ahead by
  0.11–0.17 nats (measured once, not used).
- **The paper's doorway claim.** The inverse model keeps the doorway of the
  doorway world open in every clean map (with its tuned weak hit), so the
  sensor-conflict claim holds against a hand-set inverse model, not a tuned
  one; it does close doorways elsewhere (B 2 of 3 maps, eval_office 1 of 3).
- **Why the forward model closes a doorway.** Always at a cell beside a jamb,
  never in the passage (docs/model.md section 7, diagnosed on A's tuning
  seeds): a saturated wall reflects with p_max 0.59 at most, so the rest of
  its echo's probability goes to the free cell one cell in front of it.
  p_max 0.8 (the simulator's) with p_miss 0.7 opened every clean doorway but
  missed the clean floors (B 0.832, doorway 0.932), so it was not kept. What
  is kept (`shadow_logit` 6): an echo does not raise a cell when a saturated
  cell behind it is nearer to the echo, within σ. It opened A's tuning doors
  22 → 29 of 30 and A's clean maps here 2 → 3 of 3 and moved nothing else;
  the other closed doorways have jambs at logit 4–5, below its threshold.
  A cone-relative owner for them (the echo window's strongest cell above
  logit 4) opened B's hard doorway but lost up to 0.005 of F1 in six cells,
  so it was not kept. Also kept (`shadow_free_logit` 4, chosen on tuning
  worlds A and a second one, C, whose jambs do not saturate): a cell the map
  holds free gets no credit from an echo that a cell at logit 4 or more, at
  least 0.75 σ behind it, explains as well. Evaluated once before it was
  kept, it opened every clean doorway and B's hard one and lost up to 0.0011
  of F1 in five cells; the keep was decided after that look
  (docs/model.md section 7).
- **Optimiser variants** (`steps_per_reading`, `prior_weight`, `joint_frame`):
  the last run that scored them (commit d3ce367's RESULTS.md) found none
  winning on both test worlds; they were removed from the library since.
- **One corridor.** The corridor both picked and scores the defaults: its
  figures are in-sample. No second real log with side sonars exists here.
- **Rerunning.** These figures come from the frozen parameters
  (`--params experiments/tuned.json`: the search's pick with p_miss 0.5, which
  are the library defaults), so `--real-log` with the library defaults
  reproduces the corridor row. The search itself is rerun by leaving out
  `--params` (about 11 min); it now starts from the frozen defaults.
"""


def write_results(path: Any, scores: dict[str, dict[str, Scores]], tuning: dict[str, Any],
                  configs: list[Any], seeds: list[int],
                  figures: dict[str, Any], real: dict[str, Any] | None, elapsed_s: float,
                  command: str) -> None:
    fm, ism = configs[0].label, configs[1].label
    worlds = {w for cond in scores.values() for w in cond}
    eval_worlds = [w for w in EVAL_WORLDS if w in worlds]
    lines = ["# Results: forward model against inverse model (paper sec. IV, Fig. 4, and issue 9)", "",
             f"Regenerate with `{command}` from the repository root after `make all venv` "
             f"({elapsed_s / 60:.1f} min on this machine, 2 worker processes, cores shared). Metrics: "
             "[docs/evaluation.md](../docs/evaluation.md). Each cell is mean ± std over seeds "
             f"{seeds[0]}..{seeds[-1]} (one firmware_sim log per world, seed and sonar; both methods "
             "replay the same log). Paper settings: 0.1 m cells, 0.1–3 m, 90° cones, paper12 rig, "
             "threshold 0.7; the simulator samples with δ 0.1 m, p_max 0.8, σ_φ 0.5 rad. "
             f"Worlds {', '.join(eval_worlds) or '(none)'} are kept for evaluation: never used to tune "
             "or to choose defaults; B and doorway are the paper's test worlds.", "",
             "## Done when (issue 9)", "", *done_when(scores, real, fm, ism, eval_worlds), "",
             "## The paper's claims (clean sonar)", "", *verdicts(scores, fm, ism), "",
             "## Tuning (world A and the real corridor only, then frozen)", "",
             f"Random search, {tuning['fm']['budget']} samples per method (sample 0 = the library "
             "defaults before this tuning), every filter tried on each. Objective "
             "(`python/sonarbridge/experiments/objective.py`): whole-map MSE on world A averaged over "
             "the sonar conditions and the tuning seeds 101 and 102 (never used below) ranks the samples "
             "whose clean-sonar F1 on A is at least the defaults' (item 9's floor, on tuning data; set "
             "after a first run let a forward model through that lost 0.01 of clean F1 on doorway); "
             "if a real log is given, the best 4 on A are scored on it and the one with the highest "
             "side-wall recall − 0.1 × leave-one-out mean error (m) wins, among maps whose side-beam "
             "interiors stay ≥ 99 % free (else the best on A). The real log keeps its rig's p_max and "
             "σ_φ (its beam geometry) and takes the failure terms.", "", *tuning_lines(tuning)]
    for cond, title in SONAR_TITLES.items():
        if cond not in scores:
            continue
        lines += ["", f"## Frozen parameters, {title}", ""]
        for w, s in scores[cond].items():
            lines += [f"### World {w}", "", *table(s), ""]
    if real is not None:
        lines += ["## The real corridor, frozen parameters", "", *real_lines(real), ""]
        if "calibrated" in real:
            lines += ["## The real corridor, calibrated rig", "", *calibrated_lines(real["calibrated"]), ""]
        if "frontier" in real:
            lines += ["## The real corridor, every setting tried", "", *frontier_lines(real["frontier"]), ""]
            lines += [*trade_off_lines(real["frontier"], real["methods"]), ""]
    lines += ["", DISCUSSION]
    stale = stale_claims(real) if real is not None and "frontier" in real else []
    if stale:
        lines += ["", "**Stale:** these results no longer bear out the discussion's claims that "
                  + "; that ".join(stale) + "."]
    lines += ["", "## Figures (seed 1, paper sonar): true world and route | forward model | inverse model", ""]
    lines += [f"![world {w}]({p.name})" for w, p in figures.items()]
    path.write_text("\n".join(lines) + "\n")
