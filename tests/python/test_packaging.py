"""The package as a new user gets it: built into an sdist and a wheel,
installed into a fresh virtual environment, run from an empty folder."""
from __future__ import annotations

import json
import os
import stat
import subprocess
import sys
import tarfile
import zipfile
from pathlib import Path

import pytest

from conftest import ROOT

PY = sys.executable


@pytest.fixture(scope="module")
def dist(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("dist")
    pytest.importorskip("build")
    subprocess.run([PY, "-m", "build", "--no-isolation", "--outdir", str(out), str(ROOT)],
                   check=True, capture_output=True, timeout=600)
    return out


def test_sdist_has_what_the_build_needs_and_no_symlinks(dist):
    (sdist,) = dist.glob("*.tar.gz")
    with tarfile.open(sdist) as t:
        members = t.getmembers()
    names = {m.name.split("/", 1)[1] for m in members if "/" in m.name}
    assert not [m.name for m in members if m.issym() or m.islnk()]
    for needed in ("include/sonarmap.h", "src/mapper.c", "src/sm_internal.h", "firmware_sim/main.c",
                   "sim/sim.h", "sim/sonar.c",
                   "worlds/doorway.yaml", "worlds/doorway.pgm", "worlds/doorway_route.csv",
                   "python/sonarbridge/rigs/pioneer-p3dx.toml", "setup.py", "pyproject.toml"):
        assert needed in names, needed


def test_wheel_carries_the_simulator_worlds_and_rigs(dist):
    (wheel,) = dist.glob("*.whl")
    with zipfile.ZipFile(wheel) as z:
        infos = {i.filename: i for i in z.infolist()}
    sim = infos["sonarbridge/firmware_sim"]
    assert stat.S_IMODE(sim.external_attr >> 16) & stat.S_IXUSR
    for needed in ("sonarbridge/worlds/doorway.yaml", "sonarbridge/worlds/office.pgm",
                   "sonarbridge/rigs/pioneer-p3dx.toml"):
        assert needed in infos
    assert any(n.startswith("sonarbridge/_sonarmap") for n in infos)


def test_sdist_installs_in_a_clean_venv_and_simulates_from_an_empty_folder(dist, tmp_path):
    (sdist,) = dist.glob("*.tar.gz")
    venv = tmp_path / "venv"
    subprocess.run([PY, "-m", "venv", str(venv)], check=True, timeout=300)
    pip = subprocess.run([str(venv / "bin" / "python"), "-m", "pip", "install", "-q", str(sdist)],
                         capture_output=True, text=True, timeout=900)
    if pip.returncode != 0 and "No matching distribution" in pip.stderr:
        pytest.skip("no package index reachable for the build dependencies")
    assert pip.returncode == 0, pip.stderr
    empty = tmp_path / "empty"
    empty.mkdir()
    env = {k: v for k, v in os.environ.items() if not k.endswith("FIRMWARE_SIM")}
    env["PATH"] = f"{venv / 'bin'}:/usr/bin:/bin"
    res = subprocess.run(["sonarbridge", "--simulate", "--frames", "50", "--out", "x.pgm",
                          "--stats-json", "s.json"], cwd=empty, env=env, capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert json.loads((empty / "s.json").read_text())["updates"] == 50
    assert {p.name for p in empty.iterdir()} == {"x.pgm", "x.yaml", "x.png", "s.json"}
    # The simulator itself, for a robot-less serial setup or logs of one's own.
    world = venv / "lib" / f"python{sys.version_info[0]}.{sys.version_info[1]}" / \
        "site-packages" / "sonarbridge" / "worlds" / "office.yaml"
    sim = subprocess.run(["sonarbridge-sim", "--world", str(world), "--fast", "--frames", "20",
                          "--out", "o.log"], cwd=empty, env=env, capture_output=True, text=True,
                         timeout=60)
    assert sim.returncode == 0, sim.stderr
    assert (empty / "o.log").stat().st_size > 20 * 30
