"""Independent float64 references for the forward model: eqs. 9-12 summed
as the paper writes them, and a literal port of Algorithm 1."""
from __future__ import annotations

import math

import numpy as np


def sigmoid(a: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-a))


def likelihood_eqs(a: np.ndarray, p: np.ndarray, d: np.ndarray, z: float,
                   z_max: float, delta: float) -> float:
    """P(z | m) by eqs. 9-12: P(unhit, i) as a product, P(hit, i), the
    free term, and the Gaussian-weighted sum."""
    r = sigmoid(np.asarray(a, np.float64))
    q = np.asarray(p, np.float64) * r
    eta = 1.0 / math.sqrt(2 * math.pi * delta ** 2)
    unhit = np.concatenate([[1.0], np.cumprod(1.0 - q)])             # eq. 9
    hit = unhit[:-1] * q                                             # eq. 10
    free = unhit[-1] if z >= z_max else 0.0                          # eq. 11
    if not math.isfinite(z):
        return float(free)
    gauss = np.exp(-(z - np.asarray(d, np.float64)) ** 2 / (2 * delta ** 2))
    return float(eta * np.sum(hit * gauss) + free)                   # eq. 12


def algorithm1(a: np.ndarray, p: np.ndarray, d: np.ndarray, z: float,
               z_max: float, delta: float) -> tuple[float, np.ndarray]:
    """The paper's Algorithm 1, line by line (with eq. 12's 2 delta^2)."""
    n = len(a)
    P, P_unhit = 0.0, 1.0
    dP = np.zeros(n)
    dP_unhit = np.zeros(n)
    for i in range(n):
        N = 0.0 if math.isinf(z) else (1 / math.sqrt(2 * math.pi * delta ** 2) *
                                       math.exp(-(z - d[i]) ** 2 / (2 * delta ** 2)))
        r = 1.0 / (1.0 + math.exp(-a[i]))
        P += N * P_unhit * p[i] * r
        dP[i] = N * P_unhit * p[i] * r * (1 - r)
        for j in range(i):
            dP[j] += N * r * p[i] * dP_unhit[j]
        dP_unhit[i] = P_unhit * (-p[i]) * r * (1 - r)
        P_unhit = P_unhit * (1 - p[i] * r)
        for j in range(i):
            dP_unhit[j] = dP_unhit[j] * (1 - p[i] * r)
    if z >= z_max:
        P += P_unhit
        dP += dP_unhit
    return P, dP
