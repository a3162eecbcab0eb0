"""README.md as written: its first session, its rig file, its Python and C
snippets run verbatim in an empty folder (the venv as `.venv` beside them,
HOME pointed at the folder so that `make install PREFIX=$HOME/.local`
stays in it). Blocks not run here are run elsewhere: `make demo`/`make
test` by make itself, the venv install by test_packaging.py."""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import sonarbridge as sb
from conftest import ROOT

README = (ROOT / "README.md").read_text()
BLOCKS = re.findall(r"^```(\w+)\n(.*?)^```", README, flags=re.S | re.M)
VENV = Path(sys.executable).parent.parent


def block(lang: str, containing: str) -> str:
    found = [text for kind, text in BLOCKS if kind == lang and containing in text]
    assert len(found) == 1, f"one {lang} block with {containing!r}"
    return found[0]


@pytest.fixture
def folder(tmp_path) -> Path:
    (tmp_path / ".venv").symlink_to(VENV)
    return tmp_path


def run_sh(script: str, cwd: Path, **env: str) -> subprocess.CompletedProcess:
    full_env = {k: v for k, v in os.environ.items() if not k.endswith("FIRMWARE_SIM")}
    full_env.update(MPLBACKEND="Agg", HOME=str(cwd), **env)
    full_env.pop("VIRTUAL_ENV", None)
    return subprocess.run(["bash", "-e", "-x", "-c", script], cwd=cwd, env=full_env,
                          capture_output=True, text=True, timeout=600)


def test_first_session_runs_as_written(folder):
    res = run_sh(block("sh", "sonarbridge --simulate --out doorway.pgm"), folder)
    assert res.returncode == 0, res.stderr
    assert "the replay is the same map" in res.stdout
    for name in ("doorway.pgm", "doorway.png", "office.pgm", "office.log.meta.json",
                 "again.pgm", "office_track.png"):
        assert (folder / name).is_file(), name


def test_rig_file_example_is_read_by_the_bridge_and_the_simulator(folder):
    (folder / "front3.toml").write_text(block("toml", 'name = "front3"'))
    rig = sb.Rig.from_toml(folder / "front3.toml")
    assert rig.name == "front3" and len(rig) == 3
    assert [round(s.z_max_m, 3) for s in rig.sensors] == [5.0] * 3
    res = run_sh("source .venv/bin/activate\n"
                 "sonarbridge --simulate --rig front3.toml --frames 50 --out f.pgm", folder)
    assert res.returncode == 0, res.stderr


def test_rig_table_lists_every_sensor_key():
    from dataclasses import fields
    table = README[README.index("## Rig files"):README.index("## Python")]
    for f in fields(sb.Sensor):
        key = f.name.replace("_rad", "_deg") if f.name.endswith("_rad") else f.name
        assert f"`{key}`" in table, key


def test_python_snippet_runs(folder, monkeypatch):
    monkeypatch.chdir(folder)
    exec(compile(block("python", "import sonarbridge as sb"), "README.md", "exec"), {})
    assert sb.load_map(folder / "map.yaml").probability.shape == (200, 200)


def test_c_snippet_is_the_example_program():
    text = (ROOT / "examples" / "minimal.c").read_text()
    assert block("c", "sm_mapper_init") == text[text.index("#include <math.h>"):]


@pytest.mark.skipif(not shutil.which("pkg-config") or not shutil.which("cc"),
                    reason="needs cc and pkg-config (README: what you need)")
def test_c_snippet_links_in_the_tree_and_after_make_install(folder):
    (folder / "app.c").write_text(block("c", "sm_mapper_init"))
    (folder / "include").symlink_to(ROOT / "include")
    (folder / "build").symlink_to(ROOT / "build")
    script = block("sh", "make install PREFIX=$HOME/.local")
    # make runs where the Makefile is; everything else as written.
    script = re.sub(r"^make ", f"make -s -C {ROOT} ", script, flags=re.M)
    res = run_sh(script, folder)
    assert res.returncode == 0, res.stderr
    assert res.stdout.count("readings applied") == 2, res.stdout
    assert (folder / ".local" / "lib" / "pkgconfig" / "sonarmap.pc").is_file()
    assert (folder / ".local" / "include" / "sonarmap.h").is_file()
