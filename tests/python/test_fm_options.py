"""The forward model's optional steps (sm_fm_params: steps_per_reading,
prior_weight, joint_frame) against plain Algorithm 1, each by an identity
that holds for a reason outside the code."""
from __future__ import annotations

import math

import numpy as np
import pytest

import sonarbridge as sb

ONE = sb.Rig(sb.Rig.paper12().sensors[:1], "one")
READINGS = [((2.0, 2.0, 0.3 * k), [z]) for k, z in enumerate([1.2, math.inf, 0.8, 2.5, 1.9] * 4)]


def mapped(rig: sb.Rig, frames, repeat: int = 1, **params) -> np.ndarray:
    # Repeats from one pose are the point here: the motion gate is off.
    params = {"min_travel_m": 0.0, "min_turn_rad": 0.0, **params}
    m = sb.Mapper(4.0, 4.0, 0.1, (0.0, 0.0), rig, method="fm", **params)
    for pose, ranges in frames:
        for _ in range(repeat):
            m.update(pose, ranges)
    return np.array(m.logits())


def test_two_steps_per_reading_are_two_updates_of_a_one_sensor_frame():
    # With one sensor, a frame is one reading: stepping twice on it is
    # applying it twice.
    assert np.array_equal(mapped(ONE, READINGS, steps_per_reading=2), mapped(ONE, READINGS, repeat=2))


def test_joint_step_of_a_one_sensor_frame_is_algorithm_1():
    # Eq. 20 sums over the frame's sensors: with one sensor it is that
    # sensor's own clipped step.
    assert np.array_equal(mapped(ONE, READINGS, joint_frame=1), mapped(ONE, READINGS))


def test_joint_step_differs_from_sequential_for_a_ring():
    ring = [(pose, [z] * 12) for pose, (z,) in READINGS]
    assert not np.array_equal(mapped(sb.Rig.paper12(), ring, joint_frame=1),
                              mapped(sb.Rig.paper12(), ring))


def test_prior_pull_keeps_logits_nearer_the_prior():
    free = [((2.0, 2.0, 0.0), [math.inf])] * 30
    plain, pulled = mapped(ONE, free), mapped(ONE, free, prior_weight=0.01)
    touched = plain != 0
    assert touched.any() and np.all(np.abs(pulled[touched]) < np.abs(plain[touched]))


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


@pytest.mark.parametrize("bad", [{"steps_per_reading": 0}, {"steps_per_reading": 17},
                                 {"prior_weight": -0.1}, {"prior_weight": math.nan},
                                 {"joint_frame": 2}, {"joint_frame": 1, "steps_per_reading": 2},
                                 {"failure_vs_evidence": 2}, {"min_travel_m": -0.1},
                                 {"min_turn_rad": math.nan}, {"no_echo_clear_m": 0.0},
                                 {"free_max_m": math.nan}])
def test_bad_options_are_refused(bad):
    with pytest.raises(sb.ParameterError):
        sb.Mapper(4.0, 4.0, 0.1, rig=ONE, method="fm", **bad)


def test_joint_frame_needs_its_buffer():
    from sonarbridge._sonarmap import ffi, lib
    c = ffi.new("sm_params *")
    lib.sm_params_default(c, lib.SM_METHOD_FM)
    c.fm.joint_frame = 1
    assert lib.sm_params_check(c) == lib.SM_ERR_PARAM          # no buffer
    buf = ffi.new("float[]", 10)
    c.fm.frame_step, c.fm.n_frame_step = buf, 10
    assert lib.sm_params_check(c) == lib.SM_OK
    rig = ffi.new("sm_rig *")
    lib.sm_rig_paper12(rig)
    cells, ws, m = ffi.new("float[]", 400), ffi.new("sm_workspace *"), ffi.new("sm_mapper *")
    # 20 x 20 cells need 400 sums, not 10.
    assert lib.sm_mapper_init(m, cells, 400, 20, 20, 0.1, 0.0, 0.0, rig, c, ws) == lib.SM_ERR_BUFFER
