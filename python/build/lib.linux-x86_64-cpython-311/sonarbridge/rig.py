"""The sonar ring: sensor mounts and p_hit models, from code or TOML."""
from __future__ import annotations

import json
import math
import tomllib
from dataclasses import dataclass, field, fields, replace
from importlib import resources
from pathlib import Path
from typing import Any

from ._sonarmap import ffi, lib
from .errors import RigError, SensorCountError, check

MAX_SENSORS: int = lib.SM_MAX_SENSORS
PROTOCOL_TABLES = ("arcos", "mavlink")


def _paper12_sensor0() -> Any:
    c = ffi.new("sm_rig *")
    check(lib.sm_rig_paper12(c))
    return c.sensor[0]


_P12 = _paper12_sensor0()


@dataclass(frozen=True)
class Sensor:
    """One transducer, as ``sm_sensor`` (metres, radians). Fields left out
    take paper12's values (from ``sm_rig_paper12``)."""

    x_m: float
    y_m: float
    yaw_rad: float
    cone_rad: float = float(_P12.cone_rad)
    z_min_m: float = float(_P12.z_min_m)
    z_max_m: float = float(_P12.z_max_m)
    p_max: float = float(_P12.p_max)
    sigma_phi_rad: float = float(_P12.sigma_phi_rad)
    falloff_per_m: float = float(_P12.falloff_per_m)
    p_miss: float = float(_P12.p_miss)          # no-echo although a reflector is in the cone
    p_random: float = float(_P12.p_random)      # reading uniform over [z_min, z_max)


_TOML_KEYS = {f.name for f in fields(Sensor)}
_DEGREE_KEYS = {"yaw_deg": "yaw_rad", "cone_deg": "cone_rad",
                "sigma_phi_deg": "sigma_phi_rad"}


def _sensor_fields(table: dict[str, Any], where: str) -> dict[str, float]:
    out: dict[str, float] = {}
    for key, value in table.items():
        name = _DEGREE_KEYS.get(key, key)
        if name not in _TOML_KEYS:
            raise ValueError(f"{where}: unknown key {key!r}")
        if not isinstance(value, (int, float)) or isinstance(value, bool):
            raise ValueError(f"{where}: {key} must be a number")
        out[name] = math.radians(value) if key in _DEGREE_KEYS else float(value)
    return out


@dataclass(frozen=True)
class Rig:
    """An ordered ring of sensors; range arrays follow this order."""

    sensors: tuple[Sensor, ...]
    name: str = "custom"
    # Protocol tables of the rig file ([arcos], [mavlink]): how a robot's
    # own messages name these sensors. Read by arcos.py and mavlink.py.
    protocols: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        if not 1 <= len(self.sensors) <= MAX_SENSORS:
            raise SensorCountError(lib.SM_ERR_SENSOR_COUNT,
                                   f"a rig needs 1..{MAX_SENSORS} sensors, got {len(self.sensors)}")

    def __len__(self) -> int:
        return len(self.sensors)

    @classmethod
    def paper12(cls) -> "Rig":
        """12 sensors every 30 degrees on a 0.25 m circle facing outwards,
        90 degree cones, 0.1-3 m: the library's ``sm_rig_paper12``."""
        c = ffi.new("sm_rig *")
        check(lib.sm_rig_paper12(c))
        return cls.from_c(c, name="paper12")

    @classmethod
    def from_c(cls, c: Any, name: str = "custom") -> "Rig":
        return cls(tuple(Sensor(**{f: float(getattr(c.sensor[k], f)) for f in _TOML_KEYS})
                         for k in range(c.n_sensors)), name)

    @classmethod
    def from_toml(cls, path: str | Path) -> "Rig":
        """Reads a rig file: ``[defaults]`` for every sensor, then one
        ``[[sensor]]`` table each (x_m, y_m, yaw_deg, ...), or a ``[ring]``
        of ``count`` sensors on a circle of ``radius_m`` facing outwards.
        Angles in degrees (``*_deg``) or radians (``*_rad``)."""
        path = Path(path)
        try:
            data = tomllib.loads(path.read_text())
        except (OSError, tomllib.TOMLDecodeError) as exc:
            raise RigError(lib.SM_ERR_ARG, f"rig file {path}: {exc}") from None
        return cls.from_dict(data, where=str(path))

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = "rig") -> "Rig":
        try:
            defaults = _sensor_fields(data.get("defaults", {}), f"{where} [defaults]")
            tables: list[dict[str, Any]] = list(data.get("sensor", []))
            ring = data.get("ring")
            if ring is not None:
                count, radius = int(ring["count"]), float(ring["radius_m"])
                start = math.radians(float(ring.get("first_yaw_deg", 0.0)))
                for k in range(count):
                    yaw = start + 2 * math.pi * k / count
                    tables.append({"x_m": radius * math.cos(yaw), "y_m": radius * math.sin(yaw),
                                   "yaw_rad": yaw})
            sensors = []
            for k, t in enumerate(tables):
                fields_k = {**defaults, **_sensor_fields(t, f"{where} sensor {k}")}
                sensors.append(Sensor(**fields_k))
        except (KeyError, TypeError) as exc:
            raise RigError(lib.SM_ERR_ARG, f"{where}: missing or bad field {exc}") from None
        except ValueError as exc:
            if isinstance(exc, RigError):
                raise
            raise RigError(lib.SM_ERR_ARG, str(exc)) from None
        tables = {k: v for k, v in data.items() if k in PROTOCOL_TABLES and isinstance(v, dict)}
        return cls(tuple(sensors), str(data.get("name", Path(where).stem)), tables)

    @classmethod
    def named(cls, name: str) -> "Rig":
        """``paper12``, a rig shipped with sonarbridge (``pioneer-p3dx``), or a TOML path."""
        if name == "paper12":
            return cls.paper12()
        shipped = resources.files("sonarbridge") / "rigs" / f"{name}.toml"
        if shipped.is_file():
            return cls.from_dict(tomllib.loads(shipped.read_text()), where=name)
        return cls.from_toml(name)

    @staticmethod
    def file_of(name: str) -> str:
        """What firmware_sim's --rig takes for a name: ``paper12``, or the
        TOML file of a shipped rig or path."""
        if name == "paper12" or Path(name).is_file():
            return name
        shipped = resources.files("sonarbridge") / "rigs" / f"{name}.toml"
        return str(shipped) if shipped.is_file() else name

    def with_sensors(self, **changes: float) -> "Rig":
        """The same rig with fields changed on every sensor."""
        return Rig(tuple(replace(s, **changes) for s in self.sensors), self.name, self.protocols)

    def to_toml(self, comment: str = "") -> str:
        """The rig as a TOML file that ``from_toml`` reads back exactly:
        every field of every sensor, floats written in full."""
        head = [f"# {comment}"] if comment else []
        lines = [*head, f"name = {json.dumps(self.name)}"]
        for s in self.sensors:
            lines += ["", "[[sensor]]"] + [f"{f.name} = {getattr(s, f.name)!r}" for f in fields(Sensor)]
        return "\n".join(lines) + "\n"

    def to_c(self) -> Any:
        c = ffi.new("sm_rig *")
        c.n_sensors = len(self.sensors)
        for k, s in enumerate(self.sensors):
            for f in _TOML_KEYS:
                setattr(c.sensor[k], f, getattr(s, f))
        return c

    def check(self, resolution_m: float) -> None:
        """Raises RigError naming the first impossible sensor."""
        bad = ffi.new("int32_t *")
        status = lib.sm_rig_check(self.to_c(), resolution_m, bad)
        if status < 0:
            check(status, f"rig {self.name!r} sensor {bad[0]}" if bad[0] >= 0 else f"rig {self.name!r}")
