"""A real log, no ground truth: leave-one-sensor-out prediction (the cone
ray cast, and the forward beam model's likelihood and first-echo median),
the side-wall test and its evidence ceiling (definitions in
docs/evaluation.md, "Real logs"). ``python -m sonarbridge.experiments
--real-log DIR``."""
from __future__ import annotations

import argparse
import itertools
import math
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any, Callable, NoReturn, Sequence

import numpy as np

from ..calibrate import FOLDS, calibrate
from ..errors import InputError, SonarbridgeError, one_line
from ..importers import ImportFailed, plugin, rig_path, to_frame
from ..logmeta import meta_path, read_meta
from ..mapio import png_bytes, to_pixels
from ..mapper import MAX_MAP_CELLS, PARAMS, Mapper, default_params, rig_model, too_large, too_still
from ..mapper import check_params as check_mapper_params
from ..protocol import Frame, decode_log, encode
from ..rig import Rig
from .configs import json_load, json_text
from .heldout import judge_sensor, pooled
from .metrics import THRESHOLD
from .objective import FREE_MIN

RESOLUTION_M = 0.1
INTERIOR_MARGIN_M = 0.3     # beam interior ends this far before the echo
ARC_HALF_WIDTH_M = RESOLUTION_M   # an echo arc: cone cells within one cell of the range
SIDE_TOLERANCE_RAD = math.radians(1.0)
SCALE = 4                   # picture pixels per cell side
# The picture (two RGB panels, SCALE^2 pixels a cell) is the largest array: 96 bytes a
# cell. The grid is capped so that it takes what the bridge's largest map does (8 bytes
# a cell of MAX_MAP_CELLS): 8.3e6 cells, 290 m x 290 m at RESOLUTION_M.
MAX_CELLS = MAX_MAP_CELLS * 8 // (2 * 3 * SCALE * SCALE)
# A log calibrate refuses as too still (fewer gated poses than its folds) is refused here
# too: from one viewpoint the others' map holds nothing a left-out sonar can be judged on.
MIN_POSES = FOLDS


@dataclass(frozen=True)
class RealLog:
    name: str
    frames: tuple[Frame, ...]
    rig: Rig


def load_real_log(folder: str | Path, rig: str | None,
                  warn: Callable[[str], None] | None = None) -> RealLog:
    """A RoboND folder (poses.txt + measurement.txt; rig robond8 unless
    given) or a native LOG file with the rig ``--replay LOG`` maps it with
    (log_rig). Frames go through the importer's encoder and the native
    decoder, so they carry exactly what ``--replay`` would map; a log whose
    frames do not match the rig's sensor count is an ImportFailed here,
    before any map. A damaged log is scored on its intact frames, said to
    `warn` if given."""
    path = Path(folder)
    if not path.exists():
        raise ImportFailed(f"{path}: no such folder or log")
    if path.is_dir():
        rig_obj, rig_from = named_rig(rig or "robond8", "--rig" if rig else "the default")
        args = argparse.Namespace(poses=str(path / "poses.txt"), measurements=str(path / "measurement.txt"),
                                  rig=rig or "robond8")
        rec = plugin("robond").open(args)   # refuses a rig of another sensor count
        data = b"".join(encode(to_frame(i, r, rec.rig)) for i, r in enumerate(rec.records))
    else:
        if path.suffix == ".toml":
            raise ImportFailed(f"{path} is a rig file, not a log: give the log (its frames) "
                               f"and, if need be, this rig with --rig")
        rig_obj, rig_from = log_rig(path, rig)
        try:
            data = path.read_bytes()
        except OSError as exc:
            raise ImportFailed(f"{path}: {exc.strerror}") from None
    decoded, damage = decode_log(data)
    frames = tuple(f for f in decoded if f.pose_valid)
    if not frames:
        raise ImportFailed(f"{path}: no frame with a pose")
    for i, f in enumerate(frames):
        if len(f.ranges_m) != len(rig_obj):
            mismatch(path, len(f.ranges_m), rig_obj, rig_from, i)
    if damage is not None and warn is not None:
        warn(f"{path} is damaged ({damage}); scoring its {len(frames)} intact frames with a pose")
    return RealLog(path.name, frames, rig_obj)


def mismatch(log: Path, ranges: int, rig: Rig, rig_from: str, frame: int = 0) -> NoReturn:
    raise ImportFailed(f"{log}: the log has {ranges} ranges per frame{f' (frame {frame})' if frame else ''}"
                       f" and the rig {rig.name!r} ({rig_from}) has {len(rig)} sensors: give the "
                       f"log's rig with --rig")


def named_rig(name: str, where: str) -> tuple[Rig, str]:
    """Rig.named, and where it came from; an ImportFailed saying which file or option."""
    try:
        return Rig.named(name), f"{where} {name}"
    except (SonarbridgeError, OSError) as exc:
        raise ImportFailed(f"{where} {name}: {one_line(exc)}") from None


def log_rig(log: Path, rig: str | None) -> tuple[Rig, str]:
    """The rig of a native log and where it came from: --rig, else the
    sidecar LOG.meta.json's rig (logmeta; what ``--replay LOG`` takes),
    else the importer's LOG.rig.toml (rig_path, which --replay does not
    read), else the bridge's paper12."""
    if rig is not None:
        return named_rig(rig, "--rig")
    meta = read_meta(log)
    if meta is not None:
        return meta.rig, f"from {meta_path(log)}"
    beside = rig_path(log)
    if beside.exists():
        return named_rig(str(beside), "rig file")
    return Rig.paper12(), f"the default: no --rig, {meta_path(log).name} or {beside.name}"


def grid_geometry(log: RealLog, resolution_m: float) -> tuple[float, float, tuple[float, float]]:
    """Width, height, origin: the route's box grown by the longest range + 1 m."""
    xy = np.array([f.pose[:2] for f in log.frames])
    reach = max(s.z_max_m for s in log.rig.sensors) + 1.0
    lo, hi = xy.min(axis=0) - reach, xy.max(axis=0) + reach
    cols, rows = np.ceil((hi - lo) / resolution_m)
    return float(cols * resolution_m), float(rows * resolution_m), (float(lo[0]), float(lo[1]))


def blank_map(log: RealLog, method: str, params: dict[str, float],
              resolution_m: float = RESOLUTION_M) -> Mapper:
    width, height, origin = grid_geometry(log, resolution_m)
    return Mapper(width, height, resolution_m, origin, log.rig, method=method, **params)


def build_map(log: RealLog, method: str, params: dict[str, float], sensors: Sequence[int],
              resolution_m: float = RESOLUTION_M, echoes_only: bool = False) -> Mapper:
    """A map from the readings of `sensors` only (indices into the rig);
    with `echoes_only`, their no-echo readings are left out too (as never
    made: the motion gate then measures from the last echo applied)."""
    m = blank_map(log, method, params, resolution_m)
    for f in log.frames:
        r = f.ranges_m
        idx = [k for k in sensors if not (echoes_only and r[k] >= log.rig.sensors[k].z_max_m)]
        if idx:
            m.update_subset(f.pose, idx, [r[k] for k in idx])
    return m


def side_sensors(rig: Rig) -> list[int]:
    """The perpendicular sonars: yaw +-90 degrees (within 1 degree)."""
    return [k for k, s in enumerate(rig.sensors)
            if abs(abs(math.remainder(s.yaw_rad, 2 * math.pi)) - math.pi / 2) < SIDE_TOLERANCE_RAD]


def side_wall_sensors(rig: Rig) -> list[int]:
    """side_sensors, or an ImportFailed if there is none: no side-wall test."""
    side = side_sensors(rig)
    if not side:
        raise ImportFailed(f"rig {rig.name!r} has no sensor at +-90 degrees: no side-wall test")
    return side


def judge_sigma_m(fm_params: dict[str, float]) -> float:
    """The judges' range noise: the forward mapper's sigma_m (its
    parameters as given, else the library default), for both methods."""
    return float(fm_params.get("sigma_m", default_params("fm")["sigma_m"]))


def loo_parts(log: RealLog, method: str, params: dict[str, float],
              sigma_m: float) -> list[dict[str, np.ndarray]]:
    """judge_sensor of each sensor k on the map of all others."""
    n = len(log.rig)
    parts = []
    for k in range(n):
        m = build_map(log, method, params, [j for j in range(n) if j != k])
        parts.append(judge_sensor(m, np.asarray(m.logits()).ravel(), log.frames, k, sigma_m,
                                  m.probability().ravel()))
    return parts


def leave_one_out(log: RealLog, method: str, params: dict[str, float],
                  sigma_m: float | None = None) -> dict[str, Any]:
    """Each sensor predicted from the map of all others (judge_sensor):
    the cone ray cast's absolute error (``mean_m``, ``median_m``, the
    first-measured headline), the beam model's mean log-likelihood and its
    first-echo median's error; per sensor and combined. `sigma_m` is the
    judges' (judge_sigma_m; default: the library's)."""
    return pooled(loo_parts(log, method, params, judge_sigma_m({}) if sigma_m is None else sigma_m))


BOOT_BLOCK_FRAMES = 25      # consecutive frames resampled together (readings are not independent)
BOOT_RESAMPLES = 2000


def paired(log: RealLog, a: Sequence[dict[str, np.ndarray]],
           b: Sequence[dict[str, np.ndarray]]) -> dict[str, Any]:
    """Method a minus method b per judge, on the same readings: the mean
    over frames of the per-frame mean difference, a 95 % moving-block
    bootstrap interval over frames (blocks of BOOT_BLOCK_FRAMES, seed 0),
    and the mean over frames that are no repeat of the previous frame's
    pose (a robot at rest repeats one reading many times)."""
    poses = np.array([f.pose for f in log.frames])
    moving = np.ones(len(poses), bool)
    moving[1:] = np.any(poses[1:] != poses[:-1], axis=1)
    n = len(poses)
    block = min(BOOT_BLOCK_FRAMES, n)      # a log shorter than a block is one block
    rng = np.random.default_rng(0)
    starts = rng.integers(0, n - block + 1, (BOOT_RESAMPLES, -(-n // block)))
    take = (starts[:, :, None] + np.arange(block)).reshape(BOOT_RESAMPLES, -1)[:, :n]
    out: dict[str, Any] = {"block_frames": block, "moving_frames": int(moving.sum())}
    for key in ("cast_err_m", "loglik", "model_err_m"):
        d = np.mean([x[key] - y[key] for x, y in zip(a, b)], axis=0)
        lo, hi = np.percentile(d[take].mean(axis=1), [2.5, 97.5])
        out[key] = {"mean": float(d.mean()), "ci95": [float(lo), float(hi)], "moving_mean": float(d[moving].mean())}
    return out


def blank_reference(log: RealLog, sigma_m: float) -> dict[str, Any]:
    """The judges on a map that holds nothing (every cell at the prior, logit
    0): what a map must beat to have told us anything."""
    probe = blank_map(log, "fm", {})
    flat = np.asarray(probe.logits()).ravel()
    return pooled([judge_sensor(probe, flat, log.frames, k, sigma_m) for k in range(len(log.rig))])


@dataclass
class SideWall:
    """The reference of the side-wall test, independent of the method."""

    side: list[int]
    others: list[int]
    points_rc: np.ndarray      # (n, 2) row, col of every side echo on the map
    interior: np.ndarray       # flat cell indices strictly inside the side beams
    arcs: np.ndarray           # bool (rows, cols): cells on an echo arc of the others
    shape: tuple[int, int]


def near(mask: np.ndarray, rc: np.ndarray) -> np.ndarray:
    """Per (row, col): is `mask` true at it or at one of its 8 neighbours."""
    padded = np.pad(mask, 1)
    return np.any([padded[rc[:, 0] + 1 + dr, rc[:, 1] + 1 + dc]
                   for dr in (-1, 0, 1) for dc in (-1, 0, 1)], axis=0)


def side_wall_reference(log: RealLog, probe: Mapper | None = None) -> SideWall:
    """Side echoes as world points (sensor pose + z along the beam axis),
    the side beams' interiors (cone cells with d < z - INTERIOR_MARGIN_M)
    and the others' echo arcs (|d - z| <= ARC_HALF_WIDTH_M). `probe` is
    any mapper on the evaluation grid (only its rasteriser is used; default
    a blank one)."""
    probe = blank_map(log, "fm", {}) if probe is None else probe
    side = side_wall_sensors(log.rig)
    others = [k for k in range(len(log.rig)) if k not in side]
    rows, cols = probe.shape
    points, interior = [], []
    arcs = np.zeros(rows * cols, bool)
    for f in log.frames:
        x, y, th = f.pose
        for k, z in enumerate(f.ranges_m):
            s = log.rig.sensors[k]
            if not z < s.z_max_m:
                continue
            cells, dist, _ = probe.cone_cells(f.pose, k)
            if k in side:
                sx = x + s.x_m * math.cos(th) - s.y_m * math.sin(th)
                sy = y + s.x_m * math.sin(th) + s.y_m * math.cos(th)
                rc = probe.world_to_cell(sx + z * math.cos(th + s.yaw_rad), sy + z * math.sin(th + s.yaw_rad))
                if rc is not None:
                    points.append(rc)
                interior.append(cells[dist < z - INTERIOR_MARGIN_M])
            else:
                arcs[cells[np.abs(dist - z) <= ARC_HALF_WIDTH_M]] = True
    pts = np.array(points, np.int64).reshape(-1, 2)
    inside = np.unique(np.concatenate(interior)) if interior else np.zeros(0, np.int64)
    return SideWall(side, others, pts, inside, arcs.reshape(rows, cols), (rows, cols))


def side_wall_scores(ref: SideWall, probability: np.ndarray) -> dict[str, Any]:
    """Wall recall: share of reference points with p > THRESHOLD at their
    cell or a neighbour (per point, and per distinct cell); free beam
    interiors: share of interior cells with p <= THRESHOLD."""
    occ = probability > THRESHOLD
    hit = near(occ, ref.points_rc)
    cells = np.unique(ref.points_rc, axis=0)
    return {"wall_recall": float(hit.mean()), "wall_recall_cells": float(near(occ, cells).mean()),
            "wall_recall_exact": float(occ[ref.points_rc[:, 0], ref.points_rc[:, 1]].mean()),
            "interior_free": float(1.0 - occ.ravel()[ref.interior].mean()),
            "points": int(len(ref.points_rc)), "cells": int(len(cells)),
            "interior_cells": int(ref.interior.size)}


def ceiling(ref: SideWall) -> dict[str, float]:
    """Share of reference points with an echo arc of the other sonars at
    their cell or a neighbour: what any map of those sonars could hold."""
    cells = np.unique(ref.points_rc, axis=0)
    return {"points": float(near(ref.arcs, ref.points_rc).mean()), "cells": float(near(ref.arcs, cells).mean())}


# The frontier (docs/evaluation.md, "Real logs"): the side-wall test for a
# grid over the settings that move recall, well past the tuned ones, and for
# random rig settings of the forward model (those also by leave-one-out, in
# the experiments' trade_off). A setting holds rig keys (every sensor of the
# log's rig), mapper keywords and echoes_only (1: no-echo readings left out).
FRONTIER_GRID: dict[str, dict[str, tuple[float, ...]]] = {
    "fm": {"falloff_per_m": (0.0, 0.5, 1.0, 1.5, 2.0), "p_miss": (0.1, 0.5, 0.8),
           "sigma_m": (0.12, 0.2), "echoes_only": (0, 1)},
    "ism": {"l_occ": (0.275, 0.6, 1.2), "l_free": (-0.32, -0.1, -0.03), "hit_width_m": (0.123, 0.25),
            "clear_on_no_echo": (0, 1), "no_echo_clear_m": (math.inf, 1.0), "free_max_m": (math.inf, 1.5)}}
FRONTIER_RANDOM = {"falloff_per_m": (0.5, 3.0), "p_miss": (0.05, 0.9), "p_max": (0.3, 1.0),
                   "sigma_phi_rad": (math.radians(2.0), math.radians(12.0)), "p_random": (0.0, 0.1),
                   "sigma_m": (0.08, 0.4)}
FRONTIER_SAMPLES = 200
RIG_KEYS = ("falloff_per_m", "p_miss", "p_max", "sigma_phi_rad", "p_random")


def grid_settings(grid: dict[str, dict[str, tuple[float, ...]]] = FRONTIER_GRID) -> list[tuple[str, dict[str, float]]]:
    """(method, setting) of every grid point, in the grid's order."""
    return [(m, dict(zip(axes, v))) for m, axes in grid.items() for v in itertools.product(*axes.values())]


def random_settings(samples: int = FRONTIER_SAMPLES, seed: int = 0) -> list[dict[str, float]]:
    """Forward-model settings drawn uniformly from FRONTIER_RANDOM, p_random
    cut so that p_miss + p_random < 1 (a rig sm_rig_check accepts)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(samples):
        d = {k: float(rng.uniform(lo, hi)) for k, (lo, hi) in FRONTIER_RANDOM.items()}
        d["p_random"] = min(d["p_random"], 0.99 - d["p_miss"])
        out.append(d)
    return out


def split_setting(setting: dict[str, float]) -> tuple[dict[str, float], dict[str, float], bool]:
    """A setting's rig changes, mapper keywords and echoes_only."""
    rig = {k: v for k, v in setting.items() if k in RIG_KEYS}
    kw = {k: v for k, v in setting.items() if k not in RIG_KEYS and k != "echoes_only"}
    return rig, kw, bool(setting.get("echoes_only", 0))


def frontier(log: RealLog, params: dict[str, dict[str, float]], ref: SideWall,
             settings: Sequence[tuple[str, dict[str, float]]] | None = None) -> list[dict[str, Any]]:
    """Side-wall recall and free interiors of the map without the side
    sonars for each (method, setting; default grid_settings()) over that
    method's `params`. The best of these is what was found, in-sample, not
    a bound, and none is adopted (RESULTS.md says why)."""
    rows = []
    for method, setting in grid_settings() if settings is None else settings:
        rig, kw, echoes_only = split_setting(setting)
        run = replace(log, rig=log.rig.with_sensors(**rig)) if rig else log
        m = build_map(run, method, {**params[method], **kw}, ref.others, echoes_only=echoes_only)
        sw = side_wall_scores(ref, m.probability())
        rows.append({"method": method, "setting": setting, "wall_recall": sw["wall_recall"],
                     "interior_free": sw["interior_free"]})
    return rows


def loo_front(rows: Sequence[dict[str, Any]], free_min: float = FREE_MIN) -> list[dict[str, Any]]:
    """The rows (wall_recall, interior_free, loo_mean_m) with interiors at
    least `free_min` free that no other such row matches on both recall and
    the cast's leave-one-out error and beats on one, by recall, highest
    first (of rows equal on both, the first)."""
    out: list[dict[str, Any]] = []
    for r in sorted((r for r in rows if r["interior_free"] >= free_min),
                    key=lambda r: (-r["wall_recall"], r["loo_mean_m"])):
        if all(r["loo_mean_m"] < o["loo_mean_m"] for o in out):
            out.append(r)
    return out


def picture(path: Path, log: RealLog, full: Mapper, six: Mapper, ref: SideWall) -> Path:
    """All-sensor map | map without the side sonars, its reference points
    green where the map holds them, red where not; the route in blue."""
    rows = full.shape[0]
    panels = []
    for m, mark in ((full, False), (six, True)):
        p = m.probability()
        img = np.repeat(to_pixels(p)[:, :, None], 3, axis=2)
        for f in log.frames:
            rc = m.world_to_cell(*f.pose[:2])
            if rc is not None:
                img[rows - 1 - rc[0], rc[1]] = (40, 80, 230)
        if mark:
            hit = near(p > THRESHOLD, ref.points_rc)
            img[rows - 1 - ref.points_rc[:, 0], ref.points_rc[:, 1]] = np.where(
                hit[:, None], np.array([20, 170, 40], np.uint8), np.array([230, 30, 30], np.uint8))
        panels.append(img)
    gap = np.full((rows, 2, 3), 255, np.uint8)
    big = np.kron(np.concatenate([panels[0], gap, panels[1]], axis=1), np.ones((SCALE, SCALE, 1), np.uint8))
    path.write_bytes(png_bytes(big))
    return path


def headline(log: RealLog, method: str, params: dict[str, float], ref: SideWall) -> dict[str, float]:
    """The scores the tuning reads: side-wall recall and free interiors of
    the map without the side sonars, and the leave-one-out error."""
    sw = side_wall_scores(ref, build_map(log, method, params, ref.others).probability())
    loo = leave_one_out(log, method, params)
    return {"wall_recall": sw["wall_recall"], "interior_free": sw["interior_free"],
            "loo_mean_m": loo["mean_m"], "loo_median_m": loo["median_m"]}


NOT_TUNED = "not a tuned.json (experiments/tuned.json is one)"


def _kind(node: Any) -> str:
    return {dict: "an object", list: "a list", str: "a string"}.get(type(node), f"a {type(node).__name__}")


def tuned_config(path: str | Path, doc: Any, method: str) -> dict[str, Any]:
    """tuning.<method>.config of a tuned.json's document, else an
    InputError naming the entry that is missing or not an object."""
    node, where = doc, "the file"
    for key in ("tuning", method, "config"):
        if not isinstance(node, dict):
            raise InputError(f"--params {path}: {NOT_TUNED}: {where} is {_kind(node)}, not an object")
        if key not in node:
            raise InputError(f"--params {path}: {NOT_TUNED}: {where} has no {key!r}")
        node, where = node[key], f"{'' if where == 'the file' else where + '.'}{key}"
    if not isinstance(node, dict):
        raise InputError(f"--params {path}: {NOT_TUNED}: {where} is {_kind(node)}, not an object")
    return node


def read_params_file(path: str | Path) -> Any:
    """The JSON document of a --params file; an InputError naming it if it
    cannot be read or is no JSON."""
    try:
        return json_load(Path(path).read_text())
    except OSError as exc:
        raise InputError(f"--params {path}: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise InputError(f"--params {path}: {NOT_TUNED}: not text") from None
    except ValueError as exc:
        raise InputError(f"--params {path}: not JSON: {exc}") from None


def load_params(path: str | None) -> dict[str, dict[str, float]]:
    """Mapper keywords per method: {} (library defaults), a JSON
    {"fm": {...}, "ism": {...}}, or the experiments' tuned.json."""
    if path is None:
        return {"fm": {}, "ism": {}}
    d = read_params_file(path)
    if not isinstance(d, dict):
        raise InputError(f"--params {path}: the file is {_kind(d)}; give "
                         '{"fm": {...}, "ism": {...}} or a tuned.json')
    if "tuning" in d:
        given = {m: tuned_config(path, d, m).get("params", {}) for m in ("fm", "ism")}
    else:
        unknown = [k for k in d if k not in ("fm", "ism")]
        if unknown:
            raise InputError(f"--params {path}: unknown entry {unknown[0]!r}; give "
                             '{"fm": {...}, "ism": {...}} or a tuned.json')
        given = {m: d.get(m, {}) for m in ("fm", "ism")}
    for m, v in given.items():
        if not isinstance(v, dict):
            raise InputError(f"--params {path}: the {m} parameters are {_kind(v)}, not an object")
    out = {m: dict(v) for m, v in given.items()}
    check_params(path, out)
    return out


def check_params(path: str | Path, params: dict[str, dict[str, Any]]) -> None:
    """Every method's parameters of a --params file are the mapper's, with
    numbers the library takes; else an InputError naming the file and the
    first that is not."""
    for m, by_name in params.items():
        for key, value in by_name.items():
            if key not in PARAMS or isinstance(value, bool) or not isinstance(value, (int, float)):
                raise InputError(f"--params {path}: {m}.{key} = {value!r}: not a mapper "
                                 f"parameter with a number (known: {', '.join(PARAMS)})")
        check_mapper_params(m, by_name, f"--params {path}: {m}")


def evaluate(log: RealLog, params: dict[str, dict[str, float]], out: Path | None = None,
             tag: str = "", ref: SideWall | None = None) -> dict[str, Any]:
    """Every score of both methods; with `out`, the pictures too
    (reallog_{tag}{method}.png). `ref`: the log's side_wall_reference, if
    the caller has it already."""
    t0 = time.monotonic()
    n = len(log.rig)
    ref = ref or side_wall_reference(log)
    result: dict[str, Any] = {
        "log": log.name, "frames": len(log.frames), "rig": log.rig.name, "sensors": n,
        "side_sensors": ref.side, "resolution_m": RESOLUTION_M, "threshold": THRESHOLD,
        "interior_margin_m": INTERIOR_MARGIN_M, "arc_half_width_m": ARC_HALF_WIDTH_M,
        "yaws_deg": [round(math.degrees(x.yaw_rad), 2) for x in log.rig.sensors],
        "ceiling": ceiling(ref), "methods": {}}
    sigma = judge_sigma_m(params["fm"])
    result["judge"] = {"sigma_m": sigma, "sensors": [
        {k: getattr(x, k) for k in ("p_max", "sigma_phi_rad", "falloff_per_m", "p_miss", "p_random")}
        for x in log.rig.sensors]}
    result["blank"] = blank_reference(log, sigma)
    parts = {}
    for method in ("fm", "ism"):
        full = build_map(log, method, params[method], range(n))
        six = build_map(log, method, params[method], ref.others)
        parts[method] = loo_parts(log, method, params[method], sigma)
        result["methods"][method] = {"params": full.params, "leave_one_out": pooled(parts[method]),
                                     "side_wall": side_wall_scores(ref, six.probability())}
        if out is not None:
            picture(out / f"reallog_{tag}{method}.png", log, full, six, ref)
    result["fm_minus_ism"] = paired(log, parts["fm"], parts["ism"])
    result["elapsed_s"] = time.monotonic() - t0
    return result


def calibrated(log: RealLog, params: dict[str, dict[str, float]],
               out: Path | None = None) -> dict[str, Any]:
    """evaluate() on the rig ``sonarbridge calibrate`` fits to this same log
    (in-sample: fitted and scored on one log), the forward model mapping
    with its fitted sigma_m, as ``--replay LOG --rig CALIBRATED.toml``
    would; the judges take the calibrated rig and sigma_m as well.
    Pictures as reallog_cal_{method}.png."""
    fit = calibrate(list(log.frames), log.rig, report=lambda _line: None)
    rig = fit.model.rig(log.rig)
    r = evaluate(RealLog(log.name, log.frames, rig),
                 {"fm": {**params["fm"], "sigma_m": fit.model.sigma_m}, "ism": params["ism"]}, out, "cal_")
    r["calibration"] = {"held_out_loglik": fit.log_likelihood, "history": list(fit.history),
                        "sigma_m": fit.model.sigma_m, "sensors": [asdict(s) for s in fit.model.sensors]}
    return r


def summary_lines(r: dict[str, Any]) -> list[str]:
    c = r["ceiling"]
    lines = [f"{r['log']}: {r['frames']} frames, rig {r['rig']}, side sonars {r['side_sensors']}; "
             f"evidence ceiling {100 * c['points']:.0f} % of side echoes ({100 * c['cells']:.0f} % of their cells)"]
    for m, s in r["methods"].items():
        loo, sw = s["leave_one_out"], s["side_wall"]
        lines.append(f"  {m}: leave-one-out cast |error| mean {loo['mean_m']:.2f} m, median {loo['median_m']:.2f} m "
                     f"(echoes only {loo['echo_mean_m']:.2f} m); beam-model log-likelihood "
                     f"{loo['loglik']:.3f} nats/reading, first-echo median |error| mean "
                     f"{loo['model_mean_m']:.2f} m, median {loo['model_median_m']:.2f} m; wall recall "
                     f"{100 * sw['wall_recall']:.0f} % ({100 * sw['wall_recall_cells']:.0f} % of cells), "
                     f"beam interiors free {100 * sw['interior_free']:.1f} %")
    if "blank" in r:
        b = r["blank"]
        lines.append(f"  blank map (reference): log-likelihood {b['loglik']:.3f} nats/reading, first-echo median "
                     f"|error| mean {b['model_mean_m']:.2f} m, cast mean {b['mean_m']:.2f} m")
    return lines


def load_inputs(args: argparse.Namespace,
                warn: Callable[[str], None] | None = None) -> tuple[RealLog, dict[str, dict[str, float]]]:
    """--real-log DIR [--rig RIG] [--params P.json]: the log and the
    parameters, each checked (one-line errors) before anything is written.
    An explicit --rig's [model] (a calibrated sigma_m) goes over --params,
    key by key, as ``--replay LOG --rig RIG`` maps with it."""
    log, params = load_real_log(args.real_log, args.rig, warn), load_params(args.params)
    if args.rig:
        params = {m: {**p, **rig_model(log.rig, m, f"--rig {args.rig}")} for m, p in params.items()}
    check_mappable(log, params, f"--real-log {args.real_log}")
    return log, params


def check_mappable(log: RealLog, params: dict[str, dict[str, float]], where: str) -> None:
    """An InputError starting with `where` if the log's grid is beyond
    MAX_CELLS (odometry in a global frame, say) or its robot too still
    (MIN_POSES) for either method's motion gate; before any map."""
    width, height, origin = grid_geometry(log, RESOLUTION_M)
    why = too_large(width, height, RESOLUTION_M, MAX_CELLS)
    if why is not None:
        raise InputError(f"{where}: around the route {why}, for its picture (odometry in a global frame?)")
    grid = {"width": width, "height": height, "resolution": RESOLUTION_M, "origin": origin}
    for p in params.values():
        still = too_still(log.rig, grid, p, [(f.pose, f.ranges_m) for f in log.frames], MIN_POSES)
        if still is not None:
            raise InputError(f"{where}: {still}: nothing to score; give a log of the robot driving")


def side_wall_inputs(folder: str, params: str | Path) -> tuple[RealLog, dict[str, dict[str, float]], SideWall]:
    """A real log on its own rig, the mapper parameters per method of a
    `params` file (load_params) and its side-wall reference: what the
    corridor scripts of experiments/ start from. InputError and the like
    (USER_ERRORS) for the user."""
    log = load_real_log(folder, None)
    return log, load_params(str(params)), side_wall_reference(log)


def score(log: RealLog, params: dict[str, dict[str, float]], out: Path) -> None:
    """Writes reallog.json and reallog_{fm,ism}.png to `out` (a folder)."""
    result = evaluate(log, params, out)
    (out / "reallog.json").write_text(json_text(result))
    print("\n".join(summary_lines(result)))
    print(f"sonarbridge.experiments: real log scored in {result['elapsed_s']:.1f} s; wrote {out}/reallog.json, "
          f"reallog_fm.png, reallog_ism.png")
