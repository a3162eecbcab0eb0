#!/usr/bin/env python3
"""Compares the MCU scenario's output on the host and under qemu.

Usage: compare.py HOST.txt TARGET.txt

Lines are records of hex fields (tests/mcu/scenario.c). `row` records
hold float32 logits, which may differ by libm rounding (glibc against
newlib): each must be within LOGIT_TOL. Every other record -- decoded
frames, decoder and mapper counters, the window's position -- must be
equal. Both files must end with the same `end` record. Exit 1 on any
difference, with the first few printed.
"""
from __future__ import annotations

import struct
import sys

LOGIT_TOL = 1e-3


def records(path: str) -> list[list[str]]:
    with open(path) as f:
        return [line.split() for line in f if line.strip()]


def as_float(hexbits: str) -> float:
    return struct.unpack("<f", struct.pack("<I", int(hexbits, 16)))[0]


def main(host_path: str, target_path: str) -> int:
    host, target = records(host_path), records(target_path)
    problems: list[str] = []
    worst, n_logits, n_frames, n_exact = 0.0, 0, 0, 0
    if not host or host[-1][0] != "end" or not target or target[-1][0] != "end":
        problems.append("an output does not end with its `end` record (crash or timeout?)")
    if len(host) != len(target):
        problems.append(f"{len(host)} records on the host, {len(target)} on the target")
    for i, (h, t) in enumerate(zip(host, target)):
        if h[0] == "row" and t[0] == "row" and len(h) == len(t) and h[1] == t[1]:
            for col, (a, b) in enumerate(zip(h[2:], t[2:])):
                d = abs(as_float(a) - as_float(b))
                n_logits += 1
                n_exact += a == b
                worst = max(worst, d)
                if not d <= LOGIT_TOL:
                    problems.append(f"row {int(h[1], 16)} col {col}: host {as_float(a)!r}, "
                                    f"target {as_float(b)!r} (|diff| {d:.3g} > {LOGIT_TOL})")
        elif h != t:
            field = next((k for k, (a, b) in enumerate(zip(h, t)) if a != b), min(len(h), len(t)))
            problems.append(f"record {i + 1} ({h[0]}), field {field}: host "
                            f"{h[field] if field < len(h) else '-'}, target "
                            f"{t[field] if field < len(t) else '-'}")
        else:
            n_frames += h[0] == "frame"
    print(f"compared {len(host)} records: {n_frames} decoded frames equal, "
          f"{len(problems) and 'NOT ' or ''}all else equal or in tolerance; "
          f"{n_logits} logits, {n_exact} bit-identical, max |host - target| = {worst:.3g} "
          f"(tolerance {LOGIT_TOL})")
    for p in problems[:10]:
        print("MISMATCH", p)
    if len(problems) > 10:
        print(f"... and {len(problems) - 10} more")
    if n_logits == 0 or n_frames == 0:
        problems.append("nothing compared")
        print("MISMATCH nothing compared")
    return 1 if problems else 0


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    sys.exit(main(sys.argv[1], sys.argv[2]))
