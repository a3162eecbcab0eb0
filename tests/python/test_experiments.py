"""The experiment in small (python -m sonarbridge.experiments --quick):
seed 1, the first 300 frames of each world, both methods at the frozen
parameters of experiments/tuned.json."""
from __future__ import annotations

import json

import numpy as np
import pytest

from sonarbridge.experiments.__main__ import main
from sonarbridge.experiments.logs import decode, record
from sonarbridge.experiments.truth import load_truth, reachable_cells
import ground_truth as gt
from conftest import ROOT
from test_hil import reached_cells

TUNED = ROOT / "experiments" / "tuned.json"


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("exp")
    assert main(["--quick", "--out", str(out), "--worlds", str(ROOT / "worlds"),
                 "--params", str(TUNED), "--jobs", "1"]) == 0
    return json.loads((out / "results.json").read_text()), out


def labels(scores):
    fm, ism = (next(l for l in scores if l.startswith(m)) for m in ("fm", "ism"))
    return fm, ism


def test_forward_model_maps_the_doorway_world_and_keeps_it_open(quick, capsys):
    """Floors: measured F1 of the forward model on the quick doorway run
    (0.931 at seed 1; 0.950 ± 0.011 over the full run) less a
    margin; the doorway must stay open, which is the paper's claim."""
    results, out = quick
    d = results["scores"]["paper"]["doorway"]
    fm, ism = labels(d)
    with capsys.disabled():
        print(f"\nquick doorway: fm F1 {d[fm][0]['f1']:.3f} door open {d[fm][0]['door_open']}; "
              f"ism F1 {d[ism][0]['f1']:.3f} door open {d[ism][0]['door_open']}")
    assert d[fm][0]["f1"] >= 0.85
    assert d[fm][0]["door_open"] == 1.0
    assert (out / "fig4_doorway.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_forward_model_floors_on_a_and_b(quick):
    """Floors below the measured quick-run F1 (A 0.817, B 0.831 at the frozen
    parameters) and above the inverse model's there (0.743, 0.722)."""
    s = quick[0]["scores"]["paper"]
    for world in ("A", "B"):
        fm, _ = labels(s[world])
        assert s[world][fm][0]["f1"] >= 0.75, world


def test_reachable_cells_agree_with_the_tests_own_rasteriser(tmp_path):
    """The package's reachable cells (library rasteriser) against the
    tests' numpy cone (ground_truth.cone_cells): same cells but for the
    float32 / float64 ties at a cone's edge."""
    log = record(str(ROOT / "build" / "firmware_sim"), ROOT / "worlds" / "doorway.yaml", 2,
                 "paper", tmp_path / "d.log", frames=120)
    poses = [f.pose for f in decode(log)]
    truth = load_truth(ROOT / "worlds" / "doorway.yaml")
    ours = reachable_cells(truth, poses)
    theirs = reached_cells(gt.World(truth.occupied, truth.resolution_m, truth.origin_m), poses)
    assert ours.sum() > 1000
    assert np.mean(ours != theirs) < 0.002
