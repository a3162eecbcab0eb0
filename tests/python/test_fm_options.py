"""The mapper's options beyond the paper's Algorithm 1 (the motion gate,
failure_vs_evidence) and the refusal of bad ones, each by a property that
holds for a reason outside the code."""
from __future__ import annotations

import math

import numpy as np
import pytest

import sonarbridge as sb

ONE = sb.Rig(sb.Rig.paper12().sensors[:1], "one")


def mapped(rig: sb.Rig, frames, **params) -> np.ndarray:
    m = sb.Mapper(4.0, 4.0, 0.1, (0.0, 0.0), rig, method="fm", **params)
    for pose, ranges in frames:
        m.update(pose, ranges)
    return np.array(m.logits())


def test_standing_still_is_not_new_evidence():
    # Fifty frames from one pose are one frame (the real log's start at rest).
    m = sb.Mapper(4.0, 4.0, 0.1, (0.0, 0.0), ONE, method="fm")
    once = sb.Mapper(4.0, 4.0, 0.1, (0.0, 0.0), ONE, method="fm")
    for _ in range(50):
        m.update((2.0, 2.0, 0.0), [1.2])
    once.update((2.0, 2.0, 0.0), [1.2])
    assert np.array_equal(m.logits(), once.logits())
    assert m.stats.frames == 50 and m.stats.readings == 1 and m.stats.stationary == 49


def test_evidence_responsibility_clears_unexplored_space():
    # A no-echo through a fresh cone has P ~ 1e-40 under the cone model: the
    # exact mixture calls it a dropout and moves nothing; weighed against the
    # map's evidence (none yet) it clears the cone.
    exact = mapped(ONE, [((2.0, 2.0, 0.0), [math.inf])], failure_vs_evidence=0)
    evidence = mapped(ONE, [((2.0, 2.0, 0.0), [math.inf])])
    assert np.abs(exact).max() < 1e-6 and (evidence < -0.5).sum() > 50


@pytest.mark.parametrize("bad", [{"failure_vs_evidence": 2}, {"min_travel_m": -0.1},
                                 {"shadow_logit": 0.0}, {"shadow_logit": math.nan},
                                 {"shadow_free_logit": -1.0}, {"shadow_free_logit": math.nan},
                                 {"min_turn_rad": math.nan}, {"no_echo_clear_m": 0.0},
                                 {"free_max_m": math.nan}])
def test_bad_options_are_refused(bad):
    with pytest.raises(sb.ParameterError):
        sb.Mapper(4.0, 4.0, 0.1, rig=ONE, method="fm", **bad)


# shadow_logit (docs/model.md section 7): an echo does not raise a cell when
# a confident cell later in the cone is nearer to z than it, plus sigma. Checked on one reading
# of a primed map against the exact mixture step (sm_fm_cone_mixture, itself
# checked against Algorithm 1 and central differences in test_gradient.py)
# with the rule applied by brute force, O(N^2), to its ratio.
POSE, Z_WALL = (2.0, 2.0, 0.0), 1.2


def _exact_step(m: sb.Mapper, a: np.ndarray, z: float, shadow: float,
                shadow_free: float = math.inf, prior: float = 0.0) -> np.ndarray:
    cells, dist, p_hit = m.cone_cells(POSE, 0)
    s, p = m.rig.sensors[0], m.params
    _, ratio = sb.cone_mixture(a[cells], p_hit, dist, z, z_min=s.z_min_m, z_max=s.z_max_m,
                               sigma=p["sigma_m"], p_miss=s.p_miss, p_random=s.p_random)
    ahead, off = a[cells], np.abs(np.float32(z) - dist)
    sigma = np.float32(p["sigma_m"])
    behind = np.float32(0.75) * sigma
    for n in range(len(cells)):  # a confident cell behind n, nearer to z (by sigma's grace)
        if ratio[n] > 0 and any(off[w] < off[n] + sigma and
                                (ahead[w] >= shadow or  # a free n: a fairly sure w 0.75 sigma on
                                 ahead[n] < prior and ahead[w] >= shadow_free
                                 and dist[w] >= dist[n] + behind)
                                for w in range(n + 1, len(cells))):
            ratio[n] = 0.0
    step = np.clip(ratio, -p["grad_max"], p["grad_max"]).astype(np.float32)
    out = a.copy()
    out[cells] = np.clip(a[cells] + np.float32(p["learning_rate"]) * step,
                         -p["logit_max"], p["logit_max"])
    return out


def _one_reading(a: np.ndarray, z: float, **params) -> tuple[sb.Mapper, np.ndarray]:
    # Each rule alone unless a test names both: shadow_free_logit is on by default.
    m = sb.Mapper(4.0, 4.0, 0.1, (0.0, 0.0), ONE, method="fm",
                  **{"failure_vs_evidence": 0, "shadow_free_logit": math.inf, **params})
    m._cells[:] = a.reshape(m.shape)  # the map under test, written into the C buffer
    m.update(POSE, [z])
    return m, np.array(m.logits()).ravel()


def _primed(seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Random free logits in [-4, -2], unknown ones in [-1, 1] within
    0.05-0.12 m in front of a saturated jamb (logit 6: the cell nearest the
    beam's axis at Z_WALL, the rest of that arc free, so it explains its
    echo only with p_hit < 1, as a doorway's jamb)."""
    m = sb.Mapper(4.0, 4.0, 0.1, (0.0, 0.0), ONE, method="fm")
    cells, dist, p_hit = m.cone_cells(POSE, 0)
    rng = np.random.default_rng(seed)
    a = rng.uniform(-4, -2, m.shape[0] * m.shape[1]).astype(np.float32)
    band = cells[(dist > Z_WALL - 0.12) & (dist < Z_WALL - 0.05)]
    a[band] = rng.uniform(-1, 1, band.size)
    arc = np.abs(dist - Z_WALL) < 0.05
    wall = cells[arc][np.argmax(p_hit[arc])]
    a[wall] = 6.0
    return a, wall


@pytest.mark.parametrize("seed", range(5))
def test_shadow_without_confident_cells_is_the_exact_step(seed):
    a, wall = _primed(seed)
    a[wall] = 3.5   # no cell at the threshold
    m, got = _one_reading(a, Z_WALL - 0.03, shadow_logit=4.0)
    assert np.allclose(got, _exact_step(m, a, Z_WALL - 0.03, math.inf), rtol=0, atol=1e-5)


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("dz", [-0.1, -0.06, -0.03, 0.0, 0.02, 0.04, 0.1])
def test_shadow_is_the_rule_on_a_saturated_wall(seed, dz):
    a, _ = _primed(seed)
    m, got = _one_reading(a, Z_WALL + dz, shadow_logit=4.0)
    assert np.allclose(got, _exact_step(m, a, Z_WALL + dz, 4.0), rtol=0, atol=1e-5)


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("dz", [-0.03, 0.0])
def test_shadow_keeps_the_cells_in_front_of_a_jamb_from_its_echo(seed, dz):
    # The exact step raises unknown cells a cell in front of the jamb on its
    # own echo (docs/model.md section 7's z*); the rule raises none that lie
    # farther from z than the jamb.
    a, _ = _primed(seed)
    z = Z_WALL + dz
    m, got = _one_reading(a, z, shadow_logit=4.0)
    _, exact = _one_reading(a, z, shadow_logit=math.inf)
    cells, dist, _ = m.cone_cells(POSE, 0)
    front = cells[(dist < Z_WALL - 0.05) & (np.abs(z - dist) > abs(z - Z_WALL) + 0.01)]
    assert (exact[front] > a[front]).any() and not (got[front] > a[front]).any()


def test_shadow_leaves_an_unseen_wall_to_be_learnt():
    # A fresh map has no confident cell: the echo raises its arc as without
    # the rule, bit for bit (evidence weighting on, so a fresh cone counts).
    fresh = np.zeros(40 * 40, np.float32)
    _, got = _one_reading(fresh, 0.6, shadow_logit=4.0, failure_vs_evidence=1)
    _, exact = _one_reading(fresh, 0.6, shadow_logit=math.inf, failure_vs_evidence=1)
    m = sb.Mapper(4.0, 4.0, 0.1, (0.0, 0.0), ONE, method="fm")
    cells, dist, _ = m.cone_cells(POSE, 0)
    assert np.array_equal(got, exact) and (got[cells[np.abs(dist - 0.6) < 0.03]] > 0.0).all()


# shadow_free_logit (docs/model.md section 7): for cells the map holds free
# (below the prior), a second owner threshold, if the owner lies 0.75 sigma
# or more farther along the beam; checked the same way, and cells at or
# above the prior, or beside the owner, keep the exact step.
def _jamb(seed: int, logit: float) -> tuple[np.ndarray, float]:
    """_primed's map with its jamb at `logit` (seen a few times, below
    shadow_logit) and unknown cells 0.05-0.2 m in front of it; the jamb's
    distance."""
    a, wall = _primed(seed)
    m = sb.Mapper(4.0, 4.0, 0.1, (0.0, 0.0), ONE, method="fm")
    cells, dist, _ = m.cone_cells(POSE, 0)
    d_wall = float(dist[cells == wall][0])
    band = cells[(dist > d_wall - 0.2) & (dist < d_wall - 0.05)]
    a[band] = np.random.default_rng(seed + 100).uniform(-1, 1, band.size)
    a[wall] = logit
    return a, d_wall


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("dz", [-0.1, -0.06, -0.03, 0.0, 0.04, 0.1])
def test_shadow_free_is_the_rule_on_a_jamb(seed, dz):
    a, d_wall = _jamb(seed, 4.5)
    m, got = _one_reading(a, d_wall + dz, shadow_free_logit=4.0)
    assert np.allclose(got, _exact_step(m, a, d_wall + dz, 6.0, 4.0), rtol=0, atol=1e-5)


def test_shadow_free_keeps_free_cells_in_front_free_and_spares_the_rest():
    # On echoes 0.09-0.12 m in front of a jamb at 4.5 the exact step raises
    # cells 0.1 m or more in front of it, below the prior and above it;
    # with the rule at 4 none below is raised, and those above move as
    # without the rule.
    raised_free = raised_rest = 0
    for seed in range(5):
        a, d_wall = _jamb(seed, 4.5)
        for z in (d_wall - 0.12, d_wall - 0.09):
            m, got = _one_reading(a, z, shadow_free_logit=4.0)
            _, exact = _one_reading(a, z, shadow_free_logit=math.inf)
            cells, dist, _ = m.cone_cells(POSE, 0)
            front = cells[dist < d_wall - 0.1]
            free, rest = front[a[front] < 0.0], front[a[front] >= 0.0]
            assert not (got[free] > a[free]).any() and np.array_equal(got[rest], exact[rest])
            raised_free += int((exact[free] > a[free]).sum())
            raised_rest += int((exact[rest] > a[rest]).sum())
    assert raised_free > 5 and raised_rest > 5


@pytest.mark.parametrize("seed", range(5))
def test_shadow_free_spares_the_cells_beside_its_owner(seed):
    # Free cells less than 0.75 sigma nearer than the jamb (its arc, a
    # wall being learnt) move as without the rule.
    a, d_wall = _jamb(seed, 4.5)
    m, got = _one_reading(a, d_wall - 0.03, shadow_free_logit=4.0)
    _, exact = _one_reading(a, d_wall - 0.03, shadow_free_logit=math.inf)
    cells, dist, _ = m.cone_cells(POSE, 0)
    beside = cells[(dist > d_wall - 0.08) & (dist <= d_wall)]
    assert beside.size and np.array_equal(got[beside], exact[beside])


@pytest.mark.parametrize("seed", range(3))
def test_shadow_free_below_its_threshold_is_the_default_step(seed):
    a, d_wall = _jamb(seed, 3.5)
    _, got = _one_reading(a, d_wall - 0.03, shadow_free_logit=4.0)
    _, default = _one_reading(a, d_wall - 0.03)
    assert np.array_equal(got, default)


def test_shadow_free_leaves_an_unseen_wall_to_be_learnt():
    fresh = np.zeros(40 * 40, np.float32)  # at the prior: nothing is held free
    _, got = _one_reading(fresh, 0.6, shadow_free_logit=1.0, failure_vs_evidence=1)
    _, exact = _one_reading(fresh, 0.6, shadow_free_logit=math.inf, failure_vs_evidence=1)
    assert np.array_equal(got, exact)


# failure_vs_evidence (docs/model.md section 2): the mixture weight of a reading
# is taken from the cone's P with each cell's blocking cut to its evidence above
# the prior, max(0, r - r0) / (1 - r0), while echoes are explained by the full r.
# Checked on one reading against that definition written out in float64 (no
# window, no flush, no logs), times the bare model's ratio (sm_fm_cone_mixture
# with no failure terms, checked against Algorithm 1 in test_gradient.py).
def _evidence_step(m: sb.Mapper, a: np.ndarray, z: float,
                   pose: tuple[float, float, float] = POSE) -> tuple[np.ndarray, float]:
    cells, dist, p_hit = m.cone_cells(pose, 0)
    s, p = m.rig.sensors[0], m.params
    echo = z < s.z_max_m
    _, base = sb.cone_mixture(a[cells], p_hit, dist, z if echo else math.inf, z_min=s.z_min_m,
                              z_max=s.z_max_m, sigma=p["sigma_m"])
    r = 1.0 / (1.0 + np.exp(-a[cells].astype(np.float64)))
    r0 = 1.0 / (1.0 + math.exp(-p["prior_logit"]))
    ph, d = p_hit.astype(np.float64), dist.astype(np.float64)
    sigma = float(np.float32(p["sigma_m"]))
    u = np.concatenate(([1.0], np.cumprod(1.0 - ph * np.maximum(0.0, r - r0) / (1.0 - r0))))
    if echo:
        g = np.exp(-(z - d) ** 2 / (2 * sigma ** 2)) / math.sqrt(2 * math.pi * sigma ** 2)
        evidence, c = float(np.sum(u[:-1] * ph * r * g)), s.p_random / (s.z_max_m - s.z_min_m)
    else:
        evidence, c = float(u[-1]), s.p_miss
    w = 1.0 - s.p_miss - s.p_random
    lam = w * evidence / (c + w * evidence)
    step = np.clip(lam * base, -p["grad_max"], p["grad_max"])
    out = a.astype(np.float64)
    out[cells] = np.clip(a[cells] + p["learning_rate"] * step, -p["logit_max"], p["logit_max"])
    return out, lam


@pytest.mark.parametrize("prior", [0.0, -0.4])
@pytest.mark.parametrize("seed", range(4))
def test_evidence_weight_is_its_definition(seed, prior):
    rng = np.random.default_rng(seed)
    m0 = sb.Mapper(4.0, 4.0, 0.1, (0.0, 0.0), ONE, method="fm")
    lams = []
    for z in (0.45, 1.2, 1.9, 2.6, math.inf):
        # Mostly free or unknown cells, a few fairly sure ones anywhere: the
        # weight then lands between 0 and 1, where a wrong one shows.
        a = rng.uniform(-3.0, 0.5, m0.shape[0] * m0.shape[1]).astype(np.float32)
        a[rng.random(a.size) < 0.03] = rng.uniform(1.0, 6.0)
        m, got = _one_reading(a, z, failure_vs_evidence=1, shadow_logit=math.inf,
                              prior_logit=prior)
        want, lam = _evidence_step(m, a, z)
        lams.append(lam)
        assert np.allclose(got, want, rtol=0, atol=1e-5), (z, lam, np.abs(got - want).max())
    assert any(0.05 < lam < 0.95 for lam in lams), lams   # else the weight is not tested


@pytest.mark.parametrize("z", [2.6, math.inf])
def test_evidence_weight_on_a_fresh_cone(z):
    # The whole 3 m cone, cells at the prior in front: the cone model's U
    # falls below 1e-30 within 2 m, so its passes stop there and its ratio
    # takes the log-domain path, whose sigmoids the evidence pass reads for
    # the cells beyond. The evidence is set to land the weight between 0
    # and 1: for the echo, cells about z held free; for the no-echo, a few
    # cells above the prior in the way, 2.5 m out.
    pose = (1.0, 4.0, 0.0)
    m = sb.Mapper(8.0, 8.0, 0.1, (0.0, 0.0), ONE, method="fm", failure_vs_evidence=1,
                  shadow_logit=math.inf, shadow_free_logit=math.inf)
    cells, dist, p_hit = m.cone_cells(pose, 0)
    u = np.cumprod(1.0 - 0.5 * p_hit.astype(np.float64))
    assert dist[np.argmax(u < 1e-30)] < 2.0 and u[-1] < 1e-30
    a = np.zeros(m.shape[0] * m.shape[1], dtype=np.float32)
    if z < math.inf:
        a[cells[np.abs(dist - z) < 0.6]] = -8.0
    else:
        a[cells[(dist > 2.5) & (dist < 2.6)][::6]] = 1.0
    m._cells[:] = a.reshape(m.shape)
    m.update(pose, [z])
    got = np.array(m.logits()).ravel()
    want, lam = _evidence_step(m, a, z, pose)
    assert 0.05 < lam < 0.95, lam
    assert np.allclose(got, want, rtol=0, atol=1e-5), np.abs(got - want).max()


@pytest.mark.parametrize("z", [1.0, 1.5, 2.0])
def test_evidence_weight_past_where_the_passes_stop(z):
    # A linear-path echo whose cone passes stop within 0.2 m past z: the
    # cells beyond, at a prior of logit 3, block the cone model's beam
    # (U < 1e-30) but not the evidence's, so 13-45 % of the evidence
    # comes from cells the passes never reached, whose sigmoids the
    # evidence pass takes afresh (fm.c: evidence_log_p's `i < live`).
    # p_random 0.98 keeps the weight below 1, where that share shows.
    pose = (1.0, 4.0, 0.0)
    rig = ONE.with_sensors(p_random=0.98, p_miss=0.01)
    m = sb.Mapper(8.0, 8.0, 0.05, (0.0, 0.0), rig, method="fm", failure_vs_evidence=1,
                  shadow_logit=math.inf, shadow_free_logit=math.inf, prior_logit=3.0)
    cells, dist, p_hit = m.cone_cells(pose, 0)
    a = np.full(m.shape[0] * m.shape[1], 3.0, np.float32)
    a[cells[dist < z - 0.03]] = -8.0
    r = 1.0 / (1.0 + np.exp(-a[cells].astype(np.float64)))
    stop = dist[np.argmax(np.cumprod(1.0 - p_hit * r) < 1e-30)]
    assert z < stop < z + 0.2
    m._cells[:] = a.reshape(m.shape)
    m.update(pose, [z])
    want, lam = _evidence_step(m, a, z, pose)
    assert 0.05 < lam < 0.95, lam
    assert np.allclose(np.array(m.logits()).ravel(), want, rtol=0, atol=1e-5)


def test_evidence_weight_with_a_tiny_failure_probability():
    # p_miss 1e-30 is legal: a no-echo whose evidence P is ~1e-31 then still
    # has a weight of a few per cent, which a flush of the beam's U at 1e-30
    # set to 0 (found in review: no step where the definition gives 0.65).
    rig = ONE.with_sensors(p_miss=1e-30, p_max=1.0)
    m = sb.Mapper(4.0, 4.0, 0.1, (0.0, 0.0), rig, method="fm", failure_vs_evidence=1,
                  shadow_logit=math.inf, shadow_free_logit=math.inf, prior_logit=-8.0)
    cells, dist, _ = m.cone_cells(POSE, 0)
    a = np.full(m.shape[0] * m.shape[1], -8.0, np.float32)
    a[cells[(dist > 0.8) & (dist < 1.12)]] = 3.0   # the evidence P then ~1e-31
    m._cells[:] = a.reshape(m.shape)
    m.update(POSE, [math.inf])
    want, lam = _evidence_step(m, a, math.inf)
    assert 0.01 < lam < 0.99, lam
    assert np.allclose(np.array(m.logits()).ravel(), want, rtol=0, atol=1e-4)
