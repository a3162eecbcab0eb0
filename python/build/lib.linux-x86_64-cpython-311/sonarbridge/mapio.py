"""Maps on disk in the formats the ecosystem reads: ROS map_server PGM +
YAML pairs (maps we write, worlds we load) and PNG for people."""
from __future__ import annotations

import os
import struct
import tempfile
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class GridMap:
    """An occupancy map: probabilities (rows, cols), row 0 at the lowest y."""

    probability: np.ndarray
    resolution: float
    origin: tuple[float, float]

    @property
    def occupied(self) -> np.ndarray:
        return self.probability > 0.5


def png_bytes(image: np.ndarray) -> bytes:
    """PNG of an 8-bit grey (rows, cols) or RGB (rows, cols, 3) image, top row first."""
    img = np.ascontiguousarray(image, dtype=np.uint8)
    if img.ndim == 2:
        colour = 0
    elif img.ndim == 3 and img.shape[2] == 3:
        colour = 2
    else:
        raise ValueError("PNG needs a (rows, cols) or (rows, cols, 3) image")
    rows, cols = img.shape[:2]
    raw = np.concatenate([np.zeros((rows, 1), np.uint8), img.reshape(rows, -1)], axis=1)

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (struct.pack(">I", len(data)) + kind + data +
                struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))

    header = struct.pack(">IIBBBBB", cols, rows, 8, colour, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) +
            chunk(b"IDAT", zlib.compress(raw.tobytes(), 6)) + chunk(b"IEND", b""))


def to_pixels(probability: np.ndarray) -> np.ndarray:
    """map_server greys (negate 0: occupancy = (255 - pixel) / 255), top row first."""
    p = np.clip(np.nan_to_num(probability, nan=0.5), 0.0, 1.0)
    return np.flipud(np.rint(255.0 * (1.0 - p)).astype(np.uint8))


PNG_MIN_WIDTH_PX = 480


def for_people(pixels: np.ndarray) -> np.ndarray:
    """The PNG copy, cells blown up to whole pixels so that small maps are
    at least PNG_MIN_WIDTH_PX wide (the PGM keeps one pixel per cell)."""
    scale = max(1, -(-PNG_MIN_WIDTH_PX // pixels.shape[1]))
    return np.kron(pixels, np.ones((scale, scale), np.uint8)) if scale > 1 else pixels


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _write_atomically(files: dict[Path, bytes]) -> list[Path]:
    """Writes every file to a temporary beside it, then renames them one
    after another: each file is the old one or the new one, never half
    written. (The renames are not one transaction: a crash between them can
    leave a new PGM beside the previous YAML, which still describes it.)"""
    temps: list[tuple[str, Path]] = []
    mode = 0o666 & ~_umask()  # mkstemp makes 0600; maps are for others to read
    try:
        for path, data in files.items():
            fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
            temps.append((tmp, path))
            with os.fdopen(fd, "wb") as f:
                f.write(data)
                f.flush()
                os.fchmod(f.fileno(), mode)
                os.fsync(f.fileno())
        for tmp, path in temps:
            os.replace(tmp, path)
    finally:
        for tmp, _ in temps:
            if os.path.exists(tmp):
                os.unlink(tmp)
    return list(files)


def map_yaml(image_name: str, resolution: float, origin: tuple[float, float],
             occupied_thresh: float, free_thresh: float) -> str:
    return (f"image: {image_name}\nmode: trinary\nresolution: {resolution:.6g}\n"
            f"origin: [{origin[0]:.6g}, {origin[1]:.6g}, 0.0]\nnegate: 0\n"
            f"occupied_thresh: {occupied_thresh:.6g}\nfree_thresh: {free_thresh:.6g}\n")


def save_map(path: str | Path, probability: np.ndarray, resolution: float,
             origin: tuple[float, float], occupied_thresh: float = 0.7,
             free_thresh: float = 0.3) -> list[Path]:
    """Writes stem.pgm + stem.yaml (ROS map_server) and stem.png."""
    path = Path(path)
    stem = path.with_suffix("")
    pixels = to_pixels(probability)
    rows, cols = pixels.shape
    pgm = f"P5\n# sonarbridge map\n{cols} {rows}\n255\n".encode() + pixels.tobytes()
    yaml = map_yaml(stem.with_suffix(".pgm").name, resolution, origin, occupied_thresh, free_thresh)
    return _write_atomically({stem.with_suffix(".pgm"): pgm,
                              stem.with_suffix(".yaml"): yaml.encode(),
                              stem.with_suffix(".png"): png_bytes(for_people(pixels))})


def _parse_yaml(text: str, where: Path) -> dict[str, str]:
    """The flat key: value subset that map_server YAML files use."""
    out: dict[str, str] = {}
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        key, sep, value = line.partition(":")
        if not sep:
            raise ValueError(f"{where}: cannot read line {line!r}")
        out[key.strip()] = value.strip().strip("'\"")
    return out


def _read_pgm(path: Path) -> np.ndarray:
    data = path.read_bytes()
    tokens: list[bytes] = []
    pos = 0
    while len(tokens) < 4:
        while pos < len(data) and data[pos:pos + 1].isspace():
            pos += 1
        if data[pos:pos + 1] == b"#":
            pos = data.index(b"\n", pos)
            continue
        start = pos
        while pos < len(data) and not data[pos:pos + 1].isspace():
            pos += 1
        if start == pos:
            raise ValueError(f"{path}: truncated PGM header")
        tokens.append(data[start:pos])
    magic, cols, rows, maxval = tokens[0], int(tokens[1]), int(tokens[2]), int(tokens[3])
    if magic == b"P5":
        if maxval > 255:
            raise ValueError(f"{path}: 16-bit PGM not supported")
        pixels = np.frombuffer(data, np.uint8, rows * cols, pos + 1)
    elif magic == b"P2":
        pixels = np.array(data[pos:].split()[:rows * cols], dtype=np.int64)
        if pixels.size != rows * cols:
            raise ValueError(f"{path}: truncated PGM")
    else:
        raise ValueError(f"{path}: not a PGM (P5 or P2)")
    return pixels.reshape(rows, cols).astype(np.float64) / maxval


def load_map(path: str | Path) -> GridMap:
    """Reads a map_server pair, given the YAML or the PGM with its YAML
    beside it under the same stem. Dark is occupied (negate 0)."""
    path = Path(path)
    yaml_path = path if path.suffix in (".yaml", ".yml") else path.with_suffix(".yaml")
    meta = _parse_yaml(yaml_path.read_text(), yaml_path)
    try:
        image = yaml_path.parent / meta["image"]
        resolution = float(meta["resolution"])
        origin = [float(v) for v in meta["origin"].strip("[]").split(",")]
        negate = int(meta.get("negate", "0"))
    except (KeyError, ValueError) as exc:
        raise ValueError(f"{yaml_path}: missing or bad field {exc}") from None
    grey = _read_pgm(image)
    occupancy = grey if negate else 1.0 - grey
    return GridMap(np.flipud(occupancy).astype(np.float32), resolution, (origin[0], origin[1]))
