"""Writes docs/protocol_vectors.txt, the frame test vectors that both the C
codec (tests/c/test_frame.c) and the Python decoder (test_protocol.py)
must pass. Run: .venv/bin/python tests/python/make_vectors.py"""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from sonarbridge.protocol import FLAG_POSE_VALID, FLAG_SIMULATED, NO_ECHO_MM, Frame, encode

OUT = Path(__file__).resolve().parents[2] / "docs" / "protocol_vectors.txt"


def fields(f: Frame) -> str:
    return (f"seq={f.seq};t={f.timestamp_us};x={f.x_mm};y={f.y_mm};th={f.theta_urad};"
            f"flags={f.flags};r={','.join(map(str, f.range_mm))}")


def main() -> None:
    minimal = Frame(0, 0, 0, 0, 0, FLAG_POSE_VALID, (1000,))
    ring = Frame(41, 1_234_567, -1500, 2750, -785398, FLAG_POSE_VALID | FLAG_SIMULATED,
                 (250, 3000, NO_ECHO_MM, 1234, 0, 65534, 999, 1000, 1001, 2999, 100, NO_ECHO_MM))
    full = Frame(7, 5_000_000, 35000, -35000, 3141593, FLAG_POSE_VALID,
                 tuple(100 * (k + 1) for k in range(32)))
    wrap = Frame(0xFFFFFFFF, 2 ** 40 + 17, -2147483648, 2147483647, -6283185, 0,
                 (NO_ECHO_MM,) * 3)
    rows = [("minimal", "ok", minimal, encode(minimal)),
            ("ring12", "ok", ring, encode(ring)),
            ("max_sensors", "ok", full, encode(full)),
            ("wrap_and_extremes", "ok", wrap, encode(wrap))]
    bad = bytearray(encode(ring))
    bad[40] ^= 0x04                                   # one bit of a range
    rows.append(("corrupted_range_bit", "crc", None, bytes(bad)))
    bad = bytearray(encode(minimal))
    bad[-1] ^= 0x80                                   # one bit of the CRC
    rows.append(("corrupted_crc", "crc", None, bytes(bad)))
    bad = bytearray(encode(minimal))
    bad[2] = 2
    rows.append(("unknown_version", "version", None, bytes(bad)))
    bad = bytearray(encode(minimal))
    bad[3] = 36
    rows.append(("length_disagrees", "length", None, bytes(bad)))
    bad = bytearray(encode(minimal))
    bad[4] = 33
    rows.append(("too_many_sensors", "length", None, bytes(bad)))
    rows.append(("truncated", "short", None, encode(minimal)[:-1]))
    rows.append(("no_sync", "sync", None, b"\x55\xaa" + encode(minimal)[2:]))
    # A stream: garbage, a false sync, a corrupted frame, then good frames,
    # one starting right after a stray sync byte.
    second = replace(ring, seq=42)
    third = replace(ring, seq=44)
    stream = (b"\x00\x13\xaa\x00" + bytes(bad_range := bytearray(encode(ring))) + encode(second)
              + b"\xaa" + encode(third))
    lines = ["# sonarmap native frame test vectors (docs/protocol.md).",
             "# name | expect | fields of the decoded frame | hex, sync to CRC",
             "# expect: ok, crc, version, length, short, sync; stream: decoder counters",
             "# after feeding the whole stream byte by byte or at once."]
    for name, expect, frame, data in rows:
        lines.append(f"{name} | {expect} | {fields(frame) if frame else '-'} | {data.hex().upper()}")
    del bad_range
    corrupted = bytearray(stream)
    corrupted[4 + 40] ^= 0x04
    lines.append(f"stream_resync | stream:frames_ok=2,crc_errors=1,bad_headers=0,bytes_discarded=61,seq_gaps=1,seq_lost=1 | "
                 f"{fields(second)}/{fields(third)} | {bytes(corrupted).hex().upper()}")
    OUT.write_text("\n".join(lines) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
