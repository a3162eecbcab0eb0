"""Files the command line writes: checked before any work (never an input,
never a folder, the folder writable) and written atomically, several
files as one write that leaves the earlier versions if any part fails.
Every subcommand goes through check_outputs and write_atomically."""
from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path
from typing import BinaryIO, Callable, Mapping, Optional, Sequence, Tuple, Union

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


def target(path: Path) -> Path:
    """Where a write of `path` lands: a symbolic link's file (the link stays
    a link to the new version), else the path itself."""
    return Path(os.path.realpath(path)) if path.is_symlink() else path


def check_outputs(outputs: Sequence[Named], inputs: Sequence[Named]) -> None:
    """UsageError, one line naming the user's path, if an output is one of
    the inputs or another output, is a folder or another non-file (a
    device, a pipe), or its folder is missing or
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
        if path.exists() and not path.is_file():
            # The rename of an atomic write would put a file in its place
            # (as root, a /dev/null or /dev/full for everyone).
            raise UsageError(f"{name}: {path} is not a regular file (a device, a pipe or a "
                             f"socket); it is not replaced")
        folder = target(path).absolute().parent
        refused = refuses_new_files(folder, _temp_prefix(target(path)))
        if refused is not None:
            raise UsageError(f"{name}: folder {folder} is missing or not writable "
                             f"({refused.strerror or refused})")


def refuse_other_kind(name: str, path: Path, is_kind: Callable[[bytes], bool], kind: str) -> None:
    """UsageError if `path` exists, holds bytes, and its first 64 KiB are
    not a `kind` (is_kind): an output may replace an earlier one of its
    kind, never another file the user gave by mistake (a map, a route)."""
    try:
        with open(path, "rb") as f:
            head = f.read(1 << 16)
    except (FileNotFoundError, IsADirectoryError):
        return
    except OSError as exc:
        raise UsageError(f"{name}: {path}: {exc.strerror or exc}") from None
    if head and not is_kind(head):
        raise UsageError(f"{name}: {path} exists and is not {kind}; not overwritten (remove it, "
                         f"or choose another name)")


def refuses_new_files(folder: Path, prefix: str = ".probe.") -> OSError | None:
    """Why `folder` takes no new file, or None if it does: tried with a
    temporary, not guessed from permission bits (root passes os.access on
    /proc and on read-only mounts)."""
    try:
        fd, probe = tempfile.mkstemp(prefix=prefix, dir=folder)
    except OSError as exc:
        return exc
    os.close(fd)
    os.unlink(probe)
    return None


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
    for path in map(target, paths):
        for tmp in path.parent.glob(_temp_prefix(path) + "*"):
            try:
                tmp.unlink()
                removed += 1
            except OSError:
                pass
    return removed


# What to do with a file if a later rename of the same write fails:
# (True, backup) put the backup back; (False, None) there was no file before,
# remove the new one; (True, None) there was one but no copy of it could be
# made, so leave the new one (removing it would lose both).
Undo = Tuple[bool, Optional[str]]


def _keep(path: Path, tmp: str) -> Undo:
    """A copy of the file about to be replaced, to put it back if a later
    rename of the same write fails: a hard link, else (vfat, exFAT,
    protected hard links) a byte copy."""
    if not path.is_file():
        return False, None
    backup = tmp + ".old"
    try:
        os.link(path, backup, follow_symlinks=False)
        return True, backup
    except OSError:
        pass
    try:
        shutil.copy2(path, backup)
        return True, backup
    except OSError:
        Path(backup).unlink(missing_ok=True)
        return True, None


def _undo(placed: list[tuple[Path, Undo]]) -> None:
    for path, (existed, backup) in reversed(placed):
        try:
            if backup is not None:
                os.replace(backup, path)
            elif not existed:
                path.unlink(missing_ok=True)
        except OSError:
            pass
    placed.clear()


def _names_ours(exc: OSError, paths: Sequence[Path]) -> bool:
    """Whether an OSError is about one of our outputs or their temporaries
    (then it is re-raised naming the user's file), not about something a
    streaming writer was reading."""
    if exc.filename is None:
        return True
    name = os.path.abspath(os.fsdecode(exc.filename))
    return any(name == str(p.absolute()) or name.startswith(str(p.absolute().parent / _temp_prefix(p)))
               for p in paths)


def write_atomically(files: Mapping[Path, Content]) -> list[Path]:
    """Writes every file (a link's own file, the link kept) to a temporary
    beside it, then renames them one after another: each file is the old
    one or the new one, never half written, and if any write or rename
    fails the files already renamed are put back as they were (the earlier
    version, or none), no temporary stays and the OSError names the user's
    file. (A crash between two renames can still leave a new PGM beside the
    previous YAML, which describes it.)"""
    temps: list[tuple[str, Path, Path]] = []     # (temporary, file written, the user's name)
    placed: list[tuple[Path, Undo]] = []
    mode = 0o666 & ~_umask()  # mkstemp makes 0600; maps are for others to read
    current = None
    try:
        for named, data in files.items():
            current, path = named, target(named)
            fd, tmp = tempfile.mkstemp(prefix=_temp_prefix(path), dir=path.absolute().parent)
            temps.append((tmp, path, named))
            with os.fdopen(fd, "wb") as f:
                if callable(data):
                    data(f)
                else:
                    f.write(data)
                f.flush()
                os.fchmod(f.fileno(), mode)
                os.fsync(f.fileno())
        for tmp, path, current in temps:
            undo = _keep(path, tmp)
            try:
                os.replace(tmp, path)
            except OSError:
                if undo[1] is not None:
                    os.unlink(undo[1])
                raise
            placed.append((path, undo))
    except OSError as exc:
        _undo(placed)
        if not _names_ours(exc, [*files, *(path for _, path, _ in temps)]):
            raise
        raise OSError(exc.errno, exc.strerror or str(exc), str(current)) from None
    except BaseException:
        _undo(placed)
        raise
    finally:
        for tmp, _, _ in temps:
            if os.path.exists(tmp):
                os.unlink(tmp)
        for _, (_, backup) in placed:
            if backup is not None and os.path.exists(backup):
                os.unlink(backup)
    return list(files)
