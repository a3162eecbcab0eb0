"""Soak (issue 12, item 5): firmware_sim --fast --loop with line faults on a
pseudo-terminal, read through pyserial by an in-process bridge mapping
every frame, for --frames frames (default 10^6). Asserts what hours on a
noisy line must not do:

- RSS flat: after the warm-up (the first --warmup share of the frames,
  and at least until the bridge's bounded timing window is full,
  bridge.TIMING_WINDOW frames: some 4 MiB) it grows by at most
  --rss-bound-mib;
- counters exact: every frame firmware_sim sent is delivered or counted
  lost, frames_ok = sent - damaged, each delivered frame is applied,
  rejected or skipped, and every byte read is decoded;
- no leaked file descriptor (/proc/self/fd before and after) and no
  firmware_sim left behind.

    .venv/bin/python tests/soak.py [--frames N] [--flip P] ...

Prints the figures (time, rate, RSS start / after warm-up / end / max,
counters) and exits 1 if an assertion fails. Not part of `make test`.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def rss_mib() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise RuntimeError("no VmRSS in /proc/self/status")


def fd_count() -> int:
    return len(os.listdir("/proc/self/fd"))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=int, default=1_000_000)
    ap.add_argument("--flip", type=float, default=2e-5, help="per byte [%(default)s]")
    ap.add_argument("--drop", type=float, default=1e-5, help="per byte [%(default)s]")
    ap.add_argument("--garbage", type=float, default=1e-3, help="per frame [%(default)s]")
    ap.add_argument("--truncate", type=float, default=1e-3, help="per frame [%(default)s]")
    ap.add_argument("--method", choices=["fm", "ism"], default="fm", help="[%(default)s]")
    ap.add_argument("--warmup", type=float, default=0.1, help="share of the frames [%(default)s]")
    ap.add_argument("--rss-bound-mib", type=float, default=4.0, help="[%(default)s]")
    ap.add_argument("--firmware-sim", default=str(ROOT / "build" / "firmware_sim"))
    args = ap.parse_args(argv)

    import numpy as np

    import sonarbridge as sb
    from sonarbridge import protocol as proto
    from sonarbridge.bridge import TIMING_WINDOW, Bridge
    from sonarbridge.sources import SimulatorSource

    world = sb.load_map(ROOT / "worlds" / "doorway.yaml")
    rows, cols = world.probability.shape
    mapper = sb.Mapper(cols * world.resolution, rows * world.resolution, world.resolution,
                       world.origin, sb.Rig.paper12(), method=args.method)
    bridge = Bridge(mapper, proto.NativeDecoder())
    fds_before = fd_count()
    rss0 = rss_mib()
    t0 = time.monotonic()
    src = SimulatorSource(["--world", str(ROOT / "worlds" / "doorway.yaml"), "--fast", "--loop",
                           "--frames", str(args.frames), "--flip", str(args.flip),
                           "--drop", str(args.drop), "--garbage", str(args.garbage),
                           "--truncate", str(args.truncate)], executable=args.firmware_sim)
    sim_pid = src.proc.pid
    samples: list[tuple[int, float]] = []
    first_seq: int | None = None
    next_sample = 0
    try:
        while not src.finished():
            bridge.feed(src.read())
            if first_seq is None and bridge.last_frame is not None:
                first_seq = bridge.last_frame.seq
            if bridge.stats.updates >= next_sample:
                samples.append((bridge.stats.updates, rss_mib()))
                next_sample += max(1, args.frames // 200)
    finally:
        src.close()
    elapsed = time.monotonic() - t0
    samples.append((bridge.stats.updates, rss_mib()))
    sim_line = [l for l in src.stderr_lines if "damaged by faults" in l][-1].split()
    sent, damaged = int(sim_line[1]), int(sim_line[3])
    d, b = bridge.decoder.stats, bridge.stats
    last_seq = bridge.last_frame.seq if bridge.last_frame is not None else -1
    warm_frames = max(args.warmup * args.frames, TIMING_WINDOW)
    if b.updates <= warm_frames:
        print(f"soak: {b.updates} frames mapped do not pass the warm-up ({warm_frames:.0f}): "
              f"give more --frames", file=sys.stderr)
        return 1
    warm = next(rss for n, rss in samples if n >= warm_frames)
    rss_max = max(rss for _, rss in samples)
    fds_after = fd_count()

    print(f"soak: {sent} frames sent ({damaged} damaged by faults) in {elapsed:.1f} s, "
          f"{b.updates / elapsed:.0f} frames/s mapped")
    print(f"soak: RSS start {rss0:.1f} MiB, after warm-up {warm:.1f}, end {samples[-1][1]:.1f}, "
          f"max {rss_max:.1f} (bound: warm-up + {args.rss_bound_mib:g}; warm-up "
          f"{warm_frames:.0f} frames)")
    print(f"soak: frames_ok {d.frames_ok}, crc_errors {d.crc_errors}, bad_headers {d.bad_headers}, "
          f"seq_gaps {d.seq_gaps}, seq_lost {d.seq_lost}, bytes_discarded {d.bytes_discarded}, "
          f"bytes_read {b.bytes_read}, updates {b.updates}, rejected {b.rejected_inputs}, "
          f"mean update {b.update_ns_total / max(b.updates, 1) / 1e3:.1f} us")
    print(f"soak: fds before {fds_before}, after {fds_after}")

    checks = {
        "every frame sent was read": src.bytes_sent is not None and b.bytes_read == src.bytes_sent,
        "frames_ok = sent - damaged": d.frames_ok == sent - damaged,
        "every frame delivered or counted lost": first_seq is not None and
            first_seq + d.frames_ok + d.seq_lost + (sent - 1 - last_seq) == sent,
        "each delivered frame applied, rejected or skipped":
            b.updates + b.rejected_inputs + b.skipped_no_pose == d.frames_ok,
        "every byte decoded": len(bridge.decoder._buf) == 0,
        f"RSS within warm-up + {args.rss_bound_mib:g} MiB": rss_max <= warm + args.rss_bound_mib,
        "no leaked file descriptor": fds_after == fds_before,
        "firmware_sim gone": not Path(f"/proc/{sim_pid}").exists(),
        "the map is finite": bool(np.isfinite(mapper.logits()).all()),
    }
    failed = [name for name, ok in checks.items() if not ok]
    for name in failed:
        print(f"soak: FAILED: {name}", file=sys.stderr)
    print("soak: " + ("all checks passed" if not failed else f"{len(failed)} checks failed"))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
