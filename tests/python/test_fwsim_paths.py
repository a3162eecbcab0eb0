"""firmware_sim never destroys what it reads: --out and --truth are checked
against the world (YAML and image), the route, the rig file, each other and
a recorded log's sidecar before anything is opened; every refusal and every
unknown word is one line, exit 1; Ctrl-C cuts a log short with exit 130."""
from __future__ import annotations

import hashlib
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sonarbridge import protocol as proto
from conftest import ROOT

FWSIM = str(ROOT / "build" / "firmware_sim")
SEE_HELP = "(firmware_sim --help lists every option)"


def fwsim(*args: str, cwd: Path, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([FWSIM, *args], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout)


def snapshot(folder: Path) -> dict[str, str]:
    """Every file of the folder (links as links) and a digest of its bytes."""
    return {p.name: (f"link:{os.readlink(p)}" if p.is_symlink() else
                     hashlib.sha256(p.read_bytes()).hexdigest())
            for p in sorted(folder.iterdir())}


@pytest.fixture
def world(tmp_path: Path) -> Path:
    """A copy of the doorway world, its route as r.csv, paper12 as rig.toml."""
    for name in ("doorway.yaml", "doorway.pgm", "doorway_route.csv"):
        shutil.copy(ROOT / "worlds" / name, tmp_path / name)
    shutil.copy(tmp_path / "doorway_route.csv", tmp_path / "r.csv")
    rig = fwsim("--print-rig", cwd=tmp_path)
    (tmp_path / "rig.toml").write_text(rig.stdout)
    os.symlink("r.csv", tmp_path / "link.csv")
    return tmp_path


def one_line(res: subprocess.CompletedProcess) -> str:
    lines = res.stderr.splitlines()
    assert res.returncode == 1 and len(lines) == 1, (res.returncode, res.stderr)
    return lines[0]


@pytest.mark.parametrize("args, named", [
    (["--route", "r.csv", "--out", "r.csv"], ("--out r.csv", "--route file r.csv")),
    (["--route", "r.csv", "--out", "link.csv"], ("--out link.csv", "--route file r.csv")),
    (["--out", "doorway_route.csv"], ("--out doorway_route.csv", "route file doorway_route.csv")),
    (["--out", "doorway.yaml"], ("--out doorway.yaml", "world doorway.yaml")),
    (["--out", "doorway.pgm"], ("--out doorway.pgm", "image doorway.pgm")),
    (["--world", "doorway.pgm", "--out", "./doorway.pgm"], ("--out ./doorway.pgm", "image doorway.pgm")),
    (["--rig", "rig.toml", "--out", "rig.toml"], ("--out rig.toml", "--rig file rig.toml")),
    (["--out", "z.log", "--truth", "z.log"], ("--truth z.log", "--out file z.log")),
    (["--out", "z.log", "--truth", "./z.log"], ("--truth ./z.log", "--out file z.log")),
    (["--out", "z.log", "--truth", "r.csv", "--route", "r.csv"], ("--truth r.csv", "--route file r.csv")),
])
def test_an_output_that_is_an_input_or_the_other_output_is_refused(world, args, named):
    """The reviewer's runs: each overwrote the route, world or rig with
    frames (rc 0), or interleaved two logs in one file. Now one line naming
    both, exit 1, and not a byte of the folder changed or created."""
    args = ["--world", "doorway.yaml", *args] if "--world" not in args else args
    before = snapshot(world)
    line = one_line(fwsim(*args, "--fast", "--frames", "20", cwd=world))
    assert line.startswith("firmware_sim: ") and all(n in line for n in named), line
    assert snapshot(world) == before
    # The same run with outputs of their own works: the refusal is the clash.
    own = [f"own{k}.log" if k and args[k - 1] in ("--out", "--truth") else a
           for k, a in enumerate(args)]
    res = fwsim(*own, "--fast", "--frames", "20", cwd=world)
    assert res.returncode == 0, res.stderr
    log = world / own[own.index("--out") + 1]
    assert len(proto.NativeDecoder().feed(log.read_bytes())) == 20


@pytest.mark.parametrize("line_args", [["--pty", "--wait-timeout", "0.3"],
                                       ["--port", "no-such-device"]])
def test_a_line_that_never_comes_up_leaves_the_logs_as_they_were(world, line_args):
    """--out b.log --pty cut b.log to 0 bytes, then failed for want of a
    reader. --out beside a line (the bytes as sent, what test_hil compares
    with the bridge's --record) is opened once the line is up."""
    (world / "b.log").write_bytes(b"an earlier log")
    (world / "t.log").write_bytes(b"an earlier truth")
    before = snapshot(world)
    line = one_line(fwsim("--world", "doorway.yaml", "--out", "b.log", "--truth", "t.log",
                          *line_args, cwd=world))
    assert "pseudo-terminal" in line or "no-such-device" in line, line
    assert snapshot(world) == before


def test_a_truth_that_cannot_be_opened_costs_the_out_nothing(world):
    """Both are opened before either is emptied; an --out made for the
    failed run is removed again."""
    (world / "b.log").write_bytes(b"an earlier log")
    before = snapshot(world)
    for out in ("b.log", "new.log"):
        line = one_line(fwsim("--world", "doorway.yaml", "--fast", "--out", out, "--truth", "no/t.log",
                              cwd=world))
        assert line == "firmware_sim: cannot open the --truth file no/t.log: No such file or directory"
    assert snapshot(world) == before


def test_a_directory_as_output_is_one_line(world):
    (world / "d").mkdir()
    for opt in ("--out", "--truth"):
        extra = ["--out", "x.log"] if opt == "--truth" else []
        line = one_line(fwsim("--world", "doorway.yaml", *extra, opt, "d", "--fast", cwd=world))
        assert line == f"firmware_sim: {opt} d is a directory, not a file"
    assert not (world / "x.log").exists()


def test_a_recorded_log_with_its_sidecar_is_not_overwritten(world):
    """The bridge's --record writes LOG and LOG.meta.json; firmware_sim --out
    over LOG replaced it and left the sidecar describing another log (the
    rig, the grid), which a later --replay would have used."""
    env = dict(os.environ, SONARBRIDGE_FIRMWARE_SIM=FWSIM)
    rec = subprocess.run([sys.executable, "-m", "sonarbridge", "--simulate", "--world", "doorway.yaml",
                          "--frames", "20", "--record", "corridor.log", "--out", "m.pgm"],
                         cwd=world, env=env, capture_output=True, text=True, timeout=120)
    assert rec.returncode == 0 and (world / "corridor.log.meta.json").is_file(), rec.stderr
    before = snapshot(world)
    line = one_line(fwsim("--world", "doorway.yaml", "--fast", "--out", "corridor.log", cwd=world))
    assert line == ("firmware_sim: corridor.log has a sidecar corridor.log.meta.json: a recorded "
                    "log; choose another --out or remove both")
    assert snapshot(world) == before
    # A sidecar whose log is gone would describe the new one: refused too.
    (world / "corridor.log").unlink()
    one_line(fwsim("--world", "doorway.yaml", "--fast", "--truth", "corridor.log", "--out", "n.log",
                   cwd=world))
    assert not (world / "corridor.log").exists() and not (world / "n.log").exists()


@pytest.mark.parametrize("words, message", [
    (["--x"], f"firmware_sim: unknown option '--x' {SEE_HELP}"),
    (["--bogus=3"], f"firmware_sim: unknown option '--bogus' {SEE_HELP}"),
    (["-q"], f"firmware_sim: unknown option '-q' {SEE_HELP}"),
    (["-qz"], f"firmware_sim: unknown option '-q' {SEE_HELP}"),
    (["--fast=yes"], f"firmware_sim: --fast takes no value {SEE_HELP}"),
    (["--s", "1"], f"firmware_sim: ambiguous option '--s' {SEE_HELP}"),
    (["stray"], f"firmware_sim: unexpected argument 'stray' {SEE_HELP}"),
    (["--frames"], f"firmware_sim: --frames needs a value {SEE_HELP}"),
])
def test_a_word_it_does_not_know_is_one_line(world, words, message):
    """It printed getopt's line and the 39-line usage."""
    res = fwsim("--world", "doorway.yaml", "--out", "x.log", *words, cwd=world)
    assert one_line(res) == message and not (world / "x.log").exists()


def test_an_unknown_sim_arg_is_one_line_through_the_bridge(world):
    env = dict(os.environ, SONARBRIDGE_FIRMWARE_SIM=FWSIM)
    res = subprocess.run([sys.executable, "-m", "sonarbridge", "--simulate", "--sim-arg=--x",
                          "--out", "m.pgm"], cwd=world, env=env, capture_output=True, text=True,
                         timeout=120)
    lines = res.stderr.splitlines()
    assert res.returncode == 1 and len(lines) == 1 and "unknown option '--x'" in lines[0], res.stderr


def test_an_out_file_that_cannot_be_opened_is_named_with_the_reason(world):
    line = one_line(fwsim("--world", "doorway.yaml", "--fast", "--out", "no/such/x.log", cwd=world))
    assert line == ("firmware_sim: cannot open the --out file no/such/x.log: "
                    "No such file or directory")


def test_ctrl_c_during_out_says_interrupted_and_exits_130(world):
    """It printed its normal tally and exited 0: a log cut short passed for
    the whole route. The count it gives is the log's own (decoded)."""
    full = fwsim("--world", "doorway.yaml", "--fast", "--out", "full.log", cwd=world)
    n_route = len(proto.NativeDecoder().feed((world / "full.log").read_bytes()))
    assert full.returncode == 0 and n_route > 40
    proc = subprocess.Popen([FWSIM, "--world", "doorway.yaml", "--rate", "20", "--out", "cut.log"],
                            cwd=world, stderr=subprocess.PIPE, text=True)
    time.sleep(1.0)
    assert proc.poll() is None
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    lines = err.splitlines()
    assert proc.returncode == 130 and len(lines) == 1, (proc.returncode, err)
    n_log = len(proto.NativeDecoder().feed((world / "cut.log").read_bytes()))
    assert lines[0].startswith(f"firmware_sim: interrupted after {n_log} frames"), (lines, n_log)
    assert 0 < n_log < n_route


@pytest.mark.parametrize("args", [["--out", "/dev/full"], ["--out", "/dev/full", "--frames", "3"],
                                  ["--out", "x.log", "--truth", "/dev/full"]])
def test_a_log_that_cannot_be_written_is_a_failure(world, args):
    """A full disk (/dev/full): it said "the line went away" at the first
    buffer flush, or nothing when the frames fitted the buffer, and exited 0
    with a log that lacks frames. Found with the fixes above."""
    role = "--truth" if "--truth" in args else "--out"
    line = one_line(fwsim("--world", "doorway.yaml", "--fast", *args, cwd=world))
    assert line == f"firmware_sim: cannot write the {role} file /dev/full: No space left on device"


def test_a_route_comment_of_any_length_is_a_comment(world):
    """Found in review: the tail of a comment longer than the line buffer
    (256 bytes) was read as a waypoint, and the robot drove elsewhere."""
    route = (world / "r.csv").read_text().splitlines()
    # The tail past the buffer parses as a waypoint (review: a tail of
    # letters was skipped as a header by the old reader too).
    (world / "long.csv").write_text("\n".join([route[0], "#" + "c" * 254 + "5,5", *route[1:]]) + "\n")
    assert fwsim("--world", "doorway.yaml", "--fast", "--out", "a.log", cwd=world).returncode == 0
    res = fwsim("--world", "doorway.yaml", "--route", "long.csv", "--fast", "--out", "b.log", cwd=world)
    assert res.returncode == 0, res.stderr
    assert (world / "b.log").read_bytes() == (world / "a.log").read_bytes()


def test_a_route_line_longer_than_the_reader_takes_is_refused(world):
    (world / "wide.csv").write_text("x,y\n1,2\n2," + "0" * 300 + "2\n")
    line = one_line(fwsim("--world", "doorway.yaml", "--route", "wide.csv", "--fast", "--out", "w.log",
                          cwd=world))
    assert line == "firmware_sim: route wide.csv:3: a line longer than 255 characters", line
    assert not (world / "w.log").exists()


def test_a_world_image_name_too_long_to_hold_is_refused(world):
    """It was cut to 511 characters without a word: another file opened."""
    yaml = (world / "doorway.yaml").read_text().replace("image: doorway.pgm", "image: " + "d" * 600 + ".pgm")
    assert "d" * 600 in yaml
    (world / "long.yaml").write_text(yaml)
    line = one_line(fwsim("--world", "long.yaml", "--fast", "--out", "l.log", cwd=world))
    assert "image name longer than 511 characters" in line, line


@pytest.mark.parametrize("far", ["2147484,0", "0,-1e308"])
def test_a_route_beyond_what_a_frame_holds_is_refused_at_load(world, far):
    """Found in review: the run stopped at the first pose past +-2147 km
    ("a reading does not fit") and exited 0, after up to gigabytes of log."""
    (world / "far.csv").write_text(f"x,y\n2147483,0\n{far}\n")
    line = one_line(fwsim("--world", "doorway.yaml", "--route", "far.csv", "--fast", "--out", "f.log",
                          cwd=world))
    assert line.startswith("firmware_sim: route far.csv:3: waypoint (") and "+-2147 km" in line, line
    assert not (world / "f.log").exists()


@pytest.mark.parametrize("option, value", [("--sigma", "1e39"), ("--sigma", "1e-50"),
                                           ("--sigma-phi", "1e39")])
def test_a_model_value_a_float_cannot_hold_is_refused(world, option, value):
    """Found in review: --sigma 1e39 passed its check as a double and became
    inf as the model's float (every reading 0 mm or no echo), 1e-50 became 0."""
    line = one_line(fwsim("--world", "doorway.yaml", "--fast", "--out", "v.log", option, value, cwd=world))
    assert line.startswith(f"firmware_sim: {option} needs a positive number a float holds"), line
    assert line.endswith(f"not '{value}'") and not (world / "v.log").exists()


def test_a_route_that_leaves_the_world_is_refused(world):
    """Found in the new-user run: a waypoint at (500, 1) m drove the robot
    off a 7 m world, mapping nothing there for thousands of frames."""
    (world / "off.csv").write_text("x,y\n1,1\n500,1\n")
    line = one_line(fwsim("--world", "doorway.yaml", "--route", "off.csv", "--fast", "--out", "o.log",
                          cwd=world))
    assert line.startswith("firmware_sim: route off.csv: waypoint 2 (500, 1) lies outside the world "
                           "doorway.yaml (x in [0, 12) m, y in [0, 7) m)"), line
    assert not (world / "o.log").exists()


@pytest.mark.parametrize("make, message", [
    (lambda p: p.mkdir(), "route bad: cannot read: Is a directory"),
    (lambda p: p.write_text("1;1\n2;2\n3;3\n"), "route bad:2: expected x,y in metres, comma-separated"),
    (lambda p: p.write_text("x,y\nthe route\n1,1\n2,2\n"), "route bad:2: expected x,y in metres, comma-separated"),
])
def test_a_route_that_is_not_a_csv_of_waypoints_says_why(world, make, message):
    """Found in the new-user run: a folder, random bytes and ';' between the
    numbers all said "needs at least two waypoints" (every line had been
    skipped as a header)."""
    make(world / "bad")
    assert one_line(fwsim("--world", "doorway.yaml", "--route", "bad", "--fast", "--out", "b.log",
                          cwd=world)) == f"firmware_sim: {message}"


def test_rate_and_fast_together_are_refused(world):
    """Found in the new-user run: --rate 5 --fast ran at full speed."""
    assert one_line(fwsim("--world", "doorway.yaml", "--rate", "5", "--fast", "--out", "r.log", cwd=world)) == \
        "firmware_sim: choose one of --rate and --fast"


@pytest.mark.parametrize("sim_arg, needle", [
    ("--fast", "the bridge sets firmware_sim's --fast itself; give no --rate"),
    ("--rate=5", "the bridge sets firmware_sim's --rate itself; give --rate"),
    ("--seed=3", "the bridge sets firmware_sim's --seed itself; give --seed"),
    ("--pty", "the bridge sets firmware_sim's --pty itself (it reads it on its own pseudo-terminal)"),
    # getopt_long's unique prefixes (found in review: --see=3 set the seed)
    ("--see=3", "the bridge sets firmware_sim's --seed itself; give --seed"),
    ("--wor=office.yaml", "the bridge sets firmware_sim's --world itself; give --world"),
])
def test_a_sim_arg_the_bridge_sets_itself_is_refused(world, sim_arg, needle):
    """--rate 5 --sim-arg=--fast mapped 611 frames in a second: the later
    --fast won in silence."""
    res = subprocess.run([sys.executable, "-m", "sonarbridge", "--simulate", "--rate", "5",
                          f"--sim-arg={sim_arg}", "--out", "m.pgm"], cwd=world, capture_output=True,
                         text=True, timeout=60)
    lines = res.stderr.splitlines()
    assert res.returncode == 1 and len(lines) == 1 and needle in lines[0], res.stderr
    assert not (world / "m.pgm").exists()


def test_a_world_of_ones_own_without_a_route_asks_for_one(world):
    (world / "mine.yaml").write_text((world / "doorway.yaml").read_text())
    assert one_line(fwsim("--world", "mine.yaml", "--fast", "--out", "m.log", cwd=world)) == \
        "firmware_sim: route mine_route.csv: cannot open (no route beside the world): give --route R.csv"


@pytest.mark.parametrize("key, value, needle", [
    ("origin", "[1e30, 0, 0]", "from (1e+30, 0) m; the library takes cells of 0.001 to 100 m, corners "
                               "within 262144 cells of 0, 0"),
    ("resolution", "1e-9", "--world w.yaml: its resolution 1e-09 m is outside the library's 0.001..100 m"),
])
def test_a_world_the_library_cannot_grid_names_why(world, key, value, needle):
    """Found in the new-user run: "impossible world geometry (120 x 70 cells
    of 0.1 m)" without the origin, and "a 1.2e-07 m x 7e-08 m map at 0.1 m
    has no cell" for a world of 1 nm cells."""
    text = "".join(f"{key}: {value}\n" if line.startswith(f"{key}:") else line + "\n"
                   for line in (world / "doorway.yaml").read_text().splitlines())
    (world / "w.yaml").write_text(text)
    shutil.copy(world / "r.csv", world / "w_route.csv")
    res = subprocess.run([sys.executable, "-m", "sonarbridge", "--simulate", "--world", "w.yaml",
                          "--out", "m.pgm"], cwd=world, capture_output=True, text=True, timeout=60,
                         env=dict(os.environ, SONARBRIDGE_FIRMWARE_SIM=FWSIM))
    lines = res.stderr.splitlines()
    assert res.returncode == 1 and len(lines) == 1 and needle in lines[0], res.stderr
