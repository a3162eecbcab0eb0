"""Calibration from a log (sonarbridge.calibrate): firmware_sim logs with
known sonar parameters in, the parameters back out.

The simulator samples each reading from the forward model on the true
world with its own p_max, sigma_phi and range noise, then drops it with
--dropout (p_miss) or, of the rest, replaces it by a spike with
--crosstalk, so p_random = (1 - dropout) * crosstalk. Its spikes are
uniform below the true range, not over [z_min, z_max]: a small model
error that the p_random tolerance allows for."""
from __future__ import annotations

import math
import re
import subprocess
import sys
import tomllib

import numpy as np
import pytest

import sonarbridge as sb
from sonarbridge import calibrate as cb
from sonarbridge.experiments.logs import decode, record
from sonarbridge.experiments.truth import load_truth
from sonarbridge.protocol import Frame
from conftest import ROOT

FWSIM = str(ROOT / "build" / "firmware_sim")
WORLD = ROOT / "worlds" / "doorway.yaml"
needs_failure_mixture = pytest.mark.skipif(
    not cb._HAS_FAILURES, reason="the mapper and firmware_sim read p_miss/p_random once "
                                 "sm_sensor has them (failure-mixture change)")

# Two simulators, both unlike the rig's starting model (paper12: p_max 0.59,
# sigma_phi 0.464 rad, the mapper's sigma_m 0.12 m).
SIMS = {
    "wide": dict(p_max=0.7, sigma_phi=0.35, sigma=0.08, dropout=0.10, crosstalk=0.05),
    "narrow": dict(p_max=0.9, sigma_phi=0.25, sigma=0.05, dropout=0.05, crosstalk=0.02),
}


def sim_log(tmp_path, sim, frames=200, seed=1):
    args = ["--p-max", sim["p_max"], "--sigma-phi", sim["sigma_phi"], "--sigma", sim["sigma"],
            "--dropout", sim["dropout"], "--crosstalk", sim["crosstalk"]]
    return record(FWSIM, WORLD, seed, "paper", tmp_path / "sim.log", frames=frames,
                  extra=[str(a) for a in args])


def world_readings(frames, rig):
    """The readings on the world's own grid and the world's true occupancy
    of each cone cell: the map step done perfectly."""
    truth = load_truth(WORLD)
    w, h = truth.size_m
    grid = dict(width=w, height=h, resolution=truth.resolution_m, origin=truth.origin_m)
    rd, dropped = cb.gather_readings(frames, rig, sb.Mapper(rig=rig, **grid), cb.FOLDS)
    assert dropped == 0
    return rd, truth.occupied.ravel().astype(np.float64)[rd.cell], grid


def test_cone_likelihood_matches_the_c_core():
    """The numpy float64 likelihood against sm_fm_cone_ratio (float32, in
    logs) on random cones, echoes and no-echoes, down to P ~ 1e-93."""
    rng = np.random.default_rng(7)
    rig = sb.Rig.paper12()
    n_cells = [5, 40, 300, 600]
    z = [0.7, math.inf, 1.9, math.inf]
    cells, dist, bear, logit = [], [], [], []
    for n in n_cells:
        dist.append(np.sort(rng.uniform(0.1, 3.0, n)))
        bear.append(rng.uniform(0, math.pi / 4, n))
        logit.append(rng.normal(1.5 if n == 600 else -1.0, 2.0, n).astype(np.float32))
    length = np.array(n_cells)
    start = np.concatenate(([0], np.cumsum(length)[:-1]))
    rd = cb.Readings(np.zeros(4, np.int64), np.zeros(4, np.int64), np.array(z), np.full(4, 2.9),
                     start, np.repeat(np.arange(4), length), np.arange(length.sum()),
                     np.concatenate(dist), np.concatenate(bear), np.zeros(length.sum()))
    a = np.concatenate(logit).astype(np.float64)
    s = rig.sensors[0]
    ours = cb.base_log_likelihood(rd, 1 / (1 + np.exp(-a)), np.array([s.p_max]),
                                  np.array([s.sigma_phi_rad]), 0.1)
    for j in range(4):
        p_hit = s.p_max * np.exp(-0.5 * (bear[j] / s.sigma_phi_rad) ** 2)
        theirs, _ = sb.cone_ratio(logit[j], p_hit, dist[j], z[j], 3.0, 0.1)
        assert ours[j] == pytest.approx(theirs, rel=1e-4, abs=1e-4), j
    assert ours[3] < -90 * math.log(10)   # a no echo through a confident wall: far below float32


@pytest.mark.parametrize("name", SIMS)
def test_parameter_step_recovers_the_simulator_on_the_true_map(tmp_path, name):
    """With the map step done perfectly (the world itself), one parameter
    step from paper12's model recovers the simulator's sonar. Tolerances
    from 3 seeds each (measured: p_max 0.73-0.78 for 0.7 and 0.93-1.0 for
    0.9, the weakest, as it trades off against sigma_phi along a ridge;
    sigma_phi within 2 %; sigma_m 4 %; p_miss 0.007; p_random 0.009 with
    the spike model's error), about three standard errors of 2400 readings
    (binomial: 0.006 for p_miss 0.1) and no tighter than that."""
    sim = SIMS[name]
    rig = sb.Rig.paper12()
    rd, occ, _ = world_readings(decode(sim_log(tmp_path, sim)), rig)
    model = cb.parameter_step(rd, occ, cb.initial_model(rig, 0.12), cb.MIN_READINGS, cb.MIN_ECHOES)
    assert model.sigma_m == pytest.approx(sim["sigma"], rel=0.10)
    for k, f in enumerate(model.sensors):
        assert f.pool == tuple(range(len(rig))), f"sensor {k} fitted alone on identical sensors"
        assert f.p_max == pytest.approx(sim["p_max"], abs=0.12)
        assert f.sigma_phi_rad == pytest.approx(sim["sigma_phi"], rel=0.10)
        assert f.p_miss == pytest.approx(sim["dropout"], abs=0.02)
        assert f.p_random == pytest.approx((1 - sim["dropout"]) * sim["crosstalk"], abs=0.015)


def test_a_sensor_that_differs_gets_its_own_fit(tmp_path):
    """Sensor 4 loses a further 30 % of its readings (a test rng turns them
    into no-echoes): only it beats the pool by BIC's margin, and its p_miss
    is 0.1 + 0.9 * 0.3 = 0.37 (+-0.05: 200 readings, standard error 0.034)."""
    sim = SIMS["wide"]
    rig = sb.Rig.paper12()
    frames = decode(sim_log(tmp_path, sim))
    rng = np.random.default_rng(3)
    cut = []
    for f in frames:
        r = list(f.range_mm)
        if rng.random() < 0.3:
            r[4] = 0xFFFF
        cut.append(Frame(f.seq, f.timestamp_us, f.x_mm, f.y_mm, f.theta_urad, f.flags, tuple(r)))
    rd, occ, _ = world_readings(cut, rig)
    model = cb.parameter_step(rd, occ, cb.initial_model(rig, 0.12), cb.MIN_READINGS, cb.MIN_ECHOES)
    own = [k for k, f in enumerate(model.sensors) if f.pool == (k,)]
    assert own == [4]
    assert model.sensors[4].p_miss == pytest.approx(0.1 + 0.9 * 0.3, abs=0.05)
    assert model.sensors[0].p_miss == pytest.approx(0.1, abs=0.02)


@needs_failure_mixture
def test_calibrate_from_a_log_end_to_end(tmp_path, capsys):
    """The whole loop with the forward-model mapper as the map step, from
    the command line: the held-out likelihood rises (measured -0.21..-0.24
    -> -0.04..-0.07 per reading over seeds 4-6), the range noise and the
    dropout rate come back -- sigma_m within 25 % (measured 0.076-0.081 for
    0.08), p_miss within 0.03 where pooled (0.085-0.113 for 0.10) and 0.07
    for a sensor fitted alone (0.041: the forward sensor, whose far echoes
    the map draws poorly) -- and the rig file is read by Rig.from_toml and
    firmware_sim. The lobe and p_random are not checked: on the mapper's
    maps (sparse walls, residual occupancy in free space) their held-out
    optimum is not the simulator's (docs/calibration.md)."""
    sim = SIMS["wide"]
    log = sim_log(tmp_path, sim, frames=150, seed=4)
    out = tmp_path / "calibrated.toml"
    assert cb.main([str(log), "--rig", "paper12", "-o", str(out), "--max-iter", "2"]) == 0
    err = capsys.readouterr().err
    ll = [float(l.split("log-likelihood ")[1].split()[0]) for l in err.splitlines() if l.startswith("iter ")]
    assert len(ll) >= 2 and max(ll[1:]) > ll[0] + 0.05
    data = tomllib.loads(out.read_text())
    assert data["model"]["sigma_m"] == pytest.approx(sim["sigma"], rel=0.25)
    rig = sb.Rig.from_toml(out)
    for k, s in enumerate(rig.sensors):
        assert s.p_miss == pytest.approx(sim["dropout"], abs=0.07), k
    how = re.findall(r"^\[\[sensor\]\]  # \d+: .*, (own fit|pooled)", out.read_text(), re.M)
    assert len(how) == len(rig)
    pooled = [s.p_miss for s, h in zip(rig.sensors, how) if h == "pooled"]
    assert pooled and all(abs(p - sim["dropout"]) <= 0.03 for p in pooled), pooled
    run = subprocess.run([FWSIM, "--world", str(WORLD), "--rig", str(out), "--out", str(tmp_path / "x.log"),
                          "--fast", "--frames", "5"], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr


def fitted_result(rig):
    fits = tuple(cb.SensorFit(0.61 + 0.01 * k, 0.3 + 0.01 * k, 0.07 + 0.001 * k, 0.015, 100, 80,
                              (k,) if k == 2 else tuple(range(len(rig)))) for k in range(len(rig)))
    return cb.Result(cb.Model(fits, 0.0834), 0.123, (0.1, 0.123), 100 * len(rig))


@pytest.mark.parametrize("rig_name", ["paper12", "pioneer-p3dx"])
def test_rig_file_round_trip(tmp_path, rig_name):
    """What calibrate writes reads back through Rig.from_toml with the fitted
    fields and every other field of the rig unchanged; sigma_m in [model]."""
    rig = sb.Rig.named(rig_name)
    res = fitted_result(rig)
    path = tmp_path / "out.toml"
    path.write_text(cb.rig_toml(rig, res, "test.log"))
    data = tomllib.loads(path.read_text())
    assert data["model"] == {"sigma_m": 0.0834}
    assert [s["p_miss"] for s in data["sensor"]] == pytest.approx([f.p_miss for f in res.model.sensors])
    assert [s["p_random"] for s in data["sensor"]] == pytest.approx([f.p_random for f in res.model.sensors])
    if not cb._HAS_FAILURES:
        pytest.skip("Rig.from_toml reads p_miss/p_random once sm_sensor has them")
    back = sb.Rig.from_toml(path)
    assert len(back) == len(rig)
    for s, b, f in zip(rig.sensors, back.sensors, res.model.sensors):
        assert b.p_max == pytest.approx(f.p_max) and b.sigma_phi_rad == pytest.approx(f.sigma_phi_rad)
        assert b.p_miss == pytest.approx(f.p_miss) and b.p_random == pytest.approx(f.p_random)
        for field in ("x_m", "y_m", "yaw_rad", "cone_rad", "z_min_m", "z_max_m", "falloff_per_m"):
            assert getattr(b, field) == pytest.approx(getattr(s, field), abs=1e-6), field


@needs_failure_mixture
def test_firmware_sim_reads_the_rig_file(tmp_path):
    """What calibrate writes drives firmware_sim: a 16-sensor rig (not
    the default paper12's 12) gives frames of 16 ranges."""
    rig = sb.Rig.named("pioneer-p3dx")
    path = tmp_path / "out.toml"
    path.write_text(cb.rig_toml(rig, fitted_result(rig), "test.log"))
    run = subprocess.run([FWSIM, "--world", str(WORLD), "--rig", str(path), "--out", str(tmp_path / "x.log"),
                          "--fast", "--frames", "3"], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    frames = decode(tmp_path / "x.log")
    assert len(frames) == 3 and all(len(f.range_mm) == 16 for f in frames)


def bad_inputs(tmp_path):
    garbled = tmp_path / "garbled.log"
    garbled.write_bytes(np.random.default_rng(1).integers(0, 256, 5000, dtype=np.uint8).tobytes())
    log12 = record(FWSIM, WORLD, 1, "paper", tmp_path / "ok.log", frames=20)
    return {
        "missing": ([str(tmp_path / "nope.log"), "--rig", "paper12"], "nope.log"),
        "garbled": ([str(garbled), "--rig", "paper12"], "no valid native frame"),
        "rig mismatch": ([str(log12), "--rig", "pioneer-p3dx"], "16 sensors"),
        # The refusal alone, no damage warning before it.
        "damaged, rig mismatch": ([str(damaged(tmp_path, log12)), "--rig", "pioneer-p3dx"], "16 sensors"),
        "bad rig": ([str(log12), "--rig", str(tmp_path / "none.toml")], "rig"),
        "no rig, no sidecar": ([str(log12)], "no --rig and no sidecar"),
        # Found in the new-user run: both said "no --rig and no sidecar".
        "missing, no rig": ([str(tmp_path / "nope.log")], "cannot read log " + str(tmp_path / "nope.log") +
                            ": no such file"),
        "a folder, no rig": ([str(tmp_path)], f"cannot read log {tmp_path}: a folder"),
        "too few frames": ([str(log12), "--rig", "paper12", "--folds", "30"], "too few"),
        "no iteration": ([str(log12), "--rig", "paper12", "--max-iter", "0"], "at least 2"),
        # Iteration 1 only scores the start: one would write the rig's own model as fitted.
        "no fit": ([str(log12), "--rig", "paper12", "--max-iter", "1"], "--max-iter 1: at least 2"),
        "bad resolution": ([str(log12), "--rig", "paper12", "--resolution", "-1"], "resolution"),
        # The library's range (sonarmap.h), named before numpy warns or a rig is blamed.
        "zero resolution": ([str(log12), "--rig", "paper12", "--resolution", "0"],
                            "--resolution: '0' must be positive"),
        "huge resolution": ([str(log12), "--rig", "paper12", "--resolution", "200"],
                            "--resolution: 200 m is outside"),
        "tiny resolution": ([str(log12), "--rig", "paper12", "--resolution", "1e-5"],
                            "--resolution: 1e-05 m is outside"),
        # Refused before the log is read: no damage warning before it.
        "damaged, bad resolution": ([str(damaged(tmp_path, log12)), "--rig", "paper12",
                                     "--resolution", "200"],
                                    "--resolution: 200 m is outside the library's 0.001..100 m"),
        "not a number": ([str(log12), "--rig", "paper12", "--resolution", "fine"],
                         "--resolution: 'fine' is not a number"),
        # 1000 km of odometry in one frame: 1e9 cells at 0.1 m, refused before numpy allocates.
        "far pose": ([str(far_log(tmp_path, log12)), "--rig", "paper12"], "the limit is 1e+08"),
        # 5 frames of 20 scored: fewer than a sensor's own fit needs.
        "no cells": ([str(log12), "--rig", "paper12", "--max-cells", "0"], "--max-cells 0: scores 5 of"),
        "bad start": ([str(log12), "--rig", "paper12", "--sigma-m", "-1"], "--sigma-m: mapper parameter sigma_m"),
        "bad [model]": ([str(log12), "--rig", str(model_rig(tmp_path, -0.5))],
                        "[model]: mapper parameter sigma_m = -0.5"),
    }


def damaged(tmp_path, log):
    """`log` with three range bytes flipped (frames 1, 5, 8 of 56 bytes) and its last frame cut."""
    data = bytearray(log.read_bytes())
    for i in (100, 300, 500):
        data[i] ^= 0x55
    out = tmp_path / "bad.log"
    out.write_bytes(bytes(data[:-7]))
    return out


def far_log(tmp_path, log):
    """`log` with one pose 1000 km away (odometry in a global frame)."""
    from dataclasses import replace
    from sonarbridge.protocol import encode
    frames = decode(log)
    frames[5] = replace(frames[5], x_mm=frames[5].x_mm + 1_000_000_000)
    out = tmp_path / "far.log"
    out.write_bytes(b"".join(encode(f) for f in frames))
    return out


def model_rig(tmp_path, sigma_m):
    """paper12 with [model] sigma_m, as calibrate writes it."""
    rig = sb.Rig.paper12()
    path = tmp_path / f"model{sigma_m}.toml"
    path.write_text(sb.Rig(rig.sensors, "paper12", rig.protocols, {"sigma_m": sigma_m}).to_toml())
    return path


def at_rest_log(tmp_path):
    """40 frames of a robot that never moves, each range a little off the
    last (sonar noise, so none is an exact repeat), with a sidecar naming
    paper12, as an import or --record writes it."""
    from sonarbridge.logmeta import LogMeta, write_meta
    from sonarbridge.protocol import FLAG_POSE_VALID, encode
    rng = np.random.default_rng(3)
    log = tmp_path / "still.log"
    log.write_bytes(b"".join(encode(Frame(i, 100_000 * i, 1000, 2000, 0, FLAG_POSE_VALID,
                                          tuple(int(v) for v in rng.integers(800, 820, 12))))
                             for i in range(40)))
    write_meta(log, LogMeta(sb.Rig.paper12(), source="test"))
    return log


def test_a_log_of_a_robot_at_rest_calibrates_nothing(tmp_path):
    """From one viewpoint the map explains each reading exactly, so the fit
    would run to sigma -> 0 and p_max -> 1 and write that rig. Refused, with
    the rig taken from the sidecar (no --rig given, as --replay)."""
    log = at_rest_log(tmp_path)
    run = subprocess.run([sys.executable, "-m", "sonarbridge", "calibrate", str(log), "-o", str(tmp_path / "o.toml")],
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 1 and run.stderr.count("\n") == 1, run.stderr
    assert "hardly moves" in run.stderr and "from 1 pose," in run.stderr and "40 frames" in run.stderr
    assert not (tmp_path / "o.toml").exists()


def test_bad_input_gives_one_line_and_exit_1(tmp_path):
    """Through `python -m sonarbridge calibrate`: the dispatch and the
    error contract (one line on stderr, exit 1, no traceback)."""
    for what, (args, needle) in bad_inputs(tmp_path).items():
        run = subprocess.run([sys.executable, "-m", "sonarbridge", "calibrate", *args,
                              "-o", str(tmp_path / "o.toml")], capture_output=True, text=True, timeout=60)
        assert run.returncode == 1, (what, run.stderr)
        lines = run.stderr.strip().splitlines()
        assert len(lines) == 1 and "Traceback" not in run.stderr, (what, run.stderr)
        assert needle in lines[0], (what, lines[0])
        assert not (tmp_path / "o.toml").exists()


def test_exact_repeats_are_one_frame():
    """A robot at rest repeating itself: one piece of evidence, not many."""
    f = Frame(0, 0, 100, 200, 0, 1, (500, 600))
    g = Frame(1, 100, 100, 200, 0, 1, (500, 600))     # same pose and ranges, later
    h = Frame(2, 200, 100, 200, 0, 1, (500, 610))     # one range differs
    assert [x.seq for x in cb.distinct([f, g, h, h, f])] == [0, 2, 0]


def test_a_long_log_is_scored_on_a_sample_with_every_fold_in_it():
    which = cb.scored_frames(100, 5, 4)
    assert which[:7] == [0, 1, 2, 3, 4, 20, 21]
    assert sorted({i % 5 for i in which}) == [0, 1, 2, 3, 4]
    assert cb.scored_frames(7, 5, 1) == list(range(7))


def test_a_rigs_model_is_the_start(tmp_path):
    """A calibrated rig given again starts from its [model] sigma_m, not the
    mapper's default 0.12 (iteration 1 scores the start); --sigma-m still wins."""
    log = record(FWSIM, WORLD, 1, "paper", tmp_path / "ok.log", frames=20)
    for argv, start in (([], "0.0834"), (["--sigma-m", "0.2"], "0.2")):
        run = subprocess.run([sys.executable, "-m", "sonarbridge", "calibrate", str(log), "--rig",
                              str(model_rig(tmp_path, 0.0834)), "-o", str(tmp_path / "o.toml"),
                              "--max-iter", "2", *argv], capture_output=True, text=True, timeout=120)
        assert run.returncode == 0, run.stderr
        first = next(l for l in run.stderr.splitlines() if l.startswith("iter 1:"))
        assert f"(sigma_m {start}," in first, first


def test_the_sidecars_params_are_the_start_without_rig(tmp_path):
    """Without --rig the rig is the sidecar's, and so are its forward-model
    params (an import's --rig [model]): --replay maps with them, so
    calibrate starts from them and writes them back."""
    from sonarbridge.logmeta import LogMeta, write_meta
    log = record(FWSIM, WORLD, 1, "paper", tmp_path / "ok.log", frames=20)
    write_meta(log, LogMeta(sb.Rig.paper12(), "fm", {"sigma_m": 0.0834, "grad_max": 0.2}, source="test"))
    out = tmp_path / "o.toml"
    run = subprocess.run([sys.executable, "-m", "sonarbridge", "calibrate", str(log), "-o", str(out),
                          "--max-iter", "2"], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    first = next(l for l in run.stderr.splitlines() if l.startswith("iter 1:"))
    assert "(sigma_m 0.0834," in first, first
    assert tomllib.loads(out.read_text())["model"]["grad_max"] == 0.2


def test_nothing_fitted_is_said_in_the_output_and_the_file(tmp_path):
    """A run whose fits never beat the rig's own model writes that model,
    saying so on stderr and in the file's header (not as "calibrated")."""
    rig = sb.Rig.paper12()
    res = fitted_result(rig)
    assert "Nothing fitted" not in cb.rig_toml(rig, res, "t.log")
    text = cb.rig_toml(rig, cb.Result(res.model, res.log_likelihood, res.history, res.readings, fitted=False), "t.log")
    assert text.splitlines()[2] == f"# {cb.NOT_FITTED}." and sb.Rig.from_dict(tomllib.loads(text)).name


def test_nothing_fitted_is_said_on_stderr(tmp_path, monkeypatch, capsys):
    """The command line's side: a result with nothing fitted is written with
    one warning line before the summary; a fitted one without it."""
    log = record(FWSIM, WORLD, 1, "paper", tmp_path / "ok.log", frames=20)
    for fitted in (False, True):
        res = fitted_result(sb.Rig.paper12())
        monkeypatch.setattr(cb, "calibrate", lambda *a, _r=res, _f=fitted, **k: cb.Result(
            _r.model, _r.log_likelihood, _r.history, _r.readings, fitted=_f))
        assert cb.main([str(log), "--rig", "paper12", "-o", str(tmp_path / "o.toml")]) == 0
        err = capsys.readouterr().err.splitlines()
        warned = [l for l in err if l == f"calibrate: warning: {cb.NOT_FITTED}"]
        assert len(warned) == (0 if fitted else 1), err
        assert err[-1].startswith("calibrate: held-out log-likelihood")


def test_out_must_be_a_rig_file(tmp_path):
    """-o never overwrites a log or a map with TOML: a name not ending in
    .toml, or an existing file that is no rig, is refused, the file intact."""
    log = record(FWSIM, WORLD, 1, "paper", tmp_path / "ok.log", frames=20)
    other = tmp_path / "other.log"
    other.write_bytes(log.read_bytes())
    pgm = tmp_path / "map.pgm"
    pgm.write_bytes(b"P5\n1 1\n255\n\x00")
    fake = tmp_path / "log.toml"
    fake.write_bytes(log.read_bytes())
    for out, needle in ((other, "not a .toml name"), (pgm, "not a .toml name"),
                        (tmp_path / "new.log", "not a .toml name"), (fake, "exists and is no rig file")):
        before = out.read_bytes() if out.exists() else None
        run = subprocess.run([sys.executable, "-m", "sonarbridge", "calibrate", str(log), "--rig", "paper12",
                              "-o", str(out)], capture_output=True, text=True, timeout=60)
        assert run.returncode == 1 and run.stderr.count("\n") == 1 and needle in run.stderr, run.stderr
        assert (out.read_bytes() if out.exists() else None) == before


def test_a_damaged_log_is_said_in_one_line(tmp_path):
    """Flipped bytes and a frame cut at the end: calibrate still runs on the
    intact frames, with one warning line of the decoder's counts."""
    log = record(FWSIM, WORLD, 1, "paper", tmp_path / "ok.log", frames=20)
    bad = damaged(tmp_path, log)
    lines = []
    frames = cb.load_frames(bad, sb.Rig.paper12(), lines.append)
    assert len(lines) == 1 and "bad.log is damaged" in lines[0], lines
    assert "3 CRC errors" in lines[0] and "bytes discarded" in lines[0] and "of a cut frame at the end" in lines[0]
    assert len(frames) == 20 - 3 - 1
    lines.clear()
    cb.load_frames(log, sb.Rig.paper12(), lines.append)
    assert lines == []


def test_failure_fit_when_no_cone_explains_any_reading():
    # Every reading's cone likelihood 0 (5 m cells: calibrate --resolution 5
    # raised a math domain error): every reading is a failure, and the fit
    # still leaves the map a weight, as the library requires p_miss + p_random < 1.
    echo = np.array([True, True, False, True, False])
    p_miss, p_random = cb.fit_failures(echo, np.full(5, 2.9), np.full(5, -np.inf), 0.5, 0.012)
    assert 0 < p_miss and 0 < p_random and p_miss + p_random < 1
    assert p_random / p_miss == pytest.approx(3 / 2)   # shared as the readings are: 3 echoes, 2 not


def test_the_motion_gate_probe_takes_any_forward_model_params():
    # The probe is an inverse-model mapper; a forward model's prior_logit of
    # 3 (legal there, outside the inverse model's range) was refused by it.
    frames = [((0.1 * i, 0.0, 0.0), [1.0] * 12) for i in range(8)]
    grid = {"width": 4.0, "height": 4.0, "resolution": 0.1, "origin": (-2.0, -2.0)}
    params = {"prior_logit": 3.0, "sigma_m": 0.1, "min_travel_m": 0.25}
    why = sb.mapper.too_still(sb.Rig.paper12(), grid, params, frames, 5)
    assert why is not None and "takes readings from 3 poses, fewer than 5" in why   # 0.7 m / 0.25 m
    assert sb.mapper.too_still(sb.Rig.paper12(), grid, {**params, "min_travel_m": 0.05}, frames, 5) is None
