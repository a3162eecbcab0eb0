"""How many twelve-sensor native frames per second the pure-Python decoder
takes on one core. Run: .venv/bin/python bench/decode_speed.py"""
from __future__ import annotations

import statistics
import time
from typing import Any, Callable

from sonarbridge.protocol import FLAG_POSE_VALID, Frame, NativeDecoder, encode


def frames_per_s(make_decoder: Callable[[], Any], data: bytes, n_frames: int, repeats: int,
                 chunk: int) -> str:
    """Decodes `data` (n_frames frames) `repeats` times in `chunk`-byte reads,
    each with a fresh decoder; the rate line: median, min and max frames/s."""
    rates = []
    for _ in range(repeats):
        dec = make_decoder()
        t0 = time.perf_counter()
        got = 0
        for at in range(0, len(data), chunk):
            got += len(dec.feed(data[at:at + chunk]))
        rates.append(got / (time.perf_counter() - t0))
        assert got == n_frames and dec.stats.bytes_discarded == 0
    return (f"median {statistics.median(rates):,.0f} frames/s over {repeats} runs of {n_frames} "
            f"(min {min(rates):,.0f}, max {max(rates):,.0f})")


def main(n_frames: int = 50_000, repeats: int = 7, chunk: int = 4096) -> None:
    stream = b"".join(encode(Frame(k, k * 100_000, k, -k, k * 10, FLAG_POSE_VALID,
                                   tuple((k * 7 + j * 131) % 3000 for j in range(12))))
                      for k in range(n_frames))
    print(f"native decoder, 12 sensors, {chunk}-byte reads: "
          f"{frames_per_s(NativeDecoder, stream, n_frames, repeats, chunk)}")


if __name__ == "__main__":
    main()
