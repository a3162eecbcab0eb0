"""The shipped worlds: every route can be driven by a robot of radius
ROBOT_RADIUS_M without touching an obstacle or a wall, and every doorway
box is open in the world image. Checked on the shipped files, not the
generator: the occupancy is sampled along each segment (ray march)."""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from sonarbridge.mapio import load_map
from conftest import ROOT

WORLDS = sorted((ROOT / "worlds").glob("*.yaml"))
ROBOT_RADIUS_M = 0.25       # paper12's transducers sit on a 0.25 m circle


def rows_of(path: Path) -> list[list[float]]:
    out = []
    for r in csv.reader(path.read_text().splitlines()):
        if not r or r[0].startswith("#"):
            continue
        try:
            out.append([float(v) for v in r])
        except ValueError:
            continue            # the header line
    return out


def clearance_m(occupied: np.ndarray, res: float, origin: tuple[float, float],
                a: tuple[float, float], b: tuple[float, float]) -> float:
    """The least distance from segment a-b to an occupied cell's square
    (or the world's edge), marched in steps of a quarter cell."""
    rows, cols = np.nonzero(occupied)
    x0 = origin[0] + cols * res
    y0 = origin[1] + rows * res
    n = max(2, int(np.ceil(np.hypot(b[0] - a[0], b[1] - a[1]) / (res / 4))) + 1)
    best = np.inf
    for t in np.linspace(0.0, 1.0, n):
        px, py = a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])
        dx = np.maximum(np.maximum(x0 - px, px - (x0 + res)), 0.0)
        dy = np.maximum(np.maximum(y0 - py, py - (y0 + res)), 0.0)
        best = min(best, float(np.min(np.hypot(dx, dy))) if rows.size else np.inf)
        h, w = occupied.shape
        best = min(best, px - origin[0], py - origin[1], origin[0] + w * res - px,
                   origin[1] + h * res - py)
    return best


def test_clearance_sees_a_wall_across_a_segment():
    """The check itself: a one-cell wall across a segment is distance 0,
    one beside it at 0.5 m is 0.5 m (to the cell's face)."""
    occ = np.zeros((40, 40), bool)
    occ[:, 20] = True                               # x = 2.0 .. 2.1 m
    assert clearance_m(occ, 0.1, (0.0, 0.0), (1.0, 2.0), (3.0, 2.0)) == 0.0
    assert clearance_m(occ, 0.1, (0.0, 0.0), (1.5, 1.0), (1.5, 3.0)) == pytest.approx(0.5)


@pytest.mark.parametrize("yaml_path", WORLDS, ids=[p.stem for p in WORLDS])
def test_every_route_segment_is_clear_of_walls(yaml_path):
    world = load_map(yaml_path)
    occupied = world.occupied
    route = rows_of(yaml_path.with_name(yaml_path.stem + "_route.csv"))
    assert len(route) >= 2
    bad = []
    for a, b in zip(route, route[1:]):
        c = clearance_m(occupied, world.resolution, world.origin, tuple(a), tuple(b))
        if c < ROBOT_RADIUS_M:
            bad.append(f"{tuple(a)}->{tuple(b)}: {c:.2f} m")
    assert not bad, f"{yaml_path.stem}: segments closer than {ROBOT_RADIUS_M} m: {bad}"


DOORS = [p for p in WORLDS if p.with_name(p.stem + "_doors.csv").is_file()]


@pytest.mark.parametrize("yaml_path", DOORS, ids=[p.stem for p in DOORS])
def test_every_doorway_is_open_between_two_jambs(yaml_path):
    """A doorway box is free in the image, and the wall goes on past both
    of its ends (else it is not a door but the end of a wall)."""
    world = load_map(yaml_path)
    occ = world.occupied
    for box in rows_of(yaml_path.with_name(yaml_path.stem + "_doors.csv")):
        c0, r0, c1, r1 = (round(v / world.resolution) for v in box)
        assert not occ[r0:r1, c0:c1].any(), box
        if c1 - c0 >= r1 - r0:      # opening along x: jambs left and right
            jambs = occ[r0:r1, c0 - 1], occ[r0:r1, c1]
        else:
            jambs = occ[r0 - 1, c0:c1], occ[r1, c0:c1]
        assert all(j.all() for j in jambs), box


OCCUPANCY = ROOT / "tests" / "data" / "occupancy"


def expected_occupancy() -> list[tuple[str, str]]:
    lines = (OCCUPANCY / "expected.txt").read_text().splitlines()
    return [tuple(line.split()) for line in lines if line.strip() and not line.startswith("#")]


@pytest.mark.parametrize("name,want", expected_occupancy(), ids=[n for n, _ in expected_occupancy()])
def test_occupancy_rule_at_the_threshold_edges(name, want):
    """map_server's rule (docs/sonar.md), on fixtures with pixels on and
    either side of occupied_thresh, against the hand-worked expected.txt
    that tests/c/test_sim.c holds firmware_sim's reader (sim/rosmap.c) to:
    C and Python classify every cell alike."""
    if want == "error":
        with pytest.raises(ValueError, match="negate must be 0 or 1|truncated PGM|outside 0..255"):
            load_map(OCCUPANCY / name)
        return
    world = load_map(OCCUPANCY / name)
    assert world.occupied.shape == (1, len(want))
    assert "".join("1" if v else "0" for v in world.occupied[0]) == want
