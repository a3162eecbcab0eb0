"""Hardware-in-the-loop over a real pseudo-terminal: firmware_sim on the
master side, pyserial and the bridge on the slave side, as a subprocess
and in process; fault injection checked against --truth."""
from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import sonarbridge as sb
from sonarbridge import protocol as proto
from sonarbridge.bridge import Bridge
from sonarbridge.sources import ReplaySource, SimulatorSource
import ground_truth as gt
from conftest import ROOT

FWSIM = str(ROOT / "build" / "firmware_sim")
DOORWAY = str(ROOT / "worlds" / "doorway.yaml")
PY = sys.executable


def bridge_cli(*args: str, timeout: float = 120, **kw) -> subprocess.CompletedProcess:
    env = dict(os.environ, SONARMAP_FIRMWARE_SIM=FWSIM)
    return subprocess.run([PY, "-m", "sonarbridge", *args], capture_output=True, text=True,
                          timeout=timeout, env=env, cwd=ROOT, **kw)


def frames_sent(stderr: str) -> tuple[int, int]:
    """(frames, damaged) from firmware_sim's last line."""
    line = [l for l in stderr.splitlines() if l.startswith("firmware_sim:")][-1]
    words = line.split()
    return int(words[1]), int(words[3])


def doorway_mapper(method: str = "fm") -> sb.Mapper:
    world = sb.load_map(DOORWAY)
    rows, cols = world.probability.shape
    return sb.Mapper(cols * world.resolution, rows * world.resolution, world.resolution,
                     world.origin, sb.Rig.paper12(), method=method)


def run_in_process(sim_args: list[str], method: str = "fm") -> tuple[Bridge, SimulatorSource]:
    """firmware_sim on a pty, read through pyserial by an in-process bridge."""
    src = SimulatorSource(["--world", DOORWAY, "--fast", *sim_args], executable=FWSIM)
    bridge = Bridge(doorway_mapper(method), proto.NativeDecoder())
    try:
        deadline = time.monotonic() + 120
        while not src.finished() and time.monotonic() < deadline:
            bridge.feed(src.read())
    finally:
        src.close()
    return bridge, src


def test_subprocess_bridge_matches_replay_bit_for_bit(tmp_path):
    log, stats = tmp_path / "sim.log", tmp_path / "stats.json"
    live = bridge_cli("--simulate", "--out", str(tmp_path / "live.pgm"), "--stats-json", str(stats),
                      "--record", str(tmp_path / "rec.log"), f"--sim-arg=--out={log}")
    assert live.returncode == 0, live.stderr
    s = json.loads(stats.read_text())
    n_route = sum(1 for _ in open(log, "rb").read().split(b"\xaa\x55")[1:])
    assert s["frames_ok"] == s["updates"] == n_route > 500
    assert s["crc_errors"] == s["bytes_discarded"] == s["seq_gaps"] == s["rejected_inputs"] == 0
    assert log.read_bytes() == (tmp_path / "rec.log").read_bytes()  # --record is the wire
    replay = bridge_cli("--replay", str(log), "--map-size", "12x7", "--origin", "0,0",
                        "--out", str(tmp_path / "replay.pgm"))
    assert replay.returncode == 0, replay.stderr
    assert (tmp_path / "live.pgm").read_bytes() == (tmp_path / "replay.pgm").read_bytes()


def test_in_process_bridge_over_pty_equals_replay_logits(tmp_path):
    log = tmp_path / "sim.log"
    bridge, src = run_in_process(["--seed", "4", "--out", str(log)])
    sent, damaged = frames_sent("".join(src.stderr_lines))
    assert damaged == 0 and bridge.decoder.stats.frames_ok == sent == bridge.stats.updates
    replay = Bridge(doorway_mapper(), proto.NativeDecoder())
    rs = ReplaySource(str(log))
    while not rs.finished():
        replay.feed(rs.read())
    assert np.array_equal(bridge.mapper.logits(), replay.mapper.logits())
    assert replay.mapper.stats == bridge.mapper.stats


@pytest.mark.parametrize("fault", ["--flip=0.002", "--drop=0.002", "--garbage=0.3", "--truncate=0.1"])
def test_faults_let_no_bad_frame_through(tmp_path, fault):
    truth = tmp_path / "truth.log"
    bridge, src = run_in_process(["--seed", "9", fault, "--truth", str(truth)])
    sent, damaged = frames_sent("".join(src.stderr_lines))
    clean = proto.NativeDecoder()
    truth_frames = clean.feed(truth.read_bytes())
    assert len(truth_frames) == sent and clean.stats.bytes_discarded == 0
    # Replay what the bridge saw to list the frames it accepted.
    stats = bridge.decoder.stats
    assert stats.frames_ok == bridge.stats.updates
    assert damaged > 0 or fault.startswith("--garbage")
    # Every frame sent either arrived or was damaged by a fault; with no
    # more than 2^-16 odds per damaged frame of a CRC collision, none did.
    assert stats.frames_ok + damaged == sent
    if fault.startswith("--garbage"):
        assert stats.bytes_discarded > 0 and damaged == 0


@pytest.mark.parametrize("option, value", [
    ("--seed", "abc"), ("--seed", "1x"), ("--seed", "-1"), ("--seed", str(2**64)), ("--seed", ""),
    ("--frames", "2.5"), ("--frames", "1e300"), ("--frames", "0"), ("--baud", "9600x")])
def test_whole_number_options_are_parsed_strictly(tmp_path, option, value):
    """--seed went through a bare strtoull: abc ran as seed 0, 1x as seed 1,
    -1 and 2^64 as 2^64 - 1; --frames 2.5 ran 2 frames. Each is one line, no file."""
    out = tmp_path / "x.log"
    res = subprocess.run([FWSIM, "--world", DOORWAY, "--fast", "--frames", "1", "--out", str(out),
                          option, value], capture_output=True, text=True, timeout=30)
    assert res.returncode == 1 and not out.exists()
    assert res.stderr.startswith(f"firmware_sim: {option} needs a whole number in [")
    assert res.stderr.endswith(f"not '{value}'\n") and len(res.stderr.splitlines()) == 1


def test_a_word_firmware_sim_does_not_know_is_one_line_and_exit_1(tmp_path):
    """Status 1 for every mistake, as the bridge's command lines (it was 2),
    in one line (it was getopt's line and the 39-line usage)."""
    res = subprocess.run([FWSIM, "--world", DOORWAY, "--out", str(tmp_path / "x.log"), "--bogus"],
                         capture_output=True, text=True, timeout=30)
    assert res.returncode == 1 and not (tmp_path / "x.log").exists()
    assert res.stderr == "firmware_sim: unknown option '--bogus' (firmware_sim --help lists every option)\n"


def test_the_largest_seed_is_a_seed_of_its_own(tmp_path):
    """2^64 - 1 is a valid seed, and not the same as its neighbour or seed 0."""
    logs = []
    for seed in (str(2**64 - 1), str(2**64 - 2), "0"):
        out = tmp_path / f"{seed}.log"
        subprocess.run([FWSIM, "--world", DOORWAY, "--fast", "--frames", "30", "--out", str(out),
                        "--seed", seed], check=True, capture_output=True, timeout=30)
        logs.append(out.read_bytes())
    assert len(set(logs)) == 3


def test_accepted_frames_are_the_truth(tmp_path):
    """Byte-level check with the heaviest mix: each frame the decoder
    returns is one of the clean frames, in order."""
    wire, truth = tmp_path / "wire.log", tmp_path / "truth.log"
    subprocess.run([FWSIM, "--world", DOORWAY, "--fast", "--seed", "5", "--flip=0.003",
                    "--drop=0.002", "--garbage=0.3", "--truncate=0.05", "--out", str(wire),
                    "--truth", str(truth)], check=True, capture_output=True, timeout=60)
    got = proto.NativeDecoder().feed(wire.read_bytes())
    want = proto.NativeDecoder().feed(truth.read_bytes())
    index = {proto.encode(f): k for k, f in enumerate(want)}
    positions = [index.get(proto.encode(f)) for f in got]
    assert None not in positions
    assert positions == sorted(positions) and len(got) > 0.7 * len(want)


def test_doorway_mapped_live_over_the_pty(capsys):
    """The shipped doorway world, live: occupied cells found on the cells a
    beam could reach (F1 floor 0.85; measured 0.954 for the forward model at
    seed 1 with the tuned defaults: precision 0.983, recall 0.927) and the
    doorway's passage open."""
    bridge, src = run_in_process(["--seed", "1"])
    truth = sb.load_map(DOORWAY)
    world = gt.World(truth.occupied, truth.resolution, truth.origin)
    poses = []
    log = proto.NativeDecoder()
    # The drive, from the poses the frames carried.
    subproc = subprocess.run([FWSIM, "--world", DOORWAY, "--fast", "--seed", "1", "--out", "/dev/stdout"],
                             capture_output=True, timeout=60, check=True)
    poses = [f.pose for f in log.feed(subproc.stdout)]
    seen = gt.reached_cells(world, poses)
    P = bridge.mapper.probability()
    pred, occ = (P > 0.7)[seen], world.occupied[seen]
    tp = int(np.sum(pred & occ))
    precision, recall = tp / max(int(pred.sum()), 1), tp / max(int(occ.sum()), 1)
    f1 = 2 * precision * recall / max(precision + recall, 1e-9)
    row = round(3.0 / truth.resolution)
    passage = P[row, round(5.7 / truth.resolution):round(6.3 / truth.resolution)]
    with capsys.disabled():
        print(f"\ndoorway live: F1 {f1:.3f} (precision {precision:.3f}, recall {recall:.3f}) on "
              f"{int(seen.sum())} reachable cells; passage max p {passage.max():.2f}")
    assert f1 >= 0.85
    assert passage.max() < 0.7


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_interrupt_leaves_a_complete_map(tmp_path, sig):
    out = tmp_path / "map.pgm"
    env = dict(os.environ, SONARMAP_FIRMWARE_SIM=FWSIM)
    proc = subprocess.Popen([PY, "-m", "sonarbridge", "--simulate", "--rate", "40", "--out", str(out),
                             "--save-every", "0", "--stats-json", str(tmp_path / "s.json")],
                            cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    time.sleep(2.5)
    assert proc.poll() is None, proc.stderr.read()
    proc.send_signal(sig)
    proc.wait(timeout=30)
    assert proc.returncode == 0
    m = sb.load_map(tmp_path / "map.yaml")
    assert m.probability.shape == (70, 120)
    stats = json.loads((tmp_path / "s.json").read_text())
    assert 20 < stats["updates"] < 400      # stopped mid-run, not at the end
    assert (m.probability < 0.3).sum() > 100  # and the map holds what was mapped
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_port_vanishing_saves_the_map_and_exits_2(tmp_path):
    import pty
    master, slave = pty.openpty()
    out = tmp_path / "map.pgm"
    proc = subprocess.Popen([PY, "-m", "sonarbridge", "--port", os.ttyname(slave), "--map-size", "10x10",
                             "--out", str(out), "--save-every", "0"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    os.close(slave)
    frames = b"".join(proto.encode(proto.Frame(k, 0, 0, 0, 0, proto.FLAG_POSE_VALID, (1000,) * 12))
                      for k in range(20))
    # The bridge's start-up time is unknown and pyserial flushes what came
    # before its open: keep sending for a while, as a robot would.
    os.set_blocking(master, False)
    for _ in range(15):
        try:
            os.write(master, frames)
        except BlockingIOError:
            pass  # nobody reading yet and the line's buffer is full
        time.sleep(0.2)
    os.close(master)  # the adapter is unplugged
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 2, err
    assert "port lost" in err and "map saved" in err
    # In words, one line: not pyserial's "device reports readiness to read but returned no data".
    assert "the other end closed the line" in err and len(err.strip().splitlines()) == 1
    assert sb.load_map(tmp_path / "map.yaml").probability.min() < 0.3


def test_socket_url(tmp_path):
    """--port takes pyserial URLs: frames from a TCP peer on loopback."""
    srv = socket.create_server(("127.0.0.1", 0))
    port = srv.getsockname()[1]
    frames = b"".join(proto.encode(proto.Frame(k, 0, 0, 0, 0, proto.FLAG_POSE_VALID, (1500,) * 12))
                      for k in range(30))

    def serve() -> None:
        conn, _ = srv.accept()
        time.sleep(1.0)  # pyserial's socket:// flushes its input on open
        conn.sendall(frames)
        time.sleep(2)
        conn.close()
    t = threading.Thread(target=serve, daemon=True)
    t.start()
    res = bridge_cli("--port", f"socket://127.0.0.1:{port}", "--map-size", "10x10", "--frames", "30",
                     "--out", str(tmp_path / "m.pgm"), "--stats-json", str(tmp_path / "s.json"))
    assert res.returncode == 0, res.stderr
    assert json.loads((tmp_path / "s.json").read_text())["updates"] == 30
    srv.close()


@pytest.mark.parametrize("args,needle", [
    (["--port", "/dev/ttyNOPE0"], "no such port /dev/ttyNOPE0"),
    (["--simulate", "--world", "/nonexistent/w.yaml"], "world /nonexistent/w.yaml not found"),
    (["--replay", "/nonexistent.log"], "cannot read log"),
    (["--simulate", "--rig", "/nonexistent.toml"], "rig file"),
    (["--port", "loop://", "--map-size", "ten"], "--map-size"),
])
def test_errors_are_one_clear_line(args, needle, tmp_path):
    res = bridge_cli(*args, "--out", str(tmp_path / "m.pgm"), timeout=30)
    assert res.returncode == 1
    lines = [l for l in res.stderr.splitlines() if l.strip()]
    assert len(lines) == 1 and needle in lines[0], res.stderr
    assert "Traceback" not in res.stderr


def test_bad_rig_file_for_the_simulator_is_reported(tmp_path):
    rig = tmp_path / "bad.toml"
    rig.write_text("[[sensor]]\nx_m = 0\ny_m = 0\nyaw_deg = 0\ncone_deg = 200\n")
    res = bridge_cli("--simulate", "--rig", str(rig), "--out", str(tmp_path / "m.pgm"), timeout=30)
    assert res.returncode == 1 and "cone angle" in res.stderr and "Traceback" not in res.stderr


def test_reconnect_after_the_link_drops(tmp_path):
    """--reconnect: the TCP peer drops the link after 20 frames and takes
    the next connection; the bridge saves, retries, and carries on."""
    srv = socket.create_server(("127.0.0.1", 0))
    port = srv.getsockname()[1]

    def batch(first: int) -> bytes:
        return b"".join(proto.encode(proto.Frame(k, 0, 0, 0, 0, proto.FLAG_POSE_VALID, (1500,) * 12))
                        for k in range(first, first + 20))

    def serve() -> None:
        for first in (0, 20):
            conn, _ = srv.accept()
            time.sleep(1.0)  # pyserial's socket:// flushes its input on open
            conn.sendall(batch(first))
            time.sleep(0.5)
            conn.close()
    threading.Thread(target=serve, daemon=True).start()
    res = bridge_cli("--port", f"socket://127.0.0.1:{port}", "--reconnect", "--map-size", "10x10",
                     "--frames", "40", "--out", str(tmp_path / "m.pgm"),
                     "--stats-json", str(tmp_path / "s.json"), timeout=60)
    srv.close()
    assert res.returncode == 0, res.stderr
    assert "retrying" in res.stderr
    stats = json.loads((tmp_path / "s.json").read_text())
    assert stats["updates"] == 40 and stats["crc_errors"] == 0


def test_status_line_on_a_terminal_only(tmp_path):
    import pty
    log = tmp_path / "sim.log"
    subprocess.run([FWSIM, "--world", DOORWAY, "--fast", "--out", str(log)], check=True,
                   capture_output=True, timeout=60)
    master, slave = pty.openpty()
    proc = subprocess.Popen([PY, "-m", "sonarbridge", "--replay", str(log), "--map-size", "12x7",
                             "--origin", "0,0", "--out", str(tmp_path / "m.pgm")],
                            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=slave)
    os.close(slave)
    out = b""
    while True:
        try:
            chunk = os.read(master, 4096)
        except OSError:
            break
        if not chunk:
            break
        out += chunk
    proc.wait(timeout=60)
    os.close(master)
    text = out.decode()
    assert proc.returncode == 0
    assert "\r" in text and "frames" in text and "coverage" in text
    assert text.rstrip().endswith("%") and text.count("\n") <= 2  # one line, redrawn
    quiet = bridge_cli("--replay", str(log), "--map-size", "12x7", "--origin", "0,0",
                       "--out", str(tmp_path / "q.pgm"))
    assert quiet.returncode == 0 and quiet.stderr == ""


def test_record_never_overwrites_the_replayed_log(tmp_path):
    log = tmp_path / "sim.log"
    subprocess.run([FWSIM, "--world", DOORWAY, "--fast", "--frames", "50", "--out", str(log)],
                   check=True, capture_output=True, timeout=60)
    size = log.stat().st_size
    res = bridge_cli("--replay", str(log), "--record", str(log), "--out", str(tmp_path / "m.pgm"))
    assert res.returncode == 1 and "the same file as --replay" in res.stderr
    assert log.stat().st_size == size
    res = bridge_cli("--replay", str(log), "--out", str(tmp_path / "nowhere" / "m.pgm"))
    assert res.returncode == 1 and "missing or not writable" in res.stderr
