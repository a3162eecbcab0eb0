"""atheris: the importers' text parsers (python/sonarbridge/importers/):
RoboND's poses.txt + measurement.txt, CSV, CARMEN. The first byte picks
the format (0 robond, 1 csv, 2 carmen; and --degrees / --millimetres for
CSV), the rest is the file (RoboND: the two files split at the first
0x1e byte). Contract: ImportFailed (FILE:LINE, one line) or SonarmapError
(a rig the library refuses) is all that escapes; every record becomes a
frame (fuzzlib.check_frame) or an ImportFailed; the rig writes its TOML."""
import argparse
import os
import tempfile

import atheris

from fuzzlib import check_frame, run

with atheris.instrument_imports(include=["sonarbridge"]):
    from sonarbridge.errors import SonarmapError
    from sonarbridge.importers import ImportFailed, plugin, to_frame

FOLDER = tempfile.mkdtemp(prefix="fuzz_importers.", dir="/dev/shm" if os.path.isdir("/dev/shm") else None)
FILES = [os.path.join(FOLDER, n) for n in ("a.txt", "b.txt")]


def write(path: str, data: bytes) -> str:
    with open(path, "wb") as f:
        f.write(data)
    return path


def test_one_input(data: bytes) -> None:
    if not data:
        return
    mode, body = data[0], data[1:]
    fmt = ("robond", "csv", "carmen")[mode % 3]
    if fmt == "robond":
        poses, _, meas = body.partition(b"\x1e")
        args = argparse.Namespace(poses=write(FILES[0], poses), measurements=write(FILES[1], meas),
                                  rig="robond8")
    elif fmt == "csv":
        args = argparse.Namespace(csv=write(FILES[0], body), rig="robond8",
                                  degrees=bool(mode & 4), millimetres=bool(mode & 8))
    else:
        args = argparse.Namespace(log=write(FILES[0], body), z_min=0.1, z_max=5.0)
    try:
        rec = plugin(fmt).open(args)
        rec.rig.to_toml(comment="fuzz")
        for seq, r in enumerate(rec.records):
            check_frame(to_frame(seq, r, rec.rig), len(rec.rig))
    except (ImportFailed, SonarmapError):
        pass


if __name__ == "__main__":
    run(test_one_input)
