"""What the command line writes, checked before any work: no output over an
input (log, sidecar, rig, poses), no half-written or stray files when an
output cannot be written, messages naming the user's path; a rig's [model]
applied and validated on a replay; an early Ctrl-C quiet."""
from __future__ import annotations

import json
import os
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import sonarbridge as sb
from sonarbridge.logmeta import meta_path
from sonarbridge.outputs import write_atomically

PY = sys.executable
POSES = "1000 0 0 0\n1500 0 0 0\n2000 250 -40 3590\n"
MEAS = ("1000 5110 1190 2320 2360 5110 5110 2160 1190\n"
        "1500 5110 1190 2320 2360 5110 5110 2160 1190\n"
        "2000 1000 4990 5000 170 300 5010 2160 1210\n")


def cli(*args: str, cwd: Path, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([PY, "-m", "sonarbridge", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=cwd)


def refused(res: subprocess.CompletedProcess, *needles: str) -> str:
    """rc 1 with one line holding every needle."""
    lines = [l for l in res.stderr.splitlines() if l.strip()]
    assert res.returncode == 1 and len(lines) == 1 and "Traceback" not in res.stderr, res.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


def snapshot(folder: Path) -> dict[str, bytes | None]:
    """Every entry of a folder with its bytes (None for a folder)."""
    return {p.name: None if p.is_dir() else p.read_bytes() for p in folder.iterdir()}


@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> Path:
    """A --record'ed doorway drive (100 frames) with its sidecar."""
    folder = tmp_path_factory.mktemp("rec")
    res = cli("--simulate", "--frames", "100", "--record", "r.log", "--out", "r", cwd=folder)
    assert res.returncode == 0, res.stderr
    return folder / "r.log"


@pytest.fixture()
def here(tmp_path, recorded) -> Path:
    """A folder holding the recorded log L.log, its sidecar, a paper12 rig
    file R.toml and RoboND poses and measurements."""
    (tmp_path / "L.log").write_bytes(recorded.read_bytes())
    meta_path(tmp_path / "L.log").write_bytes(meta_path(recorded).read_bytes())
    (tmp_path / "R.toml").write_text(sb.Rig.paper12().to_toml())
    (tmp_path / "pz.txt").write_text(POSES)
    (tmp_path / "mz.txt").write_text(MEAS)
    return tmp_path


# ---- 1. outputs never replace inputs ---------------------------------------

@pytest.mark.parametrize("args, needles", [
    (["import", "robond", "pz.txt", "mz.txt", "-o", "pz.txt"], ["-o pz.txt", "poses"]),
    (["import", "robond", "pz.txt", "mz.txt", "-o", "mz.txt"], ["-o mz.txt", "measurements"]),
    # the rig written beside i.log is i.rig.toml, the --rig given
    (["import", "robond", "pz.txt", "mz.txt", "--rig", "i.rig.toml", "-o", "i.log"],
     ["-o i.log: its rig", "rig i.rig.toml"]),
    (["--replay", "L.log", "--stats-json", "L.log"], ["--stats-json L.log", "--replay L.log"]),
    (["--replay", "L.log", "--stats-json", "L.log.meta.json"], ["sidecar"]),
    (["--replay", "L.log", "--record", "L.log"], ["--record L.log"]),
    (["--replay", "L.log", "--rig", "R.toml", "--stats-json", "R.toml"], ["--rig R.toml"]),
    (["--replay", "L.log", "--out", "m.pgm", "--stats-json", "m.yaml"], ["--out m.pgm"]),
    (["--replay", "L.log", "--out", "L.log.meta.json.pgm", "--record", "L.log.meta.json.pgm"], []),
    (["calibrate", "L.log", "--rig", "R.toml", "-o", "L.log"], ["-o L.log", "LOG L.log"]),
    (["calibrate", "L.log", "--rig", "R.toml", "-o", "R.toml"], ["-o R.toml", "--rig R.toml"]),
])
def test_an_output_over_an_input_is_refused_before_any_work(here, args, needles):
    (here / "i.rig.toml").write_bytes((here / "R.toml").read_bytes())
    before = snapshot(here)
    refused(cli(*args, cwd=here, timeout=30), *needles, "same file")
    assert snapshot(here) == before


def test_a_symlink_to_the_log_is_the_log(here):
    (here / "s.json").symlink_to("L.log")
    before = (here / "L.log").read_bytes()
    refused(cli("--replay", "L.log", "--stats-json", "s.json", cwd=here), "--replay L.log")
    assert (here / "L.log").read_bytes() == before


# ---- 2. a rig's [model] on a replay -----------------------------------------

@pytest.mark.parametrize("model, key", [("sigma_m = nan", "sigma_m"), ("sigma_m = -1", "sigma_m"),
                                        ("logit_max = -3", "logit_max"),
                                        ("learning_rate = nan", "learning_rate")])
def test_a_bad_model_value_in_the_rig_is_refused_on_a_replay(here, model, key):
    (here / "M.toml").write_text(sb.Rig.paper12().to_toml() + f"\n[model]\n{model}\n")
    refused(cli("--replay", "L.log", "--rig", "M.toml", "--out", "m", cwd=here), "M.toml", key)
    assert not (here / "m.pgm").exists()


def test_the_rig_model_beats_the_recorded_parameters(here):
    """--rig M.toml with [model] sigma_m = 0.5 makes the map the recording
    would have made with sigma_m 0.5: the same as a replay whose sidecar
    says 0.5 (float32 0.5 is exact), and not the plain replay's map."""
    (here / "M.toml").write_text(sb.Rig.paper12().to_toml() + "\n[model]\nsigma_m = 0.5\n")
    (here / "S.log").write_bytes((here / "L.log").read_bytes())
    doc = json.loads(meta_path(here / "L.log").read_text())
    assert doc["params"]["sigma_m"] != 0.5
    doc["params"]["sigma_m"] = 0.5
    meta_path(here / "S.log").write_text(json.dumps(doc))
    for args in (["--out", "plain"], ["--rig", "M.toml", "--out", "rig"],
                 ["--rig", "R.toml", "--out", "rig_no_model"]):
        res = cli("--replay", "L.log", *args, cwd=here)
        assert res.returncode == 0, res.stderr
    assert cli("--replay", "S.log", "--out", "sidecar", cwd=here).returncode == 0
    pgm = {name: (here / f"{name}.pgm").read_bytes()
           for name in ("plain", "rig", "rig_no_model", "sidecar")}
    assert pgm["rig"] == pgm["sidecar"]
    assert pgm["rig"] != pgm["plain"]
    assert pgm["rig_no_model"] == pgm["plain"]


# ---- 3. an unknown key in a sidecar ------------------------------------------

def test_an_unknown_sidecar_parameter_is_one_line(here):
    doc = json.loads(meta_path(here / "L.log").read_text())
    doc["params"] = {"bogus": 1}
    meta_path(here / "L.log").write_text(json.dumps(doc))
    refused(cli("--replay", "L.log", cwd=here), "L.log.meta.json", "bogus")


def test_a_sidecar_parameter_out_of_range_names_the_sidecar(here):
    doc = json.loads(meta_path(here / "L.log").read_text())
    doc["params"] = {**doc["params"], "sigma_m": -1.0}
    meta_path(here / "L.log").write_text(json.dumps(doc))
    refused(cli("--replay", "L.log", cwd=here), "L.log.meta.json params: mapper parameter sigma_m = -1.0")


@pytest.mark.parametrize("damage, needle", [
    (lambda p: p.write_text('{\n  "format": '), "not JSON (line 2 column 13"),
    (lambda p: p.write_bytes(b'{"format": "\xa7"}'), "not text (byte 13 is not UTF-8)"),
    (lambda p: (p.unlink(), p.mkdir()), "a folder, not a sidecar"),
])
def test_a_damaged_sidecar_is_said_in_words(here, damage, needle):
    """Found in the new-user run: Python's own words ("Expecting property
    name enclosed in double quotes", "[Errno 21] Is a directory")."""
    damage(meta_path(here / "L.log"))
    refused(cli("--replay", "L.log", cwd=here), "log metadata", "L.log.meta.json", needle)


# ---- 4. and 5. unwritable outputs, found first, leave nothing -----------------

@pytest.mark.parametrize("folder, args, needles", [
    ("adir", ["calibrate", "L.log", "--rig", "R.toml", "-o", "adir"], ["adir is a folder"]),
    ("dd.yaml", ["--replay", "L.log", "--out", "dd.pgm"], ["dd.yaml is a folder"]),
    ("dd.png", ["--replay", "L.log", "--out", "dd.pgm"], ["dd.png is a folder"]),
    ("i.rig.toml", ["import", "robond", "pz.txt", "mz.txt", "-o", "i.log"], ["i.rig.toml"]),
    ("i.log.meta.json", ["import", "robond", "pz.txt", "mz.txt", "-o", "i.log"],
     ["i.log.meta.json"]),
    ("r.log.meta.json", ["--simulate", "--frames", "5", "--record", "r.log"],
     ["r.log.meta.json"]),
    ("adir", ["--replay", "L.log", "--stats-json", "adir"], ["adir is a folder"]),
])
def test_an_output_that_is_a_folder_is_refused_and_nothing_is_left(here, folder, args, needles):
    (here / folder).mkdir()
    before = snapshot(here)
    line = refused(cli(*args, cwd=here, timeout=30), *needles)
    assert ".tmp" not in line
    assert snapshot(here) == before


@pytest.mark.parametrize("pipe, args", [
    ("p", ["--replay", "L.log", "--stats-json", "p"]),
    ("p.png", ["--replay", "L.log", "--out", "p"]),
    ("p", ["--replay", "L.log", "--record", "p"]),
    ("p", ["calibrate", "L.log", "--rig", "R.toml", "-o", "p"]),
    ("p", ["import", "robond", "pz.txt", "mz.txt", "-o", "p"]),
])
def test_an_output_that_is_a_pipe_is_refused_and_stays_a_pipe(here, pipe, args):
    # Found in review: the atomic write's rename put a file where the pipe
    # was (as root, on /dev/full too). A pipe stands in for any device here.
    os.mkfifo(here / pipe)
    res = cli(*args, cwd=here, timeout=30)
    assert stat.S_ISFIFO(os.lstat(here / pipe).st_mode)
    refused(res, f"{pipe} is not a regular file")


def test_an_output_that_is_a_link_is_written_through_it(here):
    """Found in review: the rename replaced the link itself, and the file
    it pointed to kept the old map."""
    (here / "real").mkdir()
    for suffix in ("pgm", "yaml", "png"):
        (here / "real" / f"m.{suffix}").write_bytes(b"old")
        os.symlink(f"real/m.{suffix}", here / f"link.{suffix}")
    os.symlink("real/s.json", here / "s.json")          # a link to nothing yet
    res = cli("--replay", "L.log", "--out", "link.pgm", "--stats-json", "s.json", cwd=here)
    assert res.returncode == 0, res.stderr
    for suffix in ("pgm", "yaml", "png"):
        assert (here / f"link.{suffix}").is_symlink()
        assert (here / "real" / f"m.{suffix}").read_bytes() != b"old"
    assert (here / "s.json").is_symlink() and json.loads((here / "real" / "s.json").read_text())
    # Read as the link and as its file (found in review: the real YAML named
    # link.pgm, which is not beside it).
    assert np.array_equal(sb.load_map(here / "link.yaml").probability,
                          sb.load_map(here / "real" / "m.yaml").probability)
    assert not [p for p in (here / "real").iterdir() if ".tmp" in p.name]


@pytest.mark.parametrize("args, needle", [
    (["--simulate", "--out", "/proc/x", "--save-every", "1"], "--out /proc/x"),
    (["calibrate", "L.log", "--rig", "R.toml", "-o", "/nonexistent/x.toml"], "-o /nonexistent"),
    (["import", "robond", "pz.txt", "mz.txt", "-o", "/nonexistent/x.log"], "/nonexistent"),
    (["--replay", "L.log", "--stats-json", "/nonexistent/s.json"], "/nonexistent"),
])
def test_an_unwritable_place_is_refused_at_once(here, args, needle):
    before = snapshot(here)
    line = refused(cli(*args, cwd=here, timeout=15), needle)
    assert ".tmp" not in line
    assert snapshot(here) == before


def test_a_failed_multi_file_write_puts_back_what_it_renamed(tmp_path):
    """The second file cannot be renamed into place (a folder is there): the
    first one is back to its earlier bytes, a third that did not exist is
    not created, no temporary stays, and the error names the folder."""
    old, blocked, new = tmp_path / "a.pgm", tmp_path / "a.yaml", tmp_path / "a.png"
    old.write_bytes(b"earlier map")
    blocked.mkdir()
    with pytest.raises(OSError) as err:
        write_atomically({old: b"new map", new: b"new png", blocked: b"new yaml"})
    assert err.value.filename == str(blocked)
    assert old.read_bytes() == b"earlier map"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.pgm", "a.yaml"]


@pytest.mark.parametrize("copy_works", [True, False], ids=["byte-copy", "no-copy"])
def test_without_hard_links_the_earlier_file_is_never_lost(tmp_path, monkeypatch, copy_works):
    """On vfat or exFAT (no hard links) the earlier file is kept by a byte
    copy and put back; if no copy can be made either, the new file stays:
    removing it would lose both (it did)."""
    from sonarbridge import outputs

    def no_link(*args, **kwargs):
        raise PermissionError(1, "Operation not permitted")
    monkeypatch.setattr(outputs.os, "link", no_link)
    if not copy_works:
        monkeypatch.setattr(outputs.shutil, "copy2", lambda *a, **k: (_ for _ in ()).throw(OSError(28, "No space")))
    old, blocked = tmp_path / "m.pgm", tmp_path / "m.yaml"
    old.write_bytes(b"earlier map")
    blocked.mkdir()
    with pytest.raises(OSError):
        write_atomically({old: b"new map", blocked: b"new yaml"})
    assert old.read_bytes() == (b"earlier map" if copy_works else b"new map")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.pgm", "m.yaml"]


def test_a_streams_own_read_error_keeps_its_file_name(tmp_path):
    """An OSError about what a streaming writer reads names that file, not
    the output being written."""
    def stream(f):
        open(tmp_path / "missing-input.bin", "rb")
    with pytest.raises(FileNotFoundError) as err:
        write_atomically({tmp_path / "out.log": stream})
    assert err.value.filename == str(tmp_path / "missing-input.bin")
    assert not list(tmp_path.iterdir())


def test_a_failed_write_of_a_stream_leaves_nothing(tmp_path):
    def stream(f):
        f.write(b"half")
        raise ValueError("bad record")
    with pytest.raises(ValueError):
        write_atomically({tmp_path / "x.toml": b"rig", tmp_path / "x.log": stream})
    assert not list(tmp_path.iterdir())


# ---- 6. an early Ctrl-C -------------------------------------------------------

def _loading(pid: int, needle: str) -> bool:
    try:
        return needle in Path(f"/proc/{pid}/maps").read_text()
    except OSError:
        return False


@pytest.mark.skipif(not Path("/proc/self/maps").exists(), reason="needs /proc")
@pytest.mark.parametrize("args", [["sonarbridge", "--replay", "L.log", "--out", "m"],
                                  ["sonarbridge", "import", "robond", "pz.txt", "mz.txt", "-o", "i.log"],
                                  # found in the new-user run: a traceback out of its imports
                                  ["sonarbridge.experiments", "--quick", "--out", "x"]])
def test_ctrl_c_while_the_libraries_load_is_quiet(here, args):
    """SIGINT the moment numpy's compiled core is mapped into the process
    (its import goes on for tens of milliseconds after): exit 130, one
    line, no traceback."""
    proc = subprocess.Popen([PY, "-m", *args], cwd=here,
                            stderr=subprocess.PIPE, text=True)
    t_end = time.monotonic() + 30
    while not _loading(proc.pid, "numpy") and proc.poll() is None and time.monotonic() < t_end:
        time.sleep(0.0005)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    # 130 when the signal lands in the imports (it does on any machine we
    # know); 0 if a very fast one got past them first and ended gracefully.
    assert proc.returncode in (130, 0), err
    assert "Traceback" not in err and len(err.splitlines()) <= 1, err


@pytest.mark.parametrize("had_sidecar", [True, False])
def test_a_record_log_that_cannot_be_opened_leaves_its_sidecar_as_it_was(here, monkeypatch, capsys, had_sidecar):
    """--record writes the sidecar first, then opens the log. If the open
    fails (as root no permission can make it fail: the open itself is
    made to fail here), the log is untouched and so must its sidecar be:
    put back if there was one, removed if there was none."""
    import builtins

    import sonarbridge.__main__ as bridge_main
    log = here / "L.log"
    if not had_sidecar:
        meta_path(log).unlink()
    before = snapshot(here)
    real_open = builtins.open

    def failing_open(file, mode="r", *a, **kw):
        if Path(file).resolve() == log.resolve() and "w" in mode:
            raise PermissionError(13, "Permission denied", str(file))
        return real_open(file, mode, *a, **kw)

    monkeypatch.chdir(here)
    monkeypatch.setattr(bridge_main, "open", failing_open, raising=False)
    rc = bridge_main.main(["--simulate", "--frames", "5", "--record", "L.log", "--out", "o"])
    err = capsys.readouterr().err
    assert rc == 1 and "L.log" in err and "Traceback" not in err, err
    assert snapshot(here) == before


def test_a_replay_whose_cones_all_miss_the_map_mapped_nothing(here):
    """A route outside the map (odometry in a global frame, a wrong
    --origin): every frame is applied but no cone holds a cell, the map is
    the prior. That run mapped nothing: one line, exit 1, an earlier map of
    the name kept."""
    (here / "o.pgm").write_bytes(b"earlier")
    before = snapshot(here)
    line = refused(cli("--replay", "L.log", "--origin", "100,100", "--map-size", "5x5", "--out", "o", cwd=here),
                   "none of the 100 frames' cones falls on the map", "5 m x 5 m from (100, 100)",
                   "--origin and --map-size")
    assert "no map written" in line
    assert snapshot(here) == before
    # The same log on a map that holds its route maps, as a control.
    res = cli("--replay", "L.log", "--out", "o2", cwd=here)
    assert res.returncode == 0 and (here / "o2.pgm").is_file(), res.stderr


def test_a_replay_whose_cones_mostly_miss_the_map_says_so(here):
    """Found in the new-user run: a 1 m map of a 7 m drive mapped without a
    word. The map is written (something is in it); a warning says why most
    readings are lost, and a map that holds the route has no such line."""
    res = cli("--replay", "L.log", "--origin", "0,0", "--map-size", "1x1", "--out", "small", cwd=here)
    lines = [l for l in res.stderr.splitlines() if l.strip()]
    assert res.returncode == 0 and (here / "small.pgm").is_file(), res.stderr
    assert len(lines) == 1 and "readings fell wholly off the map: give --origin and --map-size" in lines[0], lines
    n, m = (int(v) for v in lines[0].split()[1:4:2])
    assert 0.1 * m < n < m, lines
    res = cli("--replay", "L.log", "--out", "whole", cwd=here)
    assert res.returncode == 0 and "off the map" not in res.stderr, res.stderr


@pytest.mark.parametrize("args", [
    ["import", "robond", "pz.txt", "mz.txt", "-o", "map.yaml"],
    ["--replay", "L.log", "--record", "route.csv", "--out", "o"],
    ["import", "robond", "pz.txt", "mz.txt", "-o", "R.toml"],
])
def test_a_log_output_never_replaces_a_file_of_another_kind(here, args):
    """import -o and --record replaced a map's YAML, a route, a rig with frames
    (rc 0). A log may replace a log; anything else is refused, untouched."""
    (here / "map.yaml").write_text("image: map.pgm\nresolution: 0.1\n")
    (here / "route.csv").write_text("x,y\n0,0\n1,1\n")
    before = snapshot(here)
    refused(cli(*args, cwd=here, timeout=30), "exists and is not a frame log; not overwritten")
    assert snapshot(here) == before


def test_a_log_output_replaces_an_earlier_log(here):
    (here / "old.log").write_bytes((here / "L.log").read_bytes()[:3000])
    res = cli("import", "robond", "pz.txt", "mz.txt", "-o", "old.log", cwd=here)
    assert res.returncode == 0, res.stderr
    assert (here / "old.log").read_bytes() != (here / "L.log").read_bytes()[:3000]


def test_frames_beyond_the_log_and_an_empty_name_are_said(here):
    from sonarbridge.protocol import NativeDecoder
    n = len(NativeDecoder().feed((here / "L.log").read_bytes()))   # a recording holds bytes past its cap
    res = cli("--replay", "L.log", "--frames", "1000", "--out", "o", cwd=here)
    assert res.returncode == 0 and f"the log ended after {n} frames applied, fewer than --frames 1000" in res.stderr
    for option in ("--out", "--record", "--stats-json"):
        refused(cli("--replay", "L.log", option, "", cwd=here, timeout=30), f"{option} is empty")
    assert not (here / "map.pgm").exists()


@pytest.mark.parametrize("protocol", ["mavlink", "arcos"])
def test_a_log_of_another_protocol_may_be_replaced(tmp_path, protocol):
    """Without its rig a MAVLink decoder makes no frame of good messages, and
    an ARCOS log may hold only SYNC packets: a log is a head with checked
    packets of any protocol (the sidecar is removed, so only the bytes say it)."""
    args = ["--simulate", "--protocol", protocol, "--frames", "20", "--record", "p.log", "--out", "o"]
    first = cli(*args, cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    meta_path(tmp_path / "p.log").unlink()
    again = cli(*args, cwd=tmp_path)
    assert again.returncode == 0, again.stderr


def test_mapped_is_the_map_leaving_its_prior():
    """Readings an inverse model does not clear on (no echo, clear_on_no_echo
    0) are taken and counted, yet move no cell: that run mapped nothing.
    One echo moves cells."""
    from sonarbridge.bridge import Bridge
    from sonarbridge.protocol import FLAG_POSE_VALID, NO_ECHO_MM, Frame, NativeDecoder, encode

    def bridge_of(ranges_mm: tuple[int, ...]) -> Bridge:
        b = Bridge(sb.Mapper(10.0, 10.0, 0.1, (-5.0, -5.0), sb.Rig.paper12(), method="ism",
                             clear_on_no_echo=0), NativeDecoder())
        b.feed(b"".join(encode(Frame(i, i * 100_000, 100 * i, 0, 0, FLAG_POSE_VALID, ranges_mm))
                        for i in range(20)))
        return b
    silent = bridge_of((NO_ECHO_MM,) * 12)
    assert silent.stats.updates == 20 and silent.mapper.stats.readings > 0 and not silent.mapped()
    assert bridge_of((1500,) + (NO_ECHO_MM,) * 11).mapped()
