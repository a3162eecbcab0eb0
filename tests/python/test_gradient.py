"""sm_fm_cone_gradient against eqs. 9-12, central differences in float64
and the paper's Algorithm 1, over Hypothesis-generated cones."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import sonarbridge as sb
from reference import algorithm1, likelihood_eqs, log_likelihood_eqs, log_mixture

Z_MAX, DELTA = 3.0, 0.05
f32 = st.floats(width=32, allow_nan=False, allow_infinity=False)


@st.composite
def cones(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    n = draw(st.integers(1, 120))
    a = np.array(draw(st.lists(st.floats(-8, 8, width=32), min_size=n, max_size=n)), np.float32)
    p = np.array(draw(st.lists(st.floats(0, 1, width=32), min_size=n, max_size=n)), np.float32)
    steps = draw(st.lists(st.floats(0, 0.125, width=32), min_size=n, max_size=n))
    d = np.cumsum(np.array(steps, np.float64)).astype(np.float32)
    kind = draw(st.sampled_from(["echo", "at_zmax", "inf"]))
    if kind == "echo":
        z = float(d[draw(st.integers(0, n - 1))]) + draw(st.floats(-0.1, 0.1))
        z = min(max(z, 0.0), Z_MAX * 0.999)
    else:
        z = Z_MAX if kind == "at_zmax" else math.inf
    return a, p, d, z


def rel_err(x: np.ndarray, ref: np.ndarray, P: float) -> float:
    """Worst error relative to the gradient's largest entry, or to 1e-3 P
    when every entry is smaller: float32 resolves dP/da only to about
    1e-7 P, since it comes from differences (g_i - T_i+1) of terms of P.
    Below 1e-30 float32 has no digits left (denormals): that range is
    sm_fm_cone_ratio's, tested below."""
    scale = max(float(np.max(np.abs(ref))), 1e-3 * P, 1e-30)
    err = float(np.max(np.abs(x - ref)))
    return err / scale if scale > 0 else err


@settings(max_examples=200, deadline=None)
@given(cones())
def test_likelihood_matches_eqs_9_to_12(cone):
    a, p, d, z = cone
    P, _ = sb.cone_gradient(a, p, d, z, z_max=Z_MAX, sigma=DELTA)
    ref = likelihood_eqs(a.astype(np.float64), p, d.astype(np.float64), z, Z_MAX, DELTA)
    if ref < 1e-25:
        assert P < 1e-20
    else:
        assert abs(P - ref) <= 1e-4 * ref


@settings(max_examples=200, deadline=None)
@given(cones())
def test_gradient_matches_finite_differences(cone):
    a, p, d, z = cone
    P, grad = sb.cone_gradient(a, p, d, z, z_max=Z_MAX, sigma=DELTA)
    a64, d64 = a.astype(np.float64), d.astype(np.float64)
    h = 1e-6
    fd = np.empty(a.size)
    for i in range(a.size):
        hi, lo = a64.copy(), a64.copy()
        hi[i] += h
        lo[i] -= h
        fd[i] = (likelihood_eqs(hi, p, d64, z, Z_MAX, DELTA) -
                 likelihood_eqs(lo, p, d64, z, Z_MAX, DELTA)) / (2 * h)
    assert rel_err(grad.astype(np.float64), fd, P) <= 1e-4


@settings(max_examples=200, deadline=None)
@given(cones())
def test_gradient_matches_algorithm_1(cone):
    a, p, d, z = cone
    P, grad = sb.cone_gradient(a, p, d, z, z_max=Z_MAX, sigma=DELTA)
    P_ref, g_ref = algorithm1(a.astype(np.float64), p.astype(np.float64),
                              d.astype(np.float64), z, Z_MAX, DELTA)
    if P_ref > 1e-25:
        assert abs(P - P_ref) <= 1e-4 * P_ref
    assert rel_err(grad.astype(np.float64), g_ref, P_ref) <= 1e-4


def test_algorithm1_typo_matters():
    """Eq. 12 has 2 delta^2; Algorithm 1 prints delta^2. Ours follows eq. 12,
    so a reading 1.5 delta from the only cell must give exp(-1.125)."""
    a, p, d = np.array([9.0], np.float32), np.array([1.0], np.float32), np.array([1.0], np.float32)
    z = 1.0 + 1.5 * DELTA
    P, _ = sb.cone_gradient(a, p, d, z, z_max=Z_MAX, sigma=DELTA)
    r = 1 / (1 + math.exp(-9.0))
    expect = r / math.sqrt(2 * math.pi * DELTA ** 2) * math.exp(-1.125)
    assert P == pytest.approx(expect, rel=1e-5)


@pytest.mark.parametrize("bad", [
    dict(z=float("nan")), dict(z=-1.0), dict(sigma=0.0), dict(sigma=float("nan")),
    dict(z_max=0.0), dict(p_hit=[1.5, 0.5]), dict(logits=[float("inf"), 0.0]),
    dict(dist_m=[0.1, float("nan")]),
])
def test_cone_gradient_rejects_bad_input(bad):
    args = dict(logits=[0.0, 1.0], p_hit=[0.5, 0.5], dist_m=[0.5, 1.0], z=0.7,
                z_max=Z_MAX, sigma=DELTA)
    args.update(bad)
    with pytest.raises(sb.SonarmapError):
        sb.cone_gradient(**args)


def test_empty_cone():
    P, g = sb.cone_gradient([], [], [], 1.0, z_max=Z_MAX, sigma=DELTA)
    assert P == 0.0 and g.size == 0
    P, g = sb.cone_gradient([], [], [], math.inf, z_max=Z_MAX, sigma=DELTA)
    assert P == 1.0


@st.composite
def long_cones(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Cones long and opaque enough that P drops far below FLT_MIN."""
    n = draw(st.integers(150, 700))
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
    a = rng.uniform(-1.0, 4.0, n).astype(np.float32)
    p = rng.uniform(0.3, 1.0, n).astype(np.float32)
    d = np.sort(rng.uniform(0.0, Z_MAX, n)).astype(np.float32)
    z = draw(st.sampled_from([math.inf, Z_MAX, float(d[-1]) - 0.01, float(d[n // 2])]))
    return a, p, d, z


@settings(max_examples=150, deadline=None)
@given(st.one_of(cones(), long_cones()))
def test_ratio_matches_reference_even_when_P_underflows(cone):
    """(1/P) dP/da and log P from sm_fm_cone_ratio against Algorithm 1 in
    float64 (which holds P down to 1e-308), including cones where float32's
    P is 0."""
    a, p, d, z = cone
    log_p, ratio = sb.cone_ratio(a, p, d, z, z_max=Z_MAX, sigma=DELTA)
    P_ref, g_ref = algorithm1(a.astype(np.float64), p.astype(np.float64),
                              d.astype(np.float64), z, Z_MAX, DELTA)
    if P_ref == 0.0:
        assert log_p == -math.inf and not ratio.any()
        return
    assert P_ref > 1e-300
    assert log_p == pytest.approx(math.log(P_ref), abs=1e-3 + 1e-4 * abs(math.log(P_ref)))
    ref = g_ref / P_ref
    scale = max(float(np.max(np.abs(ref))), 1e-3)
    assert float(np.max(np.abs(ratio - ref))) / scale <= 1e-3


def test_no_echo_through_an_unexplored_cone_is_not_lost():
    """700 cells at p 0.5 and p_hit 0.9: P = 0.55^700 = 1e-182, zero in
    float32; the update direction is still exact: -p r s / (1 - q)."""
    n = 700
    a, p = np.zeros(n, np.float32), np.full(n, 0.9, np.float32)
    d = np.linspace(0.05, 2.95, n).astype(np.float32)
    P, _ = sb.cone_gradient(a, p, d, math.inf, z_max=Z_MAX, sigma=DELTA)
    assert P < 1e-40  # underflowed: 0 or a denormal
    log_p, ratio = sb.cone_ratio(a, p, d, math.inf, z_max=Z_MAX, sigma=DELTA)
    assert log_p == pytest.approx(n * math.log(1 - 0.45), rel=1e-4)
    assert np.allclose(ratio, -0.9 * 0.25 / 0.55, rtol=1e-4)


Z_MIN = 0.1


@st.composite
def mixtures(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float, float]:
    """A cone (short, or long enough that P underflows float32) and failure
    weights; a third of them with the failure term near w P, so that the
    responsibility w P / P' is neither 0 nor 1 even where P < 1e-20."""
    a, p, d, z = draw(st.one_of(cones(), long_cones()))
    z = max(z, Z_MIN)
    p_miss = draw(st.floats(0.0, 0.5, width=32))
    p_random = draw(st.floats(0.0, 0.25, width=32))
    if draw(st.booleans()):
        log_p = log_likelihood_eqs(a, p, d, z, Z_MAX, DELTA)
        c = math.exp(log_p + draw(st.floats(-3.0, 3.0))) if log_p > -80 else 0.0
        # Capped below 1: the library refuses p_miss + p_random >= 1.
        p_miss, p_random = (min(c, 0.9), 0.0) if z >= Z_MAX else (0.0, min(c * (Z_MAX - Z_MIN), 0.9))
        p_miss, p_random = float(np.float32(p_miss)), float(np.float32(p_random))
    return a, p, d, z, p_miss, p_random


def fd_log_mixture(a, p, d, z, p_miss, p_random, h=1e-6) -> np.ndarray:
    a64, d64 = a.astype(np.float64), d.astype(np.float64)
    out = np.empty(a.size)
    for i in range(a.size):
        hi, lo = a64.copy(), a64.copy()
        hi[i] += h
        lo[i] -= h
        out[i] = (log_mixture(hi, p, d64, z, Z_MIN, Z_MAX, DELTA, p_miss, p_random) -
                  log_mixture(lo, p, d64, z, Z_MIN, Z_MAX, DELTA, p_miss, p_random)) / (2 * h)
    return out


@settings(max_examples=80, deadline=None)
@given(mixtures())
def test_mixture_matches_float64_reference(cone):
    """log P' and d log P'/da of sm_fm_cone_mixture against the mixture
    written out in float64 logs and its central differences."""
    a, p, d, z, p_miss, p_random = cone
    log_p, ratio = sb.cone_mixture(a, p, d, z, z_min=Z_MIN, z_max=Z_MAX, sigma=DELTA,
                                   p_miss=p_miss, p_random=p_random)
    ref = log_mixture(a.astype(np.float64), p, d.astype(np.float64), z, Z_MIN, Z_MAX, DELTA,
                      p_miss, p_random)
    if ref == -math.inf:
        assert log_p == -math.inf and not ratio.any()
        return
    assert log_p == pytest.approx(ref, abs=1e-3 + 1e-4 * abs(ref))
    fd = fd_log_mixture(a, p, d, z, p_miss, p_random)
    scale = max(float(np.max(np.abs(fd))), 1e-3)
    assert float(np.max(np.abs(ratio - fd))) / scale <= 1e-3


def test_mixture_without_failures_is_the_base_model():
    rng = np.random.default_rng(3)
    a = rng.uniform(-4, 4, 50).astype(np.float32)
    p = rng.uniform(0, 1, 50).astype(np.float32)
    d = np.sort(rng.uniform(0, 3, 50)).astype(np.float32)
    for z in (1.3, math.inf):
        assert np.array_equal(sb.cone_mixture(a, p, d, z, p_miss=0.0, p_random=0.0)[1],
                              sb.cone_ratio(a, p, d, z)[1])


def test_dropout_explains_a_no_echo_through_a_confident_wall():
    """Ten wall cells at logit 3, p_hit 0.6: P(no echo) = (1 - 0.6 r)^10 =
    3.7e-4. With p_miss 0.1 the step on the wall shrinks by w P / P'."""
    a, p, d = np.full(10, 3.0, np.float32), np.full(10, 0.6, np.float32), np.linspace(1, 1.1, 10)
    r = 1 / (1 + math.exp(-3.0))
    P = (1 - 0.6 * r) ** 10
    _, base = sb.cone_ratio(a, p, d, math.inf)
    _, mixed = sb.cone_mixture(a, p, d, math.inf, p_miss=0.1, p_random=0.02)
    lam = 0.88 * P / (0.1 + 0.88 * P)
    assert np.allclose(mixed, lam * base, rtol=1e-4) and lam < 0.004


@pytest.mark.parametrize("bad", [dict(p_miss=-0.1), dict(p_miss=1.0), dict(p_random=-1e-3),
                                 dict(p_miss=0.5, p_random=0.5), dict(p_miss=math.nan),
                                 dict(z_min=3.0), dict(z_min=-0.1)])
def test_mixture_rejects_bad_failure_terms(bad):
    with pytest.raises(sb.SonarmapError):
        sb.cone_mixture([0.0], [0.5], [1.0], 1.0, **bad)


def _near_cell_credit(p_wall: float, gap_m: float, z: float, sigma: float) -> float:
    """The library's (1/P) dP/da of a free-ish cell (logit -1) lying gap_m
    in front of a wall the map holds (logit 6), one beam, echo at z."""
    d = np.array([1.0, 1.0 + gap_m], np.float32)
    _, ratio = sb.cone_ratio(np.array([-1.0, 6.0], np.float32), np.array([0.55, p_wall], np.float32),
                             d, z, Z_MAX, sigma)
    return float(ratio[0])


@pytest.mark.parametrize("p_wall,gap_m", [(0.59, 0.07), (0.59, 0.1), (0.8, 0.07), (0.8, 0.1)])
def test_an_echo_credits_the_cell_in_front_of_a_wall_up_to_the_closed_form_range(p_wall, gap_m):
    """docs/model.md, Doorways. With the near cell first, eq. 12 is
    P = q_n g_n + (1 - q_n) q_w g_w, so dP/dr_n = p_n (g_n - q_w g_w): an
    echo raises the near cell iff g_n > q_w g_w, i.e. iff
    z < z* = d_w + (2 sigma^2 ln(1 / q_w) - gap^2) / (2 gap)."""
    sigma, d_wall = 0.12, 1.0 + gap_m
    q_wall = p_wall / (1.0 + math.exp(-6.0))
    z_star = d_wall + (2 * sigma ** 2 * math.log(1 / q_wall) - gap_m ** 2) / (2 * gap_m)
    assert _near_cell_credit(p_wall, gap_m, z_star - 0.002, sigma) > 0
    assert _near_cell_credit(p_wall, gap_m, z_star + 0.002, sigma) < 0
