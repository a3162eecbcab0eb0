"""The real corridor's side-wall test after more passes over the log.

The forward model is an online gradient ascent: each reading is applied
once, in order, so the map need not be a maximum of the log's likelihood.
This replays the log without its side sonars into one mapper again and
again, alternately forward and backward, and prints the side-wall recall
and free beam interiors after each pass (and for one backward pass alone),
for both methods at tuned.json's parameters on the log's own rig.

    python experiments/corridor_passes.py ../shared/data/robond-corridor1 [--passes 4]
"""
from __future__ import annotations

import sys
from pathlib import Path

from sonarbridge.errors import USER_ERRORS, OneLineParser, one_line, positive_int
from sonarbridge.experiments.reallog import (RealLog, SideWall, blank_map, side_wall_inputs,
                                             side_wall_scores)

TUNED = Path(__file__).with_name("tuned.json")


def passes(log: RealLog, ref: SideWall, method: str, params: dict[str, float],
           orders: list[bool]) -> list[dict[str, float]]:
    """Scores after each pass; orders[i]: pass i runs backward."""
    m = blank_map(log, method, params)
    out = []
    for backward in orders:
        for f in (log.frames[::-1] if backward else log.frames):
            m.update_subset(f.pose, ref.others, [f.ranges_m[k] for k in ref.others])
        out.append(side_wall_scores(ref, m.probability()))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = OneLineParser(prog="corridor_passes", description=__doc__.splitlines()[0])
    ap.add_argument("folder", help="a real log folder (robond-corridor1) or native log")
    ap.add_argument("--passes", type=positive_int, default=4)
    a = ap.parse_args(argv)
    try:
        log, tuned, ref = side_wall_inputs(a.folder, TUNED)
    except USER_ERRORS as exc:
        print(f"corridor_passes: {one_line(exc)}", file=sys.stderr)
        return 1
    print("| method | passes | side-wall recall | beam interiors free |\n| --- | --- | --- | --- |")
    for method in ("fm", "ism"):
        params = tuned[method]
        rows = passes(log, ref, method, params, [i % 2 == 1 for i in range(a.passes)])
        for i, sw in enumerate(rows):
            order = " then ".join("backward" if k % 2 else "forward" for k in range(i + 1))
            print(f"| {method} | {order} | {sw['wall_recall']:.3f} | {100 * sw['interior_free']:.2f} % |")
        sw = passes(log, ref, method, params, [True])[0]
        print(f"| {method} | backward only | {sw['wall_recall']:.3f} | {100 * sw['interior_free']:.2f} % |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
