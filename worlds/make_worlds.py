"""Writes the shipped worlds: ROS map_server pairs (PGM + YAML, dark =
occupied) at 0.1 m, and a route CSV (x,y waypoints in metres) for each.
Run from the repository root: .venv/bin/python worlds/make_worlds.py"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from sonarbridge.mapio import save_map

RES = 0.1
HERE = Path(__file__).resolve().parent


class Canvas:
    """Occupancy drawn in metres; row 0 at the lowest y."""

    def __init__(self, width_m: float, height_m: float) -> None:
        self.occ = np.zeros((round(height_m / RES), round(width_m / RES)), np.float32)

    def box(self, x0: float, y0: float, x1: float, y1: float, value: float = 1.0) -> None:
        c0, c1 = round(x0 / RES), round(x1 / RES)
        r0, r1 = round(y0 / RES), round(y1 / RES)
        self.occ[r0:max(r1, r0 + 1), c0:max(c1, c0 + 1)] = value

    def wall_x(self, y: float, x0: float, x1: float) -> None:
        self.box(x0, y, x1, y + RES)

    def wall_y(self, x: float, y0: float, y1: float) -> None:
        self.box(x, y0, x + RES, y1)

    def door(self, x0: float, y0: float, x1: float, y1: float) -> None:
        self.box(x0, y0, x1, y1, 0.0)

    def outline(self) -> None:
        self.occ[0, :] = self.occ[-1, :] = self.occ[:, 0] = self.occ[:, -1] = 1.0

    def line(self, x0: float, y0: float, x1: float, y1: float) -> None:
        """A one-cell wall from (x0, y0) to (x1, y1), at any angle."""
        n = int(np.ceil(max(abs(x1 - x0), abs(y1 - y0)) / RES * 2)) + 1
        for t in np.linspace(0.0, 1.0, n):
            self.occ[int((y0 + t * (y1 - y0)) / RES), int((x0 + t * (x1 - x0)) / RES)] = 1.0


def write(name: str, canvas: Canvas, route: list[tuple[float, float]], note: str,
          doors: list[tuple[float, float, float, float]] = ()) -> None:
    """Writes the world pair, its route and, for the experiments, its
    doorways as boxes x0,y0,x1,y1 in metres (the cells canvas.door cleared)."""
    save_map(HERE / f"{name}.pgm", canvas.occ, RES, (0.0, 0.0),
             occupied_thresh=0.65, free_thresh=0.196)
    (HERE / f"{name}.png").unlink()  # worlds need no preview copy
    lines = [f"# {note}", "x,y"] + [f"{x:.2f},{y:.2f}" for x, y in route]
    (HERE / f"{name}_route.csv").write_text("\n".join(lines) + "\n")
    if doors:
        for box in doors:
            canvas.door(*box)
            assert not canvas.occ[round(box[1] / RES):round(box[3] / RES),
                                  round(box[0] / RES):round(box[2] / RES)].any()
        rows = ["# doorway boxes, metres", "x0,y0,x1,y1"] + [",".join(f"{v:.2f}" for v in b) for b in doors]
        (HERE / f"{name}_doors.csv").write_text("\n".join(rows) + "\n")


def doorway() -> None:
    """The paper's Fig. 1: a corridor wall at y = 3 m with a 0.8 m doorway
    at x = 5.6-6.4 m, passed at 1.0, 1.25 and 1.5 m; the room behind it is
    deeper than the sonar's 3 m, so the doorway gives no echo."""
    c = Canvas(12.0, 7.0)
    c.outline()
    c.wall_x(3.0, 0.0, 12.0)
    c.door(5.6, 3.0, 6.4, 3.1)
    route = [(1.0, 2.0), (11.0, 2.0), (11.0, 1.75), (1.0, 1.75), (1.0, 1.5), (11.0, 1.5)]
    write("doorway", c, route, "passes the doorway 1.0, 1.25 and 1.5 m from the wall",
          doors=[(5.6, 3.0, 6.4, 3.1)])


def tune_a() -> None:
    """Tuning world A (the paper's first map): two rooms joined by a 0.9 m
    doorway, a table, a pillar and a cupboard; the route goes round each
    room twice, so every wall is seen from several places."""
    c = Canvas(16.0, 10.0)
    c.outline()
    c.wall_y(8.0, 0.0, 10.0)
    c.door(8.0, 4.5, 8.1, 5.4)                     # the doorway between the rooms
    c.box(3.0, 3.0, 4.2, 3.8)                      # a table
    c.box(5.5, 7.0, 5.9, 7.4)                      # a pillar
    c.box(12.5, 0.0, 14.0, 1.2)                    # a cupboard against the wall
    c.wall_x(6.5, 11.0, 16.0)                      # a half partition in room 2
    loop1 = [(1.5, 1.5), (6.5, 1.5), (6.5, 8.5), (1.5, 8.5), (1.5, 1.5)]
    loop2 = [(9.5, 5.0), (9.5, 2.5), (15.0, 2.5), (15.0, 5.2), (9.5, 5.2), (9.5, 8.5),
             (15.0, 8.5), (15.0, 7.7), (9.5, 7.7)]
    route = loop1 + loop1[1:] + [(6.5, 5.0)] + loop2 + loop2[::-1][1:] + [(6.5, 5.0), (1.5, 5.0)]
    write("tune_a", c, route, "world A (tuning): each room twice, through the doorway both ways",
          doors=[(8.0, 4.5, 8.1, 5.4)])


def test_b() -> None:
    """Test world B (the paper's harder second map): a slanted wall, a
    narrow corridor, alcoves and a corner room seen from one pass only, a
    doorway driven past once at 1.2 m, and pillars that shadow each other."""
    c = Canvas(18.0, 12.0)
    c.outline()
    c.line(0.1, 8.0, 5.0, 11.9)                    # slanted wall across the top-left corner
    c.wall_x(4.0, 0.0, 12.0)                       # corridor y = 4.1 .. 6.0
    c.wall_x(6.0, 3.0, 18.0)
    c.door(7.0, 6.0, 7.8, 6.1)                     # doorway to the room above
    c.door(1.0, 4.0, 2.0, 4.1)                     # wide opening to the room below
    for x in (4.0, 7.5, 10.5):                     # alcoves below the corridor, seen once
        c.wall_y(x, 2.5, 4.0)
    c.wall_y(12.0, 0.0, 4.1)
    c.box(14.5, 2.0, 14.9, 2.4)                    # pillars in the corner room
    c.box(15.5, 3.0, 15.9, 3.4)
    c.line(12.0, 6.1, 17.9, 11.0)                  # a second slanted wall, right room
    c.box(9.0, 9.0, 10.5, 9.6)                     # a bench in the upper room
    route = [(1.5, 2.0), (1.5, 4.8), (13.5, 4.8), (13.5, 1.5), (16.5, 1.5), (16.5, 4.5),
             (13.5, 4.5), (13.5, 4.8), (2.8, 4.8), (2.8, 7.5), (6.0, 9.5), (11.0, 8.0)]
    write("test_b", c, route, "world B (test): mostly one pass; the doorway driven past twice at 1.2 m",
          doors=[(7.0, 6.0, 7.8, 6.1)])


def office() -> None:
    """A 20 m x 14 m floor: a corridor, six rooms with 0.9 m doors, desks
    and a pillar; the route visits the corridor and three rooms."""
    c = Canvas(20.0, 14.0)
    c.outline()
    c.wall_x(5.0, 0.0, 20.0)                       # corridor, y = 5.1 .. 8.0
    c.wall_x(8.0, 0.0, 20.0)
    for x in (6.5, 13.5):                          # room partitions
        c.wall_y(x, 0.0, 5.0)
        c.wall_y(x, 8.1, 14.0)
    for x0 in (2.5, 9.5, 16.0):                    # doors to the rooms
        c.door(x0, 5.0, x0 + 0.9, 5.1)
        c.door(x0, 8.0, x0 + 0.9, 8.1)
    c.box(1.0, 1.0, 2.6, 1.8)                      # desks
    c.box(8.0, 2.5, 9.0, 4.0)
    c.box(15.0, 10.5, 18.5, 11.3)
    c.box(9.8, 6.3, 10.2, 6.7)                     # a pillar in the corridor
    route = [(1.0, 6.5), (3.0, 6.5), (3.0, 3.0), (4.5, 3.0), (4.5, 6.5), (12.0, 6.5),
             (12.0, 6.0), (16.5, 6.0), (16.5, 10.0), (12.0, 10.0), (12.0, 12.5), (16.5, 12.5),
             (16.5, 6.5), (19.0, 6.5)]
    write("office", c, route, "corridor, a room below, two rooms above")


if __name__ == "__main__":
    doorway()
    office()
    tune_a()
    test_b()
    print("wrote", ", ".join(sorted(p.name for p in HERE.glob("*.yaml"))))
