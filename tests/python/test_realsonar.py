"""firmware_sim --sonar realistic (docs/sonar.md), checked by statistics
that can fail: each effect alone, on worlds and rigs built here so the
true geometry is known, against the same run with that effect off."""
from __future__ import annotations

import hashlib
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

from sonarbridge.experiments.logs import decode
from sonarbridge.mapio import save_map
from sonarbridge.protocol import NO_ECHO_MM
from conftest import ROOT

FWSIM = str(ROOT / "build" / "firmware_sim")
RES = 0.1
# Every effect of the realistic layer off: a test turns on the one it checks.
ALL_OFF = ["--escape-deg", "90", "--escape-width-deg", "0", "--multipath", "0",
           "--neighbour-crosstalk", "0", "--random-dropout", "0", "--streak-fraction", "0",
           "--quantum-m", "0", "--bias-sd-m", "0"]


def world(tmp: Path, name: str, occ: np.ndarray, route: list[tuple[float, float]]) -> Path:
    save_map(tmp / f"{name}.pgm", occ.astype(np.float32), RES, (0.0, 0.0),
             occupied_thresh=0.65, free_thresh=0.196)
    (tmp / f"{name}_route.csv").write_text("x,y\n" + "".join(f"{x},{y}\n" for x, y in route))
    return tmp / f"{name}.yaml"


def rig(tmp: Path, name: str, sensors: list[tuple[float, float, float]], cone_deg: float) -> Path:
    """A rig TOML: (x_m, y_m, yaw_deg) per sensor, 0.1-5 m."""
    text = f"[defaults]\ncone_deg = {cone_deg}\nz_min_m = 0.1\nz_max_m = 5.0\n"
    text += "".join(f"[[sensor]]\nx_m = {x}\ny_m = {y}\nyaw_deg = {yaw}\n" for x, y, yaw in sensors)
    path = tmp / f"{name}.toml"
    path.write_text(text)
    return path


def run(tmp: Path, world_yaml: Path, *args: str, frames: int = 2000, seed: int = 1,
        rig_path: Path | None = None, poses: bool = False):
    """Ranges in mm (rows: frames), NO_ECHO for no echo, and with poses the
    (x, y, theta) of each frame; --loop drives the route again and again."""
    out = tmp / f"run{hashlib.sha1(' '.join(map(str, (world_yaml, args, frames, seed, rig_path))).encode()).hexdigest()[:10]}.log"
    cmd = [FWSIM, "--world", str(world_yaml), "--fast", "--loop", "--frames", str(frames),
           "--seed", str(seed), "--out", str(out), *args]
    if rig_path is not None:
        cmd += ["--rig", str(rig_path)]
    subprocess.run(cmd, check=True, capture_output=True, timeout=120)
    frames_ = decode(out)
    ranges = np.array([f.range_mm for f in frames_], dtype=np.int64)
    return (ranges, np.array([f.pose for f in frames_])) if poses else ranges


NO_ECHO = NO_ECHO_MM


def no_echo(r: np.ndarray) -> np.ndarray:
    return r == NO_ECHO


def wall_line(occ: np.ndarray, x0: float, y0: float, x1: float, y1: float) -> None:
    n = int(math.ceil(max(abs(x1 - x0), abs(y1 - y0)) / RES * 2)) + 1
    for t in np.linspace(0.0, 1.0, n):
        r, c = int((y0 + t * (y1 - y0)) / RES), int((x0 + t * (x1 - x0)) / RES)
        if 0 <= r < occ.shape[0] and 0 <= c < occ.shape[1]:
            occ[r, c] = 1


def slanted_wall(tmp: Path, incidence_deg: float, x_wall: float = 3.0,
                 floor_y: float | None = None, drive: tuple[float, float] = (8.0, 12.0)) -> Path:
    """A one-cell wall through (x_wall, 10) whose normal is incidence_deg
    off the x axis; the robot drives up x = 1 (heading +y), so a sensor
    with yaw -90 looks along +x and meets the wall at that incidence.
    Nothing else is within 5 m behind the wall. floor_y: a wall along x
    on the robot's side that catches the mirror rays (multipath)."""
    occ = np.zeros((200, 150), np.uint8)
    a = math.radians(incidence_deg)
    dx, dy = -math.sin(a), math.cos(a)
    wall_line(occ, x_wall - 12 * dx, 10.0 - 12 * dy, x_wall + 12 * dx, 10.0 + 12 * dy)
    if floor_y is not None:
        wall_line(occ, 0.0, floor_y, 14.9, floor_y)
    name = f"slant{incidence_deg:g}_{x_wall * 10:g}_{-1 if floor_y is None else floor_y * 10:g}_{drive[0] * 10:g}"
    return world(tmp, name, occ, [(1.0, drive[0]), (1.0, drive[1])])


@pytest.fixture(scope="module")
def tmp(tmp_path_factory):
    return tmp_path_factory.mktemp("realsonar")


@pytest.fixture(scope="module")
def narrow(tmp):
    return rig(tmp, "narrow", [(0.0, 0.0, -90.0)], cone_deg=10.0)


@pytest.fixture(scope="module")
def wide(tmp):
    """30 degrees: a wall 2 m ahead fills the cone with enough cells that
    the forward model's ping always finds one."""
    return rig(tmp, "wide", [(0.0, 0.0, -90.0)], cone_deg=30.0)


def test_paper_is_the_default_and_unchanged(tmp):
    """--sonar paper is the default, and its bytes are those of the
    firmware_sim before the realistic layer (commit 4f4b9e7, sha256 of
    the same command), with and without the harder-sonar options."""
    pins = {(): "065c926854d87ae7dc6c11ae8ce64286960320c3dc65280bbff1a939851633fd",
            ("--specular-deg", "60", "--crosstalk", "0.02", "--dropout", "0.05"):
            "5273a1a933bcfad87c6e14432bef714e0cd90c74307883d8c326d3aa9f2bcb61"}
    for extra, digest in pins.items():
        for sonar in ([], ["--sonar", "paper"]):
            out = tmp / "pin.log"
            subprocess.run([FWSIM, "--world", str(ROOT / "worlds" / "doorway.yaml"), "--fast",
                            "--seed", "3", "--frames", "200", "--out", str(out), *extra, *sonar],
                           check=True, capture_output=True, timeout=60)
            assert hashlib.sha256(out.read_bytes()).hexdigest() == digest, (extra, sonar)


def test_same_seed_same_bytes_other_seed_other_bytes(tmp):
    w = ROOT / "worlds" / "tune_a.yaml"
    a = run(tmp, w, "--sonar", "realistic", frames=400, seed=5)
    b = run(tmp, w, "--sonar", "realistic", frames=400, seed=5)
    c = run(tmp, w, "--sonar", "realistic", frames=400, seed=6)
    assert np.array_equal(a, b)
    assert np.mean(a != c) > 0.1


def test_readings_are_quantised_to_10_mm(tmp):
    """Real rings report in steps (the corridor log: 10 mm); the paper's
    sonar does not, so the check can fail."""
    w = ROOT / "worlds" / "test_b.yaml"
    real = run(tmp, w, "--sonar", "realistic", frames=600)
    paper = run(tmp, w, frames=600)
    echoes = real[~no_echo(real)]
    assert echoes.size > 2000
    assert np.all(echoes % 10 == 0)
    assert np.mean(paper[~no_echo(paper)] % 10 == 0) < 0.2
    coarse = run(tmp, w, "--sonar", "realistic", "--quantum-m", "0.05", frames=200)
    assert np.all(coarse[~no_echo(coarse)] % 50 == 0)


def test_no_echo_grows_with_incidence_on_a_slanted_wall(tmp, narrow):
    """One sensor, a 10 degree cone, a smooth wall met at 0..30 degrees:
    the no-echo share rises with the angle and takes most pings past the
    preset's 20 degree midpoint (measured 0.01, 0.04, 0.18, 0.63, 0.91);
    the paper's sonar echoes at every angle (no-echo <= 0.03)."""
    share, paper = [], []
    for inc in (0, 15, 20, 25, 30):
        w = slanted_wall(tmp, inc)
        r = run(tmp, w, "--sonar", "realistic", *ALL_OFF[4:], frames=800, rig_path=narrow)
        share.append(float(np.mean(no_echo(r))))
        paper.append(float(np.mean(no_echo(run(tmp, w, frames=800, rig_path=narrow)))))
    assert all(b > a for a, b in zip(share, share[1:])), share
    assert share[0] < 0.05 and share[-1] > 0.8, share
    assert max(paper) < 0.1, paper


def test_a_step_at_25_degrees_passes_15_and_mirrors_35(tmp, narrow):
    """--escape-width-deg 0 is a step: every cell of a +-5 degree cone on
    a wall at 15 degrees is below 25 and echoes, every one at 35 is above
    and mirrors away (no second surface: no echo at all)."""
    step = ["--sonar", "realistic", *ALL_OFF[4:], "--escape-deg", "25", "--escape-width-deg", "0"]
    assert np.mean(no_echo(run(tmp, slanted_wall(tmp, 15), *step, frames=300, rig_path=narrow))) < 0.02
    assert np.mean(no_echo(run(tmp, slanted_wall(tmp, 35), *step, frames=300, rig_path=narrow))) > 0.98


def test_a_mirrored_ping_is_no_echo_or_a_reading_longer_than_the_wall(tmp, narrow):
    """A wall through (2, 10) at 35 degrees, a step at 25: every ping
    mirrors. The mirror ray (70 degrees back towards -x, and down) meets a
    floor wall at y = 7.0 .. 7.1, so with --multipath 1 the reading is the
    path there and back, d1 + d2 by the geometry, longer than the wall;
    with --multipath 0 the same pings give no echo."""
    w = slanted_wall(tmp, 35, x_wall=2.0, floor_y=7.0, drive=(8.0, 9.0))
    base = ["--sonar", "realistic", *ALL_OFF[6:], "--escape-deg", "25",
            "--escape-width-deg", "0", "--sigma", "0.01"]
    lost = run(tmp, w, *base, "--multipath", "0", frames=200, rig_path=narrow)
    long, poses = run(tmp, w, *base, "--multipath", "1", frames=200, rig_path=narrow, poses=True)
    assert np.all(no_echo(lost))
    hit = ~no_echo(long[:, 0])
    assert hit.mean() > 0.8
    y = poses[hit, 1]
    d1 = (2.0 - 1.0) + (10.0 - y) * math.tan(math.radians(35))   # along +x to the wall
    d2 = (y - 7.1) / math.sin(math.radians(70))                   # mirror ray to the floor's top
    z = long[hit, 0] / 1000.0
    assert np.all(z > d1 + 0.5)
    assert np.median(np.abs(z - (d1 + d2))) < 0.15


def perpendicular(tmp: Path) -> Path:
    """A wall along y at x = 3.0 .. 3.1; the drive up x = 1 faces it squarely."""
    occ = np.zeros((200, 60), np.uint8)
    occ[:, 30] = 1
    return world(tmp, "perp", occ, [(1.0, 2.0), (1.0, 18.0)])


def runs_of(mask: np.ndarray) -> list[int]:
    out, n = [], 0
    for v in list(mask) + [False]:
        if v:
            n += 1
        elif n:
            out.append(n)
            n = 0
    return out


def test_streak_dropouts_come_in_longer_runs_than_independent_ones(tmp, wide):
    """Same share of lost readings (10 %), two causes: independent
    dropouts give runs of mean 1 / (1 - 0.1) = 1.11 frames (geometric);
    the Markov streaks give runs of mean --streak-frames (8)."""
    w = perpendicular(tmp)
    assert np.mean(no_echo(run(tmp, w, "--sonar", "realistic", *ALL_OFF, frames=400, rig_path=wide))) == 0
    indep = no_echo(run(tmp, w, "--sonar", "realistic", *ALL_OFF, "--random-dropout", "0.1",
                        frames=6000, rig_path=wide)[:, 0])
    streak = no_echo(run(tmp, w, "--sonar", "realistic", *ALL_OFF, "--streak-fraction", "0.1",
                         "--streak-frames", "8", frames=6000, rig_path=wide)[:, 0])
    assert abs(indep.mean() - 0.1) < 0.02 and abs(streak.mean() - 0.1) < 0.03
    ri, rs = np.mean(runs_of(indep)), np.mean(runs_of(streak))
    assert 1.0 <= ri < 1.3, ri
    assert 6.0 < rs < 10.5, rs


def test_crosstalk_readings_are_a_neighbours_ping(tmp):
    """paper12 on world A, all else off: with cross-talk 0.2 every reading
    that differs from the same run without it equals, to the mm, what a
    neighbour (the sensor 30 degrees either side) measured in that frame;
    and about 0.2 of the readings whose neighbours saw something else
    change."""
    w = ROOT / "worlds" / "tune_a.yaml"
    base = run(tmp, w, "--sonar", "realistic", *ALL_OFF, frames=800)
    xt = run(tmp, w, "--sonar", "realistic", *ALL_OFF, "--neighbour-crosstalk", "0.2", frames=800)
    left, right = np.roll(base, 1, axis=1), np.roll(base, -1, axis=1)
    changed = xt != base
    assert changed.sum() > 500
    assert np.all((xt[changed] == left[changed]) | (xt[changed] == right[changed]))
    could = (left != base) & (right != base) & (left != NO_ECHO) & (right != NO_ECHO)
    assert 0.15 < changed[could].mean() < 0.25


def test_bias_is_fixed_per_sensor_and_drawn_per_seed(tmp):
    """Eight sensors facing one wall squarely; realistic with only the
    bias on minus the paper's sonar, frame by frame, is the sensor's bias:
    constant through the run (to the wire's 1 mm), different between
    sensors with about the requested spread (0.05 m), and redrawn by
    another seed."""
    w = perpendicular(tmp)
    r8 = rig(tmp, "eight", [(0.0, 0.05 * k, -90.0) for k in range(8)], cone_deg=30.0)
    bias = ["--sonar", "realistic", *ALL_OFF, "--bias-sd-m", "0.05"]

    def offsets(seed):
        diff = run(tmp, w, *bias, frames=300, seed=seed, rig_path=r8) - \
            run(tmp, w, frames=300, seed=seed, rig_path=r8)
        assert np.all(diff.max(axis=0) - diff.min(axis=0) <= 1), diff.max(axis=0) - diff.min(axis=0)
        return diff.mean(axis=0) / 1000.0

    b1, b2 = offsets(1), offsets(2)
    assert 0.02 < b1.std() < 0.1 and 0.02 < b2.std() < 0.1
    assert np.max(np.abs(b1 - b2)) > 0.02


@pytest.mark.parametrize("args, message", [
    (["--multipath", "0.1"], "need --sonar realistic"),
    (["--sonar", "realistic", "--dropout", "0.1"], "belong to --sonar paper"),
    (["--sonar", "sonic"], "paper or realistic"),
    (["--sonar", "realistic", "--streak-fraction", "1"], "streaks"),
    (["--sonar", "realistic", "--escape-deg", "95"], "[0, 90]"),
    (["--sonar", "realistic", "--streak-fraction", "0.9", "--streak-frames", "2"], "at least 9 frames"),
    # A lobe the rasteriser refuses made a ring that never echoed, exit 0.
    (["--sigma-phi", "1e-7"], "--sigma-phi 1e-07"),
    (["--p-max", "0"], "--p-max 0 "),
])
def test_bad_sonar_options_are_refused_in_one_line(tmp, args, message):
    p = subprocess.run([FWSIM, "--world", str(ROOT / "worlds" / "doorway.yaml"), "--fast",
                        "--frames", "1", "--out", str(tmp / "x.log"), *args],
                       capture_output=True, text=True, timeout=30)
    assert p.returncode != 0
    assert message in p.stderr


def test_the_experiments_record_the_realistic_condition(tmp):
    """The experiments' 'realistic' condition is firmware_sim's realistic
    sonar: 10 mm steps and, on the doorway world, more lost readings than
    the paper's sonar (measured over the whole route: 0.34 against 0.00)."""
    from sonarbridge.experiments.configs import SONAR_CONDITIONS
    from sonarbridge.experiments.logs import record
    assert "realistic" in SONAR_CONDITIONS and "paper" in SONAR_CONDITIONS
    w = ROOT / "worlds" / "doorway.yaml"
    real = np.array([f.range_mm for f in decode(record(FWSIM, w, 1, "realistic", tmp / "r.log", 300))])
    paper = np.array([f.range_mm for f in decode(record(FWSIM, w, 1, "paper", tmp / "p.log", 300))])
    assert np.all(real[real != NO_ECHO] % 10 == 0)
    assert np.mean(real == NO_ECHO) > np.mean(paper == NO_ECHO) + 0.1
