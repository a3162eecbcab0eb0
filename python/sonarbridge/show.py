"""sonarbridge show MAP.yaml [--log LOG]: a saved map drawn with axes in
metres, a scale bar and, given the frame log it was mapped from, the
robot's track. Needs matplotlib (pip install 'sonarbridge[view]')."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .errors import USER_ERRORS, InputError, MissingExtra, OneLineParser, UsageError, one_line
from .mapio import GridMap, load_map, scale_bar_length_m
from .outputs import check_outputs, file_inputs, write_atomically
from .protocol import NativeDecoder

VIEW_HINT = "needs matplotlib: pip install 'sonarbridge[view]'"


def pyplot() -> Any:
    """matplotlib.pyplot, or a MissingExtra that says how to get it."""
    try:
        import matplotlib.pyplot as plt
    except ImportError:
        raise MissingExtra(f"drawing maps {VIEW_HINT}") from None
    return plt


# matplotlib's backends that only write files.
FILE_BACKENDS = ("agg", "cairo", "pdf", "pgf", "ps", "svg", "template")


def interactive(plt: Any) -> bool:
    """Whether pyplot can open a window (without a display it falls back to Agg)."""
    return plt.get_backend().lower() not in FILE_BACKENDS


def extent(m: GridMap) -> tuple[float, float, float, float]:
    """(left, right, bottom, top) of the map in metres, for imshow."""
    rows, cols = m.probability.shape
    x0, y0 = m.origin
    return x0, x0 + cols * m.resolution, y0, y0 + rows * m.resolution


def draw_map(ax: Any, m: GridMap) -> Any:
    """The occupancy map on ax, dark = occupied, row 0 at the bottom; axes in metres."""
    image = ax.imshow(m.probability, cmap="gray_r", vmin=0.0, vmax=1.0, origin="lower",
                      extent=extent(m), interpolation="nearest")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal")
    return image


def add_scale_bar(ax: Any, width_m: float) -> Any:
    """A 1, 2 or 5 x 10^k m bar in the lower left corner."""
    from matplotlib.font_manager import FontProperties
    from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar
    length = scale_bar_length_m(width_m)
    label = f"{length * 100:g} cm" if length < 1 else f"{length:g} m"
    bar = AnchoredSizeBar(ax.transData, length, label, "lower left", pad=0.4, sep=4,
                          color="black", frameon=True, size_vertical=width_m / 300,
                          fontproperties=FontProperties(size=9))
    ax.add_artist(bar)
    return bar


def track_of(log: str | Path) -> np.ndarray:
    """(n, 2) robot positions in metres of the frames with a valid pose in a native log."""
    frames = NativeDecoder().feed(Path(log).read_bytes())
    xy = [f.pose[:2] for f in frames if f.pose_valid]
    return np.asarray(xy, dtype=np.float64).reshape(-1, 2)


def figure(map_path: str | Path, log: str | Path | None = None) -> Any:
    """The figure `show` draws: map, scale bar, and the track if a log is given."""
    plt = pyplot()
    m = load_map(map_path)
    fig, ax = plt.subplots(figsize=(8, 8 * m.probability.shape[0] / max(m.probability.shape[1], 1)
                                    + 0.8))
    draw_map(ax, m)
    left, right, _, _ = extent(m)
    add_scale_bar(ax, right - left)
    if log is not None:
        xy = track_of(log)
        if len(xy) == 0:
            raise InputError(f"{log}: no frame with a valid pose (is it a native frame log?)")
        ax.plot(xy[:, 0], xy[:, 1], "-", color="tab:blue", lw=1.2, label="track")
        ax.plot(xy[:1, 0], xy[:1, 1], "o", color="tab:green", label="start")
        ax.plot(xy[-1:, 0], xy[-1:, 1], "s", color="tab:red", label="end")
        ax.legend(loc="upper right", fontsize=8)
    ax.set_title(Path(map_path).name)
    fig.tight_layout()
    return fig


def figure_formats() -> list[str]:
    """The file formats matplotlib writes, by suffix (png, pdf, svg, ...)."""
    pyplot()
    from matplotlib.backend_bases import FigureCanvasBase
    return sorted(FigureCanvasBase.get_supported_filetypes())


def check_out(out: str, inputs: Sequence[tuple[str, str | None]] = ()) -> None:
    """Refuses an --out before anything is drawn: a folder, a suffix that
    names no format matplotlib writes (it would draw, then fail), or what
    check_outputs refuses (an input, a missing or read-only folder)."""
    path = Path(out)
    if path.is_dir():
        raise UsageError(f"--out {out} is a folder: give a file such as {path / 'map.png'}")
    formats = figure_formats()
    if path.suffix[1:].lower() not in formats:
        raise UsageError(f"--out {out}: the name must end in a figure format, one of "
                         f"{', '.join('.' + f for f in formats)}")
    check_outputs([(f"--out {out}", path)], file_inputs(inputs))


def check_map_path(path: str) -> None:
    if Path(path).is_dir():
        raise InputError(f"map {path} is a folder: give the map's .yaml (or its .pgm)")


def main(argv: list[str]) -> int:
    ap = OneLineParser(prog="sonarbridge show", description=__doc__)
    ap.add_argument("map", metavar="MAP.yaml", help="a map_server map (the .yaml, or its .pgm)")
    ap.add_argument("--log", help="the frame log the map came from: draws the track")
    ap.add_argument("--out", metavar="FIG.png", help="write the figure instead of opening a window")
    args = ap.parse_args(argv)
    try:
        check_map_path(args.map)
        if args.out:
            check_out(args.out, [(f"MAP {args.map}", args.map), (f"--log {args.log}", args.log)])
        fig = figure(args.map, args.log)
        if args.out:
            suffix = Path(args.out).suffix[1:].lower()
            write_atomically({Path(args.out): lambda f: fig.savefig(f, format=suffix, dpi=120)})
        elif interactive(pyplot()):
            pyplot().show()
        else:
            raise UsageError(f"no window to draw in (matplotlib backend {pyplot().get_backend()}, "
                             f"no display?): give --out FIG.png")
    except USER_ERRORS as exc:
        print(f"sonarbridge show: {one_line(exc)}", file=sys.stderr)
        return 1
    return 0
