"""The parts of the build pyproject.toml cannot say: the cffi extension
compiled from include/ and src/, firmware_sim (with sim/, the simulated
world and sonar) compiled into the package as an executable, and the
shipped worlds copied into it. The repository keeps one copy of each
(src/, sim/, firmware_sim/, worlds/); the sdist carries them
(MANIFEST.in) and the wheel holds the built results."""
from __future__ import annotations

import shutil
from pathlib import Path

from setuptools import find_packages, setup
from setuptools.command.build_ext import build_ext
from setuptools.command.build_py import build_py
from setuptools.errors import CompileError, LinkError

ROOT = Path(__file__).parent
WORLD_FILES = ("*.yaml", "*.pgm", "*.csv")


class BuildPyWithWorlds(build_py):
    """Copies worlds/ into sonarbridge/worlds/ of the build."""

    def run(self) -> None:
        super().run()
        dest = Path(self.build_lib) / "sonarbridge" / "worlds"
        dest.mkdir(parents=True, exist_ok=True)
        for pattern in WORLD_FILES:
            for src in sorted((ROOT / "worlds").glob(pattern)):
                shutil.copy2(src, dest / src.name)


class BuildExtWithSimulator(build_ext):
    """Builds the cffi extension, then firmware_sim (firmware_sim/*.c,
    sim/*.c and src/*.c) as sonarbridge/firmware_sim with the same C compiler."""

    def run(self) -> None:
        super().run()
        out_dir = Path("python" if self.inplace else self.build_lib) / "sonarbridge"
        sources = [str(p.relative_to(ROOT)) for folder in ("firmware_sim", "sim", "src")
                   for p in sorted((ROOT / folder).glob("*.c"))]
        try:
            objects = self.compiler.compile(
                sources, output_dir=str(Path(self.build_temp) / "firmware_sim"),
                macros=[("_POSIX_C_SOURCE", "200809L")], include_dirs=["include", "src", "sim"],
                extra_postargs=["-std=c99", "-O2"])
            self.compiler.link_executable(objects, "firmware_sim", output_dir=str(out_dir),
                                          libraries=["m"])
        except (CompileError, LinkError) as exc:
            # A host without Linux's pty/inotify calls still gets the mapper
            # and the bridge; --simulate then says the simulator is missing.
            self.warn(f"firmware_sim not built ({exc}): --simulate will not work")


setup(
    package_dir={"": "python"},
    packages=find_packages("python", include=["sonarbridge", "sonarbridge.*"]),
    package_data={"sonarbridge": ["rigs/*.toml"]},
    cffi_modules=["python/sonarbridge/_build_ffi.py:ffibuilder"],
    cmdclass={"build_py": BuildPyWithWorlds, "build_ext": BuildExtWithSimulator},
    # Beside the Makefile's build/ outputs, not among them.
    options={"build": {"build_base": "build/python"}},
)
