"""Fig. 4 of the paper, per world: the true world with the route drawn |
the forward-model map | the inverse-model map, as one PNG."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..mapio import png_bytes, to_pixels
from .truth import Truth

SCALE = 3          # pixels per cell side
GAP_PX = 6


def _rgb(grey: np.ndarray) -> np.ndarray:
    return np.repeat(grey[:, :, None], 3, axis=2)


def _route_panel(truth: Truth, route_m: np.ndarray) -> np.ndarray:
    img = _rgb(to_pixels(truth.occupied.astype(np.float32)))
    rows = truth.occupied.shape[0]
    c = ((route_m[:, 0] - truth.origin_m[0]) / truth.resolution_m).astype(int)
    r = ((route_m[:, 1] - truth.origin_m[1]) / truth.resolution_m).astype(int)
    ok = (r >= 0) & (r < rows) & (c >= 0) & (c < img.shape[1])
    img[rows - 1 - r[ok], c[ok]] = (220, 30, 30)
    return img


def write_figure(path: Path, truth: Truth, route_m: np.ndarray, fm_p: np.ndarray,
                 ism_p: np.ndarray) -> Path:
    panels = [_route_panel(truth, route_m), _rgb(to_pixels(fm_p)), _rgb(to_pixels(ism_p))]
    gap = np.full((truth.occupied.shape[0], GAP_PX // SCALE or 1, 3), 255, np.uint8)
    row = np.concatenate([x for p in panels for x in (p, gap)][:-1], axis=1)
    big = np.kron(row, np.ones((SCALE, SCALE, 1), np.uint8))
    path.write_bytes(png_bytes(big))
    return path
