"""The real-log evaluation (docs/evaluation.md, Real logs) on logs whose
answer follows from their geometry: the tests write them."""
from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import sonarbridge as sb
from sonarbridge.experiments import heldout, reallog
from sonarbridge.experiments.__main__ import main as experiments
from sonarbridge.experiments.configs import json_load
from sonarbridge.importers import Record, Recording, rig_path, write_log

YAWS = (-90, -37.5, -22.5, -7.5, 7.5, 22.5, 37.5, 90)       # robond8, 20 degree cones
HALF_WIDTH_M, STEP_M, FRAMES = 1.2, 0.15, 40


def corridor(folder: Path) -> Path:
    """A RoboND log of a straight drive along +x between walls at y = +-1.2 m:
    each sonar reads its nearest wall point inside its cone (off-axis by up to
    10 degrees), 5110 (no echo) past 5 m."""
    folder.mkdir()
    poses, meas = [], []
    for i in range(FRAMES):
        t = 1000 + 100 * i
        poses.append(f"{t} {round(i * STEP_M * 1000)} 0 0")
        r = [HALF_WIDTH_M / min(1.0, math.sin(math.radians(abs(y) + 10))) for y in YAWS]
        meas.append(f"{t} " + " ".join(str(round(1000 * v)) if v < 5 else "5110" for v in r))
    (folder / "poses.txt").write_text("\n".join(poses) + "\n")
    (folder / "measurement.txt").write_text("\n".join(meas) + "\n")
    return folder


def wall_ahead(tmp: Path, readings_m: tuple[float, ...]) -> reallog.RealLog:
    """Three sonars side by side facing a wall ahead, 30 frames, the robot
    sliding 0.05 m along the wall per frame (the mapper's motion gate skips
    repeats from one pose). The wall is put at a cell centre (2.05 m): on a
    cell boundary the forward model shares the echo between two cells,
    neither above 0.7."""
    rig = tmp / "three.toml"
    rig.write_text('name = "three"\n[defaults]\ncone_deg = 20\nz_min_m = 0.1\nz_max_m = 5.0\n'
                   + "".join(f"[[sensor]]\nx_m = 0.0\ny_m = {y}\nyaw_deg = 0\n" for y in (-0.1, 0.0, 0.1)))
    rig_obj = sb.Rig.from_toml(rig)
    log = tmp / "wall.log"
    write_log(Recording(rig_obj, [Record(0.1 * i, (0.0, 0.05 * i, 0.0), readings_m, f"t:{i}") for i in range(30)]),
              log, progress=False)
    rig_path(log).write_text(rig_obj.to_toml())
    return reallog.load_real_log(log, None)


def test_side_sensors_of_robond8():
    assert reallog.side_sensors(sb.Rig.named("robond8")) == [0, 7]


def test_cast_takes_the_nearest_cell_above_the_threshold():
    p = np.array([0.1, 0.75, 0.9, 0.2], np.float32)
    cells = np.array([0, 3, 2, 1])                 # beam order: nearest first
    dist = np.array([0.5, 0.6, 0.7, 0.8], np.float32)
    assert heldout.first_occupied(p, cells, dist) == pytest.approx(0.7)     # cell 2 (0.9), not cell 1
    assert heldout.first_occupied(p, cells[:2], dist[:2]) == math.inf


@pytest.mark.parametrize("method", ["fm", "ism"])
def test_leave_one_out_predicts_an_agreeing_sensor(tmp_path, method):
    agree = reallog.leave_one_out(wall_ahead(tmp_path, (2.05, 2.05, 2.05)), method, {})
    assert agree["readings"] == 90 and agree["mean_m"] <= 0.15
    # The middle sonar now claims 3.05 m: predicted from the others' wall
    # at 2.05 m, it is off by 1 m (the outer two, predicted through the
    # middle's contradicting readings, are not asserted).
    odd = reallog.leave_one_out(wall_ahead(tmp_path, (2.05, 3.05, 2.05)), method, {})
    assert odd["per_sensor"][1]["mean_m"] == pytest.approx(1.0, abs=0.15)


def test_side_wall_scores_against_hand_made_maps(tmp_path):
    log = reallog.load_real_log(corridor(tmp_path / "c"), None)
    probe = reallog.blank_map(log, "fm", {})
    ref = reallog.side_wall_reference(log, probe)
    assert ref.side == [0, 7] and len(ref.points_rc) == 2 * FRAMES
    rows, cols = probe.shape
    y = probe.origin[1] + (np.arange(rows) + 0.5) * probe.resolution       # cell centres
    walls = np.repeat((np.abs(np.abs(y) - HALF_WIDTH_M) < 0.1)[:, None], cols, axis=1).astype(np.float32)
    s = reallog.side_wall_scores(ref, walls)
    assert s["wall_recall"] == 1.0 and s["interior_free"] == 1.0
    middle = np.repeat((np.abs(y) < 0.1)[:, None], cols, axis=1).astype(np.float32)
    s = reallog.side_wall_scores(ref, middle)
    assert s["wall_recall"] == 0.0 and s["interior_free"] < 1.0


def test_ceiling_follows_the_geometry(tmp_path):
    # The 37.5-degree sonars meet the wall first at their cone's outer edge,
    # 1.2 / tan(47.5 deg) = 1.10 m ahead of the robot: the first 1.1 m of
    # wall beside the route (less one cell of tolerance) is in no echo arc.
    log = reallog.load_real_log(corridor(tmp_path / "c"), None)
    ref = reallog.side_wall_reference(log)
    route_m = (FRAMES - 1) * STEP_M
    expect = 1 - (HALF_WIDTH_M / math.tan(math.radians(47.5)) - 0.1) / route_m
    assert reallog.ceiling(ref)["points"] == pytest.approx(expect, abs=0.05)


def test_cli_writes_json_and_pictures(tmp_path, capsys):
    out = tmp_path / "out"
    params = tmp_path / "p.json"
    params.write_text(json.dumps({"ism": {"l_occ": 0.6}}))
    assert experiments(["--real-log", str(corridor(tmp_path / "c")), "--out", str(out),
                        "--params", str(params)]) == 0
    r = json_load((out / "reallog.json").read_text())
    assert r["frames"] == FRAMES and set(r["methods"]) == {"fm", "ism"}
    assert r["methods"]["ism"]["params"]["l_occ"] == pytest.approx(0.6)
    for m in ("fm", "ism"):
        s = r["methods"][m]
        assert 0 <= s["side_wall"]["wall_recall"] <= 1 and s["leave_one_out"]["readings"] == 8 * FRAMES
        assert (out / f"reallog_{m}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        # The beam-model judges beat a blank map on this clean corridor.
        assert s["leave_one_out"]["loglik"] > r["blank"]["loglik"]
    assert "evidence ceiling" in capsys.readouterr().out
    # RESULTS.md's corridor section: the cast's table first, then the judges' per sensor.
    from sonarbridge.experiments.report import done_when, real_lines
    text = "\n".join(real_lines(r))
    assert text.index("| LOO mean / median m") < text.index("log-lik. fm / ism / blank")
    assert text.count("\n| 90.0° |") == 1
    verdicts = done_when({}, r, "fm", "ism", [])
    assert "cone ray cast" in verdicts[2] and "log-likelihood" in verdicts[3]


def test_first_echo_median_is_where_the_beam_survives_with_one_half():
    # Three cells, certainly occupied (r ~ 1): the beam passes cell i
    # unreflected with prod (1 - p_hit_j): 0.6, then 0.36 for p_hit 0.4; 0.45 for 0.55.
    s = sb.Rig.paper12().sensors[0]
    sure = np.full(3, 30.0, np.float32)
    dist = np.array([1.0, 1.5, 2.0], np.float32)
    assert heldout.first_echo_median(sure, np.full(3, 0.4, np.float32), dist, s) == 1.5
    assert heldout.first_echo_median(sure, np.full(3, 0.55, np.float32), dist, s) == 1.0
    # 0.9^3 = 0.73 of the beam goes through: the no-echo mass wins.
    assert heldout.first_echo_median(sure, np.full(3, 0.1, np.float32), dist, s) == s.z_max_m
    # Free cells (r ~ 0) reflect nothing, whatever their p_hit.
    assert heldout.first_echo_median(-sure, np.full(3, 0.9, np.float32), dist, s) == s.z_max_m


def test_judge_likelihood_is_the_beam_models_with_the_rigs_failure_terms(tmp_path):
    """judge_sensor's log-likelihood of a reading against the tests' own
    float64 mixture (reference.log_mixture) on the same cone, with the
    held-out sensor's p_hit, z range, p_miss and p_random."""
    import reference
    log = wall_ahead(tmp_path, (2.05, 1.3, 9.0))          # an echo, an early echo, a no-echo
    m = reallog.build_map(log, "fm", {}, [0, 2])
    a = np.asarray(m.logits()).ravel()
    for k in range(3):
        j = heldout.judge_sensor(m, a, log.frames[:5], k, 0.12)
        s = m.rig.sensors[k]
        for f, got in zip(log.frames[:5], j["loglik"]):
            cells, dist, p_hit = m.cone_cells(f.pose, k)
            z = f.ranges_m[k] if f.ranges_m[k] < s.z_max_m else math.inf
            want = reference.log_mixture(a[cells], p_hit, dist, z, s.z_min_m, s.z_max_m, 0.12,
                                         s.p_miss, s.p_random)
            assert got == pytest.approx(want, abs=2e-3)
        assert list(j["echo"]) == [k < 2] * 5


@pytest.mark.parametrize("sonar", ["paper", "realistic"])
def test_truth_predicts_its_held_out_sensors_best(tmp_path, sonar):
    """On a firmware_sim log of the doorway world, the true map (cells at
    the forward mapper's logit clamp, +-9) predicts the three sonars facing
    its inner wall better, by the beam model's likelihood and by its
    first-echo median, than a blank map and than the true map with that
    wall removed. The judges' model is paper12's (the frozen defaults), not
    the simulator's (p_max 0.8, sigma_phi 0.5, sigma 0.1)."""
    from sonarbridge.experiments.logs import decode, record
    from sonarbridge.experiments.truth import load_truth
    root = Path(__file__).resolve().parents[2]
    yaml = root / "worlds" / "doorway.yaml"
    frames = decode(record(str(root / "build" / "firmware_sim"), yaml, 3, sonar, tmp_path / "d.log", frames=200))
    truth = load_truth(yaml)
    w, h = truth.size_m
    probe = sb.Mapper(w, h, truth.resolution_m, truth.origin_m, sb.Rig.paper12())
    wall_m = 3.0                                         # the inner wall, y 3.0-3.1 m, with the door
    row = round(wall_m / truth.resolution_m)
    assert truth.occupied[row, 1:-1].mean() > 0.9
    no_wall = truth.occupied.copy()
    no_wall[row, 1:-1] = False
    maps = {name: np.where(occ.ravel(), 9.0, -9.0).astype(np.float32)
            for name, occ in (("truth", truth.occupied), ("no wall", no_wall))}
    maps["blank"] = np.zeros(truth.occupied.size, np.float32)
    facing = [k for k, s in enumerate(probe.rig.sensors) if abs(round(math.degrees(s.yaw_rad)) - 90) <= 30]
    assert facing == [2, 3, 4]
    for k in facing:
        s = {name: heldout.judge_summary(heldout.judge_sensor(probe, a, frames, k, 0.12))
             for name, a in maps.items()}
        for worse in ("no wall", "blank"):
            assert s["truth"]["loglik"] > s[worse]["loglik"] + 1.0, (k, worse, s)
            assert s["truth"]["model_mean_m"] < s[worse]["model_mean_m"] - 0.3, (k, worse, s)


def test_paired_difference_of_judges(tmp_path):
    """Method a minus method b, per frame: a constant shift comes out as
    itself with a zero-width interval; frames repeating the previous pose
    are left out of the moving mean."""
    log = wall_ahead(tmp_path, (2.05, 2.05, 2.05))
    frames = len(log.frames)
    still = reallog.RealLog("still", (log.frames[0],) * 10 + log.frames[10:], log.rig)
    rng = np.random.default_rng(1)
    b = [{k: x for k in ("cast_err_m", "loglik", "model_err_m")} for x in rng.normal(size=(3, frames))]
    a = [{k: v + 0.5 for k, v in p.items()} for p in b]
    d = reallog.paired(log, a, b)
    assert d["moving_frames"] == frames
    assert d["loglik"]["mean"] == pytest.approx(0.5) and d["loglik"]["ci95"] == pytest.approx([0.5, 0.5])
    # 3 more in the 10 frames at rest: the mean counts all ten, the moving mean only the first.
    a = [{k: v + 0.5 + np.where(np.arange(frames) < 10, 3.0, 0.0) for k, v in p.items()} for p in b]
    d = reallog.paired(still, a, b)
    assert d["moving_frames"] == frames - 9
    assert d["cast_err_m"]["mean"] == pytest.approx(0.5 + 3.0 * 10 / frames)
    assert d["cast_err_m"]["moving_mean"] == pytest.approx(0.5 + 3.0 / (frames - 9))


def test_a_log_shorter_than_a_bootstrap_block_is_scored(tmp_path):
    """A real log of fewer frames than BOOT_BLOCK_FRAMES (12 of 25) is one
    block: the paired intervals come out finite and around the mean, and
    the command exits 0 (it was a numpy ValueError traceback)."""
    folder = corridor(tmp_path / "c")
    for name in ("poses.txt", "measurement.txt"):
        lines = (folder / name).read_text().splitlines()[:12]
        (folder / name).write_text("\n".join(lines) + "\n")
    out = tmp_path / "out"
    assert experiments(["--real-log", str(folder), "--out", str(out)]) == 0
    d = json_load((out / "reallog.json").read_text())["fm_minus_ism"]
    assert d["block_frames"] == 12
    for key in ("cast_err_m", "loglik", "model_err_m"):
        lo, hi = d[key]["ci95"]
        assert math.isfinite(lo) and lo <= d[key]["mean"] + 1e-12 and d[key]["mean"] <= hi + 1e-12


def test_the_corridor_with_a_calibrated_rig(tmp_path):
    """reallog.calibrated: calibrate fits the rig on the log, both methods map
    with it, and RESULTS.md's section is written from the result."""
    log = reallog.load_real_log(corridor(tmp_path / "c"), None)
    params = {"fm": {}, "ism": {}}
    r = reallog.calibrated(log, params, tmp_path)
    c = r["calibration"]
    assert len(c["sensors"]) == len(YAWS) and c["sigma_m"] > 0
    assert c["held_out_loglik"] == max(c["history"]), "calibrate keeps its best iteration"
    for m in ("fm", "ism"):
        s = r["methods"][m]
        assert (tmp_path / f"reallog_cal_{m}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        # Under the calibrated model too, a map of this clean corridor beats a blank one.
        assert s["leave_one_out"]["loglik"] > r["blank"]["loglik"]
    assert r["methods"]["fm"]["params"]["sigma_m"] == pytest.approx(c["sigma_m"], rel=1e-6)
    from sonarbridge.experiments.report import calibrated_lines
    text = "\n".join(calibrated_lines(r))
    assert "| p_miss |" in text and text.count("\n| fm |") == 1 and "reallog_cal_fm.png" in text


def test_frontier_settings_cover_the_grid_then_random_rigs():
    grid = {"fm": {"falloff_per_m": (0.0, 1.0), "echoes_only": (0, 1)}, "ism": {"l_occ": (0.3, 0.6, 1.2)}}
    g = reallog.grid_settings(grid)
    assert g == [("fm", {"falloff_per_m": f, "echoes_only": e}) for f in (0.0, 1.0) for e in (0, 1)] + [
        ("ism", {"l_occ": v}) for v in (0.3, 0.6, 1.2)]
    s = reallog.random_settings(50, seed=3)
    assert len(s) == 50
    for d in s:
        assert set(d) == set(reallog.FRONTIER_RANDOM)
        assert d["p_miss"] + d["p_random"] < 1          # a rig sm_rig_check accepts
        for k, (lo, hi) in reallog.FRONTIER_RANDOM.items():
            assert lo <= d[k] <= hi
    assert s == reallog.random_settings(50, seed=3)    # seeded: a rerun reproduces it
    assert reallog.split_setting({"p_max": 0.5, "sigma_m": 0.2, "echoes_only": 1}) == (
        {"p_max": 0.5}, {"sigma_m": 0.2}, True)


def test_echoes_only_leaves_out_exactly_the_no_echoes(tmp_path):
    # The middle sonar of three never echoes (5 m is its z_max): leaving out
    # no-echoes must give the map of the outer two, and differ from all three.
    log = wall_ahead(tmp_path, (2.05, 5.0, 2.05))
    only = reallog.build_map(log, "fm", {}, [0, 1, 2], echoes_only=True).logits()
    outer = reallog.build_map(log, "fm", {}, [0, 2]).logits()
    every = reallog.build_map(log, "fm", {}, [0, 1, 2]).logits()
    assert np.array_equal(only, outer) and not np.array_equal(only, every)


def test_frontier_applies_each_setting(tmp_path, monkeypatch):
    log = reallog.load_real_log(corridor(tmp_path / "c"), None)
    ref = reallog.side_wall_reference(log)
    flat = {"sigma_phi_rad": 1.0}
    seen = []
    build = reallog.build_map
    monkeypatch.setattr(reallog, "build_map", lambda *a, **k: seen.append(k["echoes_only"]) or build(*a, **k))
    rows = reallog.frontier(log, {"fm": {}, "ism": {}}, ref,
                            [("fm", {}), ("fm", flat), ("fm", {**flat, "echoes_only": 1}),
                             ("ism", {}), ("ism", {"l_occ": 1.2})])
    narrow, wide, _, ism, strong = rows
    assert [r["method"] for r in rows] == ["fm", "fm", "fm", "ism", "ism"]
    assert seen == [False, False, True, False, False]
    # This corridor's readings come from its cones' edges, 10 degrees off
    # axis: robond8's lobe (sigma_phi 6 degrees) gives them a quarter of the
    # axis's p_hit there, a flat lobe (a rig key) all of it, and more wall.
    assert wide["wall_recall"] > narrow["wall_recall"]
    # A mapper keyword: a stronger inverse-model hit marks more of the wall.
    assert strong["wall_recall"] > ism["wall_recall"]


def test_frontier_table_reads_the_best_per_level():
    from sonarbridge.experiments.report import frontier_lines
    rows = [{"method": "fm", "setting": {"falloff_per_m": 2.0}, "wall_recall": 0.4, "interior_free": 0.96},
            {"method": "fm", "setting": {"falloff_per_m": 1.0}, "wall_recall": 0.3, "interior_free": 0.991},
            {"method": "ism", "setting": {"l_occ": 0.6}, "wall_recall": 0.2, "interior_free": 0.999},
            {"method": "fm", "setting": {"echoes_only": 1}, "wall_recall": 0.25, "interior_free": 0.985}]
    table = {ln.split(" | ")[0]: ln.split(" | ")[1:] for ln in frontier_lines(rows) if ln.startswith("| 9")}
    assert table["| 99.5 %"] == ["0.200", "ism: l_occ 0.6", "–", "0.200 |"]
    assert table["| 99.0 %"] == ["0.300", "fm: falloff_per_m 1", "–", "0.200 |"]
    assert table["| 98.0 %"] == ["0.300", "fm: falloff_per_m 1", "0.250", "0.200 |"]
    assert table["| 95.0 %"] == ["0.400", "fm: falloff_per_m 2", "0.250", "0.200 |"]
    said = frontier_lines(rows)[-1]
    assert "0.300 for the forward model and 0.200 for the inverse model" in said
    assert "4.0 % of the side beams' interiors occupied (0.400 at 96.0 % free)" in said
    # Of two settings past 0.35 the one with the freer interiors is quoted; an
    # inverse model ahead at 99 % does not hide the forward model's best there.
    more = rows + [{"method": "fm", "setting": {}, "wall_recall": 0.36, "interior_free": 0.97},
                   {"method": "ism", "setting": {}, "wall_recall": 0.33, "interior_free": 0.992}]
    said = frontier_lines(more)[-1]
    assert "0.300 for the forward model and 0.330 for the inverse model" in said
    assert "only with 3.0 % of the side beams' interiors occupied (0.360 at 97.0 % free)" in said
    reached = rows + [{"method": "fm", "setting": {}, "wall_recall": 0.36, "interior_free": 0.995}]
    assert "came with 0.5 % of the side beams' interiors occupied" in frontier_lines(reached)[-1]
    assert "No setting reached recall" in frontier_lines(rows[1:3])[-1]


def _trade_row(recall: float, loo: float, ism: tuple[float, float] | None = None,
               free: float = 0.995) -> dict:
    r = {"method": "fm", "setting": {"p_max": 0.5}, "wall_recall": recall, "interior_free": free,
         "loo_mean_m": loo}
    return {**r, "ism": {"wall_recall": ism[0], "loo_mean_m": ism[1]}} if ism else r


FROZEN = {m: {"side_wall": {"wall_recall": 0.2}, "leave_one_out": {"mean_m": 1.0}} for m in ("fm", "ism")}


def test_trade_off_summary_reads_the_front():
    from sonarbridge.experiments.report import trade_off_lines
    rows = [_trade_row(0.30, 1.4, (0.19, 1.0)), _trade_row(0.26, 1.2, (0.19, 1.0)),
            _trade_row(0.17, 0.9, (0.18, 1.0)), _trade_row(0.16, 0.8, (0.15, 0.8)),   # a tie meets it
            _trade_row(0.24, 1.3),                                 # beaten by the second: off the front
            _trade_row(0.15, 0.95, (0.2, 1.0)),                    # beaten by the third: not counted
            _trade_row(0.27, 0.5, free=0.98)]                      # too cluttered: neither front nor quarter
    said = trade_off_lines(rows, FROZEN)[-1]
    assert "2 of the settings meet the cast criterion" in said and "(0.90, 0.80 m against 1.00, 0.80 m)" in said
    assert "holds not always fewer of the walls" in said and "0.160 against 0.150" in said
    assert "with at least 99 % free cost a cast error of 1.20 m or more" in said
    fewer = trade_off_lines(rows[:3], FROZEN)[-1]
    assert "holds fewer of the walls" in fewer and "(0.170 against 0.180)" in fewer
    as_many = trade_off_lines([rows[0], _trade_row(0.18, 0.9, (0.18, 1.0))], FROZEN)[-1]
    assert "holds not always fewer of the walls" in as_many
    none = trade_off_lines([_trade_row(0.30, 1.4, (0.19, 1.0)), _trade_row(0.2, 1.1)], FROZEN)[-1]
    assert "no setting meets the cast criterion" in none and "1 front setting(s) have no inverse-model score" in none


def test_stale_claims_name_what_the_results_no_longer_show():
    from sonarbridge.experiments.report import stale_claims
    def real(rows, frozen=0.25):
        return {"frontier": rows, "methods": {"fm": {"side_wall": {"wall_recall": frozen}}}}
    grid = [{"method": "ism", "setting": {}, "wall_recall": 0.28, "interior_free": 0.995},
            {"method": "fm", "setting": {"echoes_only": 1}, "wall_recall": 0.2, "interior_free": 0.995}]
    holds = grid + [_trade_row(0.17, 0.9, (0.18, 1.0))]
    assert stale_claims(real(holds)) == []
    broken = grid + [_trade_row(0.36, 0.9, (0.18, 1.0))]          # reaches the target, and beats the ism
    assert stale_claims(real(broken)) == ["no setting tried reaches the target",
                                          "the settings whose cast error reaches the inverse model's hold "
                                          "fewer walls than it"]
    assert stale_claims(real(holds, frozen=0.3)) == [
        "an inverse model picked on this log holds more of the walls than the frozen forward model"]
    assert stale_claims(real(holds, frozen=0.1)) == ["leaving out every no-echo does not help"]


def test_loo_front_keeps_what_nothing_beats_on_both():
    rows = [{"wall_recall": 0.30, "interior_free": 0.995, "loo_mean_m": 1.4},
            {"wall_recall": 0.28, "interior_free": 0.995, "loo_mean_m": 1.5},    # beaten by the first
            {"wall_recall": 0.25, "interior_free": 0.999, "loo_mean_m": 1.1},
            {"wall_recall": 0.40, "interior_free": 0.95, "loo_mean_m": 0.5},     # too cluttered to count
            {"wall_recall": 0.20, "interior_free": 0.991, "loo_mean_m": 1.1}]    # ties the third's LOO
    assert [r["wall_recall"] for r in reallog.loo_front(rows)] == [0.30, 0.25]
    assert [r["wall_recall"] for r in reallog.loo_front(rows, free_min=0.9)] == [0.40]


def test_trade_off_scores_each_setting_and_the_inverse_model_on_its_rig(tmp_path):
    from types import SimpleNamespace
    from sonarbridge.experiments.__main__ import trade_off
    from sonarbridge.experiments.configs import defaults
    from sonarbridge.experiments.report import trade_off_lines
    folder = corridor(tmp_path / "c")
    serial = SimpleNamespace(map=lambda f, jobs: [f(j) for j in jobs])
    rows = trade_off(serial, str(folder), {"fm": defaults("fm"), "ism": defaults("ism")}, samples=4)
    assert [r["setting"] for r in rows] == reallog.random_settings(4)     # the frontier's own
    # Each row is that setting's headline: its rig keys on the rig, sigma_m on the mapper.
    log = reallog.load_real_log(folder, None)
    ref = reallog.side_wall_reference(log)
    rig, kw, _ = reallog.split_setting(rows[2]["setting"])
    direct = reallog.headline(replace(log, rig=log.rig.with_sensors(**rig)), "fm", kw, ref)
    assert {k: rows[2][k] for k in direct} == direct
    front = reallog.loo_front(rows)
    assert all("ism" in r for r in front) and not any("ism" in r for r in rows if r not in front)
    frozen = {m: {"side_wall": {"wall_recall": 0.2}, "leave_one_out": {"mean_m": 1.0}} for m in ("fm", "ism")}
    assert sum(ln.startswith("| 0.") or ln.startswith("| 1.") for ln in trade_off_lines(rows, frozen)) == len(front)
