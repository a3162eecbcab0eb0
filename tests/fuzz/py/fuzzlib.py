"""What the atheris harnesses share: the input split into a byte stream
and its chunking, a decoder's contract, a frame's. Any exception a
contract does not allow is a finding (atheris reports it with the input)."""
from __future__ import annotations

import math
import sys
from typing import Any, Callable

import atheris

# The third-party modules the parsers import, imported uninstrumented.
import numpy  # noqa: F401
import serial  # noqa: F401


def chunked(data: bytes) -> tuple[bytes, list[bytes]]:
    """(stream, its chunks): the first byte seeds the chunk sizes (1..64
    bytes, or the whole stream when it is 0), the rest is the stream."""
    if not data:
        return b"", []
    seed, stream = data[0], data[1:]
    if seed == 0:
        return stream, [stream]
    chunks, pos, k = [], 0, seed
    while pos < len(stream):
        k = (k * 1103515245 + 12345) & 0x7FFFFFFF
        size = 1 + (k >> 16) % 64
        chunks.append(stream[pos:pos + size])
        pos += size
    return stream, chunks


def check_frame(frame: Any, n_sensors: int | None = None) -> None:
    """A delivered frame: integers in the wire's ranges, a finite pose, a
    finite or no-echo (+inf) reading per range, sensors (if named) in the rig."""
    for name, lo, hi in (("x_mm", -2**31, 2**31 - 1), ("y_mm", -2**31, 2**31 - 1),
                         ("theta_urad", -2**31, 2**31 - 1), ("seq", 0, 2**32 - 1),
                         ("timestamp_us", 0, 2**64 - 1), ("flags", 0, 255)):
        v = getattr(frame, name)
        assert isinstance(v, int) and lo <= v <= hi, (name, v)
    assert all(math.isfinite(c) for c in frame.pose), frame
    assert frame.range_mm and all(isinstance(r, int) and 0 <= r <= 0xFFFF for r in frame.range_mm)
    assert all(r > 0 or r == 0 for r in frame.ranges_m) and not any(math.isnan(r) for r in frame.ranges_m)
    if frame.sensors is not None:
        assert len(frame.sensors) == len(frame.range_mm), frame
        assert len(set(frame.sensors)) == len(frame.sensors), frame
        if n_sensors is not None:
            assert all(0 <= s < n_sensors for s in frame.sensors), frame


def check_decoder(make: Callable[[], Any], data: bytes, n_sensors: int | None = None) -> list[Any]:
    """Feeds the stream in its chunks and whole to two fresh decoders: no
    exception (garbage is counted, never raised), the same frames and
    counters either way, frames_ok the frames delivered, bytes_discarded
    at most the bytes fed."""
    stream, chunks = chunked(data)
    a, b = make(), make()
    frames_a = [f for c in chunks for f in a.feed(c)]
    frames_b = b.feed(stream)
    assert frames_a == frames_b, "the chunking changed the frames"
    assert a.stats == b.stats, (a.stats, b.stats)
    assert a.stats.frames_ok == len(frames_a), (a.stats.frames_ok, len(frames_a))
    assert 0 <= a.stats.bytes_discarded <= len(stream)
    for f in frames_a:
        check_frame(f, n_sensors)
    return frames_a


def run(test_one_input: Callable[[bytes], None]) -> None:
    atheris.Setup(sys.argv, test_one_input)
    atheris.Fuzz()


def check_rig(rig: Any) -> None:
    """A rig a reader returned: 1..SM_MAX_SENSORS sensors of finite float32
    fields that sm_rig_check takes at the coarsest resolution (its cones'
    size in cells aside, which depends on the map); a small mapper of each
    method starts from it and its [model], or refuses with our error; its
    TOML (to_toml) reads back to the same rig."""
    import tomllib

    import numpy as np

    from sonarbridge import Mapper
    from sonarbridge._sonarmap import ffi, lib
    from sonarbridge.errors import SonarbridgeError
    from sonarbridge.rig import Rig

    assert 1 <= len(rig.sensors) <= lib.SM_MAX_SENSORS, len(rig.sensors)
    c = rig.to_c()
    for s in rig.sensors:
        assert all(np.isfinite(np.float32(v)) for v in vars(s).values()), s
    bad = ffi.new("int32_t *")
    status = lib.sm_rig_check(c, 100.0, bad)   # SM_RESOLUTION_MAX_M
    assert status == lib.SM_OK, (status, bad[0], rig.sensors[bad[0]] if bad[0] >= 0 else None)
    for method in ("fm", "ism"):
        try:
            Mapper(2.0, 2.0, 0.5, (0.0, 0.0), rig, method=method, **rig.model)
        except SonarbridgeError as exc:
            assert "\n" not in str(exc), str(exc)
    again = Rig.from_dict(tomllib.loads(rig.to_toml("fuzz")), where="to_toml")
    assert again == rig and repr(again.model) == repr(rig.model), (rig, again)   # nan == nan
