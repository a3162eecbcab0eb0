"""Held-out prediction: readings left out of a map, predicted from it by
one judge for every method and source (simulated worlds, real logs)."""
from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

from ..mapper import Mapper, cone_mixture
from ..protocol import Frame
from ..rig import Sensor
from .metrics import THRESHOLD, binary_map


def held_out(frames: Sequence[Frame], every: int) -> list[Frame]:
    """The frames logs.replay leaves out with held_out_every = every."""
    return [f for i, f in enumerate(frames) if i % every == every - 1]


def first_occupied(p_flat: np.ndarray, cells: np.ndarray, dist: np.ndarray,
                   threshold: float = THRESHOLD) -> float:
    """The cone ray cast: distance of the nearest cone cell with p >
    threshold, no p_hit weighting; +inf if none."""
    hit = p_flat[cells] > threshold
    return float(dist[np.argmax(hit)]) if hit.any() else math.inf


HALF = math.log(0.5)


def first_echo_median(logits: np.ndarray, p_hit: np.ndarray, dist: np.ndarray,
                      sensor: Sensor) -> float:
    """The range a map predicts under the cone model (eqs. 9-12, no failure
    terms): the median of its first-echo distribution. The beam reaches
    cell i unreflected with U_i = prod_{j<i} (1 - p_hit_j r_j), so the echo
    comes from a cell up to i with 1 - U_{i+1}: the median is the nearest
    cell where U drops to 1/2 (raised to z_min), z_max when the no-echo
    mass U_N is above 1/2. sigma's blur is left out (it moves the median
    by well under sigma); so are the failure terms: they do not depend on
    the map, and with p_miss >= 1/2 they alone would put the mixture's
    median at z_max for every map."""
    q = p_hit.astype(np.float64) / (1.0 + np.exp(-logits.astype(np.float64)))
    with np.errstate(divide="ignore"):
        log_u = np.cumsum(np.log1p(-q))            # log U_{i+1}
    below = log_u <= HALF
    return max(float(dist[np.argmax(below)]), sensor.z_min_m) if below.any() else sensor.z_max_m


def judge_sensor(probe: Mapper, logits: np.ndarray, frames: Sequence[Frame], k: int,
                 sigma_m: float, probability: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Every reading of sensor k predicted from one map, given by its flat
    logits on `probe`'s grid (only probe's rasteriser and rig are used),
    by three judges, per reading:

    - ``cast_err_m``: |cone ray cast - z| (first_occupied on the flat
      `probability`, by default sigmoid(logits));
    - ``loglik``: log P'(z | map) under the forward beam model with the
      sensor's failure mixture (sm_fm_cone_mixture: the rig's p_hit lobe,
      falloff, p_miss, p_random, and sigma_m), nats; a density per metre
      for an echo, a probability for a no-echo;
    - ``model_err_m``: |first_echo_median - z|.

    Errors are against the reading as logged, a no-echo and a no-echo
    prediction both counting as z_max; the likelihood raises a reading
    under z_min to it, as the mapper does. ``echo`` marks z < z_max."""
    sensor = probe.rig.sensors[k]
    p = 1.0 / (1.0 + np.exp(-logits.astype(np.float64))) if probability is None else probability
    out: dict[str, list[float]] = {"cast_err_m": [], "loglik": [], "model_err_m": [], "echo": []}
    for f in frames:
        cells, dist, p_hit = probe.cone_cells(f.pose, k)
        z = f.ranges_m[k]
        echo = z < sensor.z_max_m
        z_eff = max(z, sensor.z_min_m) if echo else math.inf
        z_err = min(z, sensor.z_max_m)
        a = logits[cells]
        lp, _ = cone_mixture(a, p_hit, dist, z_eff, sensor.z_min_m, sensor.z_max_m, sigma_m,
                             sensor.p_miss, sensor.p_random)
        out["cast_err_m"].append(abs(min(first_occupied(p, cells, dist), sensor.z_max_m) - z_err))
        out["loglik"].append(lp)
        out["model_err_m"].append(abs(first_echo_median(a, p_hit, dist, sensor) - z_err))
        out["echo"].append(echo)
    return {key: np.array(v, bool if key == "echo" else np.float64) for key, v in out.items()}


def judge_summary(j: dict[str, np.ndarray]) -> dict[str, float]:
    """Means (and medians of the errors) of judge_sensor's arrays, pooled
    over any readings; NaN where a subset is empty."""
    def avg(x: np.ndarray) -> float:
        return float(np.mean(x)) if x.size else math.nan
    e = j["echo"]
    return {"mean_m": avg(j["cast_err_m"]), "median_m": float(np.median(j["cast_err_m"])),
            "echo_mean_m": avg(j["cast_err_m"][e]),
            "echo_median_m": float(np.median(j["cast_err_m"][e])) if e.any() else math.nan,
            "loglik": avg(j["loglik"]), "loglik_echo": avg(j["loglik"][e]),
            "loglik_no_echo": avg(j["loglik"][~e]),
            "model_mean_m": avg(j["model_err_m"]), "model_median_m": float(np.median(j["model_err_m"])),
            "model_echo_mean_m": avg(j["model_err_m"][e]),
            "readings": int(e.size), "echoes": int(e.sum())}


def pooled(parts: Sequence[dict[str, np.ndarray]]) -> dict[str, Any]:
    """judge_summary over all parts together, and per part."""
    whole = {key: np.concatenate([j[key] for j in parts]) for key in parts[0]}
    return {**judge_summary(whole), "per_sensor": [judge_summary(j) for j in parts]}


def prediction_scores(scorer: Mapper, mapped: Mapper, frames: Sequence[Frame],
                      sigma_m: float, filt: str) -> dict[str, float]:
    """judge_sensor over every sensor of the held-out frames, on the map's
    logits (the log-likelihood) and its binary map under `filt` (the
    cast's range error). The scorer is a mapper on the same grid: only its
    rasteriser and rig (p_hit lobe, failure terms) are used, so both
    methods' maps are judged by one model."""
    logits = np.asarray(mapped.logits()).ravel()
    occupied = binary_map(mapped.probability(), filt).ravel().astype(np.float64)
    s = pooled([judge_sensor(scorer, logits, frames, k, sigma_m, occupied)
                for k in range(len(scorer.rig.sensors))])
    return {"loglik": s["loglik"], "range_err_m": s["mean_m"]}
