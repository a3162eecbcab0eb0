"""Mapper.update from Python against the same frames in C: the cost of the
cffi layer per frame. Runs build/bench for the forward model at z_max 3 m
(which also dumps its frames) and replays those frames through two maps in
this process, frame by frame in turn: one by sonarbridge.Mapper.update with
plain lists, one by a bare call of sm_mapper_update on ready C arrays (the
same compiled library, so the ratio of the two is the Python layer alone,
whatever the machine's noise). Prints one JSON line with the medians and
ratios (target: Python <= 1.3x C).

    .venv/bin/python bench/python_overhead.py [--frames N]   (make bench-py)
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import sonarbridge as sb
from sonarbridge._sonarmap import ffi, lib

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "build" / "bench"
CASE, WARMUP, SENSORS = "fm_z3", 200, 12


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=2000)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        dump = Path(tmp) / "frames.f32"
        run = subprocess.run([str(BENCH), "--case", CASE, "--warmup", str(WARMUP),
                              "--frames", str(args.frames), "--dump", str(dump)],
                             check=True, capture_output=True, text=True)
        c_case = json.loads(run.stdout.splitlines()[0])
        frames = np.fromfile(dump, dtype=np.float32).reshape(-1, 3 + SENSORS)
    # The C bench's map (70 m x 70 m at 0.1 m, paper12, defaults) and its
    # frames, warm-up untimed, so both time the same map states.
    py = sb.Mapper(width=70.0, height=70.0, resolution=0.1, rig=sb.Rig.paper12(), method="fm")
    bare = sb.Mapper(width=70.0, height=70.0, resolution=0.1, rig=sb.Rig.paper12(), method="fm")
    poses = [tuple(float(v) for v in f[:3]) for f in frames]
    ranges = [f[3:].tolist() for f in frames]   # plain lists: what a user passes
    c_poses = [ffi.new("sm_pose *", {"x_m": p[0], "y_m": p[1], "theta_rad": p[2]}) for p in poses]
    c_ranges = [ffi.new("float[]", z) for z in ranges]
    t_py, t_bare = np.empty(len(frames) - WARMUP), np.empty(len(frames) - WARMUP)
    for k in range(len(frames)):
        t0 = time.perf_counter()
        py.update(poses[k], ranges[k])
        t1 = time.perf_counter()
        rc = lib.sm_mapper_update(bare._m, c_poses[k], c_ranges[k], SENSORS)
        t2 = time.perf_counter()
        assert rc == lib.SM_OK
        if k >= WARMUP:
            t_py[k - WARMUP], t_bare[k - WARMUP] = t1 - t0, t2 - t1
    assert np.array_equal(py.logits(), bare.logits())
    py_us, bare_us = float(np.median(t_py)) * 1e6, float(np.median(t_bare)) * 1e6
    out = {"case": CASE, "frames": len(t_py), "python_median_us": round(py_us, 1),
           "c_in_process_median_us": round(bare_us, 1),
           "c_bench_median_us": c_case["median_us"],
           "python_over_c": round(py_us / bare_us, 3),
           "python_over_c_bench": round(py_us / c_case["median_us"], 3)}
    print(json.dumps(out))
    verdict = "met" if out["python_over_c"] <= 1.3 else "NOT met"
    print(f"Python / C in process = {out['python_over_c']:.3f} (target <= 1.3: {verdict});"
          f" Python / build/bench = {out['python_over_c_bench']:.3f}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
