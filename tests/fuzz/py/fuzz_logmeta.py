"""atheris: read_meta (python/sonarbridge/logmeta.py) on any bytes as a
log's sidecar LOG.meta.json. Contract: None never (the file is there), a
SonarbridgeError of one line (what --replay prints), or a LogMeta the
rest takes: its rig passes fuzzlib.check_rig, its grid has whole sides
>= 1 and a finite resolution > 0 and origin, its params are known keys
with numbers, and a small enough grid builds its mapper (or refuses with
our error); what meta_bytes writes reads back to the same LogMeta."""
import math
import os
import tempfile

import atheris

from fuzzlib import check_rig, run

with atheris.instrument_imports(include=["sonarbridge"]):
    from sonarbridge.errors import SonarbridgeError
    from sonarbridge.logmeta import meta_bytes, meta_path, read_meta
    from sonarbridge.mapper import PARAMS

FOLDER = tempfile.mkdtemp(prefix="fuzz_logmeta.", dir="/dev/shm" if os.path.isdir("/dev/shm") else None)
LOG, AGAIN = os.path.join(FOLDER, "a.log"), os.path.join(FOLDER, "b.log")


def read(log: str, data: bytes):
    with open(meta_path(log), "wb") as f:
        f.write(data)
    return read_meta(log)


def test_one_input(data: bytes) -> None:
    try:
        meta = read(LOG, data)
    except SonarbridgeError as exc:
        assert "\n" not in str(exc), str(exc)
        return
    assert meta is not None
    check_rig(meta.rig)
    g = meta.grid
    if g is not None:
        assert isinstance(g.cols, int) and isinstance(g.rows, int) and g.cols >= 1 and g.rows >= 1, g
        assert math.isfinite(g.resolution_m) and g.resolution_m > 0, g
        assert all(math.isfinite(v) for v in g.origin), g
    assert meta.frames is None or (isinstance(meta.frames, int) and meta.frames >= 1), meta.frames
    assert all(k in PARAMS and isinstance(v, (int, float)) and not isinstance(v, bool)
               for k, v in meta.params.items()), meta.params
    if g is not None and meta.method is not None and g.cols * g.rows <= 4096:
        try:
            meta.mapper()
        except SonarbridgeError as exc:
            assert "\n" not in str(exc), str(exc)
    again = read(AGAIN, meta_bytes(meta))
    assert repr(again) == repr(meta), (meta, again)   # repr: nan params compare equal


if __name__ == "__main__":
    run(test_one_input)
