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


def log_mixture(a: np.ndarray, p: np.ndarray, d: np.ndarray, z: float, z_min: float,
                z_max: float, delta: float, p_miss: float, p_random: float) -> float:
    """log P' of the failure mixture, written out: with probability p_miss a
    no-echo, with p_random a reading uniform on [z_min, z_max), otherwise
    eqs. 9-12. Evaluated in logs (P itself may underflow even float64)."""
    w = 1.0 - p_miss - p_random
    c = p_miss if z >= z_max else p_random / (z_max - z_min)
    log_p = log_likelihood_eqs(a, p, d, z, z_max, delta)
    terms = [t for t in (math.log(c) if c > 0 else -math.inf, math.log(w) + log_p) if t > -math.inf]
    if not terms:
        return -math.inf
    top = max(terms)
    return top + math.log(sum(math.exp(t - top) for t in terms))


def log_likelihood_eqs(a: np.ndarray, p: np.ndarray, d: np.ndarray, z: float,
                       z_max: float, delta: float) -> float:
    """log P(z | m) by eqs. 9-12 term by term in logs (log-sum-exp over the
    hit terms and the free term), so it holds where P < 1e-308."""
    r = sigmoid(np.asarray(a, np.float64))
    q = np.asarray(p, np.float64) * r
    with np.errstate(divide="ignore"):
        log_unhit = np.concatenate([[0.0], np.cumsum(np.log1p(-q))])
        terms = []
        if math.isfinite(z):
            log_g = (-0.5 * math.log(2 * math.pi * delta ** 2)
                     - (z - np.asarray(d, np.float64)) ** 2 / (2 * delta ** 2))
            terms.append(log_unhit[:-1] + np.log(q) + log_g)
        if z >= z_max:
            terms.append(log_unhit[-1:])
    t = np.concatenate(terms) if terms else np.array([-math.inf])
    top = float(np.max(t))
    if top == -math.inf:
        return -math.inf
    return top + math.log(float(np.sum(np.exp(t - top))))
