"""One map per job: replay a log into a configured mapper and score it.
Jobs are plain tuples so a process pool can run them; each worker keeps
its decoded logs, truths and reachable masks."""
from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

import dataclasses

from ..mapper import default_params
from ..protocol import Frame
from .configs import Config
from .reallog import RealLog, SideWall, headline, load_real_log, side_wall_reference
from .heldout import held_out, prediction_scores
from .logs import decode, replay
from .metrics import FILTERS, map_scores
from .truth import Truth, load_truth, reachable_cells

HELD_OUT_EVERY = 10     # every 10th frame is predicted, never mapped


@lru_cache(maxsize=None)
def _truth(yaml_path: str) -> Truth:
    return load_truth(yaml_path)


@lru_cache(maxsize=8)
def _frames(log: str) -> tuple[Frame, ...]:
    return tuple(decode(Path(log)))


@lru_cache(maxsize=8)
def _reachable(log: str, yaml_path: str) -> np.ndarray:
    return reachable_cells(_truth(yaml_path), [f.pose for f in _frames(log)])


@lru_cache(maxsize=2)
def _real(folder: str) -> tuple[RealLog, SideWall]:
    log = load_real_log(folder, None)
    return log, side_wall_reference(log)


def real_rig_log(log: RealLog, cfg: Config, rig_changes: dict[str, float]) -> RealLog:
    """The log with the configuration's failure terms (tuned on paper12),
    then `rig_changes` (which may replace them), on its own rig; p_max and
    sigma_phi stay the rig's unless changed: they belong to its beam
    geometry, not to paper12's 90 degree cones."""
    return dataclasses.replace(log, rig=log.rig.with_sensors(**{**cfg.failure(), **rig_changes}))


def real_job(job: tuple[str, dict[str, Any], dict[str, float]]) -> dict[str, float]:
    """A configuration's headline scores on a real log (reallog.headline)."""
    folder, cfg_json, rig_changes = job
    cfg = Config.from_json(cfg_json)
    log, ref = _real(folder)
    return headline(real_rig_log(log, cfg, rig_changes), cfg.method, cfg.params, ref)


def tune_job(job: tuple[str, str, dict[str, Any]]) -> dict[str, dict[str, float]]:
    """Whole-map MSE (the tuning objective) and F1 (its clean-sonar guard),
    each per filter."""
    log, yaml_path, cfg_json = job
    cfg, truth = Config.from_json(cfg_json), _truth(yaml_path)
    p = replay(cfg.mapper(truth), _frames(log)).probability()
    reach = _reachable(log, yaml_path)
    scores = {f: map_scores(p, truth, reach, f) for f in FILTERS}
    return {k: {f: s[k] for f, s in scores.items()} for k in ("mse", "f1")}


def eval_job(job: tuple[str, str, dict[str, Any], dict[str, Any], bool]) -> dict[str, Any]:
    """Every score of one configuration on one log; the scorer config's
    rig and sigma_m define the forward model of the held-out prediction."""
    log, yaml_path, cfg_json, scorer_json, keep_map = job
    cfg, scorer, truth = Config.from_json(cfg_json), Config.from_json(scorer_json), _truth(yaml_path)
    frames = _frames(log)
    mapped = replay(cfg.mapper(truth), frames)
    out: dict[str, Any] = map_scores(mapped.probability(), truth, _reachable(log, yaml_path), cfg.filt)
    blind = replay(cfg.mapper(truth), frames, HELD_OUT_EVERY)
    out.update(prediction_scores(scorer.mapper(truth), blind, held_out(frames, HELD_OUT_EVERY),
                                 scorer.params.get("sigma_m", default_params("fm")["sigma_m"]), cfg.filt))
    if keep_map:
        out["probability"] = mapped.probability()
        out["route"] = np.array([f.pose[:2] for f in frames], np.float32)
    return out
