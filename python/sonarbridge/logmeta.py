"""What a frame log was mapped with: rig, map geometry, method and
parameters, in a sidecar ``LOG.meta.json`` beside the log, so that
``--replay LOG`` rebuilds the recorded map bit for bit with no flags.

The log itself stays the bytes that came off the wire (any decoder reads
it, and a log cut short is still a log); the sidecar is written atomically
when recording starts. Importers that write logs call write_meta() too.
Format: docs/protocol.md, "Log metadata".
"""
from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from .mapio import write_atomically
from .mapper import PARAMS, Mapper
from .rig import Rig

FORMAT = "sonarbridge-log-meta"
VERSION = 1


def meta_path(log_path: str | Path) -> Path:
    """The sidecar of a log: ``LOG.meta.json`` beside it."""
    p = Path(log_path)
    return p.with_name(p.name + ".meta.json")


@dataclass(frozen=True)
class LogMeta:
    """How a log's map is made. ``frames`` caps the frames applied (the
    recording's ``--frames``), None for all."""

    rig: Rig
    method: str
    params: dict[str, float]
    resolution_m: float
    cols: int
    rows: int
    origin: tuple[float, float]
    protocol: str = "native"
    frames: int | None = None
    source: str = ""

    @property
    def width_m(self) -> float:
        return self.cols * self.resolution_m

    @property
    def height_m(self) -> float:
        return self.rows * self.resolution_m

    def mapper(self) -> Mapper:
        """A fresh mapper with exactly this geometry, rig and parameters."""
        return Mapper(self.width_m, self.height_m, self.resolution_m, self.origin, self.rig,
                      method=self.method, **self.params)

    @classmethod
    def of(cls, mapper: Mapper, protocol: str = "native", frames: int | None = None,
           source: str = "") -> "LogMeta":
        rows, cols = mapper.shape
        return cls(mapper.rig, mapper.method, exact_params(mapper), mapper.resolution, cols, rows,
                   mapper.origin, protocol, frames, source)


def _number(v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ValueError(f"parameter value {v!r} is not a number")
    return v


def exact_params(mapper: Mapper) -> dict[str, float]:
    """The mapper's parameters as the float32 values it holds: Mapper.params
    rounds them to 7 digits for people, which need not read back to the
    same float32, and a replay must get the same bits."""
    out: dict[str, float] = {}
    for key, (sub, fld) in PARAMS.items():
        c = mapper._c_params
        out[key] = getattr(getattr(c, sub) if sub else c, fld)   # int fields stay int
    return out


def write_meta(log_path: str | Path, meta: LogMeta) -> Path:
    """Writes the sidecar of ``log_path`` atomically; returns its path."""
    rig = {"name": meta.rig.name, "sensor": [asdict(s) for s in meta.rig.sensors]}
    doc = {"format": FORMAT, "version": VERSION, "protocol": meta.protocol,
           "source": meta.source, "method": meta.method, "params": meta.params,
           "grid": {"resolution_m": meta.resolution_m, "cols": meta.cols, "rows": meta.rows,
                    "origin_m": list(meta.origin)},
           "frames": meta.frames, "rig": rig}
    path = meta_path(log_path)
    write_atomically({path: (json.dumps(doc, indent=1) + "\n").encode()})
    return path


def read_meta(log_path: str | Path) -> LogMeta | None:
    """The sidecar of ``log_path``, None if there is none; ValueError with
    the file named if it is unreadable or inconsistent."""
    path = meta_path(log_path)
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        return None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"log metadata {path}: {exc}") from None
    try:
        if doc.get("format") != FORMAT or doc.get("version") != VERSION:
            raise ValueError(f"not {FORMAT} version {VERSION}")
        grid = doc["grid"]
        origin = tuple(float(v) for v in grid["origin_m"])
        frames = doc.get("frames")
        meta = LogMeta(Rig.from_dict(doc["rig"], where=f"{path} rig"), str(doc["method"]),
                       {str(k): _number(v) for k, v in doc["params"].items()},
                       float(grid["resolution_m"]), int(grid["cols"]), int(grid["rows"]),
                       (origin[0], origin[1]), str(doc.get("protocol", "native")),
                       None if frames is None else int(frames), str(doc.get("source", "")))
    except (KeyError, TypeError, IndexError) as exc:
        raise ValueError(f"log metadata {path}: missing or bad field {exc}") from None
    except ValueError as exc:
        raise ValueError(f"log metadata {path}: {exc}") from None
    if not (meta.resolution_m > 0 and meta.cols > 0 and meta.rows > 0 and
            all(math.isfinite(v) for v in meta.origin)):
        raise ValueError(f"log metadata {path}: impossible grid")
    return meta

