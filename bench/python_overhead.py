"""Mapper.update from Python against the same frames in C: the cost of the
cffi layer per frame. Runs build/bench for the forward model at z_max 3 m
(which also dumps its frames), replays those frames through
sonarbridge.Mapper, and prints one JSON line with both medians and their
ratio (target: Python <= 1.3x C).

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
    m = sb.Mapper(width=70.0, height=70.0, resolution=0.1, rig=sb.Rig.paper12(), method="fm")
    poses = [tuple(float(v) for v in f[:3]) for f in frames]
    ranges = [f[3:].tolist() for f in frames]   # plain lists: what a user passes
    for k in range(WARMUP):
        m.update(poses[k], ranges[k])
    times = np.empty(len(frames) - WARMUP)
    for k in range(WARMUP, len(frames)):
        t0 = time.perf_counter()
        m.update(poses[k], ranges[k])
        times[k - WARMUP] = time.perf_counter() - t0
    py_median = float(np.median(times)) * 1e6
    out = {"case": CASE, "frames": len(times), "c_median_us": c_case["median_us"],
           "python_median_us": round(py_median, 1),
           "python_over_c": round(py_median / c_case["median_us"], 3)}
    print(json.dumps(out))
    verdict = "met" if out["python_over_c"] <= 1.3 else "NOT met"
    print(f"Python / C = {out['python_over_c']:.3f} (target <= 1.3: {verdict})", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
