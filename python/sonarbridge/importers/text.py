"""Line-oriented text logs: lines and numbers, with FILE:LINE errors."""
from __future__ import annotations

import gzip
import math
import zlib
from pathlib import Path
from typing import TYPE_CHECKING

from . import ImportFailed

if TYPE_CHECKING:
    from ..rig import Rig


# A text log is read whole, and an import peaks at about 15 times its bytes
# in memory (a 30 MB CARMEN log: 504 MB): past this (about 4 GB at the
# peak) it is refused, not left to exhaust the machine; a small .gz can
# unpack to any size.
MAX_TEXT_BYTES = 256 << 20


def read_lines(path: str | Path, comment: str = "#", sep: str | None = None) -> list[tuple[str, list[str]]]:
    """(where, fields) of every non-blank line not starting with `comment`,
    where = ``FILE:LINE``; fields split on `sep` (None: whitespace). Undecodable bytes are an ImportFailed at their line."""
    path = Path(path)
    try:
        with (gzip.open(path) if path.suffix == ".gz" else open(path, "rb")) as f:
            data = f.read(MAX_TEXT_BYTES + 1)
    except OSError as exc:
        raise ImportFailed(f"{path}: {exc.strerror or exc}") from None
    except (EOFError, zlib.error):
        raise ImportFailed(f"{path}: the gzip stream ends early: truncated") from None
    if len(data) > MAX_TEXT_BYTES:
        raise ImportFailed(f"{path}: more than {MAX_TEXT_BYTES >> 20} MiB of text"
                           f"{' unpacked' if path.suffix == '.gz' else ''}: too large to import in one piece")
    out = []
    for n, raw in enumerate(data.splitlines(), 1):
        try:
            line = raw.decode("utf-8-sig" if n == 1 else "utf-8")   # a BOM (Excel's CSV) is not data
        except UnicodeDecodeError as exc:
            raise ImportFailed(f"{path}:{n}: not text (byte {exc.start + 1} of the line)") from None
        if "\x00" in line:
            raise ImportFailed(f"{path}:{n}: not text (a NUL byte)")
        fields = [f.strip() for f in line.split(sep)] if sep and line.strip() else line.split()
        if fields and not fields[0].startswith(comment):
            out.append((f"{path}:{n}", fields))
    return out


def number(token: str, where: str, what: str) -> float:
    """A finite float, or an ImportFailed naming `what` at `where`."""
    try:
        v = float(token)
    except ValueError:
        raise ImportFailed(f"{where}: {what} {token!r} is not a number") from None
    if not math.isfinite(v):
        raise ImportFailed(f"{where}: {what} {token!r} is not finite")
    return v


def check_rig_width(path: str | Path, lines: list[tuple[str, list[str]]], fixed: int, rig: "Rig") -> None:
    """A file whose every line has `fixed` fields and one range per sensor
    of another rig is an ImportFailed naming the rig (each line is not
    garbled, the rig is wrong); lines of mixed widths are left to
    need_fields, which names the first bad line."""
    widths = {len(fields) for _, fields in lines}
    if len(widths) == 1 and (k := widths.pop() - fixed) != len(rig) and k > 0:
        raise ImportFailed(f"{path}: the log has {k} ranges per frame and the rig {rig.name!r} has "
                           f"{len(rig)} sensors: give the log's rig with --rig")


def need_fields(fields: list[str], count: int, where: str, layout: str) -> None:
    if len(fields) != count:
        raise ImportFailed(f"{where}: {len(fields)} fields, expected {count} ({layout}): "
                           "truncated or garbled")
