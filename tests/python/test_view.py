"""Maps people can read: the PNG's scale bar, `sonarbridge show` and the
live `--view` window, headless (MPLBACKEND=Agg)."""
from __future__ import annotations

import math
import os
import subprocess
import sys

import numpy as np
import pytest

import sonarbridge as sb
from sonarbridge import mapio
from sonarbridge import protocol as proto

PY = sys.executable
os.environ["MPLBACKEND"] = "Agg"
mpl = pytest.importorskip("matplotlib")


def test_scale_bar_lengths():
    assert mapio.scale_bar_length_m(70.0) == 10.0
    assert mapio.scale_bar_length_m(20.0) == 5.0
    assert mapio.scale_bar_length_m(12.0) == 2.0
    assert mapio.scale_bar_length_m(3.0) == 0.5


def test_png_scale_bar_is_as_long_as_it_says(tmp_path):
    """The bar's black run in the saved PNG, in cells, times the resolution,
    is the length the rule picked (5 m on a 20 m map)."""
    res = 0.1
    p = np.zeros((100, 200), np.float32)          # all free: white, so the bar stands out
    mapio.save_map(tmp_path / "m.pgm", p, res, (0.0, 0.0))
    img = mapio.for_people(mapio.to_pixels(p), res)
    scale = img.shape[1] // 200                     # pixels per cell
    runs = [np.diff(np.flatnonzero(np.diff(np.r_[0, row == 0, 0]))) for row in img[-30:]]
    longest = max(int(r[::2].max()) if r.size else 0 for r in runs)
    assert longest * res / scale == pytest.approx(5.0, abs=res)
    # The PGM the robots read stays the map itself: no bar in it.
    pgm = (tmp_path / "m.pgm").read_bytes()
    assert pgm.endswith(bytes([255]) * (100 * 200))


def _drive_log(path, n=40):
    frames = [proto.Frame(k, 0, 1000 + 50 * k, 2000, 0, proto.FLAG_POSE_VALID, (1200,) * 12)
              for k in range(n)]
    path.write_bytes(b"".join(proto.encode(f) for f in frames))
    return [(1.0 + 0.05 * k, 2.0) for k in range(n)]


def test_show_draws_metres_scale_bar_and_track(tmp_path):
    from sonarbridge.show import figure
    m = sb.Mapper(6.0, 4.0, 0.05, (-1.0, 0.5))
    m.save(tmp_path / "m.pgm")
    track = _drive_log(tmp_path / "d.log")
    fig = figure(tmp_path / "m.yaml", tmp_path / "d.log")
    ax = fig.axes[0]
    assert ax.get_xlabel() == "x [m]" and ax.get_ylabel() == "y [m]"
    assert ax.images[0].get_extent() == pytest.approx([-1.0, 5.0, 0.5, 4.5])
    line = ax.lines[0]
    assert np.allclose(np.c_[line.get_xdata(), line.get_ydata()], track)
    from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar
    bars = [a for a in ax.artists if isinstance(a, AnchoredSizeBar)]
    assert len(bars) == 1 and bars[0].txt_label.get_text() == "1 m"


def test_show_command_writes_a_figure(tmp_path):
    m = sb.Mapper(6.0, 4.0, 0.05, (0.0, 0.0))
    m.save(tmp_path / "m.pgm")
    _drive_log(tmp_path / "d.log")
    res = subprocess.run([PY, "-m", "sonarbridge", "show", "m.yaml", "--log", "d.log", "--out",
                          "f.png"], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "f.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    res = subprocess.run([PY, "-m", "sonarbridge", "show", "nope.yaml", "--out", "f.png"],
                         cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert res.returncode == 1 and len(res.stderr.splitlines()) == 1


def test_live_view_follows_the_bridge():
    from sonarbridge.bridge import Bridge
    from sonarbridge.logmeta import LogMeta
    from sonarbridge.view import LiveView, sensor_poses
    m = sb.Mapper(8.0, 6.0, 0.1, (0.0, 0.0))
    bridge = Bridge(m, proto.NativeDecoder())
    view = LiveView(LogMeta.of(m))
    ranges = (900,) * 11 + (0xFFFF,)
    theta = 0.5
    bridge.feed(b"".join(proto.encode(proto.Frame(k, 0, 3000, 2500, int(theta * 1e6),
                                                  proto.FLAG_POSE_VALID, ranges)) for k in range(5)))
    assert view.update(bridge, force=True)
    assert np.array_equal(view.image.get_array(), m.probability())
    assert view.robot.center == pytest.approx((3.0, 2.5))
    expected = sensor_poses((3.0, 2.5, theta), m.rig)
    for k, cone in enumerate(view.cones):
        s = m.rig.sensors[k]
        assert cone.center == pytest.approx(expected[k][:2])
        assert cone.r == pytest.approx(0.9 if k < 11 else s.z_max_m)   # no echo: the whole cone
        assert cone.theta2 - cone.theta1 == pytest.approx(math.degrees(s.cone_rad))
        assert (cone.theta1 + cone.theta2) / 2 == pytest.approx(math.degrees(expected[k][2]))
    assert not view.update(bridge)          # nothing new: no redraw
    view.close()


def test_sensor_poses_turn_with_the_robot():
    from sonarbridge.view import sensor_poses
    rig = sb.Rig((sb.Sensor(0.2, 0.0, 0.0),), "one")
    (x, y, yaw), = sensor_poses((1.0, 1.0, math.pi / 2), rig)
    assert (x, y, yaw) == pytest.approx((1.0, 1.2, math.pi / 2))


def test_view_option_runs_headless(tmp_path):
    _drive_log(tmp_path / "d.log", 60)
    res = subprocess.run([PY, "-m", "sonarbridge", "--replay", "d.log", "--view", "--map-size",
                          "8x6", "--origin", "0,0"], cwd=tmp_path, capture_output=True, text=True,
                         timeout=120, env=dict(os.environ, MPLBACKEND="Agg"))
    assert res.returncode == 0, res.stderr


@pytest.mark.parametrize("args,needle", [
    (["m.yaml", "--out", "fig.txt"], "--out fig.txt: the name must end in a figure format, one of "
                                     ".avif, .eps, .gif, .jpeg, .jpg, .pdf, .pgf, .png"),
    (["m.yaml", "--out", "fig"], "--out fig: the name must end in a figure format"),
    (["m.yaml", "--out", "sub"], "--out sub is a folder"),
    (["sub", "--out", "f.png"], "map sub is a folder: give the map's .yaml"),
    (["nope.yaml", "--out", "f.png"], "map nope.yaml: No such file or directory"),
    (["not_a_map.yaml", "--out", "f.png"], "map not_a_map.yaml: not a map_server YAML"),
    (["m.yaml", "--log", "sub", "--out", "f.png"], "sub: Is a directory"),
    (["m.yaml", "--log", "not_a_map.yaml", "--out", "f.png"], "no frame with a valid pose"),
    # Found in the new-user run: a bare "No such file or directory" after drawing.
    (["m.yaml", "--out", "nosuch/f.png"], "--out nosuch/f.png: folder"),
    (["m.yaml", "--log", "m.png", "--out", "m.png"], "--out m.png: the same file as --log m.png"),
])
def test_show_refuses_bad_input_in_one_line_writing_nothing(tmp_path, args, needle):
    """matplotlib raised its own ValueError for --out fig.txt after drawing
    the map, and --out fig wrote fig.png; each is one line, exit 1, no file."""
    sb.Mapper(2.0, 2.0, 0.1).save(tmp_path / "m.pgm")
    (tmp_path / "sub").mkdir()
    (tmp_path / "not_a_map.yaml").write_text("rooms: 3\n")
    before = set(tmp_path.iterdir())
    res = subprocess.run([PY, "-m", "sonarbridge", "show", *args], cwd=tmp_path,
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 1 and "Traceback" not in res.stderr
    assert len(res.stderr.splitlines()) == 1 and needle in res.stderr, res.stderr
    assert set(tmp_path.iterdir()) == before and not any((tmp_path / "sub").iterdir())


def test_show_without_a_window_asks_for_out(tmp_path):
    sb.Mapper(2.0, 2.0, 0.1).save(tmp_path / "m.pgm")
    res = subprocess.run([PY, "-m", "sonarbridge", "show", "m.yaml"], cwd=tmp_path,
                         capture_output=True, text=True, timeout=120,
                         env=dict(os.environ, MPLBACKEND="Agg"))
    assert res.returncode == 1 and "give --out FIG.png" in res.stderr
    assert len(res.stderr.splitlines()) == 1


def test_png_label_glyphs_are_drawn():
    """'5 m' on a 20 m map: above the bar, the dark pixels of a 5 (11 of its
    15 glyph cells) and an m (10 of 25), each cell k x k pixels."""
    img = mapio.for_people(mapio.to_pixels(np.zeros((100, 200), np.float32)), 0.1)
    k = img.shape[1] // 240
    dark_per_row = (img == 0).sum(axis=1)
    bar_row = int(np.argmax(dark_per_row))
    label = img[:bar_row - 2 * k]            # the ticks reach k above the bar
    assert (label == 0).sum() == (11 + 10) * k * k
