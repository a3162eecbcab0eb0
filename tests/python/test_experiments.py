"""The experiment in small (python -m sonarbridge.experiments --quick):
seed 1, the first 300 frames of each world, both methods at the frozen
parameters of experiments/tuned.json."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from sonarbridge.experiments.__main__ import load_tuned, main
from sonarbridge.experiments.configs import Config, json_load, json_text, search_samples
from sonarbridge.experiments.jobs import real_rig_log
from sonarbridge.experiments.objective import pick
from sonarbridge.experiments.reallog import RealLog, load_params
from sonarbridge.rig import Rig
from sonarbridge.experiments.logs import decode, record
from sonarbridge.experiments.truth import load_truth, reachable_cells
import ground_truth as gt
from conftest import ROOT

TUNED = ROOT / "experiments" / "tuned.json"


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("exp")
    assert main(["--quick", "--out", str(out), "--worlds", str(ROOT / "worlds"),
                 "--params", str(TUNED), "--jobs", "1"]) == 0
    return json_load((out / "results.json").read_text()), out


def labels(scores):
    fm, ism = (next(l for l in scores if l.startswith(m)) for m in ("fm", "ism"))
    return fm, ism


def strict(text):
    """json.loads that refuses Python's Infinity / NaN literals, as jq does."""
    def refuse(name):
        raise ValueError(f"non-standard JSON constant {name}")
    return json.loads(text, parse_constant=refuse)


def test_results_json_is_standard_json(quick):
    _, out = quick
    strict((out / "results.json").read_text())
    with pytest.raises(ValueError):
        strict(json.dumps({"x": math.inf}))
    assert strict(json_text({"a": math.inf, "b": [math.nan, -math.inf, 0.5], "c": ({"d": 1},)})) == \
        {"a": "inf", "b": ["nan", "-inf", 0.5], "c": [{"d": 1}]}


def test_an_infinite_parameter_survives_the_file_round_trip(tmp_path):
    """free_max_m = inf (no free-space cap) is written as "inf" and both
    readers of a tuned.json, the experiments' and --real-log's, read a float
    infinity back."""
    ism = Config("ism", "ism", params={"free_max_m": math.inf, "l_occ": 1.5})
    fm = Config("fm", "fm", params={"shadow_logit": math.inf})
    path = tmp_path / "tuned.json"
    path.write_text(json_text({"tuning": {"fm": {"config": fm.to_json()},
                                          "ism": {"config": ism.to_json()}}}))
    doc = strict(path.read_text())
    assert doc["tuning"]["ism"]["config"]["params"]["free_max_m"] == "inf"
    tuned, _ = load_tuned(path, required=True)
    assert tuned["ism"].params == {"free_max_m": math.inf, "l_occ": 1.5}
    assert tuned["fm"].params["shadow_logit"] == math.inf
    assert load_params(str(path))["ism"] == {"free_max_m": math.inf, "l_occ": 1.5}


def test_forward_model_maps_the_doorway_world_and_keeps_it_open(quick, capsys):
    """Floor: measured F1 of the forward model on the quick doorway run
    (0.933 at seed 1; 0.910-0.936 over seeds 1-6) less a margin; the
    doorway must stay open, which is the paper's claim."""
    results, out = quick
    d = results["scores"]["paper"]["doorway"]
    fm, ism = labels(d)
    with capsys.disabled():
        print(f"\nquick doorway: fm F1 {d[fm][0]['f1']:.3f} door open {d[fm][0]['door_open']}; "
              f"ism F1 {d[ism][0]['f1']:.3f} door open {d[ism][0]['door_open']}")
    assert d[fm][0]["f1"] >= 0.85
    assert d[fm][0]["door_open"] == 1.0
    assert (out / "fig4_doorway.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# The forward model's F1 lead over the inverse model on quick runs (300
# frames, paper sonar, tuned.json), seeds 1-12 (measured with both
# methods' eval_job): A 0.072 +- 0.024, B 0.107 +- 0.022, doorway
# 0.083 +- 0.023, smallest 0.021 (A, seed 11); seed 1, the test's: 0.105,
# 0.101, 0.114. A lead of 0.02 is under every one measured, and at seed 1
# four standard deviations under the lead.
MIN_LEAD_F1 = 0.02


def test_forward_model_beats_the_inverse_model_on_every_world(quick):
    """The paper's claim on the quick run: the forward model's F1 is above
    the inverse model's by MIN_LEAD_F1 on A, B and the doorway; and above
    0.75 (measured 0.845, 0.833, 0.933)."""
    s = quick[0]["scores"]["paper"]
    for world in ("A", "B", "doorway"):
        fm, ism = labels(s[world])
        f1_fm, f1_ism = s[world][fm][0]["f1"], s[world][ism][0]["f1"]
        assert f1_fm >= f1_ism + MIN_LEAD_F1, (world, f1_fm, f1_ism)
        assert f1_fm >= 0.75, world


def test_reachable_cells_agree_with_the_tests_own_rasteriser(tmp_path):
    """The package's reachable cells (library rasteriser) against the
    tests' numpy cone (ground_truth.cone_cells): same cells but for the
    float32 / float64 ties at a cone's edge."""
    log = record(str(ROOT / "build" / "firmware_sim"), ROOT / "worlds" / "doorway.yaml", 2,
                 "paper", tmp_path / "d.log", frames=120)
    poses = [f.pose for f in decode(log)]
    truth = load_truth(ROOT / "worlds" / "doorway.yaml")
    ours = reachable_cells(truth, poses)
    theirs = gt.reached_cells(gt.World(truth.occupied, truth.resolution_m, truth.origin_m), poses)
    assert ours.sum() > 1000
    assert np.mean(ours != theirs) < 0.002


def test_every_search_sample_builds_a_mapper_with_its_failure_terms():
    """The search spaces stay inside what the library accepts (a sample
    the C core refused would silently lose the search a slot), and the
    failure terms reach the mapper rig rather than staying in the config."""
    truth = load_truth(ROOT / "worlds" / "doorway.yaml")
    for method in ("fm", "ism"):
        for cfg in search_samples(method, 40, seed=7):
            m = cfg.mapper(truth)
            s = cfg.rig().sensors[0]
            assert (s.p_miss, s.p_random) == (cfg.p_miss, cfg.p_random)
            assert s.p_miss + s.p_random < 1.0
            assert all(m.params[k] == pytest.approx(v, rel=1e-6) for k, v in cfg.params.items())
    drawn = [c.params for c in search_samples("ism", 40, seed=7)[1:]]
    assert any("no_echo_clear_m" in p for p in drawn) and any("no_echo_clear_m" not in p for p in drawn)


def test_a_real_log_keeps_its_beam_and_takes_the_failure_terms():
    """paper12's p_max and sigma_phi were fitted to 90 degree cones: a
    real rig keeps its own, and takes only p_miss / p_random (and the
    change asked for)."""
    robond = Rig.named("robond8")
    log = RealLog("x", (), robond)
    cfg = Config("c", "fm", p_max=0.55, sigma_phi_rad=0.6, p_miss=0.3, p_random=0.04)
    s = real_rig_log(log, cfg, {"falloff_per_m": 0.5}).rig.sensors[3]
    assert (s.p_max, s.sigma_phi_rad) == (robond.sensors[3].p_max, robond.sensors[3].sigma_phi_rad)
    assert (s.p_miss, s.p_random, s.falloff_per_m) == (0.3, 0.04, 0.5)


def test_the_real_log_picks_by_recall_less_error_among_clean_maps():
    """objective.pick, on hand-made scores: the cluttered map (98 % free)
    is out however high its recall; of the rest, 0.30 - 0.1 x 1.2 = 0.18
    beats 0.25 - 0.1 x 0.9 = 0.16; with none admissible, the best on A."""
    s = [{"wall_recall": 0.25, "interior_free": 0.995, "loo_mean_m": 0.9},
         {"wall_recall": 0.50, "interior_free": 0.98, "loo_mean_m": 0.5},
         {"wall_recall": 0.30, "interior_free": 0.99, "loo_mean_m": 1.2}]
    assert pick(s) == 2
    assert pick([s[1], s[1]]) == 0
