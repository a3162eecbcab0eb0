"""Builds sonarbridge._sonarmap: cffi out-of-line API mode, compiled against
include/sonarmap.h so the C compiler checks every declaration.

The cdef is the header itself, between its "cdef begin" and "cdef end"
markers, with comments and preprocessor lines removed and the compile-time
limits left to the compiler (``...``), so the two cannot drift apart.
"""
from __future__ import annotations

import os
import re
from pathlib import Path

import cffi

# The repository (or sdist) root, where setup.py, include/ and src/ are:
# setuptools wants source paths relative to it.
ROOT = Path(__file__).absolute().parents[2]
HEADER = ROOT / "include" / "sonarmap.h"
LIMITS = ("SM_MAX_SENSORS", "SM_MAX_CONE_CELLS", "SM_MAX_DIST_BINS",
          "SM_FRAME_NO_ECHO_MM", "SM_FRAME_MAX_SENSORS", "SM_FRAME_MAX_BYTES",
          "SM_FRAME_HEADER_BYTES", "SM_VERSION_MAJOR", "SM_VERSION_MINOR",
          "SM_FRAME_VERSION", "SM_FRAME_SYNC0", "SM_FRAME_SYNC1",
          "SM_FRAME_FLAG_POSE_VALID", "SM_FRAME_FLAG_SIMULATED",
          "SM_FRAME_FLAG_ODOM_RESET")
# Float limits: cffi takes a macro's value as a constant of the declared type.
FLOAT_LIMITS = ("SM_RESOLUTION_MIN_M", "SM_RESOLUTION_MAX_M")


def cdef_from_header(text: str) -> str:
    """The declarations of the public header, in a form cffi parses."""
    body = text.split("--- cdef begin ---", 1)[1].split("/* --- cdef end", 1)[0]
    body = body.split("*/", 1)[1]  # the rest of the marker's comment
    body = re.sub(r"/\*.*?\*/", "", body, flags=re.S)
    body = "\n".join(line for line in body.splitlines()
                     if not line.lstrip().startswith("#"))
    # Array bounds come from the limit macros: let the compiler fill them.
    body = re.sub(r"\[\s*SM_[A-Z_]+(\s*[+*]\s*[0-9A-Z_]+)?\s*\]", "[...]", body)
    consts = "\n".join(f"#define {name} ..." for name in LIMITS
                       if re.search(rf"#define\s+{name}\b", text))
    consts += "".join(f"\nstatic const float {name};" for name in FLOAT_LIMITS
                      if re.search(rf"#define\s+{name}\b", text))
    return consts + "\n" + body


ffibuilder = cffi.FFI()
ffibuilder.cdef(cdef_from_header(HEADER.read_text()))
ffibuilder.set_source(
    "sonarbridge._sonarmap",
    '#include "sonarmap.h"',
    sources=[os.path.relpath(p, ROOT) for p in sorted((ROOT / "src").glob("*.c"))],
    include_dirs=[str(ROOT / "include"), str(ROOT / "src")],
    extra_compile_args=["-std=c99", "-O2"],
    libraries=["m"],
)

if __name__ == "__main__":
    ffibuilder.compile(verbose=True)
