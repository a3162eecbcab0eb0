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
    doorways as boxes x0,y0,x1,y1 in metres (cleared here, before saving)."""
    for box in doors:
        canvas.door(*box)
        assert not canvas.occ[round(box[1] / RES):round(box[3] / RES),
                              round(box[0] / RES):round(box[2] / RES)].any()
    save_map(HERE / f"{name}.pgm", canvas.occ, RES, (0.0, 0.0),
             occupied_thresh=0.65, free_thresh=0.196)
    (HERE / f"{name}.png").unlink()  # worlds need no preview copy
    lines = [f"# {note}", "x,y"] + [f"{x:.2f},{y:.2f}" for x, y in route]
    (HERE / f"{name}_route.csv").write_text("\n".join(lines) + "\n")
    if doors:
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
    # Round the table, not across it, to the doorway's line.
    route = loop1 + loop1[1:] + [(1.5, 5.0), (6.5, 5.0)] + loop2 + loop2[::-1][1:] + [(6.5, 5.0), (1.5, 5.0)]
    write("tune_a", c, route, "world A (tuning): each room twice, through the doorway both ways",
          doors=[(8.0, 4.5, 8.1, 5.4)])


def tune_c() -> None:
    """Tuning world C (doorways only; docs/model.md section 7): a long room
    below a wall with three 0.9 m doors, two rooms above split by a wall
    with a 0.8 m door. The route passes the lower doors twice (2 m and
    1 m off), enters through one and crosses into the second upper room
    once, so most jambs are seen from few places (unlike A's)."""
    c = Canvas(14.0, 9.0)
    c.outline()
    c.wall_x(4.0, 0.0, 14.0)
    c.wall_y(7.0, 4.1, 9.0)
    c.box(5.0, 0.8, 6.0, 1.3)                      # a crate in the long room
    c.box(10.5, 6.9, 10.9, 7.3)                    # a pillar in the right upper room
    doors = [(2.0, 4.0, 2.9, 4.1), (9.5, 4.0, 10.4, 4.1), (12.0, 4.0, 12.9, 4.1),
             (7.0, 6.0, 7.1, 6.8)]
    route = [(1.0, 2.0), (13.0, 2.0), (13.0, 3.0), (2.45, 3.0), (2.45, 6.4), (12.5, 6.4),
             (12.5, 8.0), (8.0, 8.0)]
    write("tune_c", c, route, "world C (tuning): doors passed twice, two crossed once", doors=doors)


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
             (13.5, 4.5), (13.5, 4.8), (2.7, 4.8), (2.7, 7.5), (6.0, 9.5), (11.0, 8.0)]
    write("test_b", c, route, "world B (test): mostly one pass; the doorway driven past twice at 1.2 m",
          doors=[(7.0, 6.0, 7.8, 6.1)])


def office() -> None:
    """A 20 m x 14 m floor: a corridor, six rooms with 0.9 m doors, desks
    and a pillar; the route visits the corridor and three rooms, through
    the middle of each door, and passes the pillar on its far side."""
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
    doors = [(x0, y, x0 + 0.9, y + 0.1) for x0 in (2.5, 9.5, 16.0) for y in (5.0, 8.0)]
    route = [(1.0, 6.5), (2.95, 6.5), (2.95, 3.0), (5.0, 3.0), (5.0, 1.2), (3.3, 1.2), (2.95, 3.0),
             (2.95, 7.3), (9.95, 7.3), (9.95, 10.0), (12.5, 10.0), (12.5, 12.5), (7.5, 12.5),
             (7.5, 10.0), (9.95, 10.0), (9.95, 7.3), (16.45, 7.3), (16.45, 9.8), (19.2, 9.8),
             (19.2, 12.5), (14.3, 12.5), (14.3, 9.8), (16.45, 9.8), (16.45, 7.3), (19.0, 6.5)]
    write("office", c, route, "corridor, a room below, two rooms above", doors=doors)


def eval_corridor() -> None:
    """Evaluation only (never tuned on): a corridor like the real robot's
    (data/robond-corridor1): straight walls 0.9 m and 1.2 m either side of
    the drive, 15 m driven, five 0.9 m doors into rooms 1.9-2.6 m deep, one
    of them recessed; the end wall 5 m past the turn, beyond the real
    ring's reach, as the log's forward sonars suggest. Out and back."""
    c = Canvas(22.0, 7.0)
    c.outline()
    c.wall_x(2.0, 0.0, 22.0)                       # corridor y = 2.1 .. 4.2
    c.wall_x(4.2, 0.0, 22.0)
    c.wall_y(21.0, 2.1, 4.2)                       # the corridor's end
    for x in (8.0, 13.0, 18.0):                    # room partitions below
        c.wall_y(x, 0.0, 2.0)
    for x in (6.0, 11.5, 17.5):                    # and above
        c.wall_y(x, 4.3, 7.0)
    c.box(15.5, 4.3, 15.6, 4.8)                    # a recess for a door above
    c.box(16.5, 4.3, 16.6, 4.8)
    c.wall_x(4.8, 15.5, 16.6)
    c.door(15.6, 4.2, 16.5, 4.8)                   # the recess itself is open
    doors = [(4.0, 2.0, 4.9, 2.1), (10.5, 2.0, 11.4, 2.1), (14.5, 2.0, 15.4, 2.1),
             (8.3, 4.2, 9.2, 4.3), (15.6, 4.8, 16.5, 4.9)]
    route = [(1.0, 3.0), (16.0, 3.0), (16.0, 3.3), (1.0, 3.3)]
    write("eval_corridor", c, route, "evaluation only: out and back along a 2.1 m corridor",
          doors=doors)


def eval_office() -> None:
    """Evaluation only (never tuned on): an office with slanted walls at
    45 degrees and steeper, doors off a corridor and between rooms, a
    pillar and a table; every door driven through."""
    c = Canvas(20.0, 14.0)
    c.outline()
    c.wall_x(5.5, 0.0, 20.0)                       # corridor y = 5.6 .. 7.6
    c.wall_x(7.6, 0.0, 20.0)
    c.wall_y(7.0, 0.0, 5.5)                        # lower rooms
    c.wall_y(12.0, 7.7, 14.0)                      # upper rooms
    c.line(0.1, 3.0, 3.0, 0.1)                     # slanted corner, lower left
    c.line(13.0, 0.1, 15.5, 4.0)                   # a slanted screen, lower right
    c.line(0.1, 11.0, 3.0, 13.9)                   # slanted corner, upper left
    c.line(17.0, 7.7, 19.9, 9.8)                   # slanted corner, upper right
    c.box(15.8, 10.8, 16.2, 11.2)                  # a pillar
    c.box(17.0, 11.0, 18.0, 11.6)                  # a table
    doors = [(3.0, 5.5, 3.9, 5.6), (9.0, 5.5, 9.9, 5.6), (5.0, 7.6, 5.9, 7.7),
             (14.5, 7.6, 15.4, 7.7), (7.0, 2.0, 7.1, 2.9), (12.0, 11.0, 12.1, 11.9)]
    route = [(1.0, 6.55), (3.45, 6.55), (3.45, 2.45), (9.0, 2.45), (11.5, 2.45), (11.5, 4.5),
             (9.45, 4.5), (9.45, 6.55), (14.95, 6.55), (14.95, 9.5), (18.5, 9.5), (18.5, 12.5),
             (13.5, 12.5), (13.5, 11.45), (5.45, 11.45), (5.45, 6.55), (1.0, 6.55)]
    write("eval_office", c, route, "evaluation only: every room, every door, the slanted walls seen",
          doors=doors)


def eval_hall() -> None:
    """Evaluation only (never tuned on): a hall whose long walls run 10 and
    14 degrees off the drive, so the ring meets them at grazing angles
    (specular for real sonar), three columns inside the loop, and a side
    room behind a 0.9 m door with a table."""
    c = Canvas(16.0, 12.0)
    c.outline()
    c.line(1.0, 1.8, 11.0, 3.5)                    # a long wall about 10 degrees off x
    c.line(0.1, 10.0, 8.0, 11.9)                   # and one about 14 degrees off
    c.wall_y(12.0, 0.0, 12.0)                      # the side room
    for x in (2.8, 5.8, 8.8):                      # columns
        c.box(x, 6.8, x + 0.4, 7.2)
    c.box(13.0, 8.0, 13.6, 9.0)                    # a table in the side room
    doors = [(12.0, 5.5, 12.1, 6.4)]
    route = [(1.5, 4.5), (10.5, 4.5), (10.5, 5.95), (14.5, 5.95), (14.5, 10.5), (14.5, 1.5),
             (14.5, 5.95), (10.5, 5.95), (10.5, 9.5), (1.5, 9.5), (1.5, 4.5)]
    write("eval_hall", c, route, "evaluation only: round the columns, into the side room and back",
          doors=doors)


if __name__ == "__main__":
    doorway()
    office()
    tune_a()
    tune_c()
    test_b()
    eval_corridor()
    eval_office()
    eval_hall()
    print("wrote", ", ".join(sorted(p.name for p in HERE.glob("*.yaml"))))
