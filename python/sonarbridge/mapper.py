"""The mapper: a thin layer over ``sm_mapper`` with numpy buffers."""
from __future__ import annotations

import argparse
import math
import numbers
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from ._sonarmap import ffi, lib
from .errors import BadPoseError, BadReadingError, InputError, ParameterError, SensorCountError, check, positive_float
from .rig import Rig

METHODS = {"fm": lib.SM_METHOD_FM, "ism": lib.SM_METHOD_ISM}
# The logits alone take 4 bytes a cell, saving as much again: a map this
# large is refused (by every command line) as a typo in a resolution or
# odometry in another frame, not allocated.
MAX_MAP_CELLS = 100_000_000


def too_large(width_m: float, height_m: float, resolution_m: float, cells_max: float = MAX_MAP_CELLS,
              hint: str = "") -> str | None:
    """Why a width_m x height_m grid at resolution_m cannot be made (more
    than cells_max cells, then `hint` says what to give instead; or no
    cell), else None; floats first, so 1e308 m says so instead of overflowing."""
    cells = (width_m / resolution_m) * (height_m / resolution_m)
    if not cells <= cells_max:
        return (f"a {width_m:g} m x {height_m:g} m map at {resolution_m:g} m is {cells:.3g} cells "
                f"({cells * 4 / 2**30:.3g} GiB); the limit is {cells_max:.0e}" + (f": {hint}" if hint else ""))
    if round(width_m / resolution_m) < 1 or round(height_m / resolution_m) < 1:
        return f"a {width_m:g} m x {height_m:g} m map at {resolution_m:g} m has no cell"
    return None


def route_extent(xy_m: np.ndarray, rig: Rig, resolution_m: float) -> tuple[float, float, tuple[float, float]]:
    """(width_m, height_m, origin) of a grid holding every cone from the
    robot positions xy_m (N x 2): their box grown by the farthest reach of
    a sensor (mount + z_max) and two cells, on whole cells of resolution_m."""
    xy = np.asarray(xy_m, np.float64).reshape(-1, 2)
    reach = max(math.hypot(s.x_m, s.y_m) + s.z_max_m for s in rig.sensors) + 2 * resolution_m
    lo = np.floor((xy.min(axis=0) - reach) / resolution_m) * resolution_m
    hi = np.ceil((xy.max(axis=0) + reach) / resolution_m) * resolution_m
    return float(hi[0] - lo[0]), float(hi[1] - lo[1]), (float(lo[0]), float(lo[1]))

# Python keyword -> (sub-struct, C field). Names say their units.
PARAMS: dict[str, tuple[str | None, str]] = {
    "prior_logit": (None, "prior_logit"),
    "min_travel_m": (None, "min_travel_m"),
    "min_turn_rad": (None, "min_turn_rad"),
    "sigma_m": ("fm", "sigma_m"),
    "learning_rate": ("fm", "learning_rate"),
    "grad_max": ("fm", "grad_max"),
    "logit_max": ("fm", "logit_max"),
    "failure_vs_evidence": ("fm", "failure_vs_evidence"),
    "shadow_logit": ("fm", "shadow_logit"),
    "shadow_free_logit": ("fm", "shadow_free_logit"),
    "l_occ": ("ism", "l_occ"),
    "l_free": ("ism", "l_free"),
    "hit_width_m": ("ism", "hit_width_m"),
    "ism_logit_min": ("ism", "logit_min"),
    "ism_logit_max": ("ism", "logit_max"),
    "clear_on_no_echo": ("ism", "clear_on_no_echo"),
    "no_echo_clear_m": ("ism", "no_echo_clear_m"),
    "free_max_m": ("ism", "free_max_m"),
}


_INT_FIELDS = ("clear_on_no_echo", "failure_vs_evidence")


def default_params(method: str = "fm") -> dict[str, float]:
    """The library's defaults for a method, as Mapper keywords."""
    c = _c_params(method, {})
    return {k: _get(c, k) for k in PARAMS}


def _get(c: Any, key: str) -> float:
    sub, field = PARAMS[key]
    v = getattr(getattr(c, sub) if sub else c, field)
    # float32 fields read back as their shortest decimal (0.05, not 0.0500000007).
    return int(v) if field in _INT_FIELDS else float(f"{v:.7g}")


def _c_params(method: str, params: dict[str, float]) -> Any:
    """A checked sm_params."""
    if method not in METHODS:
        raise ParameterError(lib.SM_ERR_METHOD, f"method must be one of {sorted(METHODS)}, not {method!r}")
    c = ffi.new("sm_params *")
    check(lib.sm_params_default(c, METHODS[method]))
    for key, value in params.items():
        if key not in PARAMS:
            raise TypeError(f"unknown mapper parameter {key!r}; known: {', '.join(PARAMS)}")
        sub, field = PARAMS[key]
        setattr(getattr(c, sub) if sub else c, field, _c_value(key, field, value))
    status = lib.sm_params_check(c)
    if status < 0:
        check(status, _params_culprit(method, params))
    return c


def _c_value(key: str, field: str, value: Any) -> Any:
    """A parameter as its C field takes it: a number, and for the integer
    fields a whole one in int32 (1.0 from a TOML table or JSON file is 1).
    Anything else is a ParameterError naming it, not cffi's TypeError."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(lib.SM_ERR_PARAM, f"mapper parameter {key} = {value!r}: not a number")
    if field not in _INT_FIELDS:
        return value
    if not (math.isfinite(value) and value == int(value) and -2**31 <= value < 2**31):
        raise ParameterError(lib.SM_ERR_PARAM, f"mapper parameter {key} = {value!r}: not a whole number within int32")
    return int(value)


def _params_culprit(method: str, params: dict[str, float]) -> str:
    """Which of the given parameters the library refuses: each is tried
    alone on the defaults (the library says only that one is wrong)."""
    bad = []
    for key, value in params.items():
        alone = ffi.new("sm_params *")
        lib.sm_params_default(alone, METHODS[method])
        sub, field = PARAMS[key]
        setattr(getattr(alone, sub) if sub else alone, field, _c_value(key, field, value))
        if lib.sm_params_check(alone) < 0:
            bad.append(f"{key} = {value!r}")
    if bad:
        return f"mapper parameter {', '.join(bad)} (ranges: sonarmap.h, sm_params)"
    given = ", ".join(f"{k} = {v!r}" for k, v in params.items())
    return f"mapper parameters {given} do not go together (ranges: sonarmap.h, sm_params)"


@dataclass(frozen=True)
class MapperStats:
    """Counters of ``sm_stats``."""

    frames: int
    rejected: int
    readings: int
    no_echo: int
    short_reads: int
    underflow: int
    empty_cones: int
    stationary: int


class Mapper:
    """An occupancy grid mapped from sonar frames by libsonarmap.

    ``width`` and ``height`` are metres; the grid has round(width /
    resolution) columns. ``method`` is "fm" (forward model, gradient
    ascent) or "ism" (inverse model baseline); keyword parameters override
    the library defaults (see ``default_params``).
    """

    def __init__(self, width: float, height: float, resolution: float = 0.1,
                 origin: tuple[float, float] = (0.0, 0.0), rig: Rig | None = None,
                 method: str = "fm", **params: float) -> None:
        self.rig = rig if rig is not None else Rig.paper12()
        self.method = method
        try:    # numbers only, each a float (10**400 overflows one)
            if not all(isinstance(v, numbers.Real) and not isinstance(v, bool)
                       for v in (width, height, resolution, *origin)):
                raise TypeError
            width, height = float(width), float(height)
            self.resolution = float(resolution)
            self.origin = (float(origin[0]), float(origin[1]))
        except (TypeError, ValueError, OverflowError, IndexError):
            raise ParameterError(lib.SM_ERR_GRID, f"map {width!r} x {height!r} m from {origin!r} at "
                                 f"{resolution!r} m: want finite numbers") from None
        if not (self.resolution > 0 and math.isfinite(self.resolution)):
            raise ParameterError(lib.SM_ERR_GRID, f"resolution {resolution!r}")
        if not all(math.isfinite(v) and v > 0 for v in (width, height)):
            raise ParameterError(lib.SM_ERR_GRID, f"map {width!r} x {height!r} m: want two finite sizes > 0")
        why = too_large(width, height, self.resolution)   # refused before numpy allocates
        if why is not None:
            raise ParameterError(lib.SM_ERR_GRID, why)
        cols, rows = round(width / self.resolution), round(height / self.resolution)
        self._cells = np.zeros((rows, cols), dtype=np.float32)
        self._ws = ffi.new("sm_workspace *")
        self._cone_ws: Any = None
        self._c_params = _c_params(method, params)
        self._c_rig = self.rig.to_c()
        self._m = ffi.new("sm_mapper *")
        self._pose = ffi.new("sm_pose *")
        self._ranges = np.zeros(len(self.rig), dtype=np.float32)
        self._ranges_c = ffi.from_buffer("float[]", self._ranges, require_writable=True)
        bad = ffi.new("int32_t *")
        if lib.sm_rig_check(self._c_rig, self.resolution, bad) < 0:
            self.rig.check(self.resolution)  # raises with the sensor named
        grid = ffi.new("sm_grid_config *", {
            "cells": ffi.from_buffer("float[]", self._cells, require_writable=True),
            "n_cells": self._cells.size, "width": cols, "height": rows,
            "resolution_m": self.resolution, "origin_x_m": self.origin[0],
            "origin_y_m": self.origin[1]})
        check(lib.sm_mapper_init(self._m, grid, self._c_rig, self._c_params, self._ws),
              f"a {width:g} m x {height:g} m map from ({self.origin[0]:g}, {self.origin[1]:g}) at "
              f"{self.resolution:g} m")

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, cols) of the grid."""
        return self._cells.shape  # type: ignore[return-value]

    @property
    def params(self) -> dict[str, float]:
        return {k: _get(self._c_params, k) for k in PARAMS}

    def update(self, pose: Sequence[float], ranges: Sequence[float] | np.ndarray) -> None:
        """Applies one frame: pose (x_m, y_m, theta_rad) and one range per
        sensor in metres (inf or >= z_max: no echo), rounded to float32 as
        the core takes them. Raises a SonarmapError subclass, leaving the
        map untouched, on bad input."""
        _pose_in(self._pose, pose)
        if _ranges_into(self._ranges, self._ranges_c, ranges):
            check(lib.sm_mapper_update(self._m, self._pose, self._ranges_c, self._ranges.size))
            return
        arr = _ranges_in(ranges)    # another count (the core says so), or not numbers
        check(lib.sm_mapper_update(self._m, self._pose, ffi.from_buffer("float[]", arr), arr.size))

    def update_subset(self, pose: Sequence[float], sensors: Sequence[int],
                      ranges: Sequence[float]) -> None:
        """Applies the readings of some sensors only (index into the rig).
        Raises as update; an index that is no integer in the rig, or a
        count unlike the ranges', is a SensorCountError."""
        _pose_in(self._pose, pose)
        arr = _ranges_in(ranges)
        raw = np.asarray(sensors)
        if raw.ndim != 1 or raw.size != arr.size:
            raise SensorCountError(lib.SM_ERR_SENSOR_COUNT, "one range per sensor index")
        if raw.size and raw.dtype.kind not in "iu":
            raise SensorCountError(lib.SM_ERR_SENSOR_COUNT, "sensor indices must be integers")
        # Outside the rig as -1, which the core refuses (and counts); a plain
        # int32 cast would wrap 2**32 + 1 to sensor 1.
        idx = np.where((raw < 0) | (raw >= len(self.rig)), -1, raw).astype(np.int32)
        check(lib.sm_mapper_update_subset(self._m, self._pose, ffi.from_buffer("int32_t[]", idx),
                                          ffi.from_buffer("float[]", arr), idx.size))

    def cone_cells(self, pose: Sequence[float], sensor: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The cone of rig sensor ``sensor`` with the robot at ``pose`` out
        to z_max (``sm_cone_rasterize``; an update rasterises only as far
        as its reading can move a cell): flat cell indices into the
        (rows, cols) grid, distances in metres and the rig's p_hit of each
        cell, nearest first. New arrays."""
        cells, dist, _, p_hit = self.cone_geometry(pose, sensor)
        return cells, dist, p_hit

    def cone_geometry(self, pose: Sequence[float],
                      sensor: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """As cone_cells, with each cell's |bearing| off the beam axis
        (radians) before p_hit: (cells, dist_m, bearing_rad, p_hit)."""
        _pose_in(self._pose, pose)
        if not 0 <= sensor < len(self.rig):
            raise IndexError(f"sensor {sensor} of a {len(self.rig)}-sensor rig")
        sp = ffi.new("sm_pose *")
        check(lib.sm_sensor_world_pose(ffi.addressof(self._c_rig.sensor, sensor), self._pose, sp))
        if self._cone_ws is None:  # its own scratch: the mapper's holds the last update
            self._cone_ws = ffi.new("sm_workspace *")
        cone_ws = self._cone_ws
        n = check(lib.sm_cone_rasterize(ffi.addressof(self._m, "grid"),
                                        ffi.addressof(self._c_rig.sensor, sensor), sp, cone_ws))
        cone = ffi.new("sm_cone *")
        lib.sm_workspace_cone(cone_ws, cone)
        return (np.frombuffer(ffi.buffer(cone.cell, 4 * n), np.int32).copy(),
                np.frombuffer(ffi.buffer(cone.dist_m, 4 * n), np.float32).copy(),
                np.frombuffer(ffi.buffer(cone.bearing_rad, 4 * n), np.float32).copy(),
                np.frombuffer(ffi.buffer(cone.p_hit, 4 * n), np.float32).copy())

    def logits(self) -> np.ndarray:
        """The grid's logits, (rows, cols), row 0 at the lowest y. A
        zero-copy, read-only view of the C buffer: it follows later updates
        and stays valid as long as you hold it."""
        view = self._cells.view()
        view.flags.writeable = False
        return view

    def probability(self) -> np.ndarray:
        """Occupancy probabilities, float32 (rows, cols), row 0 at the
        lowest y. A new array (sigmoid of the logits), not a view."""
        out = np.empty_like(self._cells)
        check(lib.sm_grid_probability(ffi.addressof(self._m, "grid"),
                                      ffi.from_buffer("float[]", out, require_writable=True), out.size))
        return out

    def reset(self) -> None:
        """Every cell back to the prior."""
        check(lib.sm_grid_fill(ffi.addressof(self._m, "grid"), self._c_params.prior_logit))

    @property
    def stats(self) -> MapperStats:
        s = self._m.stats
        return MapperStats(s.frames, s.rejected, s.readings, s.no_echo, s.short_reads,
                           s.underflow, s.empty_cones, s.stationary)

    def world_to_cell(self, x_m: float, y_m: float) -> tuple[int, int] | None:
        """(row, col) of the cell holding a world point, or None off the map."""
        col, row = ffi.new("int32_t *"), ffi.new("int32_t *")
        if lib.sm_grid_world_to_cell(ffi.addressof(self._m, "grid"), x_m, y_m, col, row) < 0:
            return None
        return row[0], col[0]

    def save(self, path: str | Path, occupied_thresh: float = 0.7,
             free_thresh: float = 0.3) -> list[Path]:
        """Writes a ROS map_server pair (PGM + YAML) and a PNG beside it,
        each atomically. Returns the paths written."""
        from .mapio import save_map
        return save_map(path, self.probability(), self.resolution, self.origin,
                        occupied_thresh=occupied_thresh, free_thresh=free_thresh)


def _pose_in(out: Any, pose: Sequence[float]) -> None:
    """pose (x_m, y_m, theta_rad) into a C sm_pose, or BadPoseError."""
    try:
        out.x_m, out.y_m, out.theta_rad = (float(v) for v in pose)
    except (TypeError, ValueError, OverflowError):
        raise BadPoseError(lib.SM_ERR_POSE, f"pose {pose!r} is not three numbers") from None


def _ranges_into(out: np.ndarray, out_c: Any, ranges: Sequence[float] | np.ndarray) -> bool:
    """Copies as many ranges as `out` holds into it as float32, rounded as
    C rounds a double to a float (beyond float32: +inf; below its least
    subnormal: 0, so -1e-50 is a zero range). False, `out` then unspecified,
    when the count differs or a value is no number."""
    try:
        if len(ranges) != out.size:
            return False
        if isinstance(ranges, np.ndarray):
            if ranges.dtype == out.dtype:
                out[:] = ranges
            else:
                with np.errstate(over="ignore"):
                    out[:] = ranges
        else:
            out_c[0:out.size] = ranges   # cffi: a C cast per value, no warning
    except (TypeError, ValueError, OverflowError):
        return False
    return True


def _ranges_in(ranges: Sequence[float] | np.ndarray) -> np.ndarray:
    """Ranges of any count as float32 for the core, which judges the count;
    BadReadingError if they are no numbers."""
    try:
        wide = np.asarray(ranges, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise BadReadingError(lib.SM_ERR_READING, "ranges must be numbers") from None
    if wide.ndim != 1:
        raise SensorCountError(lib.SM_ERR_SENSOR_COUNT, "ranges must be one number per sensor")
    with np.errstate(over="ignore"):      # beyond float32: +inf, a no-echo
        return np.ascontiguousarray(wide, dtype=np.float32)


def _cone_call(fn: Any, logits: Any, p_hit: Any, dist_m: Any, z: float, z_max: float,
               sigma: float) -> tuple[float, np.ndarray]:
    a = np.ascontiguousarray(logits, dtype=np.float32)
    p = np.ascontiguousarray(p_hit, dtype=np.float32)
    d = np.ascontiguousarray(dist_m, dtype=np.float32)
    if not (a.ndim == p.ndim == d.ndim == 1 and a.size == p.size == d.size):
        raise ValueError("logits, p_hit and dist_m must be 1-D and of one length")
    out = np.empty_like(a)
    scalar = ffi.new("float *")
    check(fn(ffi.from_buffer("float[]", a), ffi.from_buffer("float[]", p),
             ffi.from_buffer("float[]", d), a.size, z, z_max, sigma,
             ffi.from_buffer("float[]", out, require_writable=True), scalar))
    return float(scalar[0]), out


def cone_gradient(logits: Any, p_hit: Any, dist_m: Any, z: float, z_max: float = 3.0,
                  sigma: float = 0.05) -> tuple[float, np.ndarray]:
    """Likelihood P(z | cone) and dP/da for one cone given in beam order
    (``sm_fm_cone_gradient``). Inputs become float32; returns (P, grad)."""
    return _cone_call(lib.sm_fm_cone_gradient, logits, p_hit, dist_m, z, z_max, sigma)


def cone_ratio(logits: Any, p_hit: Any, dist_m: Any, z: float, z_max: float = 3.0,
               sigma: float = 0.05) -> tuple[float, np.ndarray]:
    """log P and (1/P) dP/da for one cone, safe where P underflows float32
    (``sm_fm_cone_ratio``); returns (log P, ratio)."""
    return _cone_call(lib.sm_fm_cone_ratio, logits, p_hit, dist_m, z, z_max, sigma)


def cone_mixture(logits: Any, p_hit: Any, dist_m: Any, z: float, z_min: float = 0.1,
                 z_max: float = 3.0, sigma: float = 0.05, p_miss: float = 0.0,
                 p_random: float = 0.0) -> tuple[float, np.ndarray]:
    """log P' and d log P'/da for one cone under a sensor's failure mixture
    P' = c + (1 - p_miss - p_random) P (``sm_fm_cone_mixture``); returns
    (log P', ratio). The defaults are the paper's bare model (no failure
    terms, sigma 0.05 m), not the mapper's (default_params, Rig)."""
    sensor = ffi.new("sm_sensor *")
    sensor.z_min_m, sensor.z_max_m, sensor.p_miss, sensor.p_random = z_min, z_max, p_miss, p_random

    def call(a: Any, p: Any, d: Any, n: int, z_: float, _z_max: float, sigma_: float,
             out: Any, scalar: Any) -> int:
        return lib.sm_fm_cone_mixture(a, p, d, n, z_, sensor, sigma_, out, scalar)
    return _cone_call(call, logits, p_hit, dist_m, z, z_max, sigma)


# ---- checks the command lines share --------------------------------------------

def check_params(method: str, params: dict[str, Any], where: str) -> None:
    """An InputError starting with `where` (a file, an option) and naming
    the parameter the library refuses (_params_culprit), unless `params`
    are mapper keywords a `method` mapper takes; before any map is made."""
    try:
        _c_params(method, params)
    except (ParameterError, TypeError) as exc:
        raise InputError(f"{where}: {exc}") from None


def rig_model(rig: Rig, method: str, where: str) -> dict[str, float]:
    """A rig file's [model] (e.g. a calibrated sigma_m), checked whole as
    mapper keywords of `method`: the keys a `method` mapper reads (its own
    and the shared ones; an ism mapper has no use for sigma_m), which a
    command given the rig maps with over its other parameters, key by key.
    `where`: how the user named the rig (--rig FILE)."""
    check_params(method, rig.model, f"{where} [model]")
    return {k: v for k, v in rig.model.items() if PARAMS[k][0] in (None, method)}


GATE_KEYS = ("min_travel_m", "min_turn_rad")   # the motion gate's mapper keywords


def gated_poses(probe: Mapper, frames: Iterable[tuple[Sequence[float], Sequence[float]]]) -> int:
    """How many (pose, ranges) of `frames` the motion gate of `probe` (a
    fresh mapper, either method: the gate is the same) takes readings from:
    the viewpoints a map of them rests on."""
    for pose, ranges in frames:
        probe.update(pose, ranges)
    return round(probe.stats.readings / len(probe.rig))


def too_still(rig: Rig, grid: Mapping[str, Any], params: Mapping[str, float],
              frames: Sequence[tuple[Sequence[float], Sequence[float]]], need: int) -> str | None:
    """Why a log is no log of a robot driving (fewer than `need` gated_poses),
    or None: from one viewpoint a map holds what it was told and nothing
    it can be judged on (calibrate, --real-log). `grid`: Mapper's width,
    height, resolution and origin; `params`: either method's mapper
    keywords, of which the probe takes the motion gate's (GATE_KEYS).
    Probed with the inverse model: the gate is the same, the update 4x
    cheaper (and a forward model's prior may lie outside its range)."""
    probe = Mapper(**grid, rig=rig, method="ism", **{k: v for k, v in params.items() if k in GATE_KEYS})
    poses = gated_poses(probe, frames)
    if poses >= need:
        return None
    p = probe.params
    return (f"the robot hardly moves: of {len(frames)} frames the mapper's motion gate "
            f"({p['min_travel_m']:g} m or {p['min_turn_rad']:g} rad) takes readings from "
            f"{poses} pose{'s' * (poses != 1)}, fewer than {need}")


def resolution_problem(resolution_m: float) -> str | None:
    """Why the library takes no grid at this cell side (outside
    SM_RESOLUTION_MIN_M..SM_RESOLUTION_MAX_M, compared as the float32 it
    gets; NaN), else None."""
    r32 = float(np.float32(resolution_m)) if math.isfinite(resolution_m) else resolution_m
    if lib.SM_RESOLUTION_MIN_M <= r32 <= lib.SM_RESOLUTION_MAX_M:
        return None
    return (f"{resolution_m:g} m is outside the library's {lib.SM_RESOLUTION_MIN_M:.3g}.."
            f"{lib.SM_RESOLUTION_MAX_M:g} m")


def resolution_arg(text: str) -> float:
    """An argparse type: a cell side the library takes, refused before
    any input is read."""
    value = positive_float(text)
    why = resolution_problem(value)
    if why is not None:
        raise argparse.ArgumentTypeError(why)
    return value
