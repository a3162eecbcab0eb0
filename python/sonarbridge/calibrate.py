"""python -m sonarbridge calibrate LOG [--rig RIG.toml] -o CALIBRATED.toml

Fits the sensor model to a recorded native log by maximum held-out
likelihood (docs/calibration.md): each sensor's p_hit lobe (p_max,
sigma_phi), its failure probabilities (p_miss, p_random) and the range
noise sigma_m of the forward model. Alternates a map step -- K maps, each
built by the forward-model mapper from the log without one fold of
frames -- with a parameter step that maximises the likelihood of every
held-out reading on the map that did not see it: closed-form EM for the
failure probabilities, golden-section search for the rest. Stops when the
held-out likelihood stops improving and writes a rig TOML that
``Rig.from_toml`` and ``firmware_sim --rig`` read, with sigma_m in its
``[model]`` table.
"""
from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
from tqdm import tqdm

from .errors import USER_ERRORS, CalibrationError, OneLineParser, one_line
from .logmeta import meta_path, read_meta
from .mapper import (MAX_MAP_CELLS, Mapper, check_params, default_params, resolution_arg, resolution_problem, rig_model,
                     route_extent, too_large, too_still)
from .outputs import check_outputs, file_inputs, write_atomically
from .protocol import Frame, decode_log
from .rig import Rig, Sensor

FOLDS = 5                 # frame i is held out of map i % FOLDS
MIN_READINGS = 150        # a sensor gets its own fit with this many readings ...
MIN_ECHOES = 50           # ... of which this many echoes; the others are pooled
FAILURE_FLOOR = 1e-4      # p_miss, p_random never 0: one odd reading must not be impossible
BOUNDS = {"p_max": (0.05, 1.0), "sigma_phi_rad": (0.02, 2.0), "sigma_m": (0.005, 0.5)}
LOG_SCALE = {"sigma_phi_rad", "sigma_m"}   # searched in log space
SIGMA_M_TOL = 0.005       # golden-section bracket on log sigma_m: 0.5 %
MAX_ITER = 8
MAX_CELLS = 8_000_000     # cone cells held for scoring (about 100 bytes each)
MIN_GAIN = 1e-3           # nats per reading: less, and the iteration stops
NOT_FITTED = "Nothing fitted: no fit held out better than the rig's own model, written here unchanged"
_HAS_FAILURES = {"p_miss", "p_random"} <= {f.name for f in fields(Sensor)}


@dataclass(frozen=True)
class SensorFit:
    """One sensor's fitted model; ``pool``: the sensors whose readings fitted it."""

    p_max: float
    sigma_phi_rad: float
    p_miss: float
    p_random: float
    readings: int
    echoes: int
    pool: tuple[int, ...]


@dataclass(frozen=True)
class Model:
    """The parameters calibration fits: one SensorFit per rig sensor and the
    forward model's range noise (a mapper parameter, ``sigma_m``)."""

    sensors: tuple[SensorFit, ...]
    sigma_m: float

    def rig(self, rig: Rig) -> Rig:
        """``rig`` with the fitted p_hit lobes and, where sm_sensor has them,
        failure probabilities: the rig the map step maps with."""
        out = []
        for s, f in zip(rig.sensors, self.sensors):
            extra = {"p_miss": f.p_miss, "p_random": f.p_random} if _HAS_FAILURES else {}
            out.append(replace(s, p_max=f.p_max, sigma_phi_rad=f.sigma_phi_rad, **extra))
        return Rig(tuple(out), rig.name)


# ---- the log ---------------------------------------------------------------

def load_frames(path: Path, rig: Rig, warn: Callable[[str], None] = print) -> list[Frame]:
    """Every valid frame of a native log with a pose; CalibrationError if the
    file is unreadable, holds no frame, or its sensor count is not the rig's.
    A damaged log is calibrated on its intact frames, saying so to `warn`."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise CalibrationError(f"log {path}: {exc.strerror or exc}") from None
    decoded, damage = decode_log(data)
    frames = [f for f in decoded if f.pose_valid]
    if not frames:
        raise CalibrationError(f"log {path}: no valid native frame with a pose in {len(data)} bytes")
    counts = {len(f.range_mm) for f in frames}
    if counts != {len(rig)}:
        raise CalibrationError(f"log {path}: frames carry {sorted(counts)} ranges, "
                               f"rig {rig.name!r} has {len(rig)} sensors")
    if damage is not None:
        warn(f"calibrate: warning: log {path} is damaged ({damage}); calibrating on its "
             f"{len(frames)} intact frames with a pose")
    return frames


def distinct(frames: Sequence[Frame]) -> list[Frame]:
    """The frames without exact repeats of the one before (pose and every
    range): a robot at rest sends the same reading again and again, which
    is one piece of evidence, not many -- and a held-out copy of a mapped
    reading would make the range noise look smaller than it is."""
    out: list[Frame] = []
    for f in frames:
        if not out or (f.x_mm, f.y_mm, f.theta_urad, f.range_mm) != (
                out[-1].x_mm, out[-1].y_mm, out[-1].theta_urad, out[-1].range_mm):
            out.append(f)
    return out


def check_viewpoints(frames: Sequence[Frame], rig: Rig, grid: dict,
                     params: dict[str, float], folds: int) -> None:
    """CalibrationError unless the mapper's motion gate takes readings from
    at least `folds` poses (mapper.too_still): from one viewpoint a map
    explains every reading exactly (the fit runs to sigma -> 0, p_max -> 1),
    so a log of a robot at rest calibrates nothing. `grid`, `params`: the
    maps' own."""
    why = too_still(rig, grid, params, [(f.pose, f.ranges_m) for f in frames], folds)
    if why is not None:
        raise CalibrationError(f"{why} (the folds); calibrate on a log of the robot driving")


# ---- the readings and their cones --------------------------------------------

@dataclass
class Readings:
    """Readings with their cones as flat arrays, nearest cell first in each
    segment: reading j owns elements start[j] .. start[j] + length[j] - 1."""

    sensor: np.ndarray        # (R,) rig index
    fold: np.ndarray          # (R,) map that did not see it
    z_m: np.ndarray           # (R,) range, raised to z_min; inf for no echo
    span_m: np.ndarray        # (R,) z_max - z_min of its sensor
    start: np.ndarray         # (R,) first element
    seg: np.ndarray           # (E,) reading of each element
    cell: np.ndarray          # (E,) flat grid index
    dist_m: np.ndarray        # (E,)
    bearing_rad: np.ndarray   # (E,)
    falloff_per_m: np.ndarray  # (E,) the rig's range falloff of p_hit (not fitted)

    @property
    def echo(self) -> np.ndarray:
        return np.isfinite(self.z_m)

    def __len__(self) -> int:
        return self.z_m.size

    def truncated(self, occupancy: np.ndarray, beyond_m: float) -> tuple["Readings", np.ndarray]:
        """The readings with each echo's cone cut beyond z + beyond_m and
        without empty cells (r = 0), and their occupancy: neither changes
        any likelihood (to exp(-beyond_m^2 / 2 sigma^2))."""
        z = self.z_m[self.seg]
        keep = (~np.isfinite(z) | (self.dist_m <= z + beyond_m)) & (occupancy > 0)
        keep[self.start] = True                     # no empty segment
        length = np.add.reduceat(keep.astype(np.int64), self.start)
        start = np.concatenate(([0], np.cumsum(length)[:-1])).astype(np.int64)
        return Readings(self.sensor, self.fold, self.z_m, self.span_m, start, self.seg[keep],
                        self.cell[keep], self.dist_m[keep], self.bearing_rad[keep],
                        self.falloff_per_m[keep]), occupancy[keep]

    def subset(self, keep: np.ndarray) -> "Readings":
        idx = np.flatnonzero(keep)
        length = np.diff(np.append(self.start, self.seg.size))[idx]
        elems = np.concatenate([np.arange(s, s + n) for s, n in zip(self.start[idx], length)]) \
            if idx.size else np.zeros(0, np.int64)
        start = np.concatenate(([0], np.cumsum(length)[:-1])) if idx.size else np.zeros(0, np.int64)
        return Readings(self.sensor[idx], self.fold[idx], self.z_m[idx], self.span_m[idx],
                        start.astype(np.int64), np.repeat(np.arange(idx.size), length),
                        self.cell[elems], self.dist_m[elems], self.bearing_rad[elems],
                        self.falloff_per_m[elems])


def scored_frames(n_frames: int, folds: int, stride: int) -> list[int]:
    """The frames whose readings are scored: every frame, or with stride s
    one block of `folds` consecutive frames in s, so every fold keeps its
    share (a plain every-s-th frame could fall into one fold)."""
    return [i for i in range(n_frames) if (i // folds) % stride == 0]


def gather_readings(frames: Sequence[Frame], rig: Rig, geometry: Mapper, folds: int,
                    which: Sequence[int] | None = None) -> tuple[Readings, int]:
    """The readings of frames `which` (default all) with their cones (from
    the mapper's own rasteriser), frame i in fold i % folds; readings whose
    cone misses the grid are dropped and counted."""
    sensor, fold, z, span, cells, dist, bear, fall = [], [], [], [], [], [], [], []
    dropped = 0
    for i in tqdm(range(len(frames)) if which is None else which, desc="cones", unit="frame",
                  leave=False, disable=None):
        frame = frames[i]
        for k, r in enumerate(frame.ranges_m):
            s = rig.sensors[k]
            c, d, b, _ = geometry.cone_geometry(frame.pose, k)
            if c.size == 0:
                dropped += 1
                continue
            sensor.append(k)
            fold.append(i % folds)
            z.append(math.inf if r >= s.z_max_m else max(r, s.z_min_m))
            span.append(s.z_max_m - s.z_min_m)
            cells.append(c), dist.append(d), bear.append(b)
            fall.append(np.full(c.size, s.falloff_per_m))
    length = np.array([c.size for c in cells], np.int64)
    start = np.concatenate(([0], np.cumsum(length)[:-1])).astype(np.int64)
    cat = (lambda xs, t: np.concatenate(xs).astype(t) if xs else np.zeros(0, t))
    return Readings(np.array(sensor, np.int64), np.array(fold, np.int64), np.array(z, np.float64),
                    np.array(span, np.float64), start, np.repeat(np.arange(length.size), length),
                    cat(cells, np.int64), cat(dist, np.float64), cat(bear, np.float64),
                    cat(fall, np.float64)), dropped


# ---- the likelihood ----------------------------------------------------------

def lobe_terms(rd: Readings, occupancy: np.ndarray, p_max: np.ndarray | float,
               sigma_phi_rad: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """The part of the forward model that does not depend on the range
    noise: log prod_j (1 - q_j) of each reading (its likelihood if no echo)
    and, per element, log q_i + log prod_{j<i} (1 - q_j). p_max and
    sigma_phi_rad: per rig sensor, or one number for every reading."""
    if np.ndim(p_max) or np.ndim(sigma_phi_rad):
        k = rd.sensor[rd.seg]
        p_max, sigma_phi_rad = np.asarray(p_max)[k], np.asarray(sigma_phi_rad)[k]
    x = rd.bearing_rad / sigma_phi_rad
    q = (p_max * np.exp(-0.5 * x * x)) * occupancy
    if rd.falloff_per_m.any():
        q *= np.exp(-rd.falloff_per_m * rd.dist_m)
    np.minimum(q, 1.0 - 1e-12, out=q)
    l1 = np.log1p(-q)
    cs = np.cumsum(l1)
    before = cs[rd.start] - l1[rd.start]           # sum of log(1-q) before each segment
    ends = np.append(rd.start[1:], cs.size) - 1
    with np.errstate(divide="ignore"):
        log_qu = np.log(q)
    log_qu += cs
    log_qu -= l1
    log_qu -= before[rd.seg]
    return cs[ends] - before, log_qu


def gauss_log(rd: Readings, sigma_m: float) -> np.ndarray:
    """log N(z; d_i, sigma_m) of every element (NaN for a no echo's)."""
    with np.errstate(invalid="ignore"):
        u = (rd.z_m[rd.seg] - rd.dist_m) / sigma_m
    return -0.5 * u * u - math.log(sigma_m * math.sqrt(2 * math.pi))


def echo_log_likelihood(rd: Readings, log_none: np.ndarray, log_qu: np.ndarray,
                        sigma_m: float, log_g: np.ndarray | None = None) -> np.ndarray:
    """log P of every reading from lobe_terms: the no-echo term, or for an
    echo log sum_i q_i g_i prod_{j<i} (1 - q_j) with g_i = N(z; d_i, sigma_m)
    (log_g: gauss_log(rd, sigma_m), if already at hand)."""
    echo = rd.echo
    if not echo.any():
        return log_none
    term = log_qu + (gauss_log(rd, sigma_m) if log_g is None else log_g)
    term[~echo[rd.seg]] = -np.inf
    top = np.maximum.reduceat(term, rd.start)
    safe = np.where(np.isfinite(top), top, 0.0)
    term -= safe[rd.seg]
    total = np.add.reduceat(np.exp(term), rd.start)
    with np.errstate(divide="ignore"):
        return np.where(echo, safe + np.log(total), log_none)


def base_log_likelihood(rd: Readings, occupancy: np.ndarray, p_max: np.ndarray,
                        sigma_phi_rad: np.ndarray, sigma_m: float) -> np.ndarray:
    """log P(z | cone) of the forward model (eqs. 9-12) for every reading,
    float64, in logs however small P is. occupancy: r of each element;
    p_max, sigma_phi_rad: per rig sensor."""
    return echo_log_likelihood(rd, *lobe_terms(rd, occupancy, p_max, sigma_phi_rad), sigma_m)


def mixture_terms(rd: Readings, p_miss: np.ndarray, p_random: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(log c, log w) of each reading under P' = c + w P: c = p_miss for a
    no echo, p_random / (z_max - z_min) for an echo, w = 1 - p_miss - p_random."""
    k = rd.sensor
    log_c = np.where(rd.echo, np.log(p_random[k]) - np.log(rd.span_m), np.log(p_miss[k]))
    return log_c, np.log1p(-(p_miss[k] + p_random[k]))


def mixture_log_likelihood(rd: Readings, log_p: np.ndarray, p_miss: np.ndarray,
                           p_random: np.ndarray) -> np.ndarray:
    log_c, log_w = mixture_terms(rd, p_miss, p_random)
    return np.logaddexp(log_c, log_w + log_p)


def fit_failures(echo: np.ndarray, span_m: np.ndarray, log_p: np.ndarray, p_miss: float,
                 p_random: float, iterations: int = 200) -> tuple[float, float]:
    """EM for one pool's (p_miss, p_random) with the cone likelihoods log_p
    of its readings fixed. E step: the chance that a no echo is a miss, an
    echo a random reading; M step: their means over all the pool's
    readings (closed form)."""
    n = echo.size
    log_span = np.log(span_m)
    for _ in range(iterations):
        log_c = np.where(echo, math.log(p_random) - log_span, math.log(p_miss))
        log_w = math.log1p(-(p_miss + p_random))
        resp = np.exp(log_c - np.logaddexp(log_c, log_w + log_p))
        new_miss = max(float(resp[~echo].sum()) / n, FAILURE_FLOOR)
        new_random = max(float(resp[echo].sum()) / n, FAILURE_FLOOR)
        # Every reading a failure (no cone explains any: 5 m cells, say) sums
        # to 1 and leaves the map no weight; the library takes only < 1.
        excess = (new_miss + new_random) / (1.0 - FAILURE_FLOOR)
        if excess > 1.0:
            new_miss, new_random = new_miss / excess, new_random / excess
        done = abs(new_miss - p_miss) < 1e-7 and abs(new_random - p_random) < 1e-7
        p_miss, p_random = new_miss, new_random
        if done:
            break
    return p_miss, p_random


def golden_max(f: Callable[[float], float], lo: float, hi: float, tol: float,
               log_scale: bool) -> tuple[float, float]:
    """Golden-section search for the maximum of f on [lo, hi] (in log space
    if log_scale); returns (x, f(x)) of the best point evaluated."""
    to = (math.log if log_scale else float)
    back = (math.exp if log_scale else float)
    a, b = to(lo), to(hi)
    g = (math.sqrt(5) - 1) / 2
    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = f(back(c)), f(back(d))
    best = max((fc, c), (fd, d))
    while b - a > tol:
        if fc >= fd:
            b, d, fd = d, c, fc
            c = b - g * (b - a)
            fc = f(back(c))
        else:
            a, c, fc = c, d, fd
            d = a + g * (b - a)
            fd = f(back(d))
        best = max(best, (fc, c), (fd, d))
    return back(best[1]), best[0]


# ---- the two steps -----------------------------------------------------------

def map_step(frames: Sequence[Frame], rig: Rig, model: Model, grid: dict, rd: Readings,
             folds: int, epochs: int = 1, method: str = "fm",
             params: dict[str, float] | None = None) -> np.ndarray:
    """Occupancy r of every element of rd, each on the map built from the
    frames outside its reading's fold with the current model (`epochs`
    passes over them; `params`: further mapper keywords, e.g. the rig's
    [model]). One fold's map at a time: the grid costs what the bridge's does."""
    cur = model.rig(rig)
    fold_of = rd.fold[rd.seg]
    a = np.empty(rd.cell.size, np.float64)
    bar = tqdm(total=len(frames) * folds * epochs, desc="maps", unit="frame", leave=False, disable=None)
    for f in range(folds):
        m = Mapper(rig=cur, method=method, **{**(params or {}), "sigma_m": model.sigma_m}, **grid)
        for _ in range(epochs):
            for i, frame in enumerate(frames):
                if i % folds != f:
                    m.update(frame.pose, frame.ranges_m)
            bar.update(len(frames))
        mine = fold_of == f
        a[mine] = m.logits().ravel()[rd.cell[mine]]
        del m
    bar.close()
    return 1.0 / (1.0 + np.exp(-a))


def nelder_mead(f: Callable[[np.ndarray], float], x0: np.ndarray, step: float,
                tol: float, max_evals: int = 150) -> tuple[np.ndarray, float]:
    """Maximises f from x0 by Nelder-Mead (reflect 1, expand 2, contract
    1/2, shrink 1/2) until the simplex's values agree within tol."""
    pts = [np.asarray(x0, float)] + [x0 + step * e for e in np.eye(len(x0))]
    vals = [f(x) for x in pts]
    evals = len(pts)
    while evals < max_evals:
        order = np.argsort(vals)[::-1]
        pts, vals = [pts[i] for i in order], [vals[i] for i in order]
        if vals[0] - vals[-1] < tol:
            break
        centre = np.mean(pts[:-1], axis=0)
        xr = centre + (centre - pts[-1])
        fr = f(xr)
        evals += 1
        if fr > vals[0]:
            xe = centre + 2 * (centre - pts[-1])
            fe = f(xe)
            evals += 1
            pts[-1], vals[-1] = (xe, fe) if fe > fr else (xr, fr)
        elif fr > vals[-2]:
            pts[-1], vals[-1] = xr, fr
        else:
            xc = centre + 0.5 * (pts[-1] - centre)
            fc = f(xc)
            evals += 1
            if fc > vals[-1]:
                pts[-1], vals[-1] = xc, fc
            else:
                pts = [pts[0]] + [pts[0] + 0.5 * (x - pts[0]) for x in pts[1:]]
                vals = [vals[0]] + [f(x) for x in pts[1:]]
                evals += len(pts) - 1
    best = int(np.argmax(vals))
    return pts[best], vals[best]


def _to_unit(x: float, name: str) -> float:
    """Bounded parameter -> unbounded search coordinate (logit of its place
    in BOUNDS, in log space for LOG_SCALE names)."""
    lo, hi = BOUNDS[name]
    f = (math.log if name in LOG_SCALE else float)
    t = min(max((f(x) - f(lo)) / (f(hi) - f(lo)), 1e-6), 1 - 1e-6)
    return math.log(t / (1 - t))


def _from_unit(u: float, name: str) -> float:
    lo, hi = BOUNDS[name]
    t = 1.0 / (1.0 + math.exp(-u))
    if name in LOG_SCALE:
        return math.exp(math.log(lo) + t * (math.log(hi) - math.log(lo)))
    return lo + t * (hi - lo)


@dataclass(frozen=True)
class _Lobe:
    """One fit: p_hit lobe, failure probabilities, log-likelihood of its readings."""

    p_max: float
    sigma_phi_rad: float
    p_miss: float
    p_random: float
    log_likelihood: float


def _score(rd: Readings, lobe: tuple[np.ndarray, np.ndarray], sigma_m: float, n: int,
           p_miss: float, p_random: float, log_g: np.ndarray | None = None) -> _Lobe:
    """Total log-likelihood with (p_miss, p_random) refitted by EM: the
    profile likelihood of the lobe and sigma_m."""
    log_p = echo_log_likelihood(rd, *lobe, sigma_m, log_g)
    m, r = fit_failures(rd.echo, rd.span_m, log_p, p_miss, p_random)
    ll = float(mixture_log_likelihood(rd, log_p, np.full(n, m), np.full(n, r)).sum())
    return _Lobe(math.nan, math.nan, m, r, ll)


def _fit_lobe(rd: Readings, occ: np.ndarray, start: _Lobe, sigma_m: float, n: int) -> _Lobe:
    """(p_max, sigma_phi) by Nelder-Mead on one set of readings -- they trade
    off along a ridge, so one at a time would stall -- with the failure
    probabilities refitted at each point."""
    sub, sub_occ = rd.truncated(occ, 6 * sigma_m)
    log_g = gauss_log(sub, sigma_m)

    def at(u: np.ndarray) -> _Lobe:
        pm, sp = _from_unit(u[0], "p_max"), _from_unit(u[1], "sigma_phi_rad")
        fit = _score(sub, lobe_terms(sub, sub_occ, pm, sp), sigma_m, n, start.p_miss, start.p_random,
                     log_g)
        return replace(fit, p_max=pm, sigma_phi_rad=sp)
    u = np.array([_to_unit(start.p_max, "p_max"), _to_unit(start.sigma_phi_rad, "sigma_phi_rad")])
    for step in (0.5, 0.1):  # a restart from the first answer: a simplex can stall on a ridge
        u, _ = nelder_mead(lambda u: at(u).log_likelihood, u, step, 1e-3)
    return at(u)


def parameter_step(rd: Readings, occupancy: np.ndarray, model: Model, min_readings: int,
                   min_echoes: int, sweeps: int = 2) -> Model:
    """The model maximising the held-out likelihood on fixed maps. Each
    sweep fits one lobe and failure pair to all readings (the pool), then
    to each sensor with min_readings readings and min_echoes echoes; a
    sensor keeps its own fit if it beats the pool's on its readings by
    more than BIC's price of its four parameters, 2 ln(readings).
    sigma_m (all readings, golden section) before each sweep and after."""
    n = len(model.sensors)
    rd, occupancy = rd.truncated(occupancy, math.inf)
    cur = [_Lobe(s.p_max, s.sigma_phi_rad, s.p_miss, s.p_random, math.nan) for s in model.sensors]
    sigma_m = model.sigma_m
    own = [False] * n
    subsets = {k: (rd.subset(rd.sensor == k), occupancy[np.isin(rd.seg, np.flatnonzero(rd.sensor == k))])
               for k in range(n)}
    eligible = [k for k in range(n) if len(subsets[k][0]) >= min_readings
                and int(subsets[k][0].echo.sum()) >= min_echoes]
    def fit_sigma_and_failures() -> float:
        """sigma_m by golden section over all readings, then the failure
        pairs at it: the pool's jointly, each own-fit sensor's alone."""
        terms = lobe_terms(rd, occupancy, np.array([c.p_max for c in cur]),
                           np.array([c.sigma_phi_rad for c in cur]))
        miss = np.array([c.p_miss for c in cur])
        rnd = np.array([c.p_random for c in cur])
        sm, _ = golden_max(lambda x: float(mixture_log_likelihood(
            rd, echo_log_likelihood(rd, *terms, x), miss, rnd).sum()),
            *BOUNDS["sigma_m"], SIGMA_M_TOL, True)
        log_p = echo_log_likelihood(rd, *terms, sm)
        for ks in [[k for k in range(n) if not own[k]]] + [[k] for k in range(n) if own[k]]:
            if ks:
                keep = np.isin(rd.sensor, ks)
                m, r = fit_failures(rd.echo[keep], rd.span_m[keep], log_p[keep],
                                    cur[ks[0]].p_miss, cur[ks[0]].p_random)
                for k in ks:
                    cur[k] = replace(cur[k], p_miss=m, p_random=r)
        bar.update()
        return sm

    bar = tqdm(total=sweeps * (len(eligible) + 2) + 1, desc="parameters", unit="fit", leave=False,
               disable=None)
    for _ in range(sweeps):
        sigma_m = fit_sigma_and_failures()   # first: the lobe's fit leans on sigma_m
        pooled_start = next((c for c, o in zip(cur, own) if not o), cur[0])
        pool = _fit_lobe(rd, occupancy, pooled_start, sigma_m, n)
        bar.update()
        for k in range(n):
            own[k] = False
            cur[k] = pool
        for k in eligible:
            sub, occ = subsets[k]
            mine = _fit_lobe(sub, occ, pool, sigma_m, n)
            # the pool's own parameters on this sensor's readings: no free parameter
            t_sub, t_occ = sub.truncated(occ, 6 * sigma_m)
            log_p = echo_log_likelihood(t_sub, *lobe_terms(t_sub, t_occ, pool.p_max, pool.sigma_phi_rad),
                                        sigma_m)
            theirs_ll = float(mixture_log_likelihood(t_sub, log_p, np.full(n, pool.p_miss),
                                                     np.full(n, pool.p_random)).sum())
            if mine.log_likelihood - theirs_ll > 2 * math.log(len(sub)):
                own[k], cur[k] = True, mine
            bar.update()
    sigma_m = fit_sigma_and_failures()
    bar.close()
    fits = []
    for k in range(n):
        mine = rd.sensor == k
        fits.append(SensorFit(cur[k].p_max, cur[k].sigma_phi_rad, cur[k].p_miss, cur[k].p_random,
                              int(mine.sum()), int((mine & rd.echo).sum()),
                              (k,) if own[k] else tuple(range(n))))
    return Model(tuple(fits), float(sigma_m))


def held_out_log_likelihood(rd: Readings, occupancy: np.ndarray, model: Model) -> float:
    """Mean log P' per held-out reading under the model."""
    p_max = np.array([s.p_max for s in model.sensors])
    sig = np.array([s.sigma_phi_rad for s in model.sensors])
    miss = np.array([s.p_miss for s in model.sensors])
    rnd = np.array([s.p_random for s in model.sensors])
    log_p = base_log_likelihood(rd, occupancy, p_max, sig, model.sigma_m)
    return float(mixture_log_likelihood(rd, log_p, miss, rnd).mean())


def initial_model(rig: Rig, sigma_m: float) -> Model:
    """The rig's own p_hit (and failure terms where sm_sensor has them;
    otherwise 0.05 and 0.02) as the starting point."""
    return Model(tuple(SensorFit(s.p_max, s.sigma_phi_rad,
                                 max(getattr(s, "p_miss", 0.05), 0.01),
                                 max(getattr(s, "p_random", 0.02), 0.01), 0, 0, (k,))
                       for k, s in enumerate(rig.sensors)), sigma_m)


@dataclass(frozen=True)
class Result:
    model: Model
    log_likelihood: float              # mean held-out log P' per reading of the model
    history: tuple[float, ...]         # the same for each iteration's model
    readings: int
    fitted: bool = True                # False: no fit beat the rig's own model, which is returned


def calibrate(frames: Sequence[Frame], rig: Rig, resolution_m: float = 0.1,
              folds: int = FOLDS, max_iter: int = MAX_ITER, min_gain: float = MIN_GAIN,
              min_readings: int = MIN_READINGS, min_echoes: int = MIN_ECHOES,
              sigma_m: float | None = None, grid: dict | None = None, epochs: int = 1,
              max_cells: int = MAX_CELLS, params: dict[str, float] | None = None,
              report: Callable[[str], None] = print, rig_where: str | None = None) -> Result:
    """Alternates map and parameter steps from the rig's own model until the
    held-out likelihood gains less than min_gain nats per reading; returns
    the best model seen. grid: Mapper keywords (width, height, resolution,
    origin); by default a grid around the log's poses. sigma_m: the start
    (default: the rig's [model], else the mapper's); params: the mapper
    keywords besides sigma_m (default: the rest of the rig's [model]).
    Every value is checked here; rig_where: how messages name the rig
    (default: by its name)."""
    if folds < 2:
        raise CalibrationError("--folds must be at least 2")
    if max_iter < 2:
        # Iteration 1 only scores the start; the first fit is scored in iteration 2.
        raise CalibrationError(f"--max-iter {max_iter}: at least 2 (iteration 1 scores the "
                               "rig's own model, the first fit is made after it)")
    if epochs < 1 or min_readings < 1 or min_echoes < 0:
        raise CalibrationError("--epochs and --min-readings must be at least 1")
    why = resolution_problem(resolution_m)
    if why is not None:
        raise CalibrationError(f"--resolution {why}")
    given_model = rig_model(rig, "fm", rig_where or f"rig {rig.name!r}")
    if sigma_m is None:
        sigma_m = given_model.get("sigma_m", default_params("fm")["sigma_m"])
    else:
        check_params("fm", {"sigma_m": sigma_m}, "--sigma-m")
    params = {k: v for k, v in given_model.items() if k != "sigma_m"} if params is None else params
    given = len(frames)
    frames = distinct(frames)
    if len(frames) < folds:
        raise CalibrationError(f"{len(frames)} frames: too few for {folds} folds")
    if grid is None:
        w, h, origin = route_extent(np.array([f.pose[:2] for f in frames]), rig, resolution_m)
        grid = {"width": w, "height": h, "resolution": resolution_m, "origin": origin}
    # At most two grids live at once (the rasteriser's and one fold's map; map_step): the
    # bridge's 8 bytes a cell, so the bridge's cap.
    why = too_large(grid["width"], grid["height"], grid["resolution"], MAX_MAP_CELLS,
                    hint="give a coarser --resolution")
    if why is not None:
        raise CalibrationError(why)
    model = initial_model(rig, sigma_m)
    geometry = Mapper(rig=rig, **grid)
    check_viewpoints(frames, rig, grid, params, folds)
    # Memory is ~100 bytes per cone cell scored: beyond max_cells, score a sample of the frames
    # (every frame still goes into the maps).
    per_frame = sum(geometry.cone_geometry(frames[0].pose, k)[0].size for k in range(len(rig)))
    stride = max(1, math.ceil(len(frames) * per_frame / max(max_cells, 1)))
    which = scored_frames(len(frames), folds, stride)
    if stride > 1 and len(which) < min_readings:
        # Fewer scored frames than a sensor needs for its own fit: too few to fit even the pool well.
        raise CalibrationError(
            f"--max-cells {max_cells}: scores {len(which)} of {len(frames)} frames, fewer than "
            f"--min-readings {min_readings} per sensor; give at least {min_readings * per_frame}")
    rd, dropped = gather_readings(frames, rig, geometry, folds, which)
    if stride > 1:
        report(f"calibrate: scoring one block of {folds} frames in {stride} (--max-cells {max_cells})")
    if len(rd) == 0:
        raise CalibrationError("no reading's cone falls on the grid")
    if dropped:
        report(f"calibrate: {dropped} readings left out: their cones miss the grid")
    repeats = f" ({given - len(frames)} exact repeats left out)" if given > len(frames) else ""
    report(f"calibrate: {len(frames)} frames{repeats}, {len(rd)} readings ({int(rd.echo.sum())} echoes), "
           f"{folds} folds")
    best: tuple[float, Model] | None = None
    history: list[float] = []
    proposal = model
    for it in range(1, max_iter + 1):
        # Backtracking: a proposal whose maps predict worse is pulled halfway back, twice at most.
        for halving in range(3):
            occ = map_step(frames, rig, proposal, grid, rd, folds, epochs, params=params)
            ll = held_out_log_likelihood(rd, occ, proposal)
            if best is None or ll >= best[0] + min_gain or halving == 2:
                break
            proposal = blend(best[1], proposal, 0.5)
        history.append(ll)
        report(f"iter {it}: held-out log-likelihood {ll:.4f} per reading " + describe(proposal))
        if best is not None and ll < best[0] + min_gain:
            if ll > best[0]:
                best = (ll, proposal)
            break
        best = (ll, proposal)
        if it < max_iter:
            proposal = parameter_step(rd, occ, proposal, min_readings, min_echoes)
    assert best is not None
    counted = tuple(replace(f, readings=int((rd.sensor == k).sum()),
                            echoes=int(((rd.sensor == k) & rd.echo).sum()))
                    for k, f in enumerate(best[1].sensors))
    return Result(replace(best[1], sensors=counted), best[0], tuple(history), len(rd),
                  fitted=best[1] is not model)


def blend(a: Model, b: Model, t: float) -> Model:
    """(1 - t) a + t b, field by field; b's pools."""
    mix = (lambda x, y: (1 - t) * x + t * y)
    return Model(tuple(SensorFit(mix(p.p_max, q.p_max), mix(p.sigma_phi_rad, q.sigma_phi_rad),
                                 mix(p.p_miss, q.p_miss), mix(p.p_random, q.p_random),
                                 q.readings, q.echoes, q.pool) for p, q in zip(a.sensors, b.sensors)),
                 mix(a.sigma_m, b.sigma_m))


def describe(model: Model) -> str:
    def span(name: str) -> str:
        v = [getattr(s, name) for s in model.sensors]
        return f"{min(v):.3g}" if max(v) - min(v) < 5e-4 else f"{min(v):.3g}..{max(v):.3g}"
    return (f"(sigma_m {model.sigma_m:.3g}, p_max {span('p_max')}, sigma_phi {span('sigma_phi_rad')}, "
            f"p_miss {span('p_miss')}, p_random {span('p_random')})")


# ---- the output ------------------------------------------------------------

def rig_toml(rig: Rig, result: Result, source: str) -> str:
    """A rig file with every sensor written out, the fitted fields replaced,
    and sigma_m in [model]."""
    model = result.model
    num = (lambda v: f"{v:.10g}" if "e" not in f"{v:.10g}" else f"{v:.6f}")
    lines = [f"# Calibrated by `python -m sonarbridge calibrate` from {source}:",
             f"# {result.readings} readings, mean held-out log-likelihood {result.log_likelihood:.4f}"
             " per reading (docs/calibration.md).",
             *([] if result.fitted else [f"# {NOT_FITTED}."]),
             f"name = \"{rig.name}-calibrated\"", "",
             "# Forward-model mapper parameters fitted with the sensors (Mapper keywords).",
             "[model]", f"sigma_m = {num(model.sigma_m)}",
             *(f"{k} = {num(v)}" for k, v in rig.model.items() if k != "sigma_m"), ""]
    for k, (s, f) in enumerate(zip(rig.sensors, model.sensors)):
        pool = "own fit" if f.pool == (k,) else "pooled with " + ",".join(map(str, f.pool))
        lines += [f"[[sensor]]  # {k}: {f.readings} readings, {f.echoes} echoes, {pool}",
                  f"x_m = {num(s.x_m)}", f"y_m = {num(s.y_m)}",
                  f"yaw_deg = {num(math.degrees(s.yaw_rad))}", f"cone_deg = {num(math.degrees(s.cone_rad))}",
                  f"z_min_m = {num(s.z_min_m)}", f"z_max_m = {num(s.z_max_m)}",
                  f"p_max = {num(f.p_max)}", f"sigma_phi_rad = {num(f.sigma_phi_rad)}",
                  f"falloff_per_m = {num(s.falloff_per_m)}",
                  f"p_miss = {num(f.p_miss)}", f"p_random = {num(f.p_random)}"]
    return "\n".join(lines) + "\n"


def parse_args(argv: list[str]) -> argparse.Namespace:
    ap = OneLineParser(prog="sonarbridge calibrate", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("log", metavar="LOG", help="a native log (firmware_sim --out, --record, import)")
    ap.add_argument("--rig", help="paper12, pioneer-p3dx or RIG.toml: the log's sensors "
                    "[the rig of its sidecar LOG.meta.json, as --replay]")
    ap.add_argument("-o", "--out", required=True, metavar="CALIBRATED.toml")
    ap.add_argument("--resolution", type=resolution_arg, default=0.1, help="map cell size, metres")
    ap.add_argument("--folds", type=int, default=FOLDS, help="frame i is held out of map i %% folds")
    ap.add_argument("--max-iter", type=int, default=MAX_ITER)
    ap.add_argument("--min-readings", type=int, default=MIN_READINGS,
                    help="readings a sensor needs for its own fit (and --min-echoes echoes)")
    ap.add_argument("--min-echoes", type=int, default=MIN_ECHOES)
    ap.add_argument("--epochs", type=int, default=1, help="passes over the log per map")
    ap.add_argument("--max-cells", type=int, default=MAX_CELLS,
                    help="cone cells scored at most (memory: ~100 bytes each); beyond, a sample of frames")
    ap.add_argument("--sigma-m", type=float, help="starting range noise [the mapper default]")
    ap.add_argument("--traceback", action="store_true", help="show tracebacks (for developers)")
    return ap.parse_args(argv)


def log_rig(log: Path, rig: str | None) -> Rig:
    """--rig, else the rig of the log's sidecar (what ``--replay LOG`` maps
    with); no guess beyond: the calibrated rig keeps this one's geometry."""
    if rig is not None:
        return Rig.named(rig)
    if not log.is_file():       # named as such, not as a missing sidecar
        raise CalibrationError(f"cannot read log {log}: " + ("a folder" if log.is_dir() else "no such file"))
    meta = read_meta(log)
    if meta is None:
        raise CalibrationError(f"log {log}: no --rig and no sidecar {meta_path(log)}: give the log's rig with --rig")
    # The sidecar's forward-model params are what --replay maps with (an
    # import's --rig [model]): the rig's [model] here, the start and kept.
    params = meta.params if meta.method in (None, "fm") else {}
    return Rig(meta.rig.sensors, meta.rig.name, meta.rig.protocols, dict(params))


def check_out(out: Path) -> None:
    """-o must name a rig file: a .toml that is new or a rig already (a
    calibration run again), never a log or a map it would overwrite."""
    if out.suffix != ".toml":
        raise CalibrationError(f"-o {out}: not a .toml name; calibrate writes a rig file")
    if out.exists() and not out.is_dir():
        try:
            Rig.from_toml(out)
        except (*USER_ERRORS, UnicodeDecodeError) as exc:
            raise CalibrationError(f"-o {out}: exists and is no rig file ({one_line(exc)}); "
                                   "not overwritten") from None


def main(argv: list[str] | None = None) -> int:
    args = parse_args(list(sys.argv[1:] if argv is None else argv))
    say = (lambda line: tqdm.write(line, file=sys.stderr))
    try:
        log, out = Path(args.log), Path(args.out)
        check_outputs([(f"-o {out}", out)], file_inputs([
            (f"LOG {log}", log), (f"the sidecar of {log}", meta_path(log)),
            (f"--rig {args.rig}", args.rig)]))
        check_out(out)
        rig = log_rig(log, args.rig)
        frames = load_frames(log, rig, say)
        res = calibrate(frames, rig, args.resolution, args.folds, args.max_iter,
                        min_readings=args.min_readings, min_echoes=args.min_echoes,
                        sigma_m=args.sigma_m, epochs=args.epochs, max_cells=args.max_cells,
                        report=say, rig_where=f"--rig {args.rig}" if args.rig
                        else f"the sidecar {meta_path(log)}")
        write_atomically({out: rig_toml(rig, res, log.name).encode()})
        if not res.fitted:
            say(f"calibrate: warning: {NOT_FITTED}")
        print(f"calibrate: held-out log-likelihood {res.log_likelihood:.4f} per reading "
              f"{describe(res.model)}; wrote {out}", file=sys.stderr)
        return 0
    except USER_ERRORS as exc:
        if args.traceback:
            raise
        print(f"sonarbridge calibrate: {one_line(exc)}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("sonarbridge calibrate: interrupted; nothing written", file=sys.stderr)
        return 130
