"""Held-out prediction: frames left out of a map, predicted from it."""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from ..mapper import Mapper, cone_ratio
from ..protocol import Frame
from .metrics import binary_map


def held_out(frames: Sequence[Frame], every: int) -> list[Frame]:
    """The frames logs.replay leaves out with held_out_every = every."""
    return [f for i, f in enumerate(frames) if i % every == every - 1]


def prediction_scores(scorer: Mapper, mapped: Mapper, frames: Sequence[Frame],
                      sigma_m: float, filt: str) -> dict[str, float]:
    """Mean log-likelihood of the held-out readings under the forward model
    (eqs. 9-12, the scorer's rig p_hit and sigma_m) on the map's logits,
    and the mean absolute range error against a cast on the thresholded
    map: the nearest occupied cell in the cone, z_max if none. The scorer
    is a mapper on the same grid: only its rasteriser and rig are used, so
    both methods' maps are judged by one model."""
    logits = np.asarray(mapped.logits()).ravel()
    occupied = binary_map(mapped.probability(), filt).ravel()
    log_p: list[float] = []
    range_err: list[float] = []
    for frame in frames:
        for k, z in enumerate(frame.ranges_m):
            sensor = scorer.rig.sensors[k]
            z_eff = math.inf if z >= sensor.z_max_m else max(z, sensor.z_min_m)
            cells, dist, p_hit = scorer.cone_cells(frame.pose, k)
            lp, _ = cone_ratio(logits[cells], p_hit, dist, z_eff, sensor.z_max_m, sigma_m)
            log_p.append(lp)
            hit = occupied[cells]
            predicted = float(dist[np.argmax(hit)]) if hit.any() else sensor.z_max_m
            range_err.append(abs(min(z_eff, sensor.z_max_m) - predicted))
    return {"loglik": float(np.mean(log_p)), "range_err_m": float(np.mean(range_err))}
