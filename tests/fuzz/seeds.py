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
              + b"\x01\x38\x0c" + frame(12) + u8(5) + u8(0) + frame(2) + u8(1) + u8(3) + u8(0) + u32(5) + u32(0)
              + u32(0) + u32(0) + u32(41) + u8(0) + u16(1) * 4)
    seeds["script_mixed"] = u8(0x21) + u16(99) + u32(40) + script
    seeds["script_bytewise"] = u8(0x01) + u16(3) + u32(0xFFFFFFFE) + script
    # Large chunks: the decoder holds up to 96 bytes when a false start
    # (a fake sync right before a frame) is rescanned.
    seeds["script_bulk"] = u8(0xFF) + u16(5) + u32(7) + script
    return seeds


def frame() -> dict[str, bytes]:
    return {name: data for name, data in vectors()}


def rig() -> dict[str, bytes]:
    all12 = i_in(12, -1, 34)
    def raster(w: int, h: int, res: float, gx: float, gy: float) -> bytes:
        """The rasteriser's own grid and pose (the pose at 0, 0, 0)."""
        return u8(w - 1) + u8(h - 1) + f(res) + f(gx) + f(gy) + f(0.0) + f(0.0) + f(0.0)
    return {
        # issue 14, finding 3: a finite huge z_max straight into sm_cone_rasterize.
        "issue14_cone_nan_a": f(0.1) + all12 + u32(1) + sensor(z_max=2.1e37)
                              + raster(39, 1, 0.1, 4.25e37, 1.06e37),
        "issue14_cone_nan_b": f(0.1) + all12 + u32(1) + sensor(cone=PI, z_max=3e38)
                              + raster(4, 4, 1.0, 1e20, -2.0),
        "paper12_0.1": f(0.1) + all12 + u32(0) + raster(64, 64, 0.1, -3.2, -3.2),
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
                       + raster(16, 16, 0.1, -0.8, -0.8) + f(0.0) + f(0.0) + f(0.1) + f(-0.2) + f(1.0),
        "four_cones": f(0.05) + i_in(4, -1, 34) + u32(0xF) + sensor(cone=0.3) + sensor(z_max=1.0)
                      + sensor(yaw=2.0) + sensor(cone=2.5, z_max=1.5) + raster(50, 20, 0.05, -1.0, -0.5)
                      + (f(3.0) + f(-7.0) + f(0.25) + f(-0.25) + f(0.7)) * 3,
        # found by CI's fuzz_rig run, as it found it (docs/hardening.md): a 1.3e-42 rad
        # cone took the cell just behind its apex.
        "denormal-cone-behind-apex": bytes.fromhex(
            "c07e1a973e02010000000800c0bd03000000000000003886350f0fc0cdcccc3d"
            "c0cdcc4cbfc04ccccdbfc00000320000c000000000c000000000c000000000c0"
            "00000000c000000000000000000000cdcccc3dc0cdcc4cbec0f8d24acdc0c000"
            "00000000007e1a970100000008"),
    }


def shift(d: int) -> bytes:
    """fz_shift: any int32 as raw bits (tag 0xe0)."""
    return b"\xe0" + u32(d)


def window() -> dict[str, bytes]:
    def head(w: int, h: int, spare: int, res: float, ox: float = 0.0, oy: float = 0.0,
             off: int = 0) -> bytes:
        return u8(w - 1) + u8(h - 1) + u8(spare) + u16(off) + f(res) + f(ox) + f(oy) + f(0.0)
    recenter = lambda dc, dr: u8(0) + shift(dc) + shift(dr)
    follow = lambda mx, my, margin: u8(3) + f(mx) + f(my) + i_in(margin, -1, 8)
    walk = b"".join(recenter(dc, dr) + u8(5) + u16(7 * k) + f(k - 3.5)
                    for k, (dc, dr) in enumerate([(1, 0), (0, 1), (-3, 2), (5, -5), (16, 0),
                                                  (-40, 17), (2, 2), (0, -1)]))
    return {
        # issue 14, finding 4: the origin ran to inf and NaN by +-2^29 shifts at 1e30 m ...
        "issue14_nan_origin": head(16, 16, 16, 1e30) + recenter(1 << 29, 0)
                              + recenter(-(1 << 29), 0) + follow(0.0, 0.0, 0),
        # ... and the same shifts at the largest accepted resolution, and to the box's edge.
        "issue14_nan_origin_res_max": head(16, 16, 16, 100.0) + recenter(1 << 29, 0)
                                      + recenter(-(1 << 29), 0) + follow(0.0, 0.0, 0),
        "world_edge": head(8, 8, 8, 0.1, 26200.0, -26200.0) + recenter(130, 0) + recenter(0, -130)
                      + recenter(1, 0) + recenter(0, 1) + recenter(-(1 << 30), 0)
                      + recenter(2**31 - 1, 0) + recenter(-(2**31), 0),
        "walk_spare_rows": head(12, 9, 9, 0.1, -6.4, 3.0, off=20) + walk + follow(20.0, -5.0, 2),
        "walk_no_spare": head(5, 7, 0, 0.05) + walk + u8(6) + u8(3) + u8(7),
        "off_lattice": head(16, 3, 2, 0.3, 0.123, -0.077) + walk + follow(-3.0, 9.0, 0),
    }


def update() -> dict[str, bytes]:
    def head(method: int, rig: bytes, w: int, h: int, spare: int, res: float,
             ox: float = 0.0, oy: float = 0.0, params: bytes = u16(0)) -> bytes:
        return u8(method) + params + rig + u8(w - 1) + u8(h - 1) + u8(spare) + f(res) + f(ox) + f(oy)
    def rig(n: int | None = None, sensors: dict[int, bytes] | None = None) -> bytes:
        sensors = sensors or {}
        count = u8(0) if n is None else u8(1) + i_in(n, 0, 33)
        mask = sum(1 << k for k in sensors)
        return count + u32(mask) + b"".join(sensors[k] for k in sorted(sensors))
    def update(mx: float, my: float, theta: float, ranges: list[float]) -> bytes:
        return u8(0) + f(mx) + f(my) + f(theta) + b"".join(f(z) for z in ranges)
    def recenter(dc: int, dr: int) -> bytes:
        return u8(4) + f(0.0) + f(0.0) + f(0.0) + shift(dc) + shift(dr) + u8(0)
    ring = [0.4, 1.0, 3.5, INF, 0.05, 2.0, 1.5, 0.9, 2.9, 3.0, 0.2, 1.2]
    pi_cone = {0: sensor(cone=PI, z_max=3e38)}
    return {
        # issue 14, finding 1: 1e20 m cells, a pi cone to 3e38 m, a robot at 5e19 m, no echo.
        "issue14_oob_fm": head(0, rig(1, pi_cone), 8, 8, 0, 1e20) + update(0.5, 0.5, 0.0, [INF]),
        "issue14_oob_ism": head(1, rig(1, pi_cone), 8, 8, 0, 1e20) + update(0.5, 0.5, 0.0, [INF]),
        # the largest accepted geometry of the same shape.
        "issue14_oob_edge": head(1, rig(1, {0: sensor(cone=PI, z_max=100.0)}), 8, 8, 0, 100.0)
                            + update(0.5, 0.5, 0.0, [INF]) + update(4.0, 4.0, 1.0, [50.0]),
        # issue 14, finding 3: z_max 2.1e37 on a grid 4.25e37 m away.
        "issue14_cone_nan": head(1, rig(1, {0: sensor(z_max=2.1e37)}), 32, 1, 0, 0.1, 4.25e37, 1.06e37)
                            + update(0.0, 0.0, 0.0, [1.0]),
        # issue 14, finding 4 through a mapper: +-2^29 shifts at 1e30 m, then an update ...
        "issue14_nan_origin_mapper": head(1, rig(), 32, 32, 32, 1e30) + recenter(1 << 29, 0)
                                     + recenter(-(1 << 29), 0) + update(0.0, 0.0, 0.0, [1.0] * 12),
        # ... and at 0.5 m, where the shifts are refused.
        "issue14_nan_origin_mapper_0.5": head(0, rig(), 32, 32, 32, 0.5) + recenter(1 << 29, 0)
                                         + recenter(-(1 << 29), 0) + update(16, 16, 0.0, [1.0] * 12),
        "fm_ring": head(0, rig(), 32, 32, 8, 0.1, -1.6, -1.6) + update(16, 16, 0.3, ring)
                   + update(18, 15, 0.5, ring) + recenter(3, -2) + update(10, 20, 2.0, ring),
        "ism_ring": head(1, rig(), 32, 24, 4, 0.1, -1.6, -1.2) + update(16, 12, 0.3, ring)
                    + update(40, 12, -2.0, ring) + recenter(-5, 7) + update(16, 12, 7.5, ring),
        "fm_joint": head(0, rig(4), 20, 20, 0, 0.2, params=u16(0x0080) + i_in(1, 0, 2)
                         + i_in(400, 0, 1024)) + update(10, 10, 0.0, ring[:4]) * 2,
        "bad_readings": head(0, rig(3), 16, 16, 0, 0.1) + update(8, 8, 0.0, [NAN, 1.0, 1.0])
                        + update(8, 8, 0.0, [1.0, -0.5, 1.0]) + update(8, 8, NAN, [1.0] * 3)
                        + update(INF, 8, 0.0, [1.0] * 3) + update(8, 8, 0.0, [1.0] * 3),
    }


def rigfile() -> dict[str, bytes]:
    """Rig files as they are: the shipped rigs and the forms they do not show."""
    out = {p.stem: p.read_bytes() for p in sorted((ROOT / "python" / "sonarbridge" / "rigs").glob("*.toml"))}
    out.update({
        "ring": b"[defaults]\ncone_deg = 25\nz_max_m = 4.5\n[ring]\ncount = 8\nradius_m = 0.2\n"
                b"first_yaw_deg = 22.5\n",
        "tables_and_ring": b'name = "mixed"\n[defaults]\nz_min_m = 0.2\np_max = 0.7\n[[sensor]]\n'
                           b"x_m = 0.1\ny_m = -0.05\nyaw_rad = -0.5\nsigma_phi_deg = 9\n[[sensor]]\n"
                           b"x_m = -0.1\ny_m = 0.05\nyaw_deg = 180\nz_max_m = 2.5\n[ring]\ncount = 3\n"
                           b"radius_m = 0.3\n",
        "toml_numbers": b"[defaults]\nz_max_m = 2_5e-1\n[[sensor]]\nx_m = +0.2\ny_m = -0\nyaw_deg = 1_0\n"
                        b"cone_deg = 0x1E\nz_max_m = 1E1\n[ring]\ncount = 0b11\nradius_m = 0.2_5\n"
                        b"first_yaw_deg = 0o17\n",
        "bridge_tables": b"[arcos]\ndist_conv_factor = 1.0\n[model]\nsigma_m = 0.08\n[[sensor]]\n"
                         b"x_m = 0.2\ny_m = 0\nyaw_deg = 10\np_miss = 0.3\np_random = 0.01\n",
        "long_comment": b"#" + b"a" * 510 + b"z_max_m = 2.5\n[[sensor]]\nx_m = 0\ny_m = 0\nyaw_deg = 0\n",
        "out_of_float": b"[[sensor]]\nx_m = 1e300\ny_m = 0\nyaw_deg = 0\n",
        "both_units": b"[[sensor]]\nx_m = 0.2\ny_m = 0\nyaw_deg = 10\nyaw_rad = 0\n",
    })
    return out


def rosmap() -> dict[str, bytes]:
    """fuzz_rosmap's input: a YAML naming w.pgm, a NUL byte, the PGM."""
    occ = ROOT / "tests" / "data" / "occupancy"
    def pair(yaml: Path, pgm: bytes) -> bytes:
        lines = [b"image: w.pgm" if line.startswith(b"image:") else line
                 for line in yaml.read_bytes().splitlines()]
        return b"\n".join(lines) + b"\n\0" + pgm
    out = {y.stem: pair(y, (occ / "steps.pgm").read_bytes()) for y in sorted(occ.glob("steps*.yaml"))}
    out["bytes"] = pair(occ / "bytes.yaml", (occ / "bytes.pgm").read_bytes())
    out["huge"] = pair(occ / "huge.yaml", (occ / "huge.pgm").read_bytes())
    out["bad_negate"] = pair(occ / "bad_negate.yaml", (occ / "bytes.pgm").read_bytes())
    small = b"image: w.pgm\nresolution: 0.05\norigin: [-1.5, 2.0, 0.0]\nnegate: 1\n\0"
    out["p5_3x2"] = small + b"P5\n3 2\n255\n\x00\x80\xff\xff\x10\x00"
    out["p2_comments"] = small + b"P2 # c\n3 # w\n2\n9\n0 1 2\n# mid\n7 8 9\n"
    out["p5_short"] = small + b"P5 4 4 255\n\x00\x01"
    return out


HARNESSES = {"decoder": decoder, "frame": frame, "rig": rig, "window": window, "update": update,
             "rigfile": rigfile, "rosmap": rosmap,
             # The atheris harnesses of the bridge's rig reader, and of both
             # readers side by side (tests/fuzz/py/), read the same files.
             "rigtoml": rigfile, "rigagree": rigfile}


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
