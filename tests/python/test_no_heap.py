"""The library never allocates and keeps no mutable static state: proven
by the symbols of the shared library, not claimed."""
from __future__ import annotations

import shutil
import subprocess

import pytest

from conftest import ROOT

LIB = ROOT / "build" / "libsonarmap.so"


def symbols(*flags: str) -> list[list[str]]:
    out = subprocess.run(["nm", *flags, str(LIB)], check=True, capture_output=True, text=True)
    return [line.split() for line in out.stdout.splitlines() if line.strip()]


@pytest.fixture(autouse=True)
def need_library():
    assert shutil.which("nm"), "nm (binutils) is required"
    assert LIB.is_file(), f"{LIB} missing: run make"


def test_no_allocator_symbols():
    undefined = {s[-1].split("@")[0] for s in symbols("-u", "-D")}
    assert undefined, "nm listed nothing: the check would be vacuous"
    assert "expf" in undefined  # the check sees real imports
    assert not undefined & {"malloc", "calloc", "realloc", "free", "aligned_alloc",
                            "posix_memalign", "strdup"}


def test_no_writable_static_data():
    # B/b: .bss, D/d: .data. Toolchain-owned symbols (crt, GOT) excluded.
    own = [s for s in symbols("--defined-only") if len(s) == 3 and s[1] in "BbDd"
           and s[2].startswith("sm_")]
    assert own == []
    local = [s for s in symbols("--defined-only") if len(s) == 3 and s[1] in "BbDd"
             and not s[2].startswith(("_", "completed", "__"))]
    assert local == [], f"mutable static state: {local}"
