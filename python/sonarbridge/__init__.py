"""sonarbridge: sonar occupancy mapping on the host.

cffi bindings to libsonarmap (forward-model gradient mapper and the
inverse-model baseline), map export, and the serial frame bridge.
"""
from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

if TYPE_CHECKING:   # what _HOME loads lazily, for type checkers and editors
    from .errors import (BadPoseError, BadReadingError, FrameError, InputError, ParameterError,
                         RigError, SensorCountError, SonarbridgeError, SonarmapError, SourceError)
    from .mapio import GridMap, load_map, save_map
    from .mapper import (Mapper, MapperStats, cone_gradient, cone_mixture, cone_ratio,
                         default_params)
    from .rig import Rig, Sensor

# Each public name and its module, imported on first use: `import sonarbridge`
# loads neither numpy nor the C library until a name needs them, so that the
# command line can take an early Ctrl-C quietly (__main__.py).
_HOME = {
    **dict.fromkeys(["BadPoseError", "BadReadingError", "FrameError", "InputError",
                     "ParameterError", "RigError", "SensorCountError", "SonarbridgeError",
                     "SonarmapError", "SourceError"], "errors"),
    **dict.fromkeys(["GridMap", "load_map", "save_map"], "mapio"),
    **dict.fromkeys(["Mapper", "MapperStats", "cone_gradient", "cone_mixture", "cone_ratio",
                     "default_params"], "mapper"),
    **dict.fromkeys(["Rig", "Sensor"], "rig"),
}
__all__ = sorted(_HOME)
__version__ = "0.2.0"


def __getattr__(name: str) -> object:
    if name not in _HOME:
        # A submodule (sonarbridge.rig, .protocol, ...), as attributes of the
        # package were before the names loaded lazily.
        try:
            return importlib.import_module(f".{name}", __name__)
        except ModuleNotFoundError as exc:
            if exc.name != f"{__name__}.{name}":
                raise
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{_HOME[name]}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_HOME])
