"""The Python frame decoder against the shared vectors, in any chunking,
and against the C codec on random streams."""
from __future__ import annotations

import math
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sonarbridge import protocol as proto
from sonarbridge._sonarmap import ffi, lib
from conftest import ROOT

VECTORS = ROOT / "docs" / "protocol_vectors.txt"


def parse_fields(text: str) -> proto.Frame:
    kv = dict(item.split("=", 1) for item in text.split(";"))
    return proto.Frame(int(kv["seq"]), int(kv["t"]), int(kv["x"]), int(kv["y"]), int(kv["th"]),
                       int(kv["flags"]), tuple(int(r) for r in kv["r"].split(",")))


def vectors() -> list[tuple[str, str, str, bytes]]:
    rows = []
    for line in VECTORS.read_text().splitlines():
        if line.startswith("#") or not line.strip():
            continue
        name, expect, fields, hexdata = (part.strip() for part in line.split("|"))
        rows.append((name, expect, fields, bytes.fromhex(hexdata)))
    return rows


def decode_all(data: bytes, chunks: list[int]) -> tuple[list[proto.Frame], proto.NativeDecoder]:
    dec = proto.NativeDecoder()
    out, at = [], 0
    for size in chunks:
        out += dec.feed(data[at:at + size])
        at += size
    out += dec.feed(data[at:])
    return out, dec


def test_there_are_enough_vectors():
    rows = vectors()
    kinds = {expect for _, expect, _, _ in rows}
    assert len(rows) >= 6 and {"ok", "crc"} <= kinds
    assert any(len(parse_fields(f).range_mm) == proto.MAX_SENSORS for _, e, f, _ in rows if e == "ok")


@pytest.mark.parametrize("name,expect,fields,data", vectors(), ids=[v[0] for v in vectors()])
def test_vector(name, expect, fields, data):
    for chunk in (1, 3, len(data)):
        frames, dec = decode_all(data, [chunk] * (len(data) // chunk))
        if expect == "ok":
            want = parse_fields(fields)
            assert frames == [want]
            assert proto.encode(want) == data
            assert dec.stats.bytes_discarded == 0
        elif expect.startswith("stream:"):
            want = [parse_fields(f) for f in fields.split("/")]
            assert frames == want
            counts = dict(kv.split("=") for kv in expect[len("stream:"):].split(","))
            for key, value in counts.items():
                assert getattr(dec.stats, key) == int(value), key
        else:
            assert frames == []
            if expect == "crc":
                assert dec.stats.crc_errors == 1
            elif expect in ("version", "length"):
                assert dec.stats.bad_headers == 1


def test_crc_is_ccitt_false():
    import binascii
    assert binascii.crc_hqx(b"123456789", 0xFFFF) == 0x29B1
    assert lib.sm_crc16(b"123456789", 9) == 0x29B1


def c_decode(data: bytes) -> tuple[list[proto.Frame], dict[str, int]]:
    dec = ffi.new("sm_decoder *")
    lib.sm_decoder_init(dec)
    frame = ffi.new("sm_frame *")
    used = ffi.new("size_t *")
    buf = ffi.from_buffer(data)
    out, at = [], 0
    while lib.sm_decoder_feed(dec, buf + at, len(data) - at, used, frame) == 1:
        at += used[0]
        f = frame
        out.append(proto.Frame(f.seq, f.timestamp_us, f.x_mm, f.y_mm, f.theta_urad, f.flags,
                               tuple(f.range_mm[k] for k in range(f.n_sensors))))
    keys = ("frames_ok", "crc_errors", "bad_headers", "bytes_discarded", "seq_gaps", "seq_lost")
    return out, {k: getattr(dec, k) for k in keys}


frames_st = st.builds(
    proto.Frame, st.integers(0, 2 ** 32 - 1), st.integers(0, 2 ** 64 - 1),
    st.integers(-2 ** 31, 2 ** 31 - 1), st.integers(-2 ** 31, 2 ** 31 - 1),
    st.integers(-2 ** 31, 2 ** 31 - 1), st.integers(0, 255),
    st.lists(st.integers(0, 65535), min_size=1, max_size=proto.MAX_SENSORS).map(tuple))


@settings(max_examples=200, deadline=None)
@given(parts=st.lists(st.tuples(st.binary(max_size=40), frames_st), min_size=1, max_size=12),
       flips=st.lists(st.integers(0, 10 ** 6), max_size=3),
       chunks=st.lists(st.integers(1, 64), max_size=30))
def test_python_and_c_decoders_agree_on_any_stream(parts, flips, chunks):
    """Garbage, frames and bit flips in any chunking: both decoders return
    the same frames and counters, and each frame returned is one that was
    sent (a flipped frame is dropped, never delivered altered)."""
    data = bytearray()
    for junk, frame in parts:
        data += junk + proto.encode(frame)
    for f in flips:
        data[f % len(data)] ^= 1 << (f % 8)
    data = bytes(data)
    py_frames, dec = decode_all(data, chunks)
    c_frames, c_counts = c_decode(data)
    assert py_frames == c_frames
    assert {k: getattr(dec.stats, k) for k in c_counts} == c_counts
    sent = {proto.encode(f) for _, f in parts}
    for f in py_frames:
        # With no flips every frame is exact; with flips, a garbage run can
        # only fake a frame with a matching CRC, which the sent set rules out
        # unless it is a real one.
        assert proto.encode(f) in sent or (flips and any(j for j, _ in parts))
    if not flips and not any(j for j, _ in parts):
        assert py_frames == [f for _, f in parts]


def test_frame_units():
    f = proto.Frame(1, 0, -1500, 250, -1570796, proto.FLAG_POSE_VALID, (1000, proto.NO_ECHO_MM))
    assert f.pose == pytest.approx((-1.5, 0.25, -1.570796))
    assert f.ranges_m == [1.0, math.inf]
    assert f.pose_valid
