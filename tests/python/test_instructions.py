"""The mapper's cost per frame in instructions, counted by callgrind, against
a committed baseline: a change that makes a fixed frame (bench/frame.c) more
than 10 % dearer fails here, however noisy the machine.

Counts depend on the compiler, so the baseline records the one that built
build/bench_frame (the binary's .comment section). Built by another compiler,
the counts are checked more loosely, and the test says so: the forward
model's cost relative to the inverse model's (fm / ism) at most 15 % over
the baseline's, and each count at most 25 % over. Measured on the fixed
frame, gcc 12 -O2 / -O3 and clang 14 -O2 / -O3 differ by up to 6 % in a
count and 7 % in fm / ism: the loose limits are twice that. After a
deliberate change, rewrite the baseline with

    .venv/bin/python tests/python/test_instructions.py --update
"""
from __future__ import annotations

import json
import re
import warnings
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
GROWTH_ALLOWED = 1.10           # same compiler as the baseline's
OTHER_COMPILER_RATIO = 1.15     # another compiler: fm / ism against the baseline's
OTHER_COMPILER_GROWTH = 1.25    # another compiler: each count
METHODS = ("fm", "ism")


def compiler_of(exe: Path) -> str:
    """The compilers named in an ELF's .comment section, sorted, joined by
    '; ' (the C runtime's objects name the system gcc, ours the compiler
    that built them)."""
    dump = subprocess.run(["readelf", "-p", ".comment", str(exe)], check=True,
                          capture_output=True, text=True).stdout
    names = {m.group(1).strip() for m in re.finditer(r"^\s*\[\s*[0-9a-f]+\]\s+(.*)$", dump, re.M)}
    return "; ".join(sorted(names)) or "unknown"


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


@pytest.fixture(scope="module")
def counts() -> dict[str, float]:
    now = {m: instructions_per_frame(m) for m in METHODS}
    for m in METHODS:   # zero would mean callgrind never entered sm_mapper_update
        assert now[m] > 10_000, f"{m}: {now[m]:.0f} instructions per frame: nothing counted"
    return now


def test_fixed_frame_costs_no_more_than_the_baseline_allows(counts):
    """Each method's count against the baseline: within 10 % if the same
    compiler built bench_frame; otherwise the looser check of the module
    docstring, and a warning that says which was done."""
    base = json.loads(BASELINE.read_text())
    compiler = compiler_of(FRAME)
    for m in METHODS:
        print(f"{m}: {counts[m]:,.0f} instructions per frame, baseline {base[m]:,}"
              f" ({counts[m] / base[m] - 1:+.1%})")
    if compiler == base["compiler"]:
        for m in METHODS:
            assert counts[m] <= GROWTH_ALLOWED * base[m], (
                f"{m}: {counts[m]:,.0f} instructions per frame, more than "
                f"{GROWTH_ALLOWED - 1:.0%} over the baseline {base[m]:,}")
        return
    note = (f"bench_frame built by {compiler!r}, the baseline by {base['compiler']!r}: "
            f"checked fm / ism within {OTHER_COMPILER_RATIO - 1:.0%} and each count within "
            f"{OTHER_COMPILER_GROWTH - 1:.0%} of the baseline, not {GROWTH_ALLOWED - 1:.0%}")
    print(note)
    warnings.warn(note, stacklevel=1)
    ratio, base_ratio = counts["fm"] / counts["ism"], base["fm"] / base["ism"]
    assert ratio <= OTHER_COMPILER_RATIO * base_ratio, (
        f"fm / ism = {ratio:.3f}, more than {OTHER_COMPILER_RATIO - 1:.0%} over the "
        f"baseline's {base_ratio:.3f} ({note})")
    for m in METHODS:
        assert counts[m] <= OTHER_COMPILER_GROWTH * base[m], (
            f"{m}: {counts[m]:,.0f} instructions per frame, more than "
            f"{OTHER_COMPILER_GROWTH - 1:.0%} over the baseline {base[m]:,} ({note})")


if __name__ == "__main__":
    if sys.argv[1:] != ["--update"]:
        sys.exit(__doc__)
    BASELINE.write_text(json.dumps({"compiler": compiler_of(FRAME),
                                    **{m: round(instructions_per_frame(m)) for m in METHODS}},
                                   indent=1) + "\n")
    print(BASELINE.read_text(), end="")
