"""Surfaces at a slant (src/incidence.c, docs/model.md section 3): the
map-estimated surface normal against the geometry of walls drawn at known
angles, the p_hit factors against the incidence worked out by hand, and the
forward-model step with the factors on against central differences of the
failure mixture written out in float64 (the factors held constant)."""
from __future__ import annotations

import math

import numpy as np
import pytest

import sonarbridge as sb
from sonarbridge._sonarmap import ffi, lib
from sonarbridge.errors import SonarmapError
from reference import log_mixture

RES = 0.1
FLOOR, RAMP_RAD = 0.1, math.radians(10.0)   # the documented factor shape


def grid_mapper(size_m: float = 6.0, rig: sb.Rig | None = None, **params: float) -> sb.Mapper:
    return sb.Mapper(size_m, size_m, RES, (0.0, 0.0), rig, **params)


def draw_line(m: sb.Mapper, x0: float, y0: float, angle_rad: float, half_m: float,
              logit: float = 4.0, thick: int = 1) -> None:
    """Every cell a straight segment through (x0, y0) passes, `thick` cells
    across (written into the grid the mapper maps)."""
    rows, cols = m.shape
    for t in np.arange(-half_m, half_m, RES / 20):
        x, y = x0 + t * math.cos(angle_rad), y0 + t * math.sin(angle_rad)
        for k in range(thick):
            xs, ys = x - k * RES * math.sin(angle_rad), y + k * RES * math.cos(angle_rad)
            r, c = int(ys / RES), int(xs / RES)
            if 0 <= r < rows and 0 <= c < cols:
                m._cells[r, c] = logit


def normal(m: sb.Mapper, cell: int, prior: float = 0.0) -> tuple[float, float, float]:
    nx, ny, lin = (ffi.new("float *") for _ in range(3))
    assert lib.sm_surface_normal(ffi.addressof(m._m, "grid"), cell, prior, nx, ny, lin) == 0
    return nx[0], ny[0], lin[0]


def centre_cell(m: sb.Mapper, x: float, y: float) -> int:
    return int(y / RES) * m.shape[1] + int(x / RES)


@pytest.mark.parametrize("deg", [0, 7.5, 15, 22.5, 30, 45, 60, 67.5, 80, 90, 112.5, 135, 170])
@pytest.mark.parametrize("thick", [1, 2])
def test_normal_of_a_wall_at_a_known_angle(deg, thick):
    """One- and two-cell walls (no occupancy gradient across a one-cell
    wall): the normal is the line's perpendicular within 3 degrees (an
    11-cell window of a rasterised line), the window is a line."""
    m = grid_mapper()
    a = math.radians(deg)
    draw_line(m, 3.02, 3.03, a, 2.5, thick=thick)
    nx, ny, lin = normal(m, centre_cell(m, 3.02, 3.03))
    assert math.hypot(nx, ny) == pytest.approx(1.0, abs=1e-5)
    off_perp = math.degrees(math.acos(min(1.0, abs(nx * -math.sin(a) + ny * math.cos(a)))))
    assert off_perp < 3.0
    assert lin > 0.9


def test_corner_post_and_lone_cell_are_not_lines():
    m = grid_mapper()
    draw_line(m, 3.0, 3.05, 0.0, 0.55)                 # an L whose corner is at (2.45, 3.05)
    draw_line(m, 2.45, 3.0, math.pi / 2, 0.55)
    corner = centre_cell(m, 2.47, 3.07)
    assert m._cells.ravel()[corner] > 0
    assert normal(m, corner)[2] <= 0.6                  # corners echo from any side
    m.reset()
    m._cells[28:33, 28:33] = 4.0                        # a 0.5 m post
    assert normal(m, 30 * m.shape[1] + 30)[2] < 0.05
    m.reset()
    m._cells[30, 30] = 9.0                              # one cell: under 1.5 cells of evidence
    assert normal(m, 30 * m.shape[1] + 30) == (0.0, 0.0, 0.0)


def test_empty_degenerate_and_extreme_windows_are_finite():
    """No NaN from an empty window, the grid's corner, a 1 x 1 grid, the
    logit clamp, a prior above the cells or a free map."""
    for m, cells in ((grid_mapper(), None), (sb.Mapper(0.1, 0.1, RES), None)):
        for fill in (0.0, 9.0, -9.0):
            m._cells[:] = fill
            n = m._cells.size
            for c in {0, n - 1, n // 2}:
                for prior in (0.0, 3.0, -3.0):
                    v = normal(m, c, prior)
                    assert all(math.isfinite(x) for x in v) and 0.0 <= v[2] <= 1.0
    m = grid_mapper()
    nx, ny, lin = (ffi.new("float *") for _ in range(3))
    g = ffi.addressof(m._m, "grid")
    assert lib.sm_surface_normal(g, m._cells.size, 0.0, nx, ny, lin) == lib.SM_ERR_ARG
    assert lib.sm_surface_normal(g, -1, 0.0, nx, ny, lin) == lib.SM_ERR_ARG
    assert lib.sm_surface_normal(g, 0, math.nan, nx, ny, lin) == lib.SM_ERR_ARG
    assert lib.sm_surface_normal(ffi.NULL, 0, 0.0, nx, ny, lin) == lib.SM_ERR_NULL


def wall_along_x(y_m: float = 4.05, logit: float = 3.0) -> sb.Mapper:
    m = grid_mapper()
    m._cells[int(y_m / RES), 5:56] = logit
    return m


def expected_factor(inc_rad: float, crit_rad: float, logit: float, prior: float = 0.0) -> float:
    """The documented factor from the incidence and the cell's occupancy
    beyond the prior, written out."""
    r, r0 = 1 / (1 + math.exp(-logit)), 1 / (1 + math.exp(-prior))
    own = (r - r0) / (1 - r0)
    past = min(max((inc_rad - crit_rad) / RAMP_RAD, 0.0), 1.0)
    return 1.0 - own * past * (1.0 - FLOOR)


@pytest.mark.parametrize("crit_deg", [30.0, 45.0, 60.0])
def test_factor_follows_the_incidence_of_each_wall_cell(crit_deg):
    """A sensor looking along the wall meets its cells at the incidence the
    geometry says; cells off the wall keep p_hit."""
    m = wall_along_x()
    pose, k = (1.0, 2.5, 0.6), 0                 # robot pose; sensor 0 of paper12 faces forward
    cells, dist, p = m.cone_cells(pose, k)
    f = m.incidence_factors(pose, k, math.radians(crit_deg))
    sp = ffi.new("sm_pose *")
    rp = ffi.new("sm_pose *")
    rp.x_m, rp.y_m, rp.theta_rad = pose
    lib.sm_sensor_world_pose(ffi.addressof(m._c_rig.sensor, k), rp, sp)
    on_wall = m._cells.ravel()[cells] > 0
    assert on_wall.sum() > 10 and (f[on_wall] < 1).any() and (f[on_wall] == 1).any()
    assert np.all(f[~on_wall] == 1.0)
    cols = cells % m.shape[1]
    for i in np.flatnonzero(on_wall):
        if not 8 <= cols[i] <= 52:
            continue    # near the wall's ends the window holds less of the line
        bx = (cols[i] + 0.5) * RES - sp.x_m
        by = (cells[i] // m.shape[1] + 0.5) * RES - sp.y_m
        inc = math.acos(abs(by) / math.hypot(bx, by))   # the wall's normal is y
        assert f[i] == pytest.approx(expected_factor(inc, math.radians(crit_deg), 3.0), abs=0.02)


def test_echo_keeps_the_cells_near_it_and_off_changes_nothing():
    m = wall_along_x()
    pose, k = (1.0, 2.5, 0.6), 0
    cells, dist, _ = m.cone_cells(pose, k)
    crit = math.radians(30.0)
    f_free = m.incidence_factors(pose, k, crit)
    z = float(np.median(dist[f_free < 1]))
    f_echo = m.incidence_factors(pose, k, crit, z)
    near = dist >= z - 3 * RES
    assert np.all(f_echo[near] == 1.0) and (f_free[near] < 1).any()
    assert np.array_equal(f_echo[~near], f_free[~near])
    assert np.all(m.incidence_factors(pose, k, 0.0) == 1.0)


def test_bad_arguments_are_refused_and_leave_p_hit_alone():
    m = wall_along_x()
    g = ffi.addressof(m._m, "grid")
    sp = ffi.new("sm_pose *")
    sp.x_m, sp.y_m = 1.0, 2.5
    cells = np.array([5, m._cells.size], np.int32)
    dist = np.array([0.5, 0.6], np.float32)
    p = np.array([0.5, 0.5], np.float32)
    args = (ffi.from_buffer("int32_t[]", cells), ffi.from_buffer("float[]", dist),
            ffi.from_buffer("float[]", p, require_writable=True), 2)
    assert lib.sm_incidence_scale(g, sp, *args, math.inf, 0.5, 0.0) == lib.SM_ERR_ARG
    assert np.all(p == 0.5)
    cells[1] = 6
    assert lib.sm_incidence_scale(g, sp, *args, math.nan, 0.5, 0.0) == lib.SM_ERR_ARG
    assert lib.sm_incidence_scale(g, sp, *args, math.inf, 1.6, 0.0) == lib.SM_ERR_ARG
    assert lib.sm_incidence_scale(g, sp, *args, math.inf, -0.1, 0.0) == lib.SM_ERR_ARG
    assert lib.sm_incidence_scale(g, ffi.NULL, *args, math.inf, 0.5, 0.0) == lib.SM_ERR_NULL
    with pytest.raises(SonarmapError):
        grid_mapper(specular_rad=2.0)
    with pytest.raises(SonarmapError):
        grid_mapper(specular_rad=math.nan)


@pytest.mark.parametrize("z_kind", ["no_echo", "echo"])
def test_step_is_the_mixture_gradient_with_the_factors_held_constant(z_kind):
    """One reading with specular_rad on: the mapper's step equals learning
    rate x central differences of log P' (float64, eqs. 9-12 with the
    failure mixture) on p_hit x factor, the factors held fixed; and it is
    not the step without them, so the factors are really applied."""
    crit = math.radians(30.0)
    lr = 10.0   # one step: linear in lr whatever its size; big enough to beat float32 rounding
    # Small failure terms: with paper12's p_miss 0.5 the no-echo through a
    # wall is all failure and the step is 0 (nothing to compare).
    rig = sb.Rig.paper12().with_sensors(p_miss=0.01, p_random=0.001)
    m = grid_mapper(rig=rig, specular_rad=crit, learning_rate=lr, grad_max=1e3, failure_vs_evidence=0,
                    min_travel_m=0.0, min_turn_rad=0.0)
    rng = np.random.default_rng(3)
    m._cells[:] = rng.uniform(-6, -3, m._cells.shape).astype(np.float32)   # free, unevenly
    m._cells[40, 5:56] = 3.0
    pose, k = (1.0, 2.5, 0.6), 0
    s = m.rig.sensors[k]
    cells, dist, p = m.cone_cells(pose, k)
    z = s.z_max_m if z_kind == "no_echo" else 2.2
    f = m.incidence_factors(pose, k, crit, math.inf if z_kind == "no_echo" else z)
    assert (f < 0.5).any()
    before = m.logits().ravel()[cells].astype(np.float64)
    m.update_subset(pose, [k], [z])
    step = m.logits().ravel()[cells] - before
    sigma = m.params["sigma_m"]
    zr = math.inf if z >= s.z_max_m else z

    def fd(pp: np.ndarray) -> np.ndarray:
        out = np.empty(before.size)
        for i in range(before.size):
            hi, lo = before.copy(), before.copy()
            hi[i] += 1e-6
            lo[i] -= 1e-6
            out[i] = (log_mixture(hi, pp, dist.astype(np.float64), zr, s.z_min_m, s.z_max_m, sigma,
                                  s.p_miss, s.p_random) -
                      log_mixture(lo, pp, dist.astype(np.float64), zr, s.z_min_m, s.z_max_m, sigma,
                                  s.p_miss, s.p_random)) / 2e-6
        return lr * out

    ref = fd(p.astype(np.float64) * f)
    scale = float(np.max(np.abs(ref)))
    assert scale > 0
    assert np.max(np.abs(step - ref)) <= 2e-3 * scale
    plain = fd(p.astype(np.float64))
    assert np.max(np.abs(step - plain)) > 0.05 * scale
