"""--view: the map growing live in a matplotlib window, with the robot and
the cone of each sensor's last reading. Redrawn at most VIEW_PERIOD_S
apart, so a fast source is not slowed down by drawing."""
from __future__ import annotations

import logging
import math
import time
from typing import Any

import numpy as np

from .bridge import Bridge
from .logmeta import LogMeta
from .mapio import GridMap
from .show import add_scale_bar, draw_map, interactive, pyplot

log = logging.getLogger("sonarbridge")

VIEW_PERIOD_S = 0.2
ROBOT_RADIUS_M = 0.25


def sensor_poses(pose: tuple[float, float, float], rig: Any) -> list[tuple[float, float, float]]:
    """World pose (x_m, y_m, yaw_rad) of each sensor of a rig on a robot at pose."""
    x, y, th = pose
    c, s = math.cos(th), math.sin(th)
    return [(x + c * m.x_m - s * m.y_m, y + s * m.x_m + c * m.y_m, th + m.yaw_rad)
            for m in rig.sensors]


class LiveView:
    """A window showing the bridge's map, robot and cones."""

    def __init__(self, plan: LogMeta) -> None:
        from matplotlib.patches import Circle, Wedge
        self.plt = pyplot()
        if not interactive(self.plt):
            log.warning("--view: no window (matplotlib backend %s, no display?); the map is "
                        "saved as usual", self.plt.get_backend())
        self.plt.ion()
        self.rig = plan.rig
        g = plan.grid
        assert g is not None, "the bridge's plan always has a grid"
        blank = GridMap(np.full((g.rows, g.cols), 0.5, np.float32), g.resolution_m, g.origin)
        self.figure, self.ax = self.plt.subplots(figsize=(8, 8 * g.rows / g.cols + 0.8))
        self.image = draw_map(self.ax, blank)
        add_scale_bar(self.ax, g.width_m)
        self.cones = [Wedge((0, 0), s.z_max_m, 0, 0, alpha=0.25, color="tab:orange", visible=False)
                      for s in self.rig.sensors]
        for cone in self.cones:
            self.ax.add_patch(cone)
        self.robot = Circle((0, 0), ROBOT_RADIUS_M, color="tab:blue", visible=False)
        self.ax.add_patch(self.robot)
        (self.heading,) = self.ax.plot([], [], "-", color="white", lw=2)
        self.t_drawn = 0.0
        self.frames_drawn = -1

    def update(self, bridge: Bridge, force: bool = False) -> bool:
        """Redraws if VIEW_PERIOD_S has passed and there is news; True if it drew."""
        now = time.monotonic()
        if not force and (now - self.t_drawn < VIEW_PERIOD_S or
                          bridge.stats.updates == self.frames_drawn):
            return False
        self.image.set_data(bridge.mapper.probability())
        frame = bridge.last_frame
        if frame is not None and frame.pose_valid and len(frame.range_mm) == len(self.rig):
            pose = frame.pose
            self.robot.center = pose[:2]
            self.robot.set_visible(True)
            self.heading.set_data([pose[0], pose[0] + ROBOT_RADIUS_M * math.cos(pose[2])],
                                  [pose[1], pose[1] + ROBOT_RADIUS_M * math.sin(pose[2])])
            for cone, sensor, (sx, sy, yaw), z in zip(self.cones, self.rig.sensors,
                                                     sensor_poses(pose, self.rig), frame.ranges_m):
                half = math.degrees(sensor.cone_rad) / 2
                cone.set_center((sx, sy))
                cone.set_radius(min(z, sensor.z_max_m))
                cone.set_theta1(math.degrees(yaw) - half)
                cone.set_theta2(math.degrees(yaw) + half)
                cone.set_visible(True)
        self.ax.set_title(f"{bridge.stats.updates} frames")
        self.figure.canvas.draw_idle()
        self.plt.pause(0.001)
        self.t_drawn, self.frames_drawn = now, bridge.stats.updates
        return True

    def close(self, hold: bool = True) -> None:
        """With ``hold``, leaves the final map on screen until the window is closed."""
        self.plt.ioff()
        if hold and interactive(self.plt):
            self.plt.show()
        self.plt.close(self.figure)
