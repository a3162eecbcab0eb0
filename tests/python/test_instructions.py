"""The mapper's cost per frame in instructions, counted by callgrind, against
a committed baseline: a change that makes a fixed frame (bench/frame.c) more
than 10 % dearer fails here, however noisy the machine. Counts depend on the
compiler and flags: the baseline is for the Makefile's default (gcc -O2);
after a deliberate change, rewrite it with

    .venv/bin/python tests/python/test_instructions.py --update
"""
from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from conftest import ROOT  # noqa: E402

BASELINE = Path(__file__).with_name("instructions_baseline.json")
FRAME = ROOT / "build" / "bench_frame"
GROWTH_ALLOWED = 1.10
METHODS = ("fm", "ism")


def instructions_per_frame(method: str) -> float:
    """Instructions inside sm_mapper_update per call, for the fixed frame."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "callgrind.out"
        run = subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}",
                              "--toggle-collect=sm_mapper_update", str(FRAME), method],
                             check=True, capture_output=True, text=True)
        frames = json.loads(run.stdout)["frames"]
        total = int(re.search(r"^summary:\s+(\d+)", out.read_text(), re.M).group(1))
    return total / frames


@pytest.fixture(autouse=True)
def need_tools():
    assert shutil.which("valgrind"), "valgrind is required (apt-get install valgrind)"
    assert FRAME.is_file(), f"{FRAME} missing: run make"


@pytest.mark.parametrize("method", METHODS)
def test_fixed_frame_costs_at_most_ten_percent_over_baseline(method):
    baseline = json.loads(BASELINE.read_text())[method]
    now = instructions_per_frame(method)
    # Zero would mean callgrind never entered sm_mapper_update.
    assert now > 10_000, f"{method}: {now:.0f} instructions per frame: nothing counted"
    print(f"{method}: {now:,.0f} instructions per frame, baseline {baseline:,}"
          f" ({now / baseline - 1:+.1%})")
    assert now <= GROWTH_ALLOWED * baseline, (
        f"{method}: {now:,.0f} instructions per frame, more than "
        f"{GROWTH_ALLOWED - 1:.0%} over the baseline {baseline:,}")


if __name__ == "__main__":
    if sys.argv[1:] != ["--update"]:
        sys.exit(__doc__)
    BASELINE.write_text(json.dumps({m: round(instructions_per_frame(m)) for m in METHODS},
                                   indent=1) + "\n")
    print(BASELINE.read_text(), end="")
