"""The tests' own model of the world, independent of libsonarmap: a numpy
cone rasteriser, a forward-model sampler with the tests' own random
generator, and the cells a beam could have reached."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass
class World:
    occupied: np.ndarray          # bool (rows, cols), row 0 at the lowest y
    resolution: float
    origin: tuple[float, float] = (0.0, 0.0)

    @property
    def shape(self) -> tuple[int, int]:
        return self.occupied.shape  # type: ignore[return-value]


def cone_cells(world: World, sx: float, sy: float, heading: float, cone: float,
               z_max: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(flat index, distance, |bearing|) of cells whose centres lie in the
    cone, in float64, sorted by distance then |bearing| then index."""
    rows, cols = world.shape
    res = world.resolution
    c0 = max(0, int(math.floor((sx - z_max - world.origin[0]) / res)) - 1)
    c1 = min(cols - 1, int(math.floor((sx + z_max - world.origin[0]) / res)) + 1)
    r0 = max(0, int(math.floor((sy - z_max - world.origin[1]) / res)) - 1)
    r1 = min(rows - 1, int(math.floor((sy + z_max - world.origin[1]) / res)) + 1)
    if c0 > c1 or r0 > r1:
        e = np.zeros(0)
        return e.astype(np.int64), e, e
    cc, rr = np.meshgrid(np.arange(c0, c1 + 1), np.arange(r0, r1 + 1))
    x = world.origin[0] + (cc + 0.5) * res - sx
    y = world.origin[1] + (rr + 0.5) * res - sy
    d = np.hypot(x, y)
    b = np.abs((np.arctan2(y, x) - heading + math.pi) % (2 * math.pi) - math.pi)
    keep = (d <= z_max) & (b <= cone / 2)
    idx = (rr * cols + cc)[keep]
    d, b = d[keep], b[keep]
    order = np.lexsort((idx, b, d))
    return idx[order], d[order], b[order]


@dataclass
class Drive:
    """Readings of a drive and the cells the beams reached."""

    poses: list[tuple[float, float, float]]
    ranges: list[np.ndarray]
    reached_free: np.ndarray = field(repr=False)      # bool (rows, cols)
    reached_wall: np.ndarray = field(repr=False)      # bool (rows, cols)


def sensor_pose(pose: tuple[float, float, float], mount: tuple[float, float, float]
                ) -> tuple[float, float, float]:
    x, y, th = pose
    mx, my, myaw = mount
    return (x + math.cos(th) * mx - math.sin(th) * my,
            y + math.sin(th) * mx + math.cos(th) * my, th + myaw)


def paper12_mounts() -> list[tuple[float, float, float]]:
    return [(0.25 * math.cos(k * math.pi / 6), 0.25 * math.sin(k * math.pi / 6), k * math.pi / 6)
            for k in range(12)]


def reached_cells(world: World, poses: list[tuple[float, float, float]]) -> np.ndarray:
    """Cells some paper12 cone (90 degrees, 3 m) of the drive could see, up
    to the first obstacle, from every second pose: bool (rows, cols)."""
    seen = np.zeros(world.occupied.size, bool)
    flat = world.occupied.ravel()
    for pose in poses[::2]:
        for mount in paper12_mounts():
            idx, d, _ = cone_cells(world, *sensor_pose(pose, mount), np.pi / 2, 3.0)
            occ = flat[idx]
            first = d[np.argmax(occ)] if occ.any() else np.inf
            seen[idx[d <= first + 1e-9]] = True
    return seen.reshape(world.occupied.shape)


def simulate(world: World, poses: list[tuple[float, float, float]], seed: int,
             cone: float = math.pi / 2, z_max: float = 3.0, sigma: float = 0.1,
             p_max: float = 0.8, sigma_phi: float = 0.5, free_margin: float = 0.2) -> Drive:
    """Samples every reading from the forward model on the true world: the
    cone's occupied cells, nearest first, each reflect with
    p_max exp(-phi^2 / 2 sigma_phi^2); the first one gives d + N(0, sigma)."""
    rng = np.random.default_rng(seed)
    flat_occ = world.occupied.ravel()
    reached_free = np.zeros(flat_occ.size, bool)
    reached_wall = np.zeros(flat_occ.size, bool)
    frames = []
    for pose in poses:
        ranges = np.full(12, np.inf)
        for k, mount in enumerate(paper12_mounts()):
            idx, d, b = cone_cells(world, *sensor_pose(pose, mount), cone, z_max)
            occ = flat_occ[idx]
            first = np.argmax(occ) if occ.any() else idx.size
            d_first = d[first] if first < idx.size else np.inf
            reached_free[idx[(d < d_first - free_margin) & ~occ]] = True
            reached_wall[idx[occ & (d <= d_first + 1e-9)]] = True
            p = p_max * np.exp(-b ** 2 / (2 * sigma_phi ** 2))
            hit = occ & (rng.random(idx.size) < p)
            if hit.any():
                z = d[np.argmax(hit)] + rng.normal(0.0, sigma)
                if z < z_max:
                    ranges[k] = max(z, 0.0)
        frames.append(ranges)
    shape = world.shape
    return Drive(poses, frames, reached_free.reshape(shape), reached_wall.reshape(shape))


def polyline(points: list[tuple[float, float]], step: float) -> list[tuple[float, float, float]]:
    out = []
    for (x0, y0), (x1, y1) in zip(points, points[1:]):
        n = max(1, int(round(math.hypot(x1 - x0, y1 - y0) / step)))
        th = math.atan2(y1 - y0, x1 - x0)
        out += [(x0 + (x1 - x0) * i / n, y0 + (y1 - y0) * i / n, th) for i in range(n)]
    return out


def room(width: float = 6.0, height: float = 4.0, res: float = 0.1) -> World:
    cols, rows = round(width / res), round(height / res)
    occ = np.zeros((rows, cols), bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    return World(occ, res)
