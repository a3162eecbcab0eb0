"""Robot poses between odometry samples: linear in x, y and the unwrapped
heading, as a reading's stamp falls between two samples."""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np


class PoseTrack:
    """Odometry samples (t_s, x_m, y_m, theta_rad) sorted by time; ``at``
    interpolates, and refuses a time outside the samples (no extrapolation:
    a reading before the first or after the last pose has no pose).
    Samples with a value not finite are left out (``not_finite`` counts
    them): one NaN heading would otherwise reach every later one through
    the unwrapping."""

    def __init__(self, samples: Sequence[tuple[float, float, float, float]]) -> None:
        a = np.array(samples, np.float64).reshape(-1, 4)
        finite = np.isfinite(a).all(axis=1)
        self.not_finite = int((~finite).sum())
        a = a[finite]
        a = a[np.lexsort(a.T[::-1])]    # by time, ties as sorted() orders tuples
        self.t, self.x, self.y = a[:, 0], a[:, 1], a[:, 2]
        self.theta = np.unwrap(a[:, 3])

    def __len__(self) -> int:
        return len(self.t)

    def at(self, t_s: float) -> tuple[float, float, float] | None:
        t = self.t
        if len(t) == 0 or not t[0] <= t_s <= t[-1]:
            return None
        i = int(np.searchsorted(t, t_s, side="right")) - 1
        if i >= len(t) - 1 or t[i] == t_s:
            i = min(i, len(t) - 1)
            return float(self.x[i]), float(self.y[i]), _wrap(float(self.theta[i]))
        f = (t_s - t[i]) / (t[i + 1] - t[i])
        return (float(self.x[i] + f * (self.x[i + 1] - self.x[i])),
                float(self.y[i] + f * (self.y[i + 1] - self.y[i])),
                _wrap(float(self.theta[i] + f * (self.theta[i + 1] - self.theta[i]))))


def _wrap(theta: float) -> float:
    return math.remainder(theta, 2 * math.pi)


def yaw_of(qx: float, qy: float, qz: float, qw: float) -> float:
    """Heading (rotation about z) of a unit quaternion, radians."""
    return math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
