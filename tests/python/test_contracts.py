"""What users rely on: bad input is refused with a clear error and loses
nothing; no input poisons the map; the grid's layout and units."""
from __future__ import annotations

import math
import os

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import sonarbridge as sb
from conftest import ROOT

any_float = st.floats(allow_nan=True, allow_infinity=True, width=32)
range_like = st.one_of(st.floats(-1, 8, width=32), any_float,
                       st.sampled_from([math.inf, math.nan, 0.0, 3.0, -0.0, 1e30]))
pose_like = st.tuples(st.one_of(st.floats(-3, 13), any_float),
                      st.one_of(st.floats(-3, 13), any_float),
                      st.one_of(st.floats(-10, 10), any_float))


WORLD_MAX_M = 262144 * 0.1   # sonarmap.h's world range at 0.1 m cells


@pytest.mark.parametrize("method", ["fm", "ism"])
@settings(max_examples=60, deadline=None)
@given(frames=st.lists(st.tuples(pose_like, st.lists(range_like, min_size=10, max_size=13)),
                       min_size=1, max_size=12))
def test_no_input_poisons_the_map(method, frames):
    m = sb.Mapper(10.0, 10.0, 0.1, (0.0, 0.0), sb.Rig.paper12(), method=method)
    p = m.params
    lo, hi = ((-p["logit_max"], p["logit_max"]) if method == "fm"
              else (p["ism_logit_min"], p["ism_logit_max"]))
    for pose, ranges in frames:
        before = m.logits().copy()
        rejected = m.stats.rejected
        try:
            m.update(pose, ranges)
        except sb.SonarmapError:
            assert m.stats.rejected == rejected + 1
            assert np.array_equal(m.logits(), before), "a refused frame changed the map"
            # Beyond the world range (sonarmap.h: SM_WORLD_MAX_CELLS cells,
            # here at 0.1 m) for the robot, or for a sensor 0.25 m from it.
            bad_pose = (not all(math.isfinite(v) for v in pose) or
                        max(abs(pose[0]), abs(pose[1])) > WORLD_MAX_M - 0.25)
            bad_range = any(math.isnan(r) or r < 0 for r in ranges)
            assert bad_pose or bad_range or len(ranges) != 12
        else:
            assert all(math.isfinite(v) for v in pose) and len(ranges) == 12
            assert max(abs(pose[0]), abs(pose[1])) <= WORLD_MAX_M
            assert not any(math.isnan(r) or r < 0 for r in ranges), "a bad range was accepted"
        cells = m.logits()
        assert np.isfinite(cells).all()
        assert cells.min() >= lo and cells.max() <= hi


def test_errors_name_the_problem():
    m = sb.Mapper(5.0, 5.0, 0.1)
    with pytest.raises(sb.BadPoseError, match="pose is not finite"):
        m.update((1.0, math.nan, 0.0), [1.0] * 12)
    with pytest.raises(sb.BadReadingError, match="NaN or negative"):
        m.update((1.0, 1.0, 0.0), [1.0] * 11 + [-0.2])
    with pytest.raises(sb.SensorCountError):
        m.update((1.0, 1.0, 0.0), [1.0] * 5)
    with pytest.raises(sb.SensorCountError):
        m.update_subset((1.0, 1.0, 0.0), [12], [1.0])
    with pytest.raises(TypeError, match="unknown mapper parameter"):
        sb.Mapper(5.0, 5.0, 0.1, learning_rat=3.0)
    with pytest.raises(sb.ParameterError):
        sb.Mapper(5.0, 5.0, 0.1, learning_rate=-1.0)
    with pytest.raises(sb.ParameterError):
        sb.Mapper(5.0, 5.0, 0.1, method="laser")
    # An integer field from a TOML [model] table or JSON arrives as 1.0: taken.
    # Anything not whole, or not a number, is a ParameterError, not cffi's TypeError.
    assert sb.Mapper(5.0, 5.0, 0.1, method="ism", clear_on_no_echo=1.0).params["clear_on_no_echo"] == 1
    for bad in (1.5, 2.0 ** 40, math.nan, "1", True):
        with pytest.raises(sb.ParameterError, match="clear_on_no_echo"):
            sb.Mapper(5.0, 5.0, 0.1, method="ism", clear_on_no_echo=bad)
    with pytest.raises(sb.ParameterError, match="sigma_m = 'wide': not a number"):
        sb.Mapper(5.0, 5.0, 0.1, sigma_m="wide")
    assert isinstance(sb.BadPoseError(-12), ValueError)
    # Found in the new-user run: a plain ValueError, an OverflowError and
    # numpy's "array is too big" (none an sb.SonarmapError, as README says).
    for width, needle in ((math.nan, "want two finite sizes"), (math.inf, "want two finite sizes"),
                          ("5", "want finite numbers"), (1e12, r"the limit is 1e\+08")):
        with pytest.raises(sb.ParameterError, match=needle):
            sb.Mapper(width, 5.0, 0.1)
    assert sb.Mapper(np.float32(5.0), 5.0, 0.1).shape == (50, 50)
    for kw in ({"width": 10 ** 400}, {"resolution": 10 ** 400}, {"origin": (10 ** 400, 0)},
               {"origin": (0,)}, {"resolution": "0.1"}):     # an OverflowError, an IndexError, ...
        with pytest.raises(sb.ParameterError, match="want finite numbers"):
            sb.Mapper(**{"width": 5.0, "height": 5.0, **kw})


def test_input_the_core_cannot_see_is_refused_as_the_core_would():
    """Conversions on the way to int32 / float32 must not turn bad input
    into good: the review found index 2**32 + 1 applied as sensor 1 (an
    int32 cast wraps). Ranges are rounded to float32 as C rounds a double:
    -1e-30 stays negative (refused), -1e-50 is below float32's least
    subnormal and becomes a zero range (a short reading, raised to z_min)."""
    m = sb.Mapper(5.0, 5.0, 0.1)
    pose = (2.5, 2.5, 0.0)
    before = m.logits().copy()
    for ranges in ([1.0] * 11 + [-1e-30], np.array([1.0] * 11 + [-1e-30])):
        with pytest.raises(sb.BadReadingError):
            m.update(pose, ranges)
    with pytest.raises(sb.BadReadingError):
        m.update_subset(pose, [3], [-1e-30])
    for index in ([2**32 + 1], np.array([2**32 + 1], np.int64), [-(2**32) + 1], [12]):
        with pytest.raises(sb.SensorCountError):
            m.update_subset(pose, index, [1.0])
    assert m.stats.rejected == 7, "each refusal goes through the core and is counted"
    assert m.stats.readings == 0 and np.array_equal(m.logits(), before)
    for bad_pose in ((1.0, 2.0), ("a", 1.0, 0.0), None, (1.0, 2.0, 3.0, 4.0), (10**400, 2.5, 0.0)):
        with pytest.raises(sb.BadPoseError):
            m.update(bad_pose, [1.0] * 12)
    for bad in (["a"] * 12, [10**400] * 12, ["a"] * 5):
        with pytest.raises(sb.BadReadingError):
            m.update(pose, bad)
    with pytest.raises(sb.SensorCountError):
        m.update_subset(pose, [1.5], [1.0])
    with pytest.raises(sb.SensorCountError):
        m.update_subset(pose, [1, 2], [1.0])
    with pytest.raises(sb.BadPoseError):
        m.cone_cells((1.0, 2.0), 0)
    assert np.array_equal(m.logits(), before)
    m.update(pose, [1e40] * 6 + list(np.full(6, 1e40)))   # beyond float32: no echoes
    assert m.stats.no_echo == 12
    m.update((2.0, 2.5, 0.0), [-1e-50] * 12)
    assert m.stats.short_reads == 12
    m.update((1.5, 2.5, 0.0), np.full(12, 1e40))           # a float64 array alike
    assert m.stats.no_echo == 24


def test_rig_validation_names_the_sensor():
    rig = sb.Rig.paper12()
    bad = sb.Rig(rig.sensors[:3] + (sb.Sensor(0.0, 0.0, 0.0, cone_rad=4.0),), "bad")
    with pytest.raises(sb.RigError, match="sensor 3.*cone angle"):
        bad.check(0.1)
    with pytest.raises(sb.RigError, match="z_min < z_max"):
        sb.Mapper(5.0, 5.0, 0.1, rig=rig.with_sensors(z_min_m=3.0))
    with pytest.raises(sb.RigError, match="SM_MAX_CONE_CELLS"):
        sb.Mapper(5.0, 5.0, 0.01, rig=rig)


def test_rows_start_at_the_lowest_y():
    """One sensor pointing up (+y) from near the bottom: the free cells it
    reports appear in low rows, and world_to_cell agrees."""
    rig = sb.Rig((sb.Sensor(0.0, 0.0, math.pi / 2, cone_rad=0.3),), "up")
    m = sb.Mapper(4.0, 6.0, 0.1, (-2.0, -1.0), rig=rig)
    assert m.shape == (60, 40)
    for _ in range(5):
        m.update((0.0, -0.5, 0.0), [math.inf])
    P = m.probability()
    assert m.world_to_cell(0.0, -0.5) == (5, 20)
    # Column 20's centre is 0.05 m off the axis: inside the cone from 0.33 m.
    assert P[8:30, 20].max() < 0.3          # rows 8.. (0.35 m) up to 2.5 m
    assert np.allclose(P[5:8, 20], 0.5)     # 0.05 .. 0.25 m: beside the cone
    assert np.allclose(P[40:, :], 0.5)      # far above: untouched
    assert np.allclose(P[:4, :], 0.5)       # below the sensor: untouched


def test_logits_view_is_zero_copy_and_read_only():
    m = sb.Mapper(3.0, 3.0, 0.1)
    view = m.logits()
    assert not view.flags.writeable
    m.update((1.5, 1.5, 0.0), [0.5] * 12)
    assert np.array_equal(view, m.logits())  # follows updates: same buffer
    assert view.min() < 0.0
    p = m.probability()
    assert p.dtype == np.float32
    assert np.allclose(p, 1 / (1 + np.exp(-view.astype(np.float64))), atol=1e-6)


def test_short_and_no_echo_readings_are_counted():
    m = sb.Mapper(6.0, 6.0, 0.1)
    m.update((3.0, 3.0, 0.0), [0.01, math.inf, 3.0, 9.0] + [1.0] * 8)
    s = m.stats
    assert (s.frames, s.short_reads, s.no_echo, s.readings) == (1, 1, 3, 12)


def test_save_writes_a_map_server_pair_and_png(tmp_path):
    m = sb.Mapper(4.0, 2.0, 0.05, (-1.0, 3.0))
    m.update((0.0, 4.0, 0.0), [1.0] * 12)
    written = m.save(tmp_path / "map.pgm")
    assert sorted(p.name for p in written) == ["map.pgm", "map.png", "map.yaml"]
    yaml = (tmp_path / "map.yaml").read_text()
    assert "image: map.pgm" in yaml and "resolution: 0.05" in yaml
    assert "origin: [-1, 3, 0.0]" in yaml and "negate: 0" in yaml
    back = sb.load_map(tmp_path / "map.yaml")
    assert back.probability.shape == (40, 80)
    assert back.resolution == 0.05 and back.origin == (-1.0, 3.0)
    assert np.max(np.abs(back.probability - m.probability())) <= 0.5 / 255 + 1e-6
    assert (tmp_path / "map.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporaries left


def test_rig_from_toml(tmp_path):
    path = tmp_path / "ring.toml"
    path.write_text('name = "ring8"\n[defaults]\ncone_deg = 60\nz_max_m = 4.0\n'
                    "[ring]\ncount = 8\nradius_m = 0.2\n")
    rig = sb.Rig.from_toml(path)
    assert rig.name == "ring8" and len(rig) == 8
    assert rig.sensors[2].yaw_rad == pytest.approx(math.pi / 2)
    assert rig.sensors[2].y_m == pytest.approx(0.2)
    assert rig.sensors[0].cone_rad == pytest.approx(math.radians(60))
    assert rig.sensors[0].z_max_m == 4.0
    p3dx = sb.Rig.named("pioneer-p3dx")
    assert len(p3dx) == 16 and p3dx.sensors[3].yaw_rad == pytest.approx(math.radians(10))
    p3dx.check(0.1)
    path.write_text("[[sensor]]\nx_m = 0\ny_m = 0\nyaw_deg = 0\nbogus = 1\n")
    with pytest.raises(sb.InputError, match="unknown key .bogus."):
        sb.Rig.from_toml(path)
    path.write_text("[[sensor]\n")
    with pytest.raises(sb.InputError, match="rig file .*: "):
        sb.Rig.from_toml(path)


def test_one_error_root_and_only_c_errors_carry_a_status(tmp_path):
    """Every refusal is a SonarbridgeError; a C status only where the
    library said it: a rig file's typo is not a libsonarmap code."""
    from sonarbridge import errors
    path = tmp_path / "r.toml"
    path.write_text("[[sensor]]\nx_m = 0\ny_m = 0\nyaw_deg = 0\nbogus = 1\n")
    with pytest.raises(sb.SonarbridgeError) as caught:
        sb.Rig.from_toml(path)
    assert not hasattr(caught.value, "status") and isinstance(caught.value, ValueError)
    with pytest.raises(sb.SonarbridgeError) as caught:
        sb.Mapper(5.0, 5.0, 0.1, learning_rate=-1.0)
    assert caught.value.status < 0 and isinstance(caught.value, sb.SonarmapError)
    from sonarbridge.importers import ImportFailed
    for cls in (ImportFailed, errors.CalibrationError, errors.UsageError, errors.SourceError,
                errors.PortGone, errors.MissingExtra):
        assert issubclass(cls, sb.SonarbridgeError) and not issubclass(cls, sb.SonarmapError)


def test_saved_maps_are_readable_by_others(tmp_path):
    old = os.umask(0o022)
    try:
        sb.Mapper(2.0, 2.0, 0.1).save(tmp_path / "m.pgm")
    finally:
        os.umask(old)
    for name in ("m.pgm", "m.yaml", "m.png"):
        assert (tmp_path / name).stat().st_mode & 0o777 == 0o644, name


@pytest.mark.parametrize("count,needle", [('"x"', "count must be a number"),
                                          ("1e9", "count must be a whole 1..32"),
                                          ("2.5", "count must be a whole"), ("0", "count must be a whole")])
def test_a_bad_ring_count_is_named_before_any_sensor_is_made(tmp_path, count, needle):
    """A typed 1e9 must not build a billion sensors before the size check."""
    path = tmp_path / "r.toml"
    path.write_text(f"[ring]\ncount = {count}\nradius_m = 0.2\n")
    with pytest.raises(sb.InputError, match=f"r.toml \\[ring\\]: {needle}"):
        sb.Rig.from_toml(path)


def test_lazy_public_names_match_the_type_checkers_view():
    """sonarbridge loads its public names on first use (_HOME); the
    TYPE_CHECKING imports that give type checkers the same names must list
    exactly those, from the same modules, and every name must load."""
    import ast
    import sonarbridge
    tree = ast.parse((ROOT / "python" / "sonarbridge" / "__init__.py").read_text())
    block = next(n for n in tree.body if isinstance(n, ast.If) and getattr(n.test, "id", "") == "TYPE_CHECKING")
    typed = {a.name: imp.module for imp in block.body for a in imp.names}
    assert typed == sonarbridge._HOME
    assert all(getattr(sonarbridge, name) is not None for name in sonarbridge.__all__)


def test_submodules_are_attributes_of_the_package():
    """`import sonarbridge; sonarbridge.rig.Rig` worked before the names
    loaded lazily and still does; an unknown name is an AttributeError."""
    import subprocess
    import sys
    code = ("import sonarbridge; print(sonarbridge.rig.Rig.__name__, sonarbridge.protocol.Frame.__name__, "
            "hasattr(sonarbridge, 'no_such_thing'))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.stdout.split() == ["Rig", "Frame", "False"], out.stderr
