"""atheris: the two rig readers on the same bytes, firmware_sim's
(firmware_sim/rigfile.c, through build/firmware_sim --print-rig) and the
bridge's (Rig.from_toml): both accept with the same float32 fields or both
refuse (assert_readers_agree of tests/python/test_rig_readers.py, whose
random rigs this extends to any bytes). Files holding the bridge's own
tables ([model], [arcos], [mavlink]), whose contents firmware_sim skips
by design, are passed over, as that test leaves them out. A subprocess per
input: about 200 inputs a second. Seeds: the rigfile corpus's files."""
import os
import sys
import tempfile
import tomllib
from pathlib import Path

import atheris

from fuzzlib import run

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "python"))
import numpy  # noqa: F401,E402  (uninstrumented, as fuzzlib's)
import pytest  # noqa: F401,E402
import hypothesis  # noqa: F401,E402

with atheris.instrument_imports(include=["sonarbridge"]):
    from test_rig_readers import FWSIM, assert_readers_agree

from sonarbridge.rig import PROTOCOL_TABLES  # noqa: E402

FOLDER = tempfile.mkdtemp(prefix="fuzz_rigagree.", dir="/dev/shm" if os.path.isdir("/dev/shm") else None)
PATH = Path(FOLDER) / "r.toml"
BRIDGE_ONLY = {"model", *PROTOCOL_TABLES}


def test_one_input(data: bytes) -> None:
    try:
        if BRIDGE_ONLY & set(tomllib.loads(data.decode())):
            return
    except (ValueError, RecursionError):   # not TOML: both must refuse it
        pass
    PATH.write_bytes(data)
    assert_readers_agree(PATH, data)


if __name__ == "__main__":
    assert os.access(FWSIM, os.X_OK), f"{FWSIM}: run make first"
    run(test_one_input)
