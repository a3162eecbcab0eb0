"""The two rig readers, one per language: Rig.named / Rig.from_toml (the
bridge, the mapper) and firmware_sim/rigfile.c (the simulator, which users
run with --rig RIG.toml themselves). firmware_sim --print-rig shows what
it read; every field of every sensor must equal, in float32, what Python
read from the same name, and a file one refuses the other refuses too."""
from __future__ import annotations

import re
import subprocess
import tomllib
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import sonarbridge as sb
from sonarbridge.rig import Rig, rig_source, shipped_rigs
from conftest import ROOT

FWSIM = str(ROOT / "build" / "firmware_sim")

# Tables and forms a rig file may use that the shipped rigs do not all show.
WRITTEN = {
    "ring": "[defaults]\ncone_deg = 25\nz_max_m = 4.5\n"
            "[ring]\ncount = 8\nradius_m = 0.2\nfirst_yaw_deg = 22.5\n",
    "tables_and_ring": 'name = "mixed"\n[defaults]\nz_min_m = 0.2\np_max = 0.7\n'
                       "[[sensor]]\nx_m = 0.1\ny_m = -0.05\nyaw_rad = -0.5\nsigma_phi_deg = 9\n"
                       "[[sensor]]\nx_m = -0.1\ny_m = 0.05\nyaw_deg = 180\nz_max_m = 2.5\n"
                       "[ring]\ncount = 3\nradius_m = 0.3\n",
    "mount_in_defaults": "[defaults]\ny_m = 0.0\n[[sensor]]\nx_m = 0.2\nyaw_deg = 0\n",
    "bridge_tables": "[arcos]\ndist_conv_factor = 1.0\n[model]\nsigma_m = 0.08\n"
                     "[[sensor]]\nx_m = 0.2\ny_m = 0\nyaw_deg = 10\n",
    # TOML's number forms (firmware_sim read 1_0 as not a number).
    "toml_numbers": "[defaults]\nz_max_m = 2_5e-1\n[[sensor]]\nx_m = +0.2\ny_m = -0\n"
                    "yaw_deg = 1_0\ncone_deg = 0x1E\nz_max_m = 1E1\n"
                    "[ring]\ncount = 0b11\nradius_m = 0.2_5\nfirst_yaw_deg = 0o17\n",
    # Comments longer than firmware_sim's line buffer (its tail once became a
    # line of its own: "z_max_m = 2.5" here, read as a key).
    "long_comments": "#" + "a" * 510 + "z_max_m = 2.5\n[defaults]\nz_max_m = 1.5\n"
                     "[[sensor]]\nx_m = 0\ny_m = 0\nyaw_deg = 0  # " + "b" * 600 + " cone_deg = 5\n",
    # Hex, octal and binary past 2^64 (firmware_sim's strtoull stopped there).
    "integers_past_2_64": "[[sensor]]\nx_m = 0\ny_m = 0\nyaw_deg = 0xFFFFFFFFFFFFFFFFFFFF\n"
                          "[[sensor]]\nx_m = 0\ny_m = 0\nyaw_deg = 0o7777777777777777777777777\n"
                          "[[sensor]]\nx_m = 0\ny_m = 0\nyaw_deg = 0b" + "1" * 70 + "\n",
    # TOML's other spellings of the same keys and tables (fuzz_rigagree:
    # firmware_sim refused them), and a '#' inside the name, not a comment.
    "toml_spellings": 'name = "no # comment \\u00e9"  # one\n[ defaults ]\n"cone_deg" = 30\n'
                      "[[ sensor ]]\n'x_m' = 0.2\ny_m = 0\nyaw_deg = 0\n",
}

REFUSED = {
    "no y_m": "[[sensor]]\nx_m = 0.2\nyaw_deg = 0\n",
    "no yaw": "[[sensor]]\nx_m = 0.2\ny_m = 0\n",
    "ring without radius": "[ring]\ncount = 4\n",
    "unknown key": "[[sensor]]\nx_m = 0.2\ny_m = 0\nyaw_deg = 0\ncolour = 3\n",
    "unknown table": "[extras]\n[[sensor]]\nx_m = 0.2\ny_m = 0\nyaw_deg = 0\n",
    "not a number": '[[sensor]]\nx_m = "front"\ny_m = 0\nyaw_deg = 0\n',
    "no sensor": 'name = "empty"\n',
    "single [sensor] table": "[sensor]\nx_m = 0.2\ny_m = 0\nyaw_deg = 0\n",
    "yaw in degrees and radians": "[[sensor]]\nx_m = 0.2\ny_m = 0\nyaw_deg = 10\nyaw_rad = 0\n",
    "cone in degrees and radians": "[defaults]\ncone_deg = 30\ncone_rad = 0.5\n"
                                   "[[sensor]]\nx_m = 0.2\ny_m = 0\nyaw_deg = 0\n",
    "key given twice": "[[sensor]]\nx_m = 0.2\nx_m = 0.3\ny_m = 0\nyaw_deg = 0\n",
    "negative ring radius": "[ring]\ncount = 4\nradius_m = -1\n",
    "fractional ring count": "[ring]\ncount = 4.5\nradius_m = 0.2\n",
    "name not a string": "name = 5\n[[sensor]]\nx_m = 0.2\ny_m = 0\nyaw_deg = 0\n",
    "trailing text after a number": "[[sensor]]\nx_m = 0.2 0.3\ny_m = 0\nyaw_deg = 0\n",
    "not a TOML number": "[[sensor]]\nx_m = .5\ny_m = 0\nyaw_deg = 0\n",
    "a leading zero": "[[sensor]]\nx_m = 01\ny_m = 0\nyaw_deg = 0\n",
    "a stray underscore": "[[sensor]]\nx_m = 1_\ny_m = 0\nyaw_deg = 0\n",
    "[ring] twice": "[ring]\ncount = 4\nradius_m = 0.2\n[ring]\ncount = 4\n",
    "[model] twice": "[model]\n[[sensor]]\nx_m = 0.2\ny_m = 0\nyaw_deg = 0\n[model]\n",
    # firmware_sim once quoted the key as it was: a carriage return or a
    # terminal escape in the middle of its one-line message.
    "a control character in a key": "[[sensor]]\nx_m = 0.2\ny_m = 0\nyaw_deg = 0\n"
                                     "cone_\r\x1b[2Kdeg = 30\n",
    # TOML's integers have no bound: the bridge once let float()'s
    # OverflowError, int()'s digit limit and tomllib's RecursionError out.
    "an integer past float's range": "[[sensor]]\nx_m = 1" + "0" * 400 + "\ny_m = 0\nyaw_deg = 0\n",
    "an integer of 5000 digits": "[[sensor]]\nx_m = 1" + "0" * 5000 + "\ny_m = 0\nyaw_deg = 0\n",
    "a ring count past float's range": "[ring]\ncount = 1" + "0" * 400 + "\nradius_m = 0.2\n",
    "arrays nested 3000 deep": "a = " + "[" * 3000 + "]" * 3000 + "\n[[sensor]]\nx_m = 0.2\n"
                               "y_m = 0\nyaw_deg = 0\n",
    # TOML refuses these anywhere, comments too; firmware_sim took them.
    "a control character in a comment": "# \x01\n[[sensor]]\nx_m = 0.2\ny_m = 0\nyaw_deg = 0\n",
    "an unterminated name": 'name = "abc\n[[sensor]]\nx_m = 0.2\ny_m = 0\nyaw_deg = 0\n',
    "a name of a bad escape": 'name = "a\\q"\n[[sensor]]\nx_m = 0.2\ny_m = 0\nyaw_deg = 0\n',
    # The bridge read the file as text, in which a bare CR ends a line.
    "carriage returns before a newline": "[[sensor]]\r\r\nx_m = 0.2\ny_m = 0\nyaw_deg = 0\n",
    # firmware_sim's key trim stepped over every other character: "y_m g" was y_m.
    "a blank inside a key": "[[sensor]]\nx_m = 0.2\ny_m g = 0\nyaw_deg = 0\n",
    "an infinite default, overridden": "[defaults]\nyaw_deg = inf\n"
                                       "[[sensor]]\nx_m = 0.2\ny_m = 0\nyaw_rad = 0\n",
}


def c_reading(name: str) -> Rig:
    run = subprocess.run([FWSIM, "--rig", rig_source(name), "--print-rig"],
                         capture_output=True, text=True, timeout=30)
    assert run.returncode == 0, run.stderr
    return Rig.from_dict(tomllib.loads(run.stdout), where="--print-rig")


def as_float32(rig: Rig) -> np.ndarray:
    return np.array([[getattr(s, f.name) for f in fields(sb.Sensor)] for s in rig.sensors],
                    np.float32)


def written(tmp_path: Path, key: str, text: str) -> str:
    path = tmp_path / f"{key.replace(' ', '_')}.toml"
    path.write_text(text)
    return str(path)


@pytest.mark.parametrize("name", shipped_rigs() + [str(ROOT / "python" / "sonarbridge" / "rigs" / "robond8.toml")])
def test_shipped_rigs_read_alike(name):
    np.testing.assert_array_equal(as_float32(c_reading(name)), as_float32(Rig.named(name)))


@pytest.mark.parametrize("key", WRITTEN)
def test_written_rigs_read_alike(tmp_path, key):
    path = written(tmp_path, key, WRITTEN[key])
    python = Rig.named(path)
    np.testing.assert_array_equal(as_float32(c_reading(path)), as_float32(python))


def test_what_to_toml_writes_reads_alike(tmp_path):
    """A rig Python writes back (sonarbridge calibrate, the importers) is
    read by firmware_sim to the same float32 values."""
    rig = Rig.named("pioneer-p3dx").with_sensors(p_max=0.61, sigma_phi_rad=0.2)
    path = written(tmp_path, "written", rig.to_toml("test"))
    np.testing.assert_array_equal(as_float32(c_reading(path)), as_float32(rig))


@pytest.mark.parametrize("key", REFUSED)
def test_a_rig_one_reader_refuses_the_other_refuses(tmp_path, key):
    path = written(tmp_path, key, REFUSED[key])
    with pytest.raises(sb.SonarbridgeError, match=f"^(rig file )?{re.escape(path)}"):
        Rig.named(path)
    run = subprocess.run([FWSIM, "--rig", path, "--print-rig"], capture_output=True, text=True,
                         timeout=30)
    assert run.returncode == 1 and run.stderr.startswith("firmware_sim: rig "), run.stderr
    assert len(run.stderr.splitlines()) == 1


def test_a_multi_line_string_in_a_bridge_table_is_never_read_as_the_rig(tmp_path):
    """Found in review: firmware_sim skipped [arcos] line by line, so a
    [[sensor]] inside a multi-line string there became a second sensor the
    bridge's reader (tomllib) does not have. It refuses such a file now."""
    text = ("[[sensor]]\nx_m = 0.2\ny_m = 0\nyaw_deg = 0\n"
            '[arcos]\nnote = """\n[[sensor]]\nx_m = 0\ny_m = 0\nyaw_deg = 90 #"""\n')
    path = written(tmp_path, "ml", text)
    assert len(Rig.named(path).sensors) == 1
    run = subprocess.run([FWSIM, "--rig", path, "--print-rig"], capture_output=True, text=True,
                         timeout=30)
    assert run.returncode == 1 and len(run.stderr.splitlines()) == 1, run.stderr
    assert run.stderr.startswith(f"firmware_sim: rig {path}:6: a multi-line string"), run.stderr


def test_any_name_reads_back_from_to_toml(tmp_path):
    """to_toml once wrote a character past U+FFFF as JSON's surrogate pair,
    a TOML neither reader takes."""
    rig = Rig.paper12()
    rig = Rig(rig.sensors, 'robot \U0001F916 "q" \\ \x7f\t\u00e9')
    path = written(tmp_path, "name", rig.to_toml("a comment\nof two lines"))
    assert Rig.named(path).name == rig.name
    np.testing.assert_array_equal(as_float32(c_reading(path)), as_float32(rig))


def test_a_bare_name_means_the_shipped_rig_for_both(tmp_path, monkeypatch):
    """A local file called like a shipped rig does not change what either
    reads: the name resolves once (rig_source), for the mapper and the simulator."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "pioneer-p3dx").write_text("[[sensor]]\nx_m = 0\ny_m = 0\nyaw_deg = 0\n")
    assert len(Rig.named("pioneer-p3dx")) == 16
    assert len(c_reading("pioneer-p3dx")) == 16


# Any value where a rig file has a key: TOML's scalars, arrays and tables,
# with the keys a rig file uses (and one it does not).
_KEYS = sorted({"name", "defaults", "sensor", "ring", "model", "arcos", "mavlink", "count",
                "radius_m", "first_yaw_deg", "x_m", "y_m", "yaw_deg", "yaw_rad", "cone_deg",
                "z_max_m", "p_max", "sigma_m", "colour"})
_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers(-40, 40) | st.floats(allow_nan=True) | st.text(max_size=4),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.sampled_from(_KEYS), inner, max_size=4),
    max_leaves=12)


@settings(max_examples=400, deadline=None)
@given(st.dictionaries(st.sampled_from(_KEYS), _VALUES, max_size=5))
def test_any_malformed_rig_is_a_one_line_error(data):
    """Whatever shape a rig file's tables take, the bridge's reader returns
    a rig or refuses it with a message naming the file, never Python's own
    words (AttributeError, "'int' object is not iterable", ...)."""
    try:
        Rig.from_dict(data, where="r.toml")
    except sb.SonarbridgeError as exc:
        text = str(exc)
        assert text.startswith("r.toml") and "\n" not in text, text
        assert "object" not in text and "NoneType" not in text, text


# Lines of a rig file, good and bad, for rigs made at random.
_LINES = ["[[sensor]]", "[defaults]", "[ring]", "[sensor]", "[extra]", 'name = "n"', "name = n"] + [
    f"{key} = {value}"
    for key in ("x_m", "y_m", "yaw_deg", "yaw_rad", "cone_deg", "z_max_m", "p_max", "count",
                "radius_m", "first_yaw_deg", "colour")
    for value in ("0", "0.2", "-1", "4", "4.5", "33", '"a"', "1e3", "nan", "inf", "true", "0.1 0.2",
                  "1_0", "1__0", "0x1F", "0o17", "-0x1", "+3", ".5", "5.", "01", "1.5e+2")]
_BASES = [["[[sensor]]", "x_m = 0.2", "y_m = 0", "yaw_deg = 10"],
          ["[ring]", "count = 4", "radius_m = 0.2"],
          ['name = "n"', "[defaults]", "cone_deg = 30", "[[sensor]]", "x_m = 0.1", "y_m = 0.1",
           "yaw_rad = 1"]]


def _verdict(read) -> np.ndarray | None:
    try:
        return as_float32(read())
    except sb.SonarbridgeError:
        return None


def assert_readers_agree(path: Path, context: object = None) -> None:
    """Both readers accept the rig file with the same float32 fields, or
    both refuse it (firmware_sim's values are held to sm_rig_check as the
    bridge's are, since the simulator checks them before it runs). TOML's
    forms outside firmware_sim's subset (dotted keys, inline tables, arrays,
    multi-line strings) it may refuse, saying so. Also
    tests/fuzz/py/fuzz_rigagree.py's contract."""
    python = _verdict(lambda: Rig.named(str(path)))
    run = subprocess.run([FWSIM, "--rig", str(path), "--print-rig"], capture_output=True, text=True,
                         timeout=30)
    c = None if run.returncode else _verdict(lambda: Rig.from_dict(tomllib.loads(run.stdout), "c"))
    if c is None and "TOML firmware_sim does not read" in run.stderr:
        return
    assert (python is None) == (c is None), (context, run.stderr)
    if python is not None:
        np.testing.assert_array_equal(c, python)


@settings(max_examples=150, deadline=None)
@given(st.sampled_from(_BASES), st.lists(st.tuples(st.integers(0, 7), st.sampled_from(_LINES)),
                                         min_size=1, max_size=3))
def test_random_rigs_read_alike_or_are_refused_by_both(tmp_path_factory, base, inserts):
    """A working rig with up to three lines put in anywhere: both readers
    agree (assert_readers_agree). The bridge-only tables, whose contents
    firmware_sim skips, are left out."""
    lines = list(base)
    for at, line in inserts:
        lines.insert(min(at, len(lines)), line)
    path = tmp_path_factory.mktemp("rig") / "r.toml"
    path.write_text("\n".join(lines) + "\n")
    assert_readers_agree(path, lines)
