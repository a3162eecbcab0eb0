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
                                 {"min_turn_rad": math.nan}, {"no_echo_clear_m": 0.0},
                                 {"free_max_m": math.nan}])
def test_bad_options_are_refused(bad):
    with pytest.raises(sb.ParameterError):
        sb.Mapper(4.0, 4.0, 0.1, rig=ONE, method="fm", **bad)
