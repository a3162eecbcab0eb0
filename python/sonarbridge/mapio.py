"""Maps on disk in the formats the ecosystem reads: ROS map_server PGM +
YAML pairs (maps we write, worlds we load) and PNG for people."""
from __future__ import annotations

import math
import os
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import InputError
from .outputs import target, write_atomically


# map_server's occupied_thresh where a world's YAML leaves it out.
OCCUPIED_THRESH = 0.65


@dataclass(frozen=True)
class GridMap:
    """An occupancy map: probabilities (rows, cols), row 0 at the lowest y."""

    probability: np.ndarray
    resolution: float
    origin: tuple[float, float]
    occupied_thresh: float = OCCUPIED_THRESH

    @property
    def occupied(self) -> np.ndarray:
        """map_server's rule (docs/sonar.md, "Reading a world"), as sim/rosmap.c's
        sim_map_occupied: occupied iff p > occupied_thresh; free and unknown
        cells are both not occupied."""
        return self.probability > self.occupied_thresh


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


def for_people(pixels: np.ndarray, resolution: float | None = None) -> np.ndarray:
    """The PNG copy, cells blown up to whole pixels so that small maps are
    at least PNG_MIN_WIDTH_PX wide (the PGM keeps one pixel per cell), with
    a scale bar in the lower left corner when the resolution is given."""
    scale = max(1, -(-PNG_MIN_WIDTH_PX // pixels.shape[1]))
    img = np.kron(pixels, np.ones((scale, scale), np.uint8)) if scale > 1 else pixels.copy()
    if resolution is not None:
        draw_scale_bar(img, scale / resolution)
    return img


def scale_bar_length_m(width_m: float) -> float:
    """The longest 1, 2 or 5 x 10^k metres that fits a quarter of the width."""
    target = width_m / 4
    power = 10.0 ** math.floor(math.log10(target))
    return max(m * power for m in (1, 2, 5) if m * power <= target)


# 5-row glyphs of what a scale label needs, rows top first (3 wide, "m" 5).
_GLYPHS = {
    "0": "111101101101111", "1": "010110010010111", "2": "111001111100111",
    "3": "111001111001111", "4": "101101111001001", "5": "111100111001111",
    "6": "111100111101111", "7": "111001001001001", "8": "111101111101111",
    "9": "111101111001111", ".": "000000000000010", " ": "000000000000000",
    "c": "000000111100111", "m": "0000000000111101010110101",
}


def _glyph(ch: str) -> np.ndarray:
    bits = _GLYPHS[ch]
    return np.array([int(b) for b in bits], np.uint8).reshape(5, len(bits) // 5)


def _label(length_m: float) -> str:
    if length_m < 1:
        return f"{length_m * 100:g} cm"
    return f"{length_m:g} m"


def draw_scale_bar(img: np.ndarray, px_per_m: float) -> None:
    """Draws a black bar with its length in metres on a white box, in place
    (an 8-bit grey image, top row first); nothing if the image is too small."""
    rows, cols = img.shape
    length_m = scale_bar_length_m(cols / px_per_m)
    bar_px = int(round(length_m * px_per_m))
    k = max(1, cols // 240)               # glyph pixel size
    glyphs = [_glyph(ch) for ch in _label(length_m)]
    text_w, text_h = k * (sum(g.shape[1] + 1 for g in glyphs) - 1), 5 * k
    pad = 2 * k
    box_w, box_h = max(bar_px, text_w) + 2 * pad, text_h + 3 * k + 3 * pad
    if box_w + 2 * pad > cols or box_h + 2 * pad > rows:
        return
    top, left = rows - box_h - pad, pad
    img[top:top + box_h, left:left + box_w] = 255
    y, x = top + pad, left + pad
    for glyph in glyphs:
        cell = np.kron(glyph, np.ones((k, k), np.uint8))
        img[y:y + text_h, x:x + cell.shape[1]][cell == 1] = 0
        x += cell.shape[1] + k
    y = top + box_h - pad - 3 * k
    img[y + k:y + 2 * k, left + pad:left + pad + bar_px] = 0          # the bar
    img[y:y + 3 * k, left + pad:left + pad + k] = 0                   # its end ticks
    img[y:y + 3 * k, left + pad + bar_px - k:left + pad + bar_px] = 0


def map_yaml(image_name: str, resolution: float, origin: tuple[float, float],
             occupied_thresh: float, free_thresh: float) -> str:
    return (f"image: {image_name}\nmode: trinary\nresolution: {resolution:.6g}\n"
            f"origin: [{origin[0]:.6g}, {origin[1]:.6g}, 0.0]\nnegate: 0\n"
            f"occupied_thresh: {occupied_thresh:.6g}\nfree_thresh: {free_thresh:.6g}\n")


MAP_SUFFIXES = (".pgm", ".yaml", ".yml", ".png")


def map_paths(path: str | Path) -> tuple[Path, Path, Path]:
    """(PGM, YAML, PNG) a map named ``path`` is written to: a .pgm, .yaml or
    .png ending is replaced, any other name kept whole (``run.1.fm`` ->
    ``run.1.fm.pgm``), and a folder gets ``map.pgm`` inside it."""
    text = str(path)
    p = Path(path)
    if p.is_dir() or text.endswith(os.sep):
        p = p / "map.pgm"
    stem = p.parent / p.name[:-len(p.suffix)] if p.suffix.lower() in MAP_SUFFIXES else p
    return tuple(stem.parent / (stem.name + ext) for ext in (".pgm", ".yaml", ".png"))  # type: ignore[return-value]


def save_map(path: str | Path, probability: np.ndarray, resolution: float,
             origin: tuple[float, float], occupied_thresh: float = 0.7,
             free_thresh: float = 0.3) -> list[Path]:
    """Writes stem.pgm + stem.yaml (ROS map_server) and stem.png (see map_paths)."""
    pgm_path, yaml_path, png_path = map_paths(path)
    pixels = to_pixels(probability)
    rows, cols = pixels.shape
    pgm = f"P5\n# sonarbridge map\n{cols} {rows}\n255\n".encode() + pixels.tobytes()
    # Written through a link, the YAML is read both as the link and as its
    # file (map_server resolves the image beside the path it is given): only
    # the PGM's absolute path is right from both.
    linked = pgm_path.is_symlink() or yaml_path.is_symlink()
    image = str(target(pgm_path).absolute()) if linked else pgm_path.name
    yaml = map_yaml(image, resolution, origin, occupied_thresh, free_thresh)
    return write_atomically({pgm_path: pgm, yaml_path: yaml.encode(),
                              png_path: png_bytes(for_people(pixels, resolution))})


def _parse_yaml(text: str, where: Path) -> dict[str, str]:
    """The flat key: value subset that map_server YAML files use."""
    out: dict[str, str] = {}
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        key, sep, value = line.partition(":")
        if not sep:
            raise InputError(f"map {where}: not a map_server YAML (line {line[:40]!r})")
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
            pos = data.find(b"\n", pos)
            if pos < 0:
                raise InputError(f"{path}: truncated PGM header")
            continue
        start = pos
        while pos < len(data) and not data[pos:pos + 1].isspace():
            pos += 1
        if start == pos:
            raise InputError(f"{path}: truncated PGM header")
        tokens.append(data[start:pos])
    magic = tokens[0]
    if magic not in (b"P5", b"P2"):
        raise InputError(f"{path}: not a PGM (P5 or P2)")
    try:
        cols, rows, maxval = (int(t) for t in tokens[1:])
    except ValueError:
        raise InputError(f"{path}: corrupt PGM header (width, height and maxval must be "
                         f"integers)") from None
    if cols < 1 or rows < 1 or not 1 <= maxval <= 65535:
        raise InputError(f"{path}: corrupt PGM header ({cols} x {rows}, maxval {maxval})")
    if magic == b"P5":
        if maxval > 255:
            raise InputError(f"{path}: 16-bit PGM not supported")
        if len(data) < pos + 1 + rows * cols:
            raise InputError(f"{path}: truncated PGM ({rows * cols} pixels announced, "
                             f"{max(0, len(data) - pos - 1)} bytes there)")
        pixels = np.frombuffer(data, np.uint8, rows * cols, pos + 1)
    elif magic == b"P2":
        try:
            pixels = np.array(data[pos:].split()[:rows * cols], dtype=np.int64)
        except ValueError:
            raise InputError(f"{path}: corrupt PGM (a pixel is not a number)") from None
        if pixels.size != rows * cols:
            raise InputError(f"{path}: truncated PGM")
    if pixels.size and (int(pixels.max()) > maxval or int(pixels.min()) < 0):
        raise InputError(f"{path}: a pixel is outside 0..{maxval} (the header's maxval): corrupt PGM")
    return pixels.reshape(rows, cols).astype(np.float64) / maxval


def load_map(path: str | Path) -> GridMap:
    """Reads a map_server pair, given the YAML or the PGM with its YAML
    beside it under the same stem: p = 1 - pixel / maxval (negate 0, dark
    is occupied) or pixel / maxval (negate 1), in double as firmware_sim
    reads it, and the YAML's occupied_thresh (0.65 if absent)."""
    path = Path(path)
    yaml_path = path if path.suffix in (".yaml", ".yml") else map_paths(path)[1]
    try:
        text = yaml_path.read_text()
    except OSError as exc:
        why = f"no {yaml_path.name} beside it" if path != yaml_path else exc.strerror
        raise InputError(f"map {path}: {why}") from None
    except UnicodeDecodeError:
        raise InputError(f"map {yaml_path}: not a map_server YAML (binary data)") from None
    meta = _parse_yaml(text, yaml_path)
    try:
        image = yaml_path.parent / meta["image"]
        resolution = float(meta["resolution"])
        origin = [float(v) for v in meta["origin"].strip("[]").split(",")]
        negate = meta.get("negate", "0")
        occupied_thresh = float(meta.get("occupied_thresh", OCCUPIED_THRESH))
    except KeyError as exc:
        raise InputError(f"map {yaml_path}: not a map_server YAML (no {exc.args[0]!r})") from None
    except ValueError:
        raise InputError(f"map {yaml_path}: bad resolution, origin or occupied_thresh") from None
    if negate not in ("0", "1") or not 0.0 <= occupied_thresh <= 1.0:
        raise InputError(f"map {yaml_path}: negate must be 0 or 1 and occupied_thresh in [0, 1]")
    if not (resolution > 0 and math.isfinite(resolution)) or len(origin) < 2 or \
            not all(math.isfinite(v) for v in origin):
        raise InputError(f"map {yaml_path}: resolution must be > 0 and origin finite")
    try:
        grey = _read_pgm(image)
    except OSError as exc:
        raise InputError(f"map {yaml_path}: image {image}: {exc.strerror}") from None
    occupancy = grey if negate == "1" else 1.0 - grey
    return GridMap(np.flipud(occupancy), resolution, (origin[0], origin[1]), occupied_thresh)
