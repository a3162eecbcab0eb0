"""sonarbridge: sonar occupancy mapping on the host.

cffi bindings to libsonarmap (forward-model gradient mapper and the
inverse-model baseline), map export, and the serial frame bridge.
"""
from .errors import (BadPoseError, BadReadingError, FrameError, InputError, ParameterError,
                     RigError, SensorCountError, SonarbridgeError, SonarmapError, SourceError)
from .mapio import GridMap, load_map, save_map
from .mapper import Mapper, MapperStats, cone_gradient, cone_mixture, cone_ratio, default_params
from .rig import Rig, Sensor

__all__ = [
    "BadPoseError", "BadReadingError", "FrameError", "GridMap", "InputError", "Mapper",
    "MapperStats", "ParameterError", "Rig", "RigError", "Sensor", "SensorCountError",
    "SonarbridgeError", "SonarmapError", "SourceError",
    "cone_gradient", "cone_mixture", "cone_ratio", "default_params", "load_map", "save_map",
]
__version__ = "0.2.0"
