"""sonarbridge's exceptions, one tree, the message for people in ``args[0]``.

    SonarbridgeError            the root: catch it to catch them all
    ├── SonarmapError           a libsonarmap status (``.status``), a ValueError
    │   └── BadPoseError, BadReadingError, SensorCountError, RigError,
    │       ParameterError, FrameError
    ├── InputError              a file, option or setting that cannot be right,
    │   │                       found in Python (no C status), a ValueError
    │   └── CalibrationError, ImportFailed, UsageError
    ├── MissingExtra            an optional dependency is missing, an ImportError
    └── SourceError             a port, simulator or log that cannot be opened
        └── PortGone            or read; an open port that vanished

C status codes become exceptions here only (``check``)."""
from __future__ import annotations

import argparse
import math
from typing import Any, NoReturn

from ._sonarmap import ffi, lib


class SonarbridgeError(Exception):
    """Anything sonarbridge refuses; ``str(exc)`` is one line for people."""


class SonarmapError(SonarbridgeError, ValueError):
    """A libsonarmap call refused its input; ``status`` is the C code."""

    def __init__(self, status: int, message: str | None = None) -> None:
        """``message`` says where, and the library's text says what."""
        text = ffi.string(lib.sm_strerror(status)).decode()
        super().__init__(f"{message}: {text}" if message else text)
        self.status = status


class BadPoseError(SonarmapError):
    """A pose with a NaN or an infinity."""


class BadReadingError(SonarmapError):
    """A range that is NaN or negative."""


class SensorCountError(SonarmapError):
    """Ranges do not match the rig, or a sensor index is outside it."""


class RigError(SonarmapError):
    """An impossible sensor: cone angle, range limits, p_hit model or size."""


class ParameterError(SonarmapError):
    """A mapper parameter or grid geometry is out of range."""


class FrameError(SonarmapError):
    """A native packet (a frame's bytes) that does not decode."""


class InputError(SonarbridgeError, ValueError):
    """Malformed input found in Python: a rig or map file, log metadata, a
    protocol table, a value out of range."""


class CalibrationError(InputError):
    """A log or rig calibration cannot use."""


class ImportFailed(InputError):
    """A log an importer cannot read; the message starts with the file and
    the line (``FILE:LINE:``) or byte offset."""


class UsageError(InputError):
    """Command-line options that cannot work together or cannot be right."""


class MissingExtra(SonarbridgeError, ImportError):
    """An optional dependency is not installed; the message says how to."""


class SourceError(SonarbridgeError):
    """A source could not be opened or used."""


class PortGone(SourceError):
    """A port that was open has vanished (unplugged, reset)."""


# What a command line reports in one line and exit 1: ours, and the OS's
# own word on a file or device the user named.
USER_ERRORS = (SonarbridgeError, OSError)


def plural(n: int, word: str) -> str:
    """"1 frame", "3 frames": counts in the messages."""
    return f"{n} {word}{'s' * (n != 1)}"


def one_line(exc: BaseException) -> str:
    """The message of a USER_ERRORS exception, for a person."""
    if isinstance(exc, OSError) and exc.filename:
        return f"{exc.filename}: {exc.strerror}"
    return str(exc)


_BY_STATUS: dict[int, type[SonarmapError]] = {
    lib.SM_ERR_POSE: BadPoseError,
    lib.SM_ERR_READING: BadReadingError,
    lib.SM_ERR_SENSOR_COUNT: SensorCountError,
    lib.SM_ERR_CONE_ANGLE: RigError,
    lib.SM_ERR_Z_RANGE: RigError,
    lib.SM_ERR_CONE_TOO_BIG: RigError,
    lib.SM_ERR_P_HIT: RigError,
    lib.SM_ERR_PARAM: ParameterError,
    lib.SM_ERR_GRID: ParameterError,
    lib.SM_ERR_METHOD: ParameterError,
    lib.SM_ERR_FRAME_SHORT: FrameError,
    lib.SM_ERR_FRAME_SYNC: FrameError,
    lib.SM_ERR_FRAME_VERSION: FrameError,
    lib.SM_ERR_FRAME_LENGTH: FrameError,
    lib.SM_ERR_FRAME_CRC: FrameError,
}


def check(status: int, message: str | None = None) -> int:
    """Returns a non-negative status; raises the matching error otherwise."""
    if status < 0:
        raise _BY_STATUS.get(status, SonarmapError)(status, message)
    return status


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line and exit 1, as
    every mistake of our command lines (README); the usage is one --help away."""

    def __init__(self, *args: Any, name: str | None = None, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.name = name or self.prog       # how its other messages start

    def error(self, message: str) -> NoReturn:
        self.exit(1, f"{self.name}: {message} (see {self.prog} --help)\n")


def positive_int(text: str) -> int:
    """An argparse type: a whole number >= 1 (counts, seeds, baud rates)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be at least 1")
    return value


def _float_from(text: str, zero_ok: bool) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value) or value < 0 or (value == 0 and not zero_ok):
        raise argparse.ArgumentTypeError(f"{text!r} must be {'0 or more' if zero_ok else 'positive'}")
    return value


def positive_float(text: str) -> float:
    """An argparse type: a finite number > 0 (seconds, metres, rates)."""
    return _float_from(text, zero_ok=False)


def non_negative_float(text: str) -> float:
    """An argparse type: a finite number >= 0."""
    return _float_from(text, zero_ok=True)
