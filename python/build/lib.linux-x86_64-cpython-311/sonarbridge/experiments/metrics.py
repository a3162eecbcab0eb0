"""Scores of a map against the true world (docs/evaluation.md)."""
from __future__ import annotations

import numpy as np

from .truth import Truth

THRESHOLD = 0.7                       # the paper's (Table I)
FILTERS = ("none", "open", "close")   # 3 x 3 erode/dilate, as in sec. IV


def _shift_all(mask: np.ndarray, combine: str) -> np.ndarray:
    """3 x 3 dilation ("any") or erosion ("all") of a bool image; off the
    map counts as free."""
    rows, cols = mask.shape
    padded = np.pad(mask, 1)
    out = np.zeros_like(mask) if combine == "any" else np.ones_like(mask)
    for dr in range(3):
        for dc in range(3):
            window = padded[dr:dr + rows, dc:dc + cols]
            out = out | window if combine == "any" else out & window
    return out


def binary_map(probability: np.ndarray, filt: str) -> np.ndarray:
    """Occupied where p > THRESHOLD, then the filter: "open" (erode, then
    dilate) drops specks, "close" (dilate, then erode) fills gaps."""
    occ = probability > THRESHOLD
    if filt == "open":
        return _shift_all(_shift_all(occ, "all"), "any")
    if filt == "close":
        return _shift_all(_shift_all(occ, "any"), "all")
    if filt != "none":
        raise ValueError(f"filter {filt!r} is not one of {FILTERS}")
    return occ


def map_scores(probability: np.ndarray, truth: Truth, reachable: np.ndarray,
               filt: str) -> dict[str, float]:
    """MSE over the map and over reachable cells, precision / recall / F1
    of occupied cells on reachable cells, and whether every doorway
    (and every doorway's passage) stays below the threshold."""
    pred = binary_map(probability, filt)
    err = pred != truth.occupied
    p, t = pred[reachable], truth.occupied[reachable]
    tp = int(np.sum(p & t))
    precision = tp / max(int(p.sum()), 1)
    recall = tp / max(int(t.sum()), 1)
    f1 = 2 * precision * recall / max(precision + recall, 1e-12)
    out = {"mse": float(err.mean()), "mse_reach": float(err[reachable].mean()),
           "precision": precision, "recall": recall, "f1": f1}
    if truth.doors:
        out["door_open"] = float(all(not pred[d.cells].any() for d in truth.doors))
        out["passage_open"] = float(all(not pred[d.passage].any() for d in truth.doors))
    return out
