"""atheris: Rig.from_toml (python/sonarbridge/rig.py) on any bytes as a rig
file. Contract: a SonarbridgeError (what the CLI prints as one line) or a
rig the rest of the library takes (fuzzlib.check_rig: sm_rig_check, a
mapper built with its [model]); what to_toml writes reads back to the
same rig. Seeds: the same rig files as the C reader's harness (rigfile)."""
import os
import tempfile

import atheris

from fuzzlib import check_rig, run

with atheris.instrument_imports(include=["sonarbridge"]):
    from sonarbridge.errors import SonarbridgeError
    from sonarbridge.rig import Rig

FOLDER = tempfile.mkdtemp(prefix="fuzz_rigtoml.", dir="/dev/shm" if os.path.isdir("/dev/shm") else None)
PATH = os.path.join(FOLDER, "r.toml")


def test_one_input(data: bytes) -> None:
    with open(PATH, "wb") as f:
        f.write(data)
    try:
        rig = Rig.from_toml(PATH)
    except SonarbridgeError as exc:
        assert "\n" not in str(exc), str(exc)
        return
    check_rig(rig)


if __name__ == "__main__":
    run(test_one_input)
