"""Sonar logs: recorded by firmware_sim, replayed through the native
decoder into a mapper -- the path of ``python -m sonarbridge --replay``."""
from __future__ import annotations

import subprocess
from pathlib import Path
from typing import Sequence

from ..errors import InputError
from ..mapper import Mapper
from ..protocol import Frame, NativeDecoder
from .configs import SONAR_CONDITIONS



def record(fwsim: str, world_yaml: Path, seed: int, condition: str, out: Path,
           frames: int | None = None, extra: Sequence[str] = ()) -> Path:
    """firmware_sim --fast --out LOG with the paper's settings (its defaults:
    sigma 0.1 m, p_max 0.8, sigma_phi 0.5 rad) plus the condition's options
    and any extra firmware_sim arguments."""
    cmd = [fwsim, "--world", str(world_yaml), "--out", str(out), "--fast", "--seed", str(seed),
           *SONAR_CONDITIONS[condition], *extra]
    if frames is not None:
        cmd += ["--frames", str(frames)]
    subprocess.run(cmd, check=True, capture_output=True, timeout=300)
    return out


def decode(log: Path) -> list[Frame]:
    """Every frame of a log, in order, through the native decoder."""
    dec = NativeDecoder()
    frames = [f for f in dec.feed(log.read_bytes()) if f.pose_valid]
    if dec.stats.crc_errors or dec.stats.bad_headers:
        raise InputError(f"{log}: damaged frames ({dec.stats})")
    return frames


def replay(mapper: Mapper, frames: Sequence[Frame], held_out_every: int = 0) -> Mapper:
    """Applies the frames with Mapper.update; with held_out_every = k,
    frames k-1, 2k-1, ... are left out (see heldout.held_out)."""
    for i, frame in enumerate(frames):
        if held_out_every and i % held_out_every == held_out_every - 1:
            continue
        mapper.update(frame.pose, frame.ranges_m)
    return mapper
