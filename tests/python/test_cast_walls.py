"""experiments/cast_walls.py: the cast's classes follow from the geometry of
hand-made cones and of a corridor whose forward sonars never echo."""
from __future__ import annotations

import importlib.util
import math
import sys

import numpy as np

from conftest import ROOT            # noqa: E402
from sonarbridge.experiments import reallog
from sonarbridge.experiments.reallog import SideWall
from test_reallog import FRAMES, HALF_WIDTH_M, STEP_M, YAWS

spec = importlib.util.spec_from_file_location("cast_walls", ROOT / "experiments" / "cast_walls.py")
cw = importlib.util.module_from_spec(spec)
sys.modules["cast_walls"] = cw       # its dataclass looks its module up
spec.loader.exec_module(cw)

EARLY_WALL, EARLY_ELSEWHERE, LATE, RIGHT = range(4)


def test_wall_mask_is_the_echoes_cells_and_their_neighbours():
    ref = SideWall([0], [1], np.array([[2, 3], [0, 0]]), np.zeros(0, np.int64),
                   np.zeros((5, 6), bool), (5, 6))
    mask = cw.wall_mask(ref).reshape(5, 6)
    want = np.zeros((5, 6), bool)
    want[1:4, 2:5] = True     # round (2, 3)
    want[0:2, 0:2] = True     # round the corner (0, 0), clipped by the map's edge
    assert np.array_equal(mask, want)


def test_sort_cast_by_hand():
    # Five cone cells 0.5 m apart along a beam; the map holds the one at 1.5 m.
    cells, dist = np.arange(5), np.array([0.5, 1.0, 1.5, 2.0, 2.5], np.float32)
    p = np.array([0.1, 0.2, 0.9, 0.1, 0.1])
    on_wall, off_wall = np.zeros(5, bool), np.zeros(5, bool)
    on_wall[2] = True
    assert cw.sort_cast(p, on_wall, cells, dist, 2.5, 3.0) == (EARLY_WALL, 1.0)
    assert cw.sort_cast(p, off_wall, cells, dist, 2.5, 3.0) == (EARLY_ELSEWHERE, 1.0)
    assert cw.sort_cast(p, on_wall, cells, dist, math.inf, 3.0) == (EARLY_WALL, 1.5)  # no echo
    assert cw.sort_cast(p, on_wall, cells, dist, 1.55, 3.0)[0] == RIGHT               # within a cell
    assert cw.sort_cast(p, on_wall, cells, dist, 1.0, 3.0) == (LATE, 0.5)
    blank = np.full(5, 0.5)
    assert cw.sort_cast(blank, on_wall, cells, dist, math.inf, 3.0) == (RIGHT, 0.0)   # none, rightly
    assert cw.sort_cast(blank, on_wall, cells, dist, 2.0, 3.0) == (LATE, 1.0)         # none, wrongly


def test_a_corridor_whose_forward_sonars_never_echo(tmp_path):
    # Only the side sonars hear the walls (at 1.2 m); every forward reading is
    # a no-echo, as a smooth wall met at a slant reflects away. The map then
    # holds nothing but the side walls, so every early cast ends on them, and
    # the forward cones (edges at up to 47.5 degrees) graze them within 5 m.
    folder = tmp_path / "specular"
    folder.mkdir()
    poses, meas = [], []
    for i in range(FRAMES):
        t = 1000 + 100 * i
        poses.append(f"{t} {round(i * STEP_M * 1000)} 0 0")
        meas.append(f"{t} " + " ".join(str(round(1000 * HALF_WIDTH_M)) if abs(y) == 90 else "5110"
                                       for y in YAWS))
    (folder / "poses.txt").write_text("\n".join(poses) + "\n")
    (folder / "measurement.txt").write_text("\n".join(meas) + "\n")
    log = reallog.load_real_log(folder, None)
    ref = reallog.side_wall_reference(log)
    tallies = {m: cw.tally(log, ref, m, {}) for m in ("fm", "ism")}
    for method, t in tallies.items():
        assert t.readings.sum() == FRAMES * len(ref.others)
        assert t.readings[EARLY_ELSEWHERE] == 0, (method, t)
        assert t.readings[LATE] == 0     # nothing was heard, so nothing can be found late
        # An early cast on a no-echo costs z_max minus the wall's distance, > 1.2 m.
        assert t.error_m[EARLY_WALL] >= 1.2 * t.readings[EARLY_WALL]
    # The forward model holds the walls through the no-echoes (its failure
    # terms): its casts end on them. The inverse model clears them on every
    # no-echo through them, and is not blamed.
    assert tallies["fm"].readings[EARLY_WALL] > tallies["ism"].readings[EARLY_WALL]


def test_a_folder_that_is_no_log_is_one_line(tmp_path, capsys):
    assert cw.main([str(tmp_path / "nothing")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("cast_walls: ")
