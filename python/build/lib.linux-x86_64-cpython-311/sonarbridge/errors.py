"""libsonarmap status codes as Python exceptions: the one place they are made."""
from __future__ import annotations

from ._sonarmap import ffi, lib


class SonarmapError(ValueError):
    """A libsonarmap call refused its input; ``status`` is the C code."""

    def __init__(self, status: int, message: str | None = None) -> None:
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
    """A wire frame that does not decode."""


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
