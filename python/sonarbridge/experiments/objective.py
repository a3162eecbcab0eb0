"""The tuning objective (docs/evaluation.md, Tuning). Whole-map MSE on world
A, averaged over the sonar conditions and the tuning seeds, ranks a
method's samples whose clean-sonar F1 on A is at least the library
defaults' (MSE alone, dominated by free space, let a sample trade clean
walls for robustness); a real log, if given, picks among the TOP_K best by its
side-wall recall less LOO_WEIGHT_PER_M times its leave-one-out error,
among maps whose side beams stay at least FREE_MIN free. The same value
picks the real rig's range falloff for the forward model."""
from __future__ import annotations

import math
from typing import Sequence

TOP_K = 4
CLEAN_F1_KEEP = 1.0               # item 9: the clean-sonar figures must not fall
FREE_MIN = 0.99                   # the "99 % of beam interiors free"
LOO_WEIGHT_PER_M = 0.1            # 1 m of mean LOO error weighs as 10 points of recall
FALLOFFS_PER_M = (0.0, 0.25, 0.5, 0.75, 1.0, 1.5)


def real_value(s: dict[str, float]) -> float:
    """Higher is better; -inf if the map clutters the side beams."""
    if not s["interior_free"] >= FREE_MIN:
        return -math.inf
    return s["wall_recall"] - LOO_WEIGHT_PER_M * s["loo_mean_m"]


def pick(scores: Sequence[dict[str, float]]) -> int:
    """Index of the best real-log value; 0 (the best on A) if none is
    admissible."""
    values = [real_value(s) for s in scores]
    best = max(range(len(values)), key=lambda i: values[i])
    return best if values[best] > -math.inf else 0


__all__ = ["CLEAN_F1_KEEP", "FALLOFFS_PER_M", "FREE_MIN", "LOO_WEIGHT_PER_M", "TOP_K", "pick", "real_value"]
