"""Maps of simulated worlds against ground truth: the room sanity check
for both methods, and the doorway of the paper's Fig. 1."""
from __future__ import annotations

import math

import numpy as np
import pytest

import sonarbridge as sb
import ground_truth as gt


def within_one_cell(mask: np.ndarray) -> np.ndarray:
    """Cells with a True cell in their 3 x 3 neighbourhood."""
    padded = np.pad(mask, 1)
    rows, cols = mask.shape
    out = np.zeros_like(mask)
    for dr in range(3):
        for dc in range(3):
            out |= padded[dr:dr + rows, dc:dc + cols]
    return out


def run(world: gt.World, drive: gt.Drive, method: str) -> np.ndarray:
    rows, cols = world.shape
    m = sb.Mapper(cols * world.resolution, rows * world.resolution, world.resolution,
                  world.origin, sb.Rig.paper12(), method=method)
    for pose, ranges in zip(drive.poses, drive.ranges):
        m.update(pose, ranges)
    assert m.stats.frames == len(drive.poses) and m.stats.rejected == 0
    return m.probability()


@pytest.fixture(scope="module")
def room_drive() -> tuple[gt.World, gt.Drive]:
    world = gt.room(6.0, 4.0)
    poses = gt.polyline([(1.0, 1.0), (5.0, 1.0), (5.0, 3.0), (1.0, 3.0), (1.0, 1.0)], 0.05)
    # The simulator's p_hit (0.8, 0.5 rad) and noise (0.1 m) are not the mapper's.
    return world, gt.simulate(world, poses, seed=11)


@pytest.mark.parametrize("method", ["fm", "ism"])
def test_room_walls_and_free_space(room_drive, method, capsys):
    """Of the wall cells some beam met first, 90% are found (> 0.7, at the
    cell or, for range noise of a cell, next to it) and 80% exactly; of
    the free cells some beam crossed on its way to an echo at least 0.2 m
    (2 sigma of the range noise) farther, 90% are < 0.3."""
    world, drive = room_drive
    P = run(world, drive, method)
    assert drive.reached_wall.sum() > 150 and drive.reached_free.sum() > 1500
    wall_exact = float(np.mean(P[drive.reached_wall] > 0.7))
    wall_near = float(np.mean(within_one_cell(P > 0.7)[drive.reached_wall]))
    free_ok = float(np.mean(P[drive.reached_free] < 0.3))
    with capsys.disabled():
        print(f"\nroom, {method}: wall cells > 0.7 {wall_exact:.3f} (within a cell {wall_near:.3f}) "
              f"of {drive.reached_wall.sum()}; free cells < 0.3 {free_ok:.3f} of {drive.reached_free.sum()}")
    assert wall_near >= 0.9
    assert wall_exact >= 0.8
    assert free_ok >= 0.9


def doorway_world(res: float = 0.1) -> tuple[gt.World, slice, int]:
    """A 10 m x 5 m box whose middle wall, at y = 2.5 m, has a 0.8 m doorway
    at x = 4.6..5.4 m (the paper's Fig. 1)."""
    world = gt.room(10.0, 5.0, res)
    row = round(2.5 / res)
    world.occupied[row, :] = True
    door = slice(round(4.6 / res), round(5.4 / res))
    world.occupied[row, door] = False
    return world, door, row


@pytest.mark.parametrize("offset_m", [1.0, 1.25, 1.5])
def test_doorway_stays_open_in_forward_model(offset_m, capsys):
    world, door, row = doorway_world()
    y = 2.55 - offset_m
    poses = gt.polyline([(1.0, y), (9.0, y)], 0.05)
    drive = gt.simulate(world, poses, seed=5)
    fm = run(world, drive, "fm")
    ism = run(world, drive, "ism")
    # The cells next to a jamb are a cell's range noise from the wall and
    # may go either way; the six between them are the passage.
    inner = slice(door.start + 1, door.stop - 1)
    door_fm, door_ism = fm[row, inner], ism[row, inner]
    with capsys.disabled():
        print(f"\ndoorway passed at {offset_m} m: max p of the passage fm {door_fm.max():.2f} "
              f"(with jamb cells {fm[row, door].max():.2f}), ism {door_ism.max():.2f} "
              f"(with jamb cells {ism[row, door].max():.2f})")
    # The wall beside the doorway was found, so an open doorway is not blindness.
    near = within_one_cell(fm > 0.7)[row]
    beside = np.r_[near[door.start - 8:door.start - 1], near[door.stop + 1:door.stop + 8]]
    assert np.mean(beside) >= 0.9
    assert door_fm.max() < 0.7
