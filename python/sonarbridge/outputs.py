"""Files the command line writes: checked before any work (never an input,
never a folder, the folder writable) and written atomically, several
files as one write that leaves the earlier versions if any part fails.
Every subcommand goes through check_outputs and write_atomically."""
from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import BinaryIO, Callable, Mapping, Sequence, Union

from .errors import UsageError

# What a file is written from: its bytes, or a function that streams them
# into the open temporary (an importer's log, too long to hold).
Content = Union[bytes, Callable[[BinaryIO], None]]
Named = tuple[str, Path]     # (how the user named it, e.g. "--out m.pgm", the file)


def same_file(a: str | Path, b: str | Path) -> bool:
    """The same file (links followed), or the same resolved path if one of
    them does not exist yet."""
    try:
        return os.path.samefile(a, b)
    except OSError:
        return Path(a).resolve() == Path(b).resolve()


def check_outputs(outputs: Sequence[Named], inputs: Sequence[Named]) -> None:
    """UsageError, one line naming the user's path, if an output is one of
    the inputs or another output, is a folder, or its folder is missing or
    refuses a new file (tried, not guessed from permission bits: root
    passes os.access on /proc)."""
    for i, (name, path) in enumerate(outputs):
        for other, other_path in [*inputs, *outputs[:i]]:
            if same_file(path, other_path):
                what = f"{path}, " if str(path) not in name else ""
                raise UsageError(f"{name}: {what}the same file as {other}; it would be "
                                 f"overwritten")
        if path.is_dir():
            raise UsageError(f"{name}: {path} is a folder")
        folder = path.absolute().parent
        try:
            fd, probe = tempfile.mkstemp(prefix=_temp_prefix(path), dir=folder)
        except OSError as exc:
            raise UsageError(f"{name}: folder {folder} is missing or not writable "
                             f"({exc.strerror or exc})") from None
        os.close(fd)
        os.unlink(probe)


def file_inputs(named: Sequence[tuple[str, str | Path | None]]) -> list[Named]:
    """The (name, path) pairs whose path is given and names an existing
    file (a rig may be a shipped name, not a file)."""
    return [(name, Path(p)) for name, p in named if p is not None and Path(p).exists()]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _temp_prefix(path: Path) -> str:
    return f".{path.name}.tmp."


def remove_stale_temps(paths: Sequence[Path]) -> int:
    """Removes the temporaries a killed writer left beside ``paths`` (a
    SIGKILL mid-save skips write_atomically's clean-up); returns how many."""
    removed = 0
    for path in paths:
        for tmp in path.parent.glob(_temp_prefix(path) + "*"):
            try:
                tmp.unlink()
                removed += 1
            except OSError:
                pass
    return removed


def _keep(path: Path, tmp: str) -> str | None:
    """A hard link to the file about to be replaced, to put it back if a
    later rename of the same write fails; None if there is none (or the
    file system has no hard links: the file is then removed instead)."""
    if not path.is_file():
        return None
    backup = tmp + ".old"
    try:
        os.link(path, backup, follow_symlinks=False)
    except OSError:
        return None
    return backup


def _undo(placed: list[tuple[Path, str | None]]) -> None:
    for path, backup in reversed(placed):
        try:
            if backup is not None:
                os.replace(backup, path)
            else:
                path.unlink(missing_ok=True)
        except OSError:
            pass
    placed.clear()


def write_atomically(files: Mapping[Path, Content]) -> list[Path]:
    """Writes every file to a temporary beside it, then renames them one
    after another: each file is the old one or the new one, never half
    written, and if any write or rename fails the files already renamed
    are put back as they were (the earlier version, or none), no temporary
    stays and the OSError names the user's file. (A crash between two
    renames can still leave a new PGM beside the previous YAML, which
    describes it.)"""
    temps: list[tuple[str, Path]] = []
    placed: list[tuple[Path, str | None]] = []
    mode = 0o666 & ~_umask()  # mkstemp makes 0600; maps are for others to read
    current = None
    try:
        for path, data in files.items():
            current = path
            fd, tmp = tempfile.mkstemp(prefix=_temp_prefix(path), dir=path.absolute().parent)
            temps.append((tmp, path))
            with os.fdopen(fd, "wb") as f:
                if callable(data):
                    data(f)
                else:
                    f.write(data)
                f.flush()
                os.fchmod(f.fileno(), mode)
                os.fsync(f.fileno())
        for tmp, path in temps:
            current = path
            backup = _keep(path, tmp)
            try:
                os.replace(tmp, path)
            except OSError:
                if backup is not None:
                    os.unlink(backup)
                raise
            placed.append((path, backup))
    except OSError as exc:
        _undo(placed)
        raise OSError(exc.errno, exc.strerror or str(exc), str(current)) from None
    except BaseException:
        _undo(placed)
        raise
    finally:
        for tmp, _ in temps:
            if os.path.exists(tmp):
                os.unlink(tmp)
        for _, backup in placed:
            if backup is not None and os.path.exists(backup):
                os.unlink(backup)
    return list(files)
