"""python -m sonarbridge.experiments as a new user meets it: every mistake
one line on stderr and exit 1, found before anything is recorded, mapped
or written; options a mode would ignore refused; a real log's rig found as
``--replay`` finds it; Ctrl-C one line and exit 130, nothing left behind.
Small hand-made logs only: no run here maps a world."""
from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
import textwrap
from pathlib import Path

import pytest

import sonarbridge as sb
from sonarbridge.experiments import __main__ as cli
from sonarbridge.experiments import reallog
from sonarbridge.importers import import_to, rig_path
from sonarbridge.logmeta import LogMeta, meta_path, write_meta
from conftest import ROOT
from test_reallog import corridor

TUNED = ROOT / "experiments" / "tuned.json"
PY = sys.executable


def run(argv, capsys):
    """main(argv) in process: exit code and stderr's lines."""
    try:
        rc = cli.main([str(a) for a in argv])
    except SystemExit as exc:           # argparse
        rc = exc.code
    return rc, capsys.readouterr().err.strip().splitlines()


def refused(argv, capsys, needle):
    rc, err = run(argv, capsys)
    assert rc == 1, err
    assert len(err) == 1 and err[0].startswith("sonarbridge.experiments: ") and needle in err[0], err
    assert "Error" not in err[0], err        # no Python exception names (KeyError, ...)
    return err[0]


def native_log(tmp: Path, name: str = "office.log") -> Path:
    """The 8-sonar corridor of test_reallog as `sonarbridge import robond`
    writes it: LOG, LOG.meta.json (the rig --replay takes) and LOG's .rig.toml."""
    folder = corridor(tmp / (name + ".src"))
    log = tmp / name
    import_to("robond", argparse.Namespace(poses=str(folder / "poses.txt"), rig="robond8",
                                           measurements=str(folder / "measurement.txt"), out=str(log)))
    assert meta_path(log).is_file() and rig_path(log).is_file()
    return log


def no_map(monkeypatch):
    """Any map built from here on fails the test."""
    def built(*_a, **_k):
        raise AssertionError("a map was built")
    monkeypatch.setattr(reallog, "blank_map", built)
    monkeypatch.setattr(cli, "record", built)


# ---- usage: one line, exit 1, nothing recorded or made ----------------------

@pytest.mark.parametrize("argv,needle", [
    (["--jobs", "0"], "--jobs"), (["--jobs", "-1"], "--jobs"), (["--seeds", "0"], "--seeds"),
    (["--budget", "0"], "--budget"), (["--jobs", "two"], "--jobs"), (["--bogus"], "--bogus"),
    (["--quick", "--tune-real-log", "nope"], "--tune-real-log does nothing"),
    (["--quick", "--seeds", "3"], "--seeds does nothing"),
    (["--quick", "--budget", "3"], "--budget does nothing"),
    (["--params", TUNED, "--budget", "3"], "--budget does nothing"),
    (["--quick", "--rig", "robond8"], "--rig does nothing"),
    (["--real-log", "x", "--quick"], "--quick does nothing"),
    (["--real-log", "x", "--jobs", "2"], "--jobs does nothing"),
    (["--real-log", "x", "--worlds", "w"], "--worlds does nothing"),
    (["--real-log", "x", "--eval-worlds"], "--eval-worlds does nothing"),
    (["--real-log", "x", "--tune-real-log", "y"], "--tune-real-log does nothing"),
])
def test_options_that_cannot_be_right_or_would_be_ignored(tmp_path, capsys, monkeypatch, argv, needle):
    no_map(monkeypatch)
    refused([*argv, "--out", tmp_path / "out"], capsys, needle)
    assert not (tmp_path / "out").exists()


def test_help_still_exits_0(capsys):
    rc, _ = run(["--help"], capsys)
    assert rc == 0


def test_every_path_is_checked_before_anything_is_recorded(tmp_path, capsys, monkeypatch):
    no_map(monkeypatch)
    out = tmp_path / "out"
    refused(["--quick", "--worlds", tmp_path / "nope", "--out", out], capsys, "no tune_a.yaml")
    partial = tmp_path / "w"
    partial.mkdir()
    (partial / "tune_a.yaml").write_text((ROOT / "worlds" / "tune_a.yaml").read_text())
    refused(["--quick", "--worlds", partial, "--out", out], capsys, "tune_a.pgm")   # its image
    (partial / "tune_a.pgm").write_bytes((ROOT / "worlds" / "tune_a.pgm").read_bytes())
    refused(["--quick", "--worlds", partial, "--out", out], capsys, "no test_b.yaml")
    refused(["--params", TUNED, "--tune-real-log", tmp_path / "nope", "--out", out], capsys,
            "--tune-real-log: ")
    assert not out.exists()
    refused(["--quick", "--out", "/proc/x"], capsys, "--out /proc/x")
    afile = tmp_path / "a-file"
    afile.write_text("x")
    refused(["--quick", "--out", afile], capsys, "is a file, not a folder")
    refused(["--real-log", native_log(tmp_path), "--out", afile], capsys, "is a file, not a folder")


def test_a_simulator_that_refuses_a_world_is_one_line(tmp_path, capsys, monkeypatch):
    """A world the Python side reads but firmware_sim refuses: its own last
    word, exit 1 (was a CalledProcessError traceback); nothing left."""
    fake = tmp_path / "firmware_sim"
    fake.write_text("#!/bin/sh\necho 'starting' >&2\necho 'firmware_sim: route leaves the map' >&2\nexit 3\n")
    fake.chmod(0o755)
    monkeypatch.setenv("SONARBRIDGE_FIRMWARE_SIM", str(fake))
    out = tmp_path / "out"
    line = refused(["--quick", "--params", TUNED, "--jobs", "1", "--out", out], capsys,
                   "firmware_sim failed (exit 3): firmware_sim: route leaves the map")
    assert "starting" not in line
    assert not out.exists()


# ---- real logs: the rig as --replay finds it, a mismatch found at once -------

def test_a_rig_of_another_sensor_count_is_refused_before_any_map(tmp_path, capsys, monkeypatch):
    log = native_log(tmp_path)
    no_map(monkeypatch)
    line = refused(["--real-log", log, "--rig", "pioneer-p3dx", "--out", tmp_path / "out"], capsys,
                   "the log has 8 ranges per frame")
    assert "pioneer-p3dx" in line and "16 sensors" in line
    # The sidecar's rig does not match either: it is named as the rig's source.
    meta = LogMeta(sb.Rig.named("pioneer-p3dx"), source="test")
    write_meta(log, meta)
    line = refused(["--real-log", log, "--out", tmp_path / "out"], capsys, "16 sensors")
    assert str(meta_path(log)) in line
    # A RoboND folder: said as plainly (the importer would call each line garbled).
    line = refused(["--real-log", corridor(tmp_path / "folder"), "--rig", "pioneer-p3dx", "--out",
                    tmp_path / "out"], capsys, "the log has 8 ranges per frame")
    assert "16 sensors" in line
    refused(["--real-log", log, "--rig", "nope", "--out", tmp_path / "out"], capsys, "--rig nope: unknown rig")
    assert not (tmp_path / "out").exists()


def scored_rig(tmp_path, capsys, log):
    out = tmp_path / "out"
    rc, err = run(["--real-log", log, "--out", out], capsys)
    assert rc == 0, err
    return json.loads((out / "reallog.json").read_text())["rig"]


def renamed(rig_name: str, name: str) -> sb.Rig:
    rig = sb.Rig.named(rig_name)
    return sb.Rig(rig.sensors, name, rig.protocols, rig.model)


def test_a_native_log_takes_its_sidecar_rig_as_replay_does(tmp_path, capsys):
    """import writes LOG.meta.json and LOG's .rig.toml; --replay reads the
    first. With only the sidecar the log is scored on its rig; with both,
    the sidecar's wins; with only the .rig.toml, that."""
    log = native_log(tmp_path)
    rig_path(log).unlink()
    write_meta(log, LogMeta(renamed("robond8", "sidecar8"), source="test"))
    assert scored_rig(tmp_path, capsys, log) == "sidecar8"
    rig_path(log).write_text(renamed("robond8", "beside8").to_toml())
    assert scored_rig(tmp_path, capsys, log) == "sidecar8"
    meta_path(log).unlink()
    assert scored_rig(tmp_path, capsys, log) == "beside8"


def test_rig_files_are_named_as_the_user_knows_them(tmp_path, capsys, monkeypatch):
    log = native_log(tmp_path)
    no_map(monkeypatch)
    out = tmp_path / "out"
    # A rig file given as the log: said so, no "office.rig.rig.toml".
    line = refused(["--real-log", rig_path(log), "--out", out], capsys, "is a rig file, not a log")
    assert ".rig.rig." not in line
    # A broken .rig.toml beside a log without sidecar: that file is named, not a --rig never given.
    meta_path(log).unlink()
    rig_path(log).write_text("name = 3\n[[sensor]]\n")
    line = refused(["--real-log", log, "--out", out], capsys, f"rig file {rig_path(log)}")
    assert "--rig" not in line.split(":")[1]
    assert not out.exists()


# ---- --params in user terms ---------------------------------------------------

@pytest.mark.parametrize("doc,needle", [
    ({"tuning": {"fm": {}}}, "tuning.fm has no 'config'"),
    ({"tuning": []}, "tuning is a list, not an object"),
    ([1, 2], "a list"),
    ({"tuning": {"fm": {"config": {"label": "a", "method": "fm", "stepz": 1}},
                 "ism": {"config": {"label": "b", "method": "ism"}}}}, "unknown entry 'stepz'"),
])
def test_a_bad_tuned_json_reads_in_the_files_terms(tmp_path, capsys, monkeypatch, doc, needle):
    """Both readers, the --quick run's and --real-log's: the entry that is
    missing or wrong is named, never a KeyError or AttributeError."""
    no_map(monkeypatch)
    path = tmp_path / "tuned.json"
    path.write_text(json.dumps(doc))
    refused(["--quick", "--params", path, "--out", tmp_path / "out"], capsys, needle)
    if "unknown entry" not in needle:       # --real-log reads the mapper keywords only
        refused(["--real-log", native_log(tmp_path), "--params", path, "--out", tmp_path / "out"],
                capsys, needle)
    assert not (tmp_path / "out").exists()


def test_a_plain_params_file_with_a_stray_key_is_refused(tmp_path, capsys):
    path = tmp_path / "p.json"
    path.write_text(json.dumps({"fn": {"sigma_m": 0.2}}))
    refused(["--real-log", native_log(tmp_path), "--params", path, "--out", tmp_path / "out"], capsys,
            "unknown entry 'fn'")


def test_params_the_library_refuses_name_the_file_and_the_key(tmp_path, capsys, monkeypatch):
    """Not the library's bare "argument out of range"."""
    no_map(monkeypatch)
    path = tmp_path / "p.json"
    path.write_text(json.dumps({"fm": {"sigma_m": -1}}))
    refused(["--real-log", native_log(tmp_path), "--params", path, "--out", tmp_path / "out"], capsys,
            f"--params {path}: fm: mapper parameter sigma_m = -1")


# ---- a rig's [model], damaged and unusable logs ------------------------------------

def model_rig(tmp: Path, name: str, model: dict) -> Path:
    rig = sb.Rig.named("robond8")
    path = tmp / name
    path.write_text(sb.Rig(rig.sensors, "robond8", rig.protocols, model).to_toml())
    return path


def scores(tmp_path, capsys, argv, name):
    out = tmp_path / name
    rc, err = run(["--real-log", *argv, "--out", out], capsys)
    assert rc == 0, err
    r = json.loads((out / "reallog.json").read_text())
    r.pop("elapsed_s")
    return r, err


def test_a_rigs_model_goes_over_params_as_in_replay(tmp_path, capsys, monkeypatch):
    """--rig CAL.toml maps with its [model] sigma_m (what calibrate writes),
    over --params, key by key: the scores equal those of --params with that
    sigma_m, and differ from the default's; an invalid [model] is refused
    naming the file before any map."""
    log = native_log(tmp_path)
    cal = model_rig(tmp_path, "cal.toml", {"sigma_m": 0.05})
    bare = model_rig(tmp_path, "bare.toml", {})
    sm = tmp_path / "sm.json"
    sm.write_text(json.dumps({"fm": {"sigma_m": 0.05}}))
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"fm": {"sigma_m": 0.3, "learning_rate": 0.5}}))
    with_rig, _ = scores(tmp_path, capsys, [log, "--rig", cal], "a")
    with_params, _ = scores(tmp_path, capsys, [log, "--rig", bare, "--params", sm], "b")
    default, _ = scores(tmp_path, capsys, [log, "--rig", bare], "c")
    assert with_rig == with_params and with_rig["judge"]["sigma_m"] == 0.05
    assert default["methods"]["fm"] != with_rig["methods"]["fm"]
    # [model] over --params key by key: its sigma_m wins, --params' learning_rate stays.
    over, _ = scores(tmp_path, capsys, [log, "--rig", cal, "--params", other], "d")
    assert over["methods"]["fm"]["params"]["sigma_m"] == 0.05
    assert over["methods"]["fm"]["params"]["learning_rate"] == 0.5
    no_map(monkeypatch)
    bad = model_rig(tmp_path, "bad.toml", {"sigma_m": -0.5})
    refused(["--real-log", log, "--rig", bad, "--out", tmp_path / "e"], capsys,
            f"--rig {bad} [model]: mapper parameter sigma_m = -0.5")


def test_a_damaged_log_is_scored_with_one_warning(tmp_path, capsys):
    """Flipped bytes and a cut last frame: scored on the intact frames, with
    the decoder's counts in one warning line (as --replay warns)."""
    log = native_log(tmp_path)
    data = bytearray(log.read_bytes())
    for i in (131, 755, 1379):          # a range byte of frames 2, 15 and 28 (48-byte frames)
        data[i] ^= 0x55
    log.write_bytes(bytes(data[:-5]))
    r, err = scores(tmp_path, capsys, [log], "out")
    warn = [l for l in err if "warning" in l]
    assert len(warn) == 1 and f"{log} is damaged (3 CRC errors" in warn[0], err
    assert "bytes of a cut frame at the end" in warn[0] and r["frames"] == 40 - 3 - 1
    # A refusal of the log is its one line, no warning before it.
    refused(["--real-log", log, "--rig", "pioneer-p3dx", "--out", tmp_path / "x"], capsys, "16 sensors")


def test_a_robot_at_rest_is_refused(tmp_path, capsys, monkeypatch):
    """One viewpoint (the corridor's first pose, 40 times, noisy ranges): the
    map of the others holds nothing to judge a sonar on; refused as calibrate
    refuses it, before any map, not scored as 0 % recall, 100 % free."""
    import numpy as np
    from sonarbridge.protocol import FLAG_POSE_VALID, Frame, encode
    log = tmp_path / "still.log"
    rng = np.random.default_rng(3)
    log.write_bytes(b"".join(encode(Frame(i, 100_000 * i, 0, 0, 0, FLAG_POSE_VALID,
                                          tuple(int(v) for v in rng.integers(1100, 1200, 8))))
                             for i in range(40)))
    write_meta(log, LogMeta(sb.Rig.named("robond8"), source="test"))
    monkeypatch.setattr(reallog, "evaluate", lambda *_a, **_k: pytest.fail("scored"))
    refused(["--real-log", log, "--out", tmp_path / "out"], capsys,
            "the robot hardly moves: of 40 frames the mapper's motion gate")
    assert not (tmp_path / "out").exists()


def test_a_still_tuning_log_is_refused_before_anything_is_recorded(tmp_path, capsys, monkeypatch):
    """--tune-real-log picks among the best on A by the real log's scores:
    a log of a robot at rest would pick on scores of nothing."""
    folder = corridor(tmp_path / "c")
    poses = (folder / "poses.txt").read_text().splitlines()
    (folder / "poses.txt").write_text("".join(p.split()[0] + " 0 0 0\n" for p in poses))
    no_map(monkeypatch)
    refused(["--params", TUNED, "--tune-real-log", folder, "--out", tmp_path / "out"], capsys,
            f"--tune-real-log: {folder}: the robot hardly moves")


def test_a_route_too_wide_to_map_is_refused(tmp_path, capsys, monkeypatch):
    """One pose 15 km off (odometry in a global frame): refused before the
    grid or the picture is allocated, not an ArrayMemoryError."""
    from dataclasses import replace
    from sonarbridge.protocol import decode_log, encode
    log = native_log(tmp_path)
    frames, _ = decode_log(log.read_bytes())
    frames[10] = replace(frames[10], x_mm=frames[10].x_mm + 15_000_000)
    log.write_bytes(b"".join(encode(f) for f in frames))
    no_map(monkeypatch)
    refused(["--real-log", log, "--out", tmp_path / "out"], capsys, f"limit is {reallog.MAX_CELLS:.0e}")


# ---- Ctrl-C ---------------------------------------------------------------------

def test_ctrl_c_before_anything_is_written_leaves_no_folder(tmp_path, capsys, monkeypatch):
    def interrupted(*_a, **_k):
        raise KeyboardInterrupt
    monkeypatch.setattr(cli, "record", interrupted)
    out = tmp_path / "a" / "out"
    rc, err = run(["--quick", "--params", TUNED, "--jobs", "1", "--out", out], capsys)
    assert rc == 130 and err == ["sonarbridge.experiments: interrupted; nothing written"]
    assert not (tmp_path / "a").exists()
    monkeypatch.setattr(reallog, "evaluate", interrupted)
    rc, err = run(["--real-log", native_log(tmp_path), "--out", out], capsys)
    assert rc == 130 and err == ["sonarbridge.experiments: interrupted; nothing written"]
    assert not (tmp_path / "a").exists()


def test_ctrl_c_says_what_was_written(tmp_path, capsys, monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    (out / "old.txt").write_text("kept")

    def evaluate(log, params, out_, **_k):
        (out_ / "reallog_fm.png").write_bytes(b"x")
        raise KeyboardInterrupt
    monkeypatch.setattr(reallog, "evaluate", evaluate)
    rc, err = run(["--real-log", native_log(tmp_path), "--out", out], capsys)
    assert rc == 130 and err == [f"sonarbridge.experiments: interrupted; wrote {out / 'reallog_fm.png'}"]
    assert (out / "old.txt").read_text() == "kept"


def running_in_group(pgid: int) -> list[int]:
    """The processes of process group pgid that are not zombies (from /proc)."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
        except (OSError, ValueError):
            continue
        if int(fields[2]) == pgid and fields[0] != "Z":
            out.append(int(d.name))
    return out


def children(pid: int) -> list[int]:
    """Every live descendant of pid (from /proc)."""
    parent = {}
    for d in Path("/proc").iterdir():
        try:
            stat = (d / "stat").read_text()
        except (OSError, ValueError):
            continue
        if d.name.isdigit():
            parent[int(d.name)] = int(stat.rsplit(")", 1)[1].split()[1])
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        kids = [c for c, pp in parent.items() if pp == p]
        out += kids
        todo += kids
    return out


@pytest.mark.parametrize("after_s", [0.0, 0.8])
def test_ctrl_c_in_a_run_with_workers(tmp_path, after_s):
    """SIGINT to the whole process group (what a terminal's Ctrl-C sends),
    while firmware_sim records or the workers map: exit 130, one line, no
    worker traceback, no process left, no empty folder."""
    out = tmp_path / "out"
    proc = subprocess.Popen([PY, "-m", "sonarbridge.experiments", "--quick", "--params", str(TUNED),
                             "--jobs", "2", "--out", str(out)], cwd=tmp_path, start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t_end = time.monotonic() + 60
    while len(children(proc.pid)) < 2 and time.monotonic() < t_end:   # the pool is up
        time.sleep(0.02)
    time.sleep(after_s)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("sonarbridge.experiments: interrupted"), err
    # No process of the group still runs: an exited firmware_sim whose worker
    # the pool's SIGTERM ended goes to PID 1, which in a container may reap it
    # late; a zombie (state Z) runs nothing.
    t_end = time.monotonic() + 2.0
    while running_in_group(proc.pid) and time.monotonic() < t_end:
        time.sleep(0.05)
    assert not running_in_group(proc.pid)
    assert out.exists() == ("wrote" in lines[0])


def test_a_ctrl_c_while_the_workers_fork_is_not_lost():
    """quiet_pool ignored SIGINT in the main process while it forked the
    workers, so a Ctrl-C landing then was lost and the run went on to the
    end, exit 0 (seen in CI). The signal is made to land exactly there: an
    interrupt, and no worker left running."""
    script = textwrap.dedent("""
        import multiprocessing, os, signal, time
        from sonarbridge.experiments.__main__ import quiet_pool
        ctx = multiprocessing.get_context("fork")
        make = ctx.Pool
        def pool(*a, **k):
            os.kill(os.getpid(), signal.SIGINT)     # Ctrl-C while the workers fork
            return make(*a, **k)
        ctx.Pool = pool
        try:
            with quiet_pool(2) as p:
                assert p.apply(os.getpid) != os.getpid()
                time.sleep(1.0)
            print("lost")
        except KeyboardInterrupt:
            print("interrupted, workers left:", len(multiprocessing.active_children()))
    """)
    res = subprocess.run([PY, "-c", script], capture_output=True, text=True, timeout=60)
    assert res.stdout.strip() == "interrupted, workers left: 0", (res.stdout, res.stderr)
