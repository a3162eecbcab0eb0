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
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from .errors import InputError, SonarbridgeError
from .mapper import PARAMS, Mapper
from .outputs import refuse_other_kind, write_atomically
from .protocol import holds_frames
from .rig import Rig, as_float

FORMAT = "sonarbridge-log-meta"
VERSION = 1


def meta_path(log_path: str | Path) -> Path:
    """The sidecar of a log: ``LOG.meta.json`` beside it."""
    p = Path(log_path)
    return p.with_name(p.name + ".meta.json")


@dataclass(frozen=True)
class Grid:
    """A map's geometry: cells of resolution_m, cols x rows, lower-left corner at origin."""

    resolution_m: float
    cols: int
    rows: int
    origin: tuple[float, float]

    @property
    def width_m(self) -> float:
        return self.cols * self.resolution_m

    @property
    def height_m(self) -> float:
        return self.rows * self.resolution_m


@dataclass(frozen=True)
class LogMeta:
    """How a log's map is made. What a writer does not know stays None (an
    importer may know the rig but not the map): the replay then takes the
    command line's value or the default. ``params`` are mapper keywords
    (empty: the library defaults); ``frames`` caps the frames applied (the
    recording's ``--frames``), None for all."""

    rig: Rig
    method: str | None = None
    params: dict[str, float] = field(default_factory=dict)
    grid: Grid | None = None
    protocol: str = "native"
    frames: int | None = None
    source: str = ""

    def mapper(self) -> Mapper:
        """A fresh mapper with exactly this geometry, rig and parameters."""
        if self.grid is None or self.method is None:
            raise InputError("the log metadata has no map geometry or method")
        g = self.grid
        return Mapper(g.width_m, g.height_m, g.resolution_m, g.origin, self.rig,
                      method=self.method, **self.params)

    @classmethod
    def of(cls, mapper: Mapper, protocol: str = "native", frames: int | None = None,
           source: str = "") -> "LogMeta":
        """Everything about a mapper, to the bit."""
        rows, cols = mapper.shape
        return cls(mapper.rig, mapper.method, exact_params(mapper),
                   Grid(mapper.resolution, cols, rows, mapper.origin), protocol, frames, source)


def _number(key: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise InputError(f"params: {key} = {v!r} is not a number")
    if isinstance(v, int) and math.isinf(as_float(v)):
        raise InputError(f"params: {key} is an integer past float's range")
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


def meta_bytes(meta: LogMeta) -> bytes:
    """The sidecar's text (docs/protocol.md, "Log metadata")."""
    rig = {"name": meta.rig.name, "sensor": [asdict(s) for s in meta.rig.sensors]}
    g = meta.grid
    grid = None if g is None else {"resolution_m": g.resolution_m, "cols": g.cols,
                                   "rows": g.rows, "origin_m": list(g.origin)}
    doc = {"format": FORMAT, "version": VERSION, "protocol": meta.protocol,
           "source": meta.source, "method": meta.method, "params": meta.params,
           "grid": grid, "frames": meta.frames, "rig": rig}
    return (json.dumps(doc, indent=1) + "\n").encode()


def write_meta(log_path: str | Path, meta: LogMeta) -> Path:
    """Writes the sidecar of ``log_path`` atomically; returns its path."""
    path = meta_path(log_path)
    write_atomically({path: meta_bytes(meta)})
    return path


def _params(doc: Any) -> dict[str, float]:
    """The sidecar's mapper parameters: known keys with numbers (their
    ranges are the mapper's to check)."""
    if not isinstance(doc, dict):
        raise InputError(f"params must be an object, not {doc!r}")
    for key in doc:
        if key not in PARAMS:
            raise InputError(f"params: unknown key {key!r} (known: {', '.join(PARAMS)})")
    return {str(k): _number(k, v) for k, v in doc.items()}


def _finite(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(as_float(v))


def _whole(v: Any, least: int, below: float = 2**31) -> bool:
    return _finite(v) and v == int(v) and least <= v < below


def read_meta(log_path: str | Path) -> LogMeta | None:
    """The sidecar of ``log_path``, None if there is none; InputError with
    the file named if it is unreadable or inconsistent."""
    path = meta_path(log_path)
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        return None
    except IsADirectoryError:
        raise InputError(f"log metadata {path}: a folder, not a sidecar (move it aside)") from None
    except OSError as exc:
        raise InputError(f"log metadata {path}: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise InputError(f"log metadata {path}: not text (byte {exc.start + 1} is not UTF-8): "
                         f"not a sidecar") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"log metadata {path}: not JSON (line {exc.lineno} column {exc.colno}: "
                         f"{exc.msg}): damaged, or not a sidecar") from None
    except ValueError:
        # int()'s refusal, which json lets out, of an integer of more than
        # sys.get_int_max_str_digits() digits.
        raise InputError(f"log metadata {path}: an integer of too many digits") from None
    except RecursionError:
        raise InputError(f"log metadata {path}: arrays or objects nested too deeply") from None
    try:
        if not isinstance(doc, dict) or doc.get("format") != FORMAT or doc.get("version") != VERSION:
            raise InputError(f"not {FORMAT} version {VERSION}")
        grid = None
        if doc.get("grid") is not None:
            g = doc["grid"]
            if not isinstance(g, dict):
                raise InputError("grid must be an object with resolution_m, cols, rows, origin_m")
            origin = g.get("origin_m")
            if not (isinstance(origin, list) and len(origin) == 2 and all(_finite(v) for v in origin)):
                raise InputError(f"grid.origin_m = {origin!r}: want two finite numbers [x, y] in metres")
            if not (_finite(g.get("resolution_m")) and g["resolution_m"] > 0):
                raise InputError(f"grid.resolution_m = {g.get('resolution_m')!r}: want a number > 0")
            for key in ("cols", "rows"):
                if not _whole(g.get(key), 1):
                    raise InputError(f"grid.{key} = {g.get(key)!r}: want a whole number >= 1")
            grid = Grid(float(g["resolution_m"]), int(g["cols"]), int(g["rows"]),
                        (float(origin[0]), float(origin[1])))
        method = doc.get("method")
        frames = doc.get("frames")
        if frames is not None and not _whole(frames, 1, math.inf):   # --frames has no cap
            raise InputError(f"frames = {frames!r}: want a whole number >= 1")
        return LogMeta(Rig.from_dict(doc["rig"], where=f"{path} rig"),
                       None if method is None else str(method),
                       _params(doc.get("params") or {}),
                       grid, str(doc.get("protocol", "native")),
                       None if frames is None else int(frames), str(doc.get("source", "")))
    except SonarbridgeError as exc:
        # A rig error already names the file and key; others get the file here.
        if str(path) in str(exc):
            raise
        raise InputError(f"log metadata {path}: {exc}") from None
    except (KeyError, TypeError, IndexError, AttributeError) as exc:
        raise InputError(f"log metadata {path}: missing or bad field {exc}") from None
    except ValueError as exc:
        raise InputError(f"log metadata {path}: {exc}") from None


def refuse_non_log(name: str, path: str | Path) -> None:
    """UsageError (refuse_other_kind) unless `path` is new, empty or a frame
    log: checked packets of any protocol in its head, or its sidecar beside
    it (--record and import -o replace only a log)."""
    refuse_other_kind(name, Path(path), lambda head: holds_frames(head) or meta_path(path).is_file(),
                      "a frame log")
