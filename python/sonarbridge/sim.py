"""Sonar readings sampled from the forward model on a true map, in
process. (firmware_sim does the same in C on the other end of a serial
line.) The simulator's p_hit and noise differ from the mapper's on
purpose: robustness to model error is the point of the paper."""
from __future__ import annotations

from dataclasses import replace
from typing import Any, Sequence

import numpy as np

from ._sonarmap import ffi, lib
from .errors import check
from .mapio import GridMap
from .rig import Rig


class SonarSimulator:
    """Each occupied cell of a cone, nearest first, reflects with the
    simulator's p_hit; the first reflection gives the range plus Gaussian
    noise, none gives no echo (+inf)."""

    def __init__(self, world: GridMap, rig: Rig, sigma_m: float = 0.1,
                 p_max: float = 0.8, sigma_phi_rad: float = 0.5, seed: int = 0) -> None:
        self.world = world
        self.rig = Rig(tuple(replace(s, p_max=p_max, sigma_phi_rad=sigma_phi_rad)
                             for s in rig.sensors), rig.name + "-sim")
        self.sigma_m = sigma_m
        self.rng = np.random.default_rng(seed)
        self._occupied = np.ascontiguousarray(world.probability > 0.5).ravel()
        rows, cols = world.probability.shape
        # The grid only lends its geometry to the rasteriser.
        self._cells = np.zeros(rows * cols, np.float32)
        self._grid = ffi.new("sm_grid *")
        check(lib.sm_grid_init(self._grid, ffi.from_buffer("float[]", self._cells, require_writable=True),
                               self._cells.size, cols, rows, world.resolution,
                               world.origin[0], world.origin[1], 0.0))
        self._c_rig = self.rig.to_c()
        self.rig.check(world.resolution)
        self._ws = ffi.new("sm_workspace *")
        self._robot = ffi.new("sm_pose *")
        self._sensor_pose = ffi.new("sm_pose *")

    def cone(self, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(cell index, distance, p_hit) of the last rasterised cone."""
        n = self._ws.n_cells

        def view(name: str, dtype: Any) -> np.ndarray:
            return np.frombuffer(ffi.buffer(getattr(self._ws, name), n * 4), dtype).copy()
        return view("cell", np.int32), view("dist_m", np.float32), view("p_hit", np.float32)

    def sample(self, pose: Sequence[float]) -> np.ndarray:
        """One frame of ranges in metres for a robot at (x, y, theta)."""
        self._robot.x_m, self._robot.y_m, self._robot.theta_rad = pose
        out = np.full(len(self.rig), np.inf, dtype=np.float32)
        for k in range(len(self.rig)):
            sensor = ffi.addressof(self._c_rig.sensor[k])
            check(lib.sm_sensor_world_pose(sensor, self._robot, self._sensor_pose))
            check(lib.sm_cone_rasterize(self._grid, sensor, self._sensor_pose, self._ws))
            cells, dist, p_hit = self.cone(k)
            hit = self._occupied[cells] & (self.rng.random(cells.size) < p_hit)
            if hit.any():
                z = dist[np.argmax(hit)] + self.rng.normal(0.0, self.sigma_m)
                if z < self.rig.sensors[k].z_max_m:
                    out[k] = max(z, 0.0)
        return out


def route_poses(waypoints: Sequence[tuple[float, float]], step_m: float) -> list[tuple[float, float, float]]:
    """Poses every step_m along a polyline, heading along the segment."""
    poses: list[tuple[float, float, float]] = []
    for (x0, y0), (x1, y1) in zip(waypoints, waypoints[1:]):
        length = float(np.hypot(x1 - x0, y1 - y0))
        theta = float(np.arctan2(y1 - y0, x1 - x0))
        for s in np.arange(0.0, length, step_m):
            poses.append((x0 + (x1 - x0) * s / length, y0 + (y1 - y0) * s / length, theta))
    return poses
