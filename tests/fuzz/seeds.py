#!/usr/bin/env python3
"""Writes the fuzzers' seed corpora into tests/fuzz/corpus/<harness>/.

The byte format is the one tests/fuzz/fuzz.h reads: values in order, a
float as a tag byte and its payload (here always 0xc0 and the raw IEEE
bits, so a seed holds a finding's values exactly). Run it after changing a
harness's input format, and commit the result:
    python3 tests/fuzz/seeds.py
Seeds named issue14_* carry the values of the findings in
../shared/fuzz-findings/ (issue 14); they must keep returning error codes.
"""
from __future__ import annotations

import math
import struct
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CORPUS = ROOT / "tests" / "fuzz" / "corpus"
INF, NAN = math.inf, math.nan
PI = 3.14159265


def f(v: float) -> bytes:
    """A float, raw bits."""
    return b"\xc0" + struct.pack("<f", v)


def u8(v: int) -> bytes:
    return struct.pack("<B", v)


def u16(v: int) -> bytes:
    return struct.pack("<H", v)


def u32(v: int) -> bytes:
    return struct.pack("<I", v & 0xFFFFFFFF)


def i_in(v: int, lo: int, hi: int) -> bytes:
    """fz_int(lo, hi) reading back v (spans below 256 take one byte)."""
    span = hi - lo + 1
    return u8(v - lo) if span <= 256 else u16(v - lo) if span <= 65536 else u32(v - lo)


SENSOR_FIELDS = ("x", "y", "yaw", "cone", "z_min", "z_max", "p_max", "sigma", "falloff")


def sensor(**fields: float) -> bytes:
    """fz_sensor: a mask of the fields given, then each in order."""
    mask = sum(1 << SENSOR_FIELDS.index(k) for k in fields)
    return u16(mask) + b"".join(f(fields[k]) for k in SENSOR_FIELDS if k in fields)


def vectors() -> list[tuple[str, bytes]]:
    out = []
    for line in (ROOT / "docs" / "protocol_vectors.txt").read_text().splitlines():
        if line.startswith("#") or not line.strip():
            continue
        name, _, _, hexdata = (s.strip() for s in line.split("|"))
        out.append((name, bytes.fromhex(hexdata)))
    return out


def decoder() -> dict[str, bytes]:
    seeds = {}
    for name, data in vectors():
        seeds[f"bytewise_{name}"] = u8(0) + u16(1) + data       # chunks of 0..1 bytes
        seeds[f"bulk_{name}"] = u8(0xFE) + u16(7) + data        # chunks up to 1009 bytes
    # Script mode: frames with seq steps and jumps, garbage, flips, cuts, fake syncs.
    frame = lambda n: (u8(0) + u8(n - 1) + u8(1) + u32(1234567) + u32(-1500) + u32(2750)
                       + u32(-785398) + u8(0) + b"".join(u16(100 * k) for k in range(n)))
    script = (frame(12) + frame(12) + u8(2) + u8(5) + b"\xaa\x55\x01\x00\xaa" + frame(1)
              + u8(3) + u8(10) + u8(3) + frame(32) + u8(4) + u8(20) + u8(5) + u8(3)
              + b"\x01\x38\x0c" + frame(12) + u8(1) + u8(3) + u8(0) + u32(5) + u32(0)
              + u32(0) + u32(0) + u32(41) + u8(0) + u16(1) * 4)
    seeds["script_mixed"] = u8(0x21) + u16(99) + u32(40) + script
    seeds["script_bytewise"] = u8(0x01) + u16(3) + u32(0xFFFFFFFE) + script
    return seeds


def frame() -> dict[str, bytes]:
    return {name: data for name, data in vectors()}


def rig() -> dict[str, bytes]:
    all12 = i_in(12, -1, 34)
    return {
        "paper12_0.1": f(0.1) + all12 + u32(0),
        # issue 14, finding 2: res^2 overflows (1e20 m) and underflows (1e-29 m).
        "issue14_bound_res_1e20": f(1e20) + all12 + u32(0),
        "issue14_bound_underflow": f(1e-29) + all12 + u32(1) + sensor(cone=1e-38, z_min=0.0, z_max=1e-38),
        # issue 14, finding 1: a pi cone with z_max 3e38 at 1e20 m.
        "issue14_oob_geometry": f(1e20) + i_in(1, -1, 34) + u32(1) + sensor(cone=PI, z_max=3e38),
        # the largest accepted cone at the coarsest grid, and every range edge.
        "edges": f(100.0) + i_in(2, -1, 34) + u32(3) + sensor(cone=PI, z_max=100.0, x=10.0, y=-10.0)
                 + sensor(cone=1e-6, z_min=0.0, z_max=100.0, sigma=1e-6, falloff=0.0, p_max=1.0),
        # found by fuzz_rig: a 1e-6 rad cone rasterised 700 times too wide.
        "narrow_cone": f(0.295124) + i_in(1, -1, 34) + u32(1) + sensor(cone=1e-6)
                       + f(0.0) + f(0.0) + f(0.1) + f(-0.2) + f(1.0),
        "four_cones": f(0.05) + i_in(4, -1, 34) + u32(0xF) + sensor(cone=0.3) + sensor(z_max=1.0)
                      + sensor(yaw=2.0) + sensor(cone=2.5, z_max=1.5)
                      + (f(3.0) + f(-7.0) + f(0.25) + f(-0.25) + f(0.7)) * 3,
    }


HARNESSES = {"decoder": decoder, "frame": frame, "rig": rig}


def main() -> None:
    for name, make in HARNESSES.items():
        folder = CORPUS / name
        folder.mkdir(parents=True, exist_ok=True)
        for old in folder.glob("*"):
            old.unlink()
        for seed, data in make().items():
            (folder / seed).write_bytes(data)
        print(f"{folder.relative_to(ROOT)}: {len(make())} seeds")


if __name__ == "__main__":
    main()
