"""The command line as a new user meets it: run from an empty folder, every
mistake a one-line message and a non-zero exit, a run that mapped nothing a
failure, --frames exact, Ctrl-C quick, recordings that replay bit for bit."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import sonarbridge as sb
from sonarbridge import protocol as proto
from sonarbridge.logmeta import meta_path, read_meta
from sonarbridge.mapio import map_paths
from sonarbridge.sources import find_firmware_sim, world_file
from conftest import stderr_on_a_terminal

PY = sys.executable
# Ctrl-C must feel immediate; 2 s is what a person waits before pressing it again.
INTERRUPT_BOUND_S = 2.0


def cli(*args: str, cwd: Path, env: dict[str, str] | None = None, timeout: float = 120,
        **kw) -> subprocess.CompletedProcess:
    return subprocess.run([PY, "-m", "sonarbridge", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=cwd, env=env, **kw)


def one_line(res: subprocess.CompletedProcess) -> str:
    lines = [l for l in res.stderr.splitlines() if l.strip()]
    assert len(lines) == 1, res.stderr
    assert "Traceback" not in res.stderr
    return lines[0]


@pytest.fixture(scope="module")
def sim_log(tmp_path_factory) -> Path:
    """The doorway drive (611 frames of 12 ranges) as firmware_sim logs it."""
    log = tmp_path_factory.mktemp("log") / "doorway.log"
    subprocess.run([find_firmware_sim(), "--world", world_file("doorway"), "--fast",
                    "--out", str(log)], check=True, capture_output=True, timeout=60)
    return log


def frames_in(log: Path) -> int:
    return len(proto.NativeDecoder().feed(log.read_bytes()))


# ---- runs from anywhere ----------------------------------------------------

def test_simulate_from_an_empty_folder(tmp_path):
    res = cli("--simulate", "--frames", "50", "--out", "x.pgm", "--stats-json", "s.json",
              cwd=tmp_path, env={k: v for k, v in os.environ.items()
                                 if not k.endswith("FIRMWARE_SIM")})
    assert res.returncode == 0, res.stderr
    assert {p.name for p in tmp_path.iterdir()} == {"x.pgm", "x.yaml", "x.png", "s.json"}
    assert json.loads((tmp_path / "s.json").read_text())["updates"] == 50
    world = sb.load_map(world_file("doorway"))
    assert sb.load_map(tmp_path / "x.yaml").probability.shape == world.probability.shape


@pytest.mark.parametrize("n", [1, 10, 100])
def test_frames_applies_exactly_n(tmp_path, sim_log, n):
    res = cli("--replay", str(sim_log), "--frames", str(n), "--stats-json", "s.json", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert json.loads((tmp_path / "s.json").read_text())["updates"] == n


def test_frames_of_a_simulation_are_exact(tmp_path):
    res = cli("--simulate", "--frames", "10", "--stats-json", "s.json", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert json.loads((tmp_path / "s.json").read_text())["updates"] == 10


@pytest.mark.parametrize("args", [["--frames", "0"], ["--frames", "-3"], ["--duration", "0"],
                                  ["--duration", "-1"], ["--frames", "ten"],
                                  ["--resolution", "0"], ["--rate", "-5"]])
def test_impossible_counts_and_times_are_refused(tmp_path, sim_log, args):
    res = cli("--replay", str(sim_log), *args, cwd=tmp_path)
    assert res.returncode == 1          # a mistake exits 1 (README); 2 is a port that vanished
    assert args[0] in one_line(res)
    assert not list(tmp_path.iterdir())


# ---- nothing mapped is a failure, said in one line --------------------------

def test_a_rig_that_does_not_match_the_frames(tmp_path, sim_log):
    res = cli("--replay", str(sim_log), "--rig", "pioneer-p3dx", cwd=tmp_path)
    assert res.returncode == 1
    n = frames_in(sim_log)
    assert one_line(res) == (f"sonarbridge: {n} of {n} frames rejected: the frames carry 12 "
                             f"ranges, the rig pioneer-p3dx has 16 sensors; no map written")


def test_an_eight_sonar_log_against_the_default_rig(tmp_path):
    frames = b"".join(proto.encode(proto.Frame(k, 0, 0, 0, 0, proto.FLAG_POSE_VALID, (1000,) * 8))
                      for k in range(30))
    (tmp_path / "eight.log").write_bytes(frames)
    res = cli("--replay", "eight.log", cwd=tmp_path)
    assert res.returncode == 1
    assert one_line(res).endswith("30 of 30 frames rejected: the frames carry 8 ranges, "
                                  "the rig paper12 has 12 sensors; no map written")


def test_a_log_of_random_bytes(tmp_path):
    (tmp_path / "r.log").write_bytes(np.random.default_rng(3).bytes(20000))
    res = cli("--replay", "r.log", cwd=tmp_path)
    assert res.returncode == 1
    assert "no native frame in 20000 bytes" in one_line(res)
    assert one_line(res).endswith("not a native frame stream? (wrong --protocol?); no map written")


def test_a_log_whose_every_frame_is_damaged_is_not_blamed_on_the_protocol_alone(tmp_path):
    """Found in the new-user run: native frames, each with a flipped byte,
    were said to be "not a native frame stream? (wrong --protocol?)". A
    count of failed checks cannot tell damage from a foreign stream
    (MAVLink's header check passes random bytes every few kB), so both
    are said."""
    frames = [bytearray(proto.encode(proto.Frame(k, 0, 0, 0, 0, proto.FLAG_POSE_VALID, (1000,) * 12)))
              for k in range(30)]
    for f in frames:
        f[20] ^= 0x10
    (tmp_path / "d.log").write_bytes(b"".join(frames))
    res = cli("--replay", "d.log", cwd=tmp_path)
    assert res.returncode == 1
    assert "(30 CRC errors" in one_line(res)
    assert one_line(res).endswith("its frames fail their check: a noisy or faulty line, or wrong "
                                  "--protocol?; no map written")


def test_an_empty_log(tmp_path):
    (tmp_path / "e.log").write_bytes(b"")
    res = cli("--replay", "e.log", cwd=tmp_path)
    assert res.returncode == 1
    assert "the log is empty" in one_line(res)


def test_a_run_that_mapped_nothing_keeps_the_earlier_map(tmp_path, sim_log):
    assert cli("--replay", str(sim_log), "--frames", "50", cwd=tmp_path).returncode == 0
    before = (tmp_path / "map.pgm").read_bytes()
    (tmp_path / "e.log").write_bytes(b"")
    res = cli("--replay", "e.log", cwd=tmp_path)
    assert res.returncode == 1 and one_line(res).endswith("no map written")
    assert (tmp_path / "map.pgm").read_bytes() == before


def test_some_rejected_frames_are_reported_but_the_map_stands(tmp_path):
    good = [proto.Frame(k, 0, 0, 0, 0, proto.FLAG_POSE_VALID, (1000,) * 12) for k in range(20)]
    bad = [proto.Frame(20 + k, 0, 0, 0, 0, proto.FLAG_POSE_VALID, (1000,) * 8) for k in range(5)]
    (tmp_path / "mixed.log").write_bytes(b"".join(proto.encode(f) for f in good + bad))
    res = cli("--replay", "mixed.log", "--map-size", "10x10", cwd=tmp_path)
    assert res.returncode == 0
    assert "5 of 25 frames rejected: the frames carry 8 ranges" in one_line(res)


# ---- options a robotics user types ------------------------------------------

def test_negative_origin_and_size_are_values_not_options(tmp_path, sim_log):
    res = cli("--replay", str(sim_log), "--origin", "-5,-15", "--map-size", "20x30",
              "--frames", "5", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    m = sb.load_map(tmp_path / "map.yaml")
    assert m.origin == (-5.0, -15.0) and m.probability.shape == (300, 200)
    res = cli("--replay", str(sim_log), "--map-size", "-5x10", cwd=tmp_path)
    assert res.returncode == 1
    assert "--map-size -5x10: width and height must be positive" in one_line(res)


@pytest.mark.parametrize("out,written", [
    ("run.1.fm.pgm", "run.1.fm.pgm"), ("run.1.fm", "run.1.fm.pgm"), ("a.b.yaml", "a.b.pgm"),
    ("sub", "sub/map.pgm"), ("sub/", "sub/map.pgm"), ("sub/m.png", "sub/m.pgm")])
def test_out_names(tmp_path, sim_log, out, written):
    (tmp_path / "sub").mkdir()
    (tmp_path / "run.1.pgm").write_bytes(b"someone else's map")
    res = cli("--replay", str(sim_log), "--frames", "5", "--out", out, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    stem = (tmp_path / written).with_suffix("")
    for ext in (".pgm", ".yaml", ".png"):
        assert stem.with_name(stem.name + ext).is_file()
    assert (tmp_path / "run.1.pgm").read_bytes() == b"someone else's map"
    assert sb.load_map(stem.with_name(stem.name + ".yaml")).probability.size > 0


def test_map_paths_keep_dotted_stems(tmp_path):
    assert [p.name for p in map_paths("x/run.1.fm.pgm")] == ["run.1.fm.pgm", "run.1.fm.yaml",
                                                           "run.1.fm.png"]
    sb.save_map(tmp_path / "run.1.fm", np.zeros((3, 4), np.float32), 0.1, (0.0, 0.0))
    for name in ("run.1.fm", "run.1.fm.pgm", "run.1.fm.yaml"):
        assert sb.load_map(tmp_path / name).probability.shape == (3, 4)


def test_a_replay_decodes_with_the_recorded_protocol(tmp_path, sim_log):
    from sonarbridge.logmeta import LogMeta, write_meta
    log = tmp_path / "a.log"
    log.write_bytes(sim_log.read_bytes())
    write_meta(log, LogMeta(sb.Rig.paper12(), protocol="arcos"))
    res = cli("--replay", "a.log", cwd=tmp_path)
    # The recorded protocol is used: native frames read as ARCOS give no SIP.
    assert res.returncode == 1 and "arcos" in one_line(res).lower() and "--protocol" in one_line(res)
    res = cli("--replay", "a.log", "--protocol", "native", "--frames", "3", cwd=tmp_path)
    assert res.returncode == 0, res.stderr


@pytest.mark.parametrize("args,needle", [
    (["--resolution", "0.001"], "18.3 GiB"),
    (["--map-size", "1e9x1e9"], "cells"),
    (["--map-size", "1e308x1e308"], "inf cells"),   # was an OverflowError in round()
])
def test_maps_over_the_memory_limit_are_refused(tmp_path, sim_log, args, needle):
    res = cli("--replay", str(sim_log), *args, cwd=tmp_path, timeout=30)
    assert res.returncode == 1
    line = one_line(res)
    assert needle in line and "limit" in line


@pytest.mark.parametrize("resolution", ["150", "0.0009"])
def test_a_resolution_outside_the_library_range_is_named(tmp_path, sim_log, resolution):
    # A map small enough in cells for the memory check, at a cell side the
    # library refuses: the message said "rig 'paper12': argument out of range".
    res = cli("--replay", str(sim_log), "--resolution", resolution, "--map-size", "1000x1000",
              cwd=tmp_path, timeout=30)
    assert res.returncode == 1 and not (tmp_path / "map.pgm").exists()
    assert one_line(res) == (f"sonarbridge: argument --resolution: {float(resolution):g} m is outside "
                             "the library's 0.001..100 m (see sonarbridge --help)")


def test_a_damaged_replay_is_mapped_and_said_to_be_damaged(tmp_path, sim_log):
    # Three frames each with one payload byte flipped (firmware_sim frames are
    # 56 bytes of 12 ranges): each fails its CRC and is lost, as calibrate and
    # --real-log say of such a log.
    data = bytearray(sim_log.read_bytes())
    for k in (10, 100, 300):
        data[56 * k + 30] ^= 0x55
    (tmp_path / "bad.log").write_bytes(data)
    res = cli("--replay", "bad.log", "--out", "m.pgm", cwd=tmp_path)
    assert res.returncode == 0 and (tmp_path / "m.pgm").is_file(), res.stderr
    # One line, at the end (it said the losses twice more, as a serial line's).
    assert one_line(res).startswith("sonarbridge: log bad.log is damaged (3 CRC errors")
    clean = cli("--replay", str(sim_log), "--out", "c.pgm", cwd=tmp_path)
    assert clean.returncode == 0 and "damaged" not in clean.stderr, clean.stderr
    # --frames stops the reading mid-log: the bytes left are no cut frame.
    part = cli("--replay", str(sim_log), "--frames", "50", "--out", "p.pgm", cwd=tmp_path)
    assert part.returncode == 0 and part.stderr == "", part.stderr
    # A log cut 20 bytes into its 100th frame.
    (tmp_path / "cut.log").write_bytes(sim_log.read_bytes()[:56 * 99 + 20])
    cut = cli("--replay", "cut.log", "--out", "k.pgm", cwd=tmp_path)
    assert cut.returncode == 0 and one_line(cut) == ("sonarbridge: log cut.log is damaged (20 bytes "
                                                     "of a cut frame at the end); mapped its intact frames")


@pytest.mark.parametrize("value", ["abc", "", "-9"])
def test_baud_from_the_environment(tmp_path, value):
    env = dict(os.environ, SONARBRIDGE_BAUD=value)
    res = cli("--port", "loop://", "--duration", "0.2", "--map-size", "4x4", cwd=tmp_path, env=env)
    if value == "":
        # Set but empty is unset: the default baud, and nothing arrived.
        assert res.returncode == 1 and "no bytes read" in one_line(res)
    else:
        assert res.returncode == 1
        assert f"$SONARBRIDGE_BAUD={value!r} is not a baud rate" in one_line(res)
    helped = cli("--help", cwd=tmp_path, env=env)
    assert helped.returncode == 0 and "Traceback" not in helped.stderr


@pytest.mark.parametrize("args, needles", [
    (["--replay", "LOG", "--world", "office", "--seed", "5", "--rate", "3", "--route",
      "missing.csv", "--sim-arg=--flip=0.1", "--reconnect", "--baud", "9"],
     ["not options of --replay", "--world", "--seed", "--rate", "--route", "--sim-arg",
      "--reconnect", "--baud"]),
    (["--replay", "LOG", "--seed", "1"], ["--seed (--simulate only)"]),
    (["--simulate", "--baud", "9600", "--reconnect"], ["--baud", "--reconnect (--port only)"]),
    (["--port", "loop://", "--world", "office"], ["not options of --port", "--world"]),
])
def test_options_of_another_source_are_refused(tmp_path, sim_log, args, needles):
    res = cli(*[str(sim_log) if a == "LOG" else a for a in args], cwd=tmp_path, timeout=30)
    line = one_line(res)
    assert res.returncode == 1
    for needle in needles:
        assert needle in line, line
    assert not list(tmp_path.iterdir())


def test_help_shows_every_default(tmp_path):
    text = cli("--help", cwd=tmp_path).stdout
    for needle in ("default fm", "default 0.1", "default paper12", "default doorway",
                   "default map.pgm", "default 10.0", "else native", "115200", "70x70"):
        assert needle in text, needle


# ---- rigs, worlds, maps: errors name the file and the field -----------------

@pytest.mark.parametrize("text,needle", [
    ("[[sensor]]\nx_m = 0\ny_m = 0\nyaw_deg = 0\ncone_deg = 200\n",
     "r.toml sensor 0: cone_deg = 200: cone angle (full opening) must be in (0, 180] degrees"),
    ("[[sensor]]\nx_m = 0\ny_m = 0\nyaw_deg = 0\np_max = 1.5\n", "sensor 0: p_max = 1.5: sensor model needs p_max in (0, 1]"),
    ("[[sensor]]\nx_m = inf\ny_m = 0\nyaw_deg = 0\n", "sensor 0: x_m = inf"),
    ("[defaults]\nz_min_m = 4\nz_max_m = 6\ncone_deg = 0\n[[sensor]]\nx_m = 0\ny_m = 0\nyaw_deg = 0\n",
     "sensor 0: cone_deg = 0: cone angle"),
    ("[[sensor]]\nx_m = 0\ny_m = 0\nyaw_deg = 0\nz_max_m = 0.05\n",
     "sensor 0: z_max_m = 0.05: sensor range needs 0 <= z_min < z_max"),
    ("[[sensor]]\nx_m = 0\ny_m = 0\nyaw_deg = 0\ncone_dg = 30\n", "sensor 0: unknown key 'cone_dg'"),
    ("[[sensors]]\nx_m = 0\n", "unknown key 'sensors'"),
    ("[ring]\ncount = 8\nradius_m = 0.2\nfirst_yaw = 0\n", "[ring]: unknown key 'first_yaw'"),
    ("[[sensor]]\nx_m = 0\ny_m = 0\n", "sensor 0: needs yaw_deg"),
    ("[[sensor]]\nx_m = 0\ny_m = 0\nyaw_deg = 0\nz_max_m = 60\n", "more than SM_MAX_CONE_CELLS"),
    # Tables of the wrong shape, in words, not Python's ('str' object has no attribute ...).
    ("[sensor]\nx_m = 0\ny_m = 0\nyaw_deg = 0\n", "r.toml: [sensor] is a single table: write [[sensor]]"),
    ("sensor = 3\n", "r.toml: sensor must be [[sensor]] tables, one per sensor, not 3"),
    ('sensor = ["front"]\n', 'r.toml: sensor 0 must be a table of keys, not the string "front"'),
    ('defaults = "none"\n[[sensor]]\nx_m = 0\ny_m = 0\nyaw_deg = 0\n',
     'r.toml: defaults must be a table [defaults], not the string "none"'),
    ("ring = 8\n", "r.toml: ring must be a table [ring], not 8"),
    ("[ring]\ncount = 8\n", "r.toml [ring]: needs count and radius_m (no radius_m)"),
    ('arcos = "yes"\n[[sensor]]\nx_m = 0\ny_m = 0\nyaw_deg = 0\n', "r.toml: arcos must be a table [arcos]"),
    ('name = "empty"\n', "r.toml: a rig needs 1..32 sensors ([[sensor]] tables or a [ring]), got 0"),
])
def test_rig_errors_name_the_field(tmp_path, sim_log, text, needle):
    (tmp_path / "r.toml").write_text(text)
    res = cli("--replay", str(sim_log), "--rig", "r.toml", cwd=tmp_path)
    assert res.returncode == 1
    line = one_line(res)
    assert needle in line and "argument out of range" not in line


def test_unknown_rig_names_the_known_ones(tmp_path, sim_log):
    res = cli("--replay", str(sim_log), "--rig", "nope", cwd=tmp_path)
    assert res.returncode == 1
    assert "unknown rig 'nope': give one of paper12, pioneer-p3at, pioneer-p3dx, robond8" in one_line(res)


def test_binary_rig_file_is_named(tmp_path, sim_log):
    (tmp_path / "r.toml").write_bytes(bytes(range(256)))
    res = cli("--replay", str(sim_log), "--rig", "r.toml", cwd=tmp_path)
    assert res.returncode == 1 and "rig file r.toml: not a TOML file" in one_line(res)


def test_world_errors(tmp_path):
    (tmp_path / "notes.md").write_text("# not a world\n")
    res = cli("--simulate", "--world", "notes.md", cwd=tmp_path)
    assert res.returncode == 1 and "world notes.md: not a map_server world" in one_line(res)
    (tmp_path / "w.pgm").write_bytes(Path(world_file("doorway")).with_suffix(".pgm").read_bytes())
    res = cli("--simulate", "--world", "w.pgm", cwd=tmp_path)
    assert res.returncode == 1 and "world w.pgm: no w.yaml beside it" in one_line(res)
    (tmp_path / "c.pgm").write_bytes(b"P5\nab 3\n255\n")
    (tmp_path / "c.yaml").write_text("image: c.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n")
    res = cli("--simulate", "--world", "c.yaml", cwd=tmp_path)
    assert res.returncode == 1 and "c.pgm: corrupt PGM header" in one_line(res)
    res = cli("--simulate", "--world", "atlantis", cwd=tmp_path)
    assert res.returncode == 1 and "shipped worlds: doorway, eval_corridor" in one_line(res)


SIM = str(Path(PY).parent / "sonarbridge-sim")


def sim(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, SONARBRIDGE_FIRMWARE_SIM=find_firmware_sim())
    return subprocess.run([SIM, *args], capture_output=True, text=True, timeout=60, cwd=cwd, env=env)


@pytest.mark.parametrize("world", [["--world", "doorway"], ["--world=office"]])
def test_the_simulator_knows_the_shipped_worlds_and_rigs_by_name(tmp_path, world):
    """sonarbridge-sim --world doorway said 'world doorway.yaml: cannot open'
    and --rig pioneer-p3dx was refused, where the bridge takes both names."""
    res = sim(*world, "--rig", "pioneer-p3dx", "--fast", "--frames", "5", "--out", "x.log",
              cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    frames = proto.NativeDecoder().feed((tmp_path / "x.log").read_bytes())
    assert len(frames) == 5 and all(len(f.range_mm) == 16 for f in frames)
    printed = sim("--rig=pioneer-p3dx", "--print-rig", cwd=tmp_path)
    assert printed.returncode == 0 and printed.stdout.count("[[sensor]]") == 16


def test_the_simulator_names_the_shipped_worlds_for_an_unknown_one(tmp_path):
    res = sim("--world", "atlantis", "--fast", "--out", "x.log", cwd=tmp_path)
    assert res.returncode == 1 and "Traceback" not in res.stderr
    assert res.stderr.startswith("sonarbridge-sim: world atlantis not found (shipped worlds: doorway")
    assert len(res.stderr.splitlines()) == 1 and not (tmp_path / "x.log").exists()


def test_a_pgm_world_with_its_yaml_beside_it(tmp_path):
    for ext in (".pgm", ".yaml"):
        (tmp_path / f"doorway{ext}").write_bytes(
            Path(world_file("doorway")).with_suffix(ext).read_bytes())
    (tmp_path / "doorway_route.csv").write_text("1,1\n5,1\n")
    res = cli("--simulate", "--world", "doorway.pgm", "--frames", "5", cwd=tmp_path)
    assert res.returncode == 0, res.stderr


@pytest.mark.parametrize("data,needle", [
    (b"P5\n12 7\n255\n" + bytes(10), "truncated PGM"),
    (b"P5\n-3 7\n255\n", "corrupt PGM header"),
    (b"P6\n3 3\n255\n" + bytes(27), "not a PGM"),
    (b"P2\n2 2\n255\n1 2 x 4\n", "corrupt PGM"),
    (b"P5 # comment without end", "truncated PGM header"),
])
def test_corrupt_pgms_are_named(tmp_path, data, needle):
    (tmp_path / "m.pgm").write_bytes(data)
    (tmp_path / "m.yaml").write_text("image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n")
    with pytest.raises(ValueError, match=needle):
        sb.load_map(tmp_path / "m.yaml")


# ---- recordings replay bit for bit, with no flags ---------------------------

def test_record_then_replay_with_no_flags_is_bit_for_bit(tmp_path):
    rig = tmp_path / "ring8.toml"
    rig.write_text("name = 'ring8'\n[defaults]\ncone_deg = 60\nz_max_m = 2.5\n"
                   "[ring]\ncount = 8\nradius_m = 0.2\n")
    live = cli("--simulate", "--rig", str(rig), "--method", "ism", "--resolution", "0.07",
               "--map-size", "14x8", "--origin", "-1,-0.5", "--frames", "200",
               "--record", "run.log", "--out", "live.pgm", cwd=tmp_path)
    assert live.returncode == 0, live.stderr
    assert meta_path(tmp_path / "run.log").is_file()
    # The log holds more frames than were mapped (the last chunk's): the
    # metadata's frame cap is what makes the replay stop at the same place.
    assert frames_in(tmp_path / "run.log") >= 200
    replay = cli("--replay", "run.log", "--out", "replay.pgm", cwd=tmp_path)
    assert replay.returncode == 0, replay.stderr
    assert (tmp_path / "live.pgm").read_bytes() == (tmp_path / "replay.pgm").read_bytes()
    m = sb.load_map(tmp_path / "replay.yaml")
    assert m.resolution == pytest.approx(0.07) and m.origin == (-1.0, -0.5)
    meta = read_meta(tmp_path / "run.log")
    assert meta is not None and meta.method == "ism" and len(meta.rig) == 8 and meta.frames == 200
    assert meta.params == pytest.approx(sb.default_params("ism"), rel=1e-6)   # all, not just options
    # An option given at replay overrides the recording.
    fm = cli("--replay", "run.log", "--method", "fm", "--out", "fm.pgm", cwd=tmp_path)
    assert fm.returncode == 0, fm.stderr
    assert (tmp_path / "fm.pgm").read_bytes() != (tmp_path / "live.pgm").read_bytes()


def test_replayed_logits_equal_the_recorded_mapper(tmp_path):
    """In process: the mapper the metadata rebuilds has the recorded
    parameters to the bit, not their 7-digit print."""
    from sonarbridge.logmeta import LogMeta, write_meta
    m = sb.Mapper(6.0, 4.0, 0.05, (-3.0, -2.0), sb.Rig.paper12(), method="fm",
                  learning_rate=17.123457, sigma_m=0.1111111)
    write_meta(tmp_path / "x.log", LogMeta.of(m, frames=7))
    back = read_meta(tmp_path / "x.log")
    assert back is not None and back.frames == 7
    m2 = back.mapper()
    pose, ranges = (0.1, 0.2, 0.3), [1.0, 2.5, float("inf")] + [1.7] * 9
    for _ in range(5):
        m.update(pose, ranges)
        m2.update(pose, ranges)
    assert np.array_equal(m.logits(), m2.logits())


def test_metadata_with_only_a_rig_gives_the_rig(tmp_path):
    """What an importer may know: the rig, not the map. The replay takes
    the rig from the sidecar and the rest from the options or defaults."""
    from sonarbridge.logmeta import LogMeta, write_meta
    frames = b"".join(proto.encode(proto.Frame(k, 0, 1000, 1000, 0, proto.FLAG_POSE_VALID,
                                               (1500,) * 16)) for k in range(30))
    (tmp_path / "p3dx.log").write_bytes(frames)
    write_meta(tmp_path / "p3dx.log", LogMeta(sb.Rig.named("pioneer-p3dx"), source="test"))
    res = cli("--replay", "p3dx.log", "--map-size", "8x8", "--stats-json", "s.json", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert json.loads((tmp_path / "s.json").read_text())["updates"] == 30
    assert sb.load_map(tmp_path / "map.yaml").origin == (-4.0, -4.0)


def test_bad_metadata_is_named(tmp_path, sim_log):
    log = tmp_path / "a.log"
    log.write_bytes(sim_log.read_bytes())
    meta_path(log).write_text("{not json")
    res = cli("--replay", "a.log", cwd=tmp_path)
    assert res.returncode == 1 and "log metadata" in one_line(res) and "a.log.meta.json" in res.stderr


@pytest.mark.parametrize("text, says", [
    pytest.param('{"frames": 1' + "0" * 5000 + "}", "an integer of too many digits", id="digits"),
    ('{"source": ' + "[" * 100_000 + "]" * 100_000 + "}", "arrays or objects nested too deeply"),
    ('{"format": "sonarbridge-log-meta", "version": 1, "rig": {"sensor": [{"x_m": 0, "y_m": 0, '
     '"yaw_rad": 0}]}, "params": {"sigma_m": 1' + "0" * 400 + "}}",
     "params: sigma_m is an integer past float's range"),
])
def test_metadata_json_python_cannot_hold_is_named(tmp_path, text, says):
    """What json.loads itself lets out (int()'s digit limit, RecursionError)
    is the file's error too."""
    log = tmp_path / "a.log"
    meta_path(log).write_text(text)
    with pytest.raises(sb.InputError) as err:
        read_meta(log)
    assert str(err.value) == f"log metadata {meta_path(log)}: {says}"


@pytest.mark.parametrize("field, value, says", [
    ("cols", float("inf"), "grid.cols = inf"), ("cols", 2.5, "grid.cols = 2.5"), ("rows", 0, "grid.rows = 0"),
    ("cols", "200", "grid.cols = '200'"), ("resolution_m", float("inf"), "grid.resolution_m = inf"),
    ("resolution_m", -0.1, "grid.resolution_m = -0.1"), ("origin_m", "ab", "grid.origin_m = 'ab'"),
    ("origin_m", [0.0], "grid.origin_m = [0.0]"), (None, "x", "grid must be an object"),
    ("frames", float("inf"), "frames = inf"), ("frames", 0, "frames = 0"),
    # JSON's integers have no bound: float() of these raised OverflowError.
    pytest.param("cols", 10**400, "grid.cols = 1000", id="cols-1e400"),
    pytest.param("resolution_m", 10**400, "grid.resolution_m = 1000", id="resolution-1e400"),
    pytest.param("frames", 10**400, "frames = 1000", id="frames-1e400"),
])
def test_impossible_metadata_fields_are_named(tmp_path, field, value, says):
    """A sidecar's grid and frame count, edited by hand or by a tool, are
    checked field by field: the file and field named, never a Python
    OverflowError or 'invalid literal' (which both once reached the CLI)."""
    from sonarbridge.logmeta import Grid, LogMeta, write_meta
    log = tmp_path / "a.log"
    write_meta(log, LogMeta(sb.Rig.paper12(), "fm", {}, Grid(0.1, 200, 140, (0.0, 0.0)), frames=40))
    assert read_meta(log).grid == Grid(0.1, 200, 140, (0.0, 0.0))
    write_meta(log, LogMeta(sb.Rig.paper12(), frames=3_000_000_000))   # --frames has no cap
    assert read_meta(log).frames == 3_000_000_000
    write_meta(log, LogMeta(sb.Rig.paper12(), "fm", {}, Grid(0.1, 200, 140, (0.0, 0.0)), frames=40))
    doc = json.loads(meta_path(log).read_text())
    if field == "frames":
        doc["frames"] = value
    elif field is None:
        doc["grid"] = value
    else:
        doc["grid"][field] = value
    meta_path(log).write_text(json.dumps(doc))
    with pytest.raises(sb.InputError) as err:
        read_meta(log)
    assert str(err.value).startswith(f"log metadata {meta_path(log)}: {says}")


# ---- the end of a session ---------------------------------------------------

@pytest.mark.parametrize("whole_group", [True, False], ids=["terminal-ctrl-c", "kill-int"])
def test_ctrl_c_on_simulate_ends_quickly_with_the_map_saved(tmp_path, whole_group):
    """A terminal's Ctrl-C reaches the bridge and firmware_sim together;
    `kill -INT` the bridge alone. Either way the session ends at once."""
    proc = subprocess.Popen([PY, "-m", "sonarbridge", "--simulate", "--rate", "40", "--save-every",
                             "0", "--stats-json", "s.json"], cwd=tmp_path, start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(2.5)
    assert proc.poll() is None, proc.stderr.read()
    t0 = time.monotonic()
    if whole_group:
        os.killpg(proc.pid, signal.SIGINT)
    else:
        proc.send_signal(signal.SIGINT)
    try:
        proc.wait(timeout=30)
    finally:
        elapsed = time.monotonic() - t0
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert elapsed < INTERRUPT_BOUND_S, f"{elapsed:.1f} s"
    assert proc.returncode == 0, proc.stderr.read()
    updates = json.loads((tmp_path / "s.json").read_text())["updates"]
    assert 20 < updates < 400
    assert (sb.load_map(tmp_path / "map.yaml").probability < 0.3).sum() > 100


def test_messages_start_on_their_own_line_on_a_terminal(tmp_path, sim_log):
    """On a terminal the status line is redrawn with \\r; a message must not
    be glued to its end."""
    good = [proto.Frame(k, 0, 0, 0, 0, proto.FLAG_POSE_VALID, (1000,) * 12) for k in range(20)]
    bad = [proto.Frame(20 + k, 0, 0, 0, 0, proto.FLAG_POSE_VALID, (1000,) * 8) for k in range(5)]
    (tmp_path / "mixed.log").write_bytes(b"".join(proto.encode(f) for f in good + bad))
    _, out = stderr_on_a_terminal([PY, "-m", "sonarbridge", "--replay", "mixed.log",
                                   "--map-size", "6x6"], tmp_path)
    lines = out.decode().replace("\r\n", "\n").split("\n")
    msg = [l for l in lines if "frames rejected" in l]
    assert msg and all(l.split("\r")[-1].startswith("sonarbridge: ") for l in msg), lines


def test_quick_experiments_never_write_over_the_committed_results():
    from sonarbridge.experiments.__main__ import parse_args
    quick = parse_args(["--quick"])
    assert Path(quick.out).resolve() != Path("experiments").resolve()
    assert parse_args([]).out == "experiments"
    assert (Path(quick.worlds) / "tune_a.yaml").is_file()   # the shipped worlds, from anywhere


@pytest.mark.parametrize("content,needle", [
    (None, "No such file"),
    (bytes(range(128, 256)), "not a tuned.json (experiments/tuned.json is one): not text"),
    (b'{"tuning": {}}', "not a tuned.json"),
    (b'{"tuning": {"fm": {"config": {"label": "x", "method": "fm", "params": {"steps_per_reading": 2}}},'
     b' "ism": {"config": {"label": "y", "method": "ism"}}}}', "fm.steps_per_reading = 2: not a mapper parameter"),
])
def test_experiments_refuse_a_bad_params_file_in_one_line(tmp_path, content, needle):
    """A missing, binary, incomplete or outdated --params file stops the run
    before any map, in one line (it used to be a traceback, or for a missing
    file a run on the defaults)."""
    path = tmp_path / "tuned.json"
    if content is not None:
        path.write_bytes(content)
    run = subprocess.run([PY, "-m", "sonarbridge.experiments", "--quick", "--params", str(path),
                          "--out", str(tmp_path / "out")], capture_output=True, text=True, timeout=120)
    assert run.returncode == 1, run.stderr
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("sonarbridge.experiments: --params ") \
        and needle in lines[0], run.stderr
    assert not (tmp_path / "out" / "RESULTS.md").exists()


@pytest.mark.parametrize("params,needle", [
    ({"learning_rate": -1.0}, "mapper parameter learning_rate = -1.0"),
    ({"sigma_m": 0.1, "logit_max": 100.0}, "mapper parameter logit_max = 100.0"),
    ({"prior_logit": 5.0, "logit_max": 4.0}, "prior_logit = 5.0, logit_max = 4.0 do not go together"),
])
def test_a_bad_mapper_parameter_is_named(params, needle):
    with pytest.raises(sb.ParameterError, match=needle.replace(".", r"\.")):
        sb.Mapper(2.0, 2.0, 0.1, **params)


def test_a_bigger_map_of_a_world_keeps_the_world_s_origin(tmp_path):
    world = sb.load_map(world_file("doorway"))
    res = cli("--simulate", "--map-size", "30x20", "--frames", "5", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    m = sb.load_map(tmp_path / "map.yaml")
    assert m.origin == world.origin and m.probability.shape == (200, 300)


def test_a_rig_files_model_table_sets_the_mappers_parameters(tmp_path, sim_log):
    """calibrate writes sigma_m in [model]: the bridge's mapper takes it (as
    its recording says), and a rig without the table keeps the default."""
    from sonarbridge.logmeta import read_meta
    from sonarbridge.mapper import default_params
    rig = sb.Rig.paper12()
    plain, fitted = tmp_path / "plain.toml", tmp_path / "fitted.toml"
    plain.write_text(rig.to_toml())
    fitted.write_text(rig.to_toml() + "\n[model]\nsigma_m = 0.2\n")
    for toml, want in ((plain, default_params("fm")["sigma_m"]), (fitted, 0.2)):
        rec = tmp_path / f"{toml.stem}.log"
        res = cli("--replay", str(sim_log), "--rig", str(toml), "--frames", "5",
                  "--record", str(rec), "--out", str(tmp_path / f"{toml.stem}.pgm"), cwd=tmp_path)
        assert res.returncode == 0, res.stderr
        assert read_meta(rec).params["sigma_m"] == pytest.approx(want, rel=1e-6)
    assert default_params("fm")["sigma_m"] != pytest.approx(0.2)
    bad = tmp_path / "bad.toml"
    bad.write_text(rig.to_toml() + "\n[model]\nsigma = 0.2\n")
    res = cli("--replay", str(sim_log), "--rig", str(bad), cwd=tmp_path)
    assert res.returncode == 1 and "[model]: unknown key 'sigma'" in one_line(res)
