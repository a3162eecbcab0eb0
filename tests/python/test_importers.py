"""Importers: recorded formats in, native logs out. Each test writes its
own small input files; the expected frames are worked out here from the
format's definition, not read back from the importer."""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import sonarbridge as sb
from sonarbridge import importers
from sonarbridge.__main__ import main as cli
from sonarbridge.protocol import FLAG_POSE_VALID, NO_ECHO_MM, NativeDecoder

# Three frames of a RoboND log: standing, then moving and turning through
# 3590 (= -1 degree). Range 5010 is the log's no-echo value.
POSES = "1000 0 0 0\n1500 0 0 0\n2000 250 -40 3590\n"
MEAS = ("1000 5110 1190 2320 2360 5110 5110 2160 1190\n"
        "1500 5110 1190 2320 2360 5110 5110 2160 1190\n"
        "2000 1000 4990 5000 170 300 5010 2160 1210\n")


def write(tmp: Path, name: str, text: str | bytes) -> str:
    p = tmp / name
    p.write_bytes(text if isinstance(text, bytes) else text.encode())
    return str(p)


def decode(log: Path) -> list:
    dec = NativeDecoder()
    frames = dec.feed(log.read_bytes())
    assert dec.stats.crc_errors == dec.stats.bad_headers == dec.stats.bytes_discarded == 0
    return frames


def robond(tmp: Path, poses: str | bytes = POSES, meas: str | bytes = MEAS, *extra: str) -> tuple[int, Path]:
    log = tmp / "corridor.log"
    rc = importers.main(["robond", write(tmp, "poses.txt", poses), write(tmp, "measurement.txt", meas),
                         "--rig", "robond8", "-o", str(log), *extra])
    return rc, log


def test_robond_frames_follow_the_format(tmp_path):
    rc, log = robond(tmp_path)
    assert rc == 0
    frames = decode(log)
    assert [f.seq for f in frames] == [0, 1, 2]
    assert [f.timestamp_us for f in frames] == [1_000_000, 1_500_000, 2_000_000]
    assert all(f.flags == FLAG_POSE_VALID for f in frames)
    last = frames[2]
    assert (last.x_mm, last.y_mm) == (250, -40)
    assert last.theta_urad == round(math.radians(-1.0) * 1e6)          # 3590 tenths = -1 degree
    # >= 5000 mm is no echo; 4990 and 170 (= z_min) are echoes, kept to the mm.
    assert last.range_mm == (1000, 4990, NO_ECHO_MM, 170, 300, NO_ECHO_MM, 2160, 1210)
    assert frames[0].range_mm[0] == NO_ECHO_MM and frames[0].range_mm[1] == 1190


def test_robond_rig_file_is_written_and_reads_back(tmp_path):
    rc, log = robond(tmp_path)
    assert rc == 0
    rig = sb.Rig.from_toml(tmp_path / "corridor.rig.toml")
    yaws = [round(math.degrees(s.yaw_rad), 6) for s in rig.sensors]
    assert yaws == [-90, -37.5, -22.5, -7.5, 7.5, 22.5, 37.5, 90]        # the README's column order
    assert {(s.z_min_m, s.z_max_m) for s in rig.sensors} == {(0.17, 5.0)}
    assert rig.sensors == sb.Rig.named("robond8").sensors


def test_robond_replays_to_the_map_of_its_frames(tmp_path):
    rc, log = robond(tmp_path)
    assert rc == 0
    out = tmp_path / "map.pgm"
    assert cli(["--replay", str(log), "--rig", str(tmp_path / "corridor.rig.toml"), "--map-size", "20x20",
                "--origin=-10,-10", "--out", str(out), "--save-every", "0"]) == 0
    # The same frames fed to a mapper by hand, quantised as docs/protocol.md says.
    m = sb.Mapper(20, 20, 0.1, (-10, -10), sb.Rig.named("robond8"))
    theta = [0.0, 0.0, round(math.radians(-1.0) * 1e6) * 1e-6]
    for (line, th) in zip(MEAS.splitlines(), theta):
        t, *mm = (int(v) for v in line.split())
        pose = (0.0, 0.0, 0.0) if t < 2000 else (0.25, -0.04, th)
        m.update(pose, [math.inf if r >= 5000 else r * 1e-3 for r in mm])
    got = sb.load_map(tmp_path / "map.yaml").probability
    want = sb.load_map(m.save(tmp_path / "want.pgm")[1]).probability
    assert m.stats.frames == 3 and np.array_equal(got, want)


def test_an_imported_log_replays_with_no_flags(tmp_path):
    """The importer writes LOG.meta.json with the rig: --replay LOG alone maps
    every frame with robond8 (the default paper12 would reject all of them)."""
    rc, log = robond(tmp_path)
    assert rc == 0
    assert sb.logmeta.read_meta(log).rig.sensors == sb.Rig.named("robond8").sensors
    stats = tmp_path / "s.json"
    assert cli(["--replay", str(log), "--out", str(tmp_path / "m.pgm"), "--stats-json", str(stats)]) == 0
    assert json.loads(stats.read_text())["updates"] == 3


@pytest.mark.parametrize("poses,meas,needle", [
    (POSES, MEAS.rsplit("\n", 2)[0] + "\n", "measurement.txt:2: ends after 2 frames"),
    (POSES, MEAS[:-12] + "\n", "measurement.txt:3: 7 fields, expected 9"),
    (POSES.replace("250", "2x0"), MEAS, "poses.txt:3: x_mm '2x0' is not a number"),
    (POSES, MEAS.replace("2320", "nan", 1), "measurement.txt:1: range 3 'nan' is not finite"),
    (POSES, MEAS.replace("1190", "-5", 1), "measurement.txt:1: range 2 is negative"),
    (POSES.replace("1500", "1600"), MEAS, "measurement.txt:2: timestamp 1500 differs"),
    (POSES, b"1000 5110 \xff\xfe 2320\n", "measurement.txt:1: not text"),
    ("", "", "no complete frame"),
])
def test_robond_refuses_bad_input_in_one_line(tmp_path, capsys, poses, meas, needle):
    rc, log = robond(tmp_path, poses, meas)
    err = capsys.readouterr().err
    assert rc == 1 and needle in err and err.count("\n") == 1
    assert sorted(os.listdir(tmp_path)) == ["measurement.txt", "poses.txt"]   # no partial log left


def test_a_rig_of_another_sensor_count_is_named_not_called_garbled(tmp_path, capsys):
    # Every line is whole and 8 ranges wide: the rig (16 sensors) is what is wrong.
    rc = importers.main(["robond", write(tmp_path, "poses.txt", POSES), write(tmp_path, "measurement.txt", MEAS),
                         "--rig", "pioneer-p3dx", "-o", str(tmp_path / "x.log")])
    err = capsys.readouterr().err
    assert rc == 1 and err.count("\n") == 1 and "garbled" not in err
    assert "8 ranges per frame" in err and "'pioneer-p3dx' has 16 sensors" in err and "--rig" in err
    csv = write(tmp_path, "log.csv", "0.5,0,0,0,1,2\n0.6,0,0,0,1,2\n")
    assert importers.main(["csv", csv, "--rig", "robond8", "-o", str(tmp_path / "x.log")]) == 1
    assert "2 ranges per frame and the rig 'robond8' has 8 sensors" in capsys.readouterr().err
    # Lines of mixed widths are a damaged file: its first bad line is named.
    rc = importers.main(["robond", write(tmp_path, "poses.txt", POSES),
                         write(tmp_path, "measurement.txt", MEAS.replace(" 1210", "")),
                         "--rig", "robond8", "-o", str(tmp_path / "x.log")])
    assert rc == 1 and "measurement.txt:3: 8 fields, expected 9" in capsys.readouterr().err
    assert not (tmp_path / "x.log").exists()


def test_swapped_files_are_said_to_be_swapped(tmp_path, capsys):
    # Not "the log has 3 ranges per frame ... give the log's rig", which sends the user to a 3-sensor rig.
    rc = importers.main(["robond", write(tmp_path, "m.txt", MEAS), write(tmp_path, "p.txt", POSES),
                         "-o", str(tmp_path / "x.log")])
    err = capsys.readouterr().err
    assert rc == 1 and "swapped?" in err and err.count("\n") == 1


def test_a_utf8_bom_is_not_part_of_the_first_field(tmp_path):
    """Excel writes a CSV with a byte-order mark: 't' read as '\\ufefft'."""
    rig = tmp_path / "two.toml"
    rig.write_text(TWO)
    csv = write(tmp_path, "bom.csv", "\ufefft,x,y,theta,r1,r2\n0.5,1,2,0,1.5,2.0\n".encode("utf-8"))
    assert importers.main(["csv", csv, "--rig", str(rig), "-o", str(tmp_path / "b.log")]) == 0
    assert [f.range_mm for f in decode(tmp_path / "b.log")] == [(1500, 2000)]


def test_cli_import_error_is_one_line_without_traceback(tmp_path):
    meas = write(tmp_path, "m.txt", MEAS[:40])
    run = subprocess.run([sys.executable, "-m", "sonarbridge", "import", "robond",
                          write(tmp_path, "p.txt", POSES), meas, "-o", str(tmp_path / "x.log")],
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 1 and "Traceback" not in run.stderr
    assert run.stderr.startswith("sonarbridge import: ") and run.stderr.count("\n") == 1
    assert "m.txt:1" in run.stderr


def test_to_frame_edges():
    rig = sb.Rig.named("robond8")
    rec = importers.Record(1.25, (1.0, -2.0, 1.5 * math.pi), (math.inf, -math.inf, 5.0, 4.9994, 0.3, 0.3, 0.3, 70.0), "x:1")
    f = importers.to_frame(7, rec, rig)
    assert f.theta_urad == round(-0.5 * math.pi * 1e6)            # wrapped into [-pi, pi)
    assert f.range_mm[:4] == (NO_ECHO_MM, 170, NO_ECHO_MM, 4999)   # -inf: z_min (REP-117); z_max: none
    assert f.range_mm[7] == NO_ECHO_MM and f.timestamp_us == 1_250_000
    for bad in ((math.nan,) + (1.0,) * 7, (-0.5,) + (1.0,) * 7, (1.0,) * 7):
        with pytest.raises(importers.ImportFailed, match="^x:1: "):
            importers.to_frame(0, importers.Record(0.0, (0.0, 0.0, 0.0), bad, "x:1"), rig)
    with pytest.raises(importers.ImportFailed, match="not finite"):
        importers.to_frame(0, importers.Record(0.0, (math.nan, 0.0, 0.0), (1.0,) * 8, "x:1"), rig)


def test_csv_with_header_degrees_and_millimetres(tmp_path):
    rig = tmp_path / "two.toml"
    rig.write_text('name = "two"\n[defaults]\nz_max_m = 3.0\ncone_deg = 30\n'
                   '[[sensor]]\nx_m = 0.1\ny_m = 0.0\nyaw_deg = 0\n[[sensor]]\nx_m = 0.0\ny_m = 0.1\nyaw_deg = 90\n')
    csv = write(tmp_path, "log.csv", "t,x,y,theta,r1,r2\n0.5,1000,2000,90,1500,\n0.6,1010,2000,-90,inf,3000\n")
    log = tmp_path / "csv.log"
    assert importers.main(["csv", csv, "--rig", str(rig), "--degrees", "--millimetres", "-o", str(log)]) == 0
    f0, f1 = decode(log)
    assert (f0.timestamp_us, f0.x_mm, f0.y_mm, f0.theta_urad) == (500_000, 1000, 2000, round(math.pi / 2 * 1e6))
    assert f0.range_mm == (1500, NO_ECHO_MM) and f1.range_mm == (NO_ECHO_MM, NO_ECHO_MM)
    assert f1.theta_urad == round(-math.pi / 2 * 1e6)
    bad = write(tmp_path, "bad.csv", "0.5,1,2,0,1.5\n")
    assert importers.main(["csv", bad, "--rig", str(rig), "-o", str(log)]) == 1


CARMEN = """# CARMEN Logfile
# file format is one message per line
PARAM robot_use_sonar on 0.0 host 0.0
ODOM 0.000 0.000 3.100000 0 0 0 100.0 host 100.01
SONAR 0.5236 2 1.50 6.00 0.200 0.100 0.000000 -0.200 0.000 -1.570796 100.25 host 100.3
ODOM 1.000 2.000 -3.100000 0 0 0 101.0 host 101.01
SONAR 0.5236 2 0.75 2.25 0.200 0.100 0.000000 -0.200 0.000 -1.570796 100.5 host 101.1
SONAR 0.5236 2 0.75 2.25 0.200 0.100 0.000000 -0.200 0.000 -1.570796 101.5 host 101.6
"""


def test_carmen_interpolates_odometry_and_takes_the_rig_from_the_line(tmp_path, capsys):
    log = tmp_path / "c.log"
    assert importers.main(["carmen", write(tmp_path, "run.clf", CARMEN), "-o", str(log)]) == 0
    f0, f1 = decode(log)                     # the SONAR at 101.5 s is past the last ODOM
    assert "left out 1" in capsys.readouterr().out
    # 100.25 s is a quarter of the way from the first ODOM to the second; the
    # heading turns +0.083 rad through pi (3.1 -> -3.1 is not a 6.2 rad turn).
    assert (f0.x_mm, f0.y_mm, f0.timestamp_us) == (250, 500, 100_250_000)
    assert f0.theta_urad == round((3.1 + 0.25 * (2 * math.pi - 6.2)) * 1e6)
    assert abs(f1.theta_urad) == round(math.pi * 1e6) and (f1.x_mm, f1.y_mm) == (500, 1000)
    assert f0.range_mm == (1500, NO_ECHO_MM) and f1.range_mm == (750, 2250)   # 6 m > --z-max 5
    rig = sb.Rig.from_toml(tmp_path / "c.rig.toml")
    assert [(s.x_m, s.y_m, s.yaw_rad) for s in rig.sensors] == [(0.2, 0.1, 0.0), (-0.2, 0.0, -1.570796)]
    assert {s.cone_rad for s in rig.sensors} == {0.5236} and rig.sensors[0].z_max_m == 5.0


@pytest.mark.parametrize("text,needle", [
    (CARMEN[:-30], "run.clf:8: SONAR line with 10 fields for 2 sonars (expected 14)"),
    (CARMEN.replace("0.75 2.25", "0.75 2.2.5", 1), "run.clf:7: range 2 '2.2.5' is not a number"),
    (CARMEN.replace("ODOM 1.000 2.000 -3.100000 0 0 0", "ODOM 1.000 2.000 -3.100000 0 0"), "run.clf:6: ODOM line"),
    (CARMEN.replace("SONAR 0.5236 2 0.75 2.25 0.200", "SONAR 0.5236 2 0.75 2.25 0.300", 1), "geometry changed"),
    ("ODOM 0 0 0 0 0 0 1 h 1\n", "no SONAR line"),
    # A 1-sonar line's 10 fields, its count garbled: it was read as 1.
    (CARMEN.replace("SONAR 0.5236 2 1.50 6.00 0.200 0.100 0.000000 -0.200 0.000 -1.570796",
                    "SONAR 0.5236 1.9 1.50 0.200 0.100 0.000000", 1),
     "run.clf:5: num_sonars '1.9' is not a whole number"),
    # A cone of 0 made a log that every replay then refused: the derived rig
    # is checked before anything is written.
    (CARMEN.replace("SONAR 0.5236", "SONAR 0"), "rig the mapper refuses, nothing imported: rig 'carmen' sensor 0: cone_deg = 0"),
])
def test_carmen_refuses_bad_lines(tmp_path, capsys, text, needle):
    rc = importers.main(["carmen", write(tmp_path, "run.clf", text), "-o", str(tmp_path / "c.log")])
    err = capsys.readouterr().err
    assert rc == 1 and needle in err and err.count("\n") == 1
    assert not (tmp_path / "c.log").exists()


@pytest.mark.parametrize("option, value, needle", [("--z-max", "nan", "'nan' must be positive"),
                                                   ("--z-min", "-1", "'-1' must be 0 or more")])
def test_carmen_range_options_are_checked_as_options(tmp_path, capsys, option, value, needle):
    """--z-max nan was blamed on "rig 'carmen' sensor 0: z_max_m", not on the option."""
    with pytest.raises(SystemExit) as stop:        # argparse's exit, status 1 (OneLineParser)
        importers.main(["carmen", write(tmp_path, "run.clf", CARMEN), option, value, "-o", str(tmp_path / "c.log")])
    err = capsys.readouterr().err
    assert stop.value.code == 1 and f"argument {option}: {needle}" in err and err.count("\n") == 1, err
    assert not (tmp_path / "c.log").exists()


def test_carmen_gzipped_and_truncated_gzip(tmp_path, capsys):
    import gzip
    data = gzip.compress(CARMEN.encode())
    assert importers.main(["carmen", write(tmp_path, "a.log.gz", data), "-o", str(tmp_path / "a.log")]) == 0
    assert len(decode(tmp_path / "a.log")) == 2
    assert importers.main(["carmen", write(tmp_path, "b.log.gz", data[:-20]), "-o", str(tmp_path / "b.log")]) == 1
    assert "b.log.gz: the gzip stream ends early" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["big.log", "bomb.log.gz"])
def test_a_text_log_past_the_size_limit_is_refused_unread(tmp_path, capsys, monkeypatch, name):
    """A small .gz unpacks to any size (a 10 MB bomb to 10 GB): read whole,
    it would exhaust memory. The limit is lowered here to the log's size."""
    import gzip
    from sonarbridge.importers import text
    monkeypatch.setattr(text, "MAX_TEXT_BYTES", len(CARMEN) - 1)
    data = gzip.compress(CARMEN.encode()) if name.endswith(".gz") else CARMEN.encode()
    assert importers.main(["carmen", write(tmp_path, name, data), "-o", str(tmp_path / "o.log")]) == 1
    err = capsys.readouterr().err
    assert f"{name}: more than 0 MiB of text" in err and err.count("\n") == 1, err
    assert not (tmp_path / "o.log").exists()
    monkeypatch.setattr(text, "MAX_TEXT_BYTES", len(CARMEN))
    assert importers.main(["carmen", write(tmp_path, name, data), "-o", str(tmp_path / "o.log")]) == 0


from hypothesis import HealthCheck, given, settings   # noqa: E402
from hypothesis import strategies as st               # noqa: E402

TOKENS = st.sampled_from(["ODOM", "SONAR", "PARAM", "2", "0.5", "-1", "nan", "inf", "1e999", "x", "3", "0",
                          "host", "1.5", "-3.2", "\xff", ""])
LINES = st.lists(st.lists(TOKENS, max_size=16).map(" ".join), max_size=8).map("\n".join)


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(poses=st.one_of(LINES, st.binary(max_size=200)), meas=st.one_of(LINES, st.binary(max_size=200)),
       carmen=st.one_of(LINES, st.binary(max_size=200)))
def test_text_importers_never_raise_on_garbage(tmp_path, capsys, poses, meas, carmen):
    """Whatever the bytes, the answer is a log (0) or one line (1)."""
    rc = [robond(tmp_path, poses.encode() if isinstance(poses, str) else poses,
                 meas.encode() if isinstance(meas, str) else meas)[0],
          importers.main(["carmen", write(tmp_path, "g.clf", carmen), "-o", str(tmp_path / "g.log")]),
          importers.main(["csv", write(tmp_path, "g.csv", meas), "--rig", "robond8", "-o", str(tmp_path / "h.log")])]
    err = capsys.readouterr().err
    assert all(r in (0, 1) for r in rc) and err.count("\n") == rc.count(1)


def far_csv(tmp: Path, x0: float, rows: int = 30, x_step: float = 0.05, reading: str = "1.5",
            y_step: float = 0.0) -> str:
    """A 2-sensor CSV drive from (x0, 2000) m: odometry in a global frame."""
    lines = [f"{0.1 * i:.1f},{x0 + x_step * i:.3f},{2000.0 + y_step * i:.3f},0.0,{reading},{reading}"
             for i in range(rows)]
    return write(tmp, "far.csv", "\n".join(lines) + "\n")


TWO = ('name = "two"\n[defaults]\nz_max_m = 3.0\ncone_deg = 30\n'
       '[[sensor]]\nx_m = 0.1\ny_m = 0.0\nyaw_deg = 0\n[[sensor]]\nx_m = 0.0\ny_m = 0.1\nyaw_deg = 90\n')


def test_the_sidecar_holds_a_map_of_the_route(tmp_path, capsys):
    """A route 1 km and 2 km from the odometry's origin: --replay LOG with no
    flags mapped nothing on its default 70 m map round (0, 0). The sidecar's
    grid now holds every cone of the route (worked out here: the route's box
    grown by the farthest mount + z_max and two cells)."""
    rig = write(tmp_path, "two.toml", TWO)
    log = tmp_path / "far.log"
    assert importers.main(["csv", far_csv(tmp_path, 1000.0), "--rig", rig, "-o", str(log)]) == 0
    grid = sb.logmeta.read_meta(log).grid
    reach = 0.1 + 3.0 + 0.2
    assert grid.resolution_m == 0.1
    assert grid.origin[0] <= 1000.0 - reach and grid.origin[1] <= 2000.0 - reach
    assert grid.origin[0] + grid.width_m >= 1000.0 + 0.05 * 29 + reach
    assert grid.origin[1] + grid.height_m >= 2000.0 + reach
    assert grid.width_m < 0.05 * 29 + 2 * reach + 0.3 and grid.height_m < 2 * reach + 0.3   # not from (0, 0)
    stats = tmp_path / "s.json"
    assert cli(["--replay", str(log), "--out", str(tmp_path / "m"), "--stats-json", str(stats)]) == 0
    s = json.loads(stats.read_text())["mapper"]
    assert s["empty_cones"] == 0 and s["readings"] > 0
    # A route too long for one map at 0.1 m: no grid, and the import says what to give the replay.
    capsys.readouterr()
    assert importers.main(["csv", far_csv(tmp_path, 0.0, rows=3, x_step=12000.0, y_step=-1000.0), "--rig", rig,
                           "-o", str(tmp_path / "long.log")]) == 0
    assert sb.logmeta.read_meta(tmp_path / "long.log").grid is None
    assert "--map-size and --origin" in capsys.readouterr().err


def test_a_log_in_the_wrong_unit_is_refused_or_warned(tmp_path, capsys):
    """Metres read as millimetres put every echo below z_min, where no sensor
    measures: refused. Millimetres read as metres make every reading a
    no-echo, which open space does too: imported, with a warning."""
    rig = write(tmp_path, "two.toml", TWO)
    before = sorted(os.listdir(tmp_path))
    assert importers.main(["csv", far_csv(tmp_path, 0.0, reading="1.5"), "--rig", rig, "--millimetres",
                           "-o", str(tmp_path / "x.log")]) == 1
    err = capsys.readouterr().err
    assert "every one of the 60 echoes is shorter than its sensor's z_min" in err
    assert "nothing imported" in err and err.count("\n") == 1
    assert sorted(os.listdir(tmp_path)) == sorted(before + ["far.csv"])
    assert importers.main(["csv", far_csv(tmp_path, 0.0, reading="1500"), "--rig", rig,
                           "-o", str(tmp_path / "x.log")]) == 0
    assert "warning: every one of the 60 readings is no echo" in capsys.readouterr().err
    assert (tmp_path / "x.log").is_file()


def test_a_calibrated_rig_goes_into_the_sidecar(tmp_path, capsys):
    """import --rig CAL.toml: its [model] (calibrate's sigma_m) is the
    sidecar's forward-model parameters, so --replay LOG maps as --replay LOG
    --rig LOG.rig.toml does; a bad [model] is refused before anything is written."""
    cal = write(tmp_path, "cal.toml", sb.Rig.named("robond8").to_toml() + "\n[model]\nsigma_m = 0.05\n")
    rc, log = robond(tmp_path, POSES, MEAS, "--rig", cal)
    assert rc == 0
    meta = sb.logmeta.read_meta(log)
    assert meta.method == "fm" and meta.params == {"sigma_m": 0.05}
    a, b = tmp_path / "a", tmp_path / "b"
    assert cli(["--replay", str(log), "--out", str(a)]) == 0
    assert cli(["--replay", str(log), "--rig", str(importers.rig_path(log)), "--out", str(b)]) == 0
    assert (tmp_path / "a.pgm").read_bytes() == (tmp_path / "b.pgm").read_bytes()
    plain = tmp_path / "plain"
    plain.mkdir()
    rc, log_d = robond(plain)             # robond8 has no [model]: the library's defaults
    assert rc == 0 and sb.logmeta.read_meta(log_d).params == {}
    assert cli(["--replay", str(log_d), "--out", str(tmp_path / "d")]) == 0
    assert (tmp_path / "d.pgm").read_bytes() != (tmp_path / "a.pgm").read_bytes()   # sigma_m 0.05 mattered
    bad = write(tmp_path, "bad.toml", sb.Rig.named("robond8").to_toml() + "\n[model]\nsigma_m = -0.5\n")
    capsys.readouterr()
    worse = tmp_path / "worse"
    worse.mkdir()
    rc, bad_log = robond(worse, POSES, MEAS, "--rig", bad)
    assert rc == 1 and "[model]" in capsys.readouterr().err
    assert sorted(os.listdir(worse)) == ["measurement.txt", "poses.txt"]
