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
from .errors import InputError, SensorCountError, check

MAX_SENSORS: int = lib.SM_MAX_SENSORS
PROTOCOL_TABLES = ("arcos", "mavlink")


def _paper12() -> Any:
    c = ffi.new("sm_rig *")
    check(lib.sm_rig_paper12(c))
    return c


# The rig stays referenced: c.sensor[0] alone does not keep cffi's memory alive.
_P12_RIG = _paper12()
_P12 = _P12_RIG.sensor[0]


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
_TOP_KEYS = {"name", "defaults", "sensor", "ring", "model", *PROTOCOL_TABLES}
_RING_KEYS = {"count", "radius_m", "first_yaw_deg"}
_REFERENCE = Sensor(0.25, 0.0, 0.0)   # paper12's sensor 0: what a field is reset to for blame


def _check_one(s: Sensor, resolution_m: float) -> int:
    c = ffi.new("sm_rig *")
    c.n_sensors = 1
    for f in _TOML_KEYS:
        setattr(c.sensor[0], f, getattr(s, f))
    return lib.sm_rig_check(c, resolution_m, ffi.NULL)


def _shown(name: str, value: float) -> str:
    """A field as a rig file writes it: angles in degrees."""
    if name.endswith("_rad"):
        return f"{name[:-4]}_deg = {math.degrees(value):.6g}"
    return f"{name} = {value:.6g}"


def sensor_fault(s: Sensor, resolution_m: float) -> tuple[int, str]:
    """sm_rig_check()'s status for one sensor and the fields to blame:
    those whose paper12 value would clear that status (the library says
    what is wrong, not where). (status >= 0, "") if the sensor is fine."""
    status = _check_one(s, resolution_m)
    if status >= 0:
        return status, ""
    blamed = [_shown(f.name, getattr(s, f.name)) for f in fields(Sensor)
              if _check_one(replace(s, **{f.name: getattr(_REFERENCE, f.name)}), resolution_m)
              != status]
    return status, ", ".join(blamed)


# Resolution for checking a rig file's fields before any map exists: coarse,
# so that only the fields, not the cone's size in cells, can fail.
_FIELD_CHECK_RESOLUTION_M = 10.0


def shipped_rigs() -> list[str]:
    """The rigs known by name: paper12 and the TOML files shipped in sonarbridge/rigs."""
    folder = resources.files("sonarbridge") / "rigs"
    return ["paper12"] + sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def rig_file(name: str) -> Path:
    """The TOML file of a shipped rig (not paper12, which is built in)."""
    return Path(str(resources.files("sonarbridge") / "rigs" / f"{name}.toml"))


def rig_source(name: str) -> str:
    """What a --rig name means, resolved in this one place: ``paper12``
    (built in), the file of a shipped rig for a bare name such as
    ``pioneer-p3dx``, otherwise the path as given. ``Rig.named`` reads it;
    firmware_sim's --rig takes it as it is (its reader is firmware_sim/rigfile.c)."""
    if name == "paper12":
        return name
    shipped = rig_file(name)
    return str(shipped) if "/" not in name and shipped.is_file() else name


def _kind(value: Any) -> str:
    """A TOML value's type in a rig file's words, for messages."""
    if value is None:   # JSON's null, in a log's rig metadata
        return "null"
    if isinstance(value, bool):
        return f"{str(value).lower()} (true/false)"
    if isinstance(value, str):
        return f"the string {json.dumps(value)}"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return "an array"
    return repr(value)   # numbers, and the dates TOML also knows


def as_float(value: int | float) -> float:
    """A number as a float; inf for an integer past float's range (TOML's
    and JSON's integers have no bound, and float() refuses those)."""
    try:
        return float(value)
    except OverflowError:
        return math.inf if value > 0 else -math.inf


def _number(value: Any, where: str, key: str) -> float:
    """A finite number (firmware_sim's reader takes no inf or nan either)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{where}: {key} must be a number, not {_kind(value)}")
    v = as_float(value)
    if not math.isfinite(v):
        shown = f"= {value}" if isinstance(value, float) else "is an integer past float's range"
        raise InputError(f"{where}: {key} {shown}: must be a finite number")
    return v


def _load_toml(path: Path) -> dict[str, Any]:
    """A TOML file as TOML defines it: UTF-8 whatever the locale, lines
    ended by LF or CRLF (read_text would also end one at a bare CR, which
    firmware_sim's reader and TOML refuse)."""
    return tomllib.loads(path.read_bytes().decode("utf-8"))


def _table(value: Any, where: str, key: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise InputError(f"{where}: {key} must be a table [{key}], not {_kind(value)}")
    return value


def _sensor_tables(value: Any, where: str) -> list[dict[str, Any]]:
    """The [[sensor]] array: a single [sensor] table is the usual slip."""
    if isinstance(value, dict):
        raise InputError(f"{where}: [sensor] is a single table: write [[sensor]] (double "
                         f"brackets) above each sensor")
    if not isinstance(value, list):
        raise InputError(f"{where}: sensor must be [[sensor]] tables, one per sensor, not "
                         f"{_kind(value)}")
    for k, t in enumerate(value):
        if not isinstance(t, dict):
            raise InputError(f"{where}: sensor {k} must be a table of keys, not {_kind(t)}")
    return value


def _sensor_fields(table: dict[str, Any], where: str) -> dict[str, float]:
    out: dict[str, float] = {}
    for key, value in table.items():
        name = _DEGREE_KEYS.get(key, key)
        if name not in _TOML_KEYS:
            raise InputError(f"{where}: unknown key {key!r}")
        if name in out:   # yaw_deg and yaw_rad: neither may silently win
            raise InputError(f"{where}: give {name[:-4]}_deg or {name}, not both")
        v = _number(value, where, key)
        out[name] = math.radians(v) if key in _DEGREE_KEYS else v
    return out


def _ring_tables(ring: dict[str, Any], where: str) -> list[dict[str, Any]]:
    """[ring]: count sensors every 360/count degrees from first_yaw_deg on
    a circle of radius_m, facing outwards; as sensor tables."""
    where = f"{where} [ring]"
    unknown = sorted(set(ring) - _RING_KEYS)
    if unknown:
        raise InputError(f"{where}: unknown key {unknown[0]!r} (known: "
                         f"{', '.join(sorted(_RING_KEYS))})")
    for key in ("count", "radius_m"):
        if key not in ring:
            raise InputError(f"{where}: needs count and radius_m (no {key})")
    count = _number(ring["count"], where, "count")
    radius = _number(ring["radius_m"], where, "radius_m")
    start = math.radians(_number(ring.get("first_yaw_deg", 0.0), where, "first_yaw_deg"))
    if count != int(count) or not 1 <= count <= MAX_SENSORS:
        raise InputError(f"{where}: count must be a whole 1..{MAX_SENSORS}, not {ring['count']!r}")
    if not radius >= 0:
        raise InputError(f"{where}: radius_m must be >= 0 (the sensors face outwards from "
                         f"the centre), not {radius:g}")
    n = int(count)
    yaws = [start + 2 * math.pi * k / n for k in range(n)]
    return [{"x_m": radius * math.cos(y), "y_m": radius * math.sin(y), "yaw_rad": y} for y in yaws]


def _toml_string(text: str) -> str:
    """A TOML basic string of text: json.dumps would write a character
    past U+FFFF as a surrogate pair, which TOML refuses."""
    def escaped(c: str) -> str:
        if c in '"\\':
            return "\\" + c
        return f"\\u{ord(c):04x}" if ord(c) < 0x20 or ord(c) == 0x7F else c
    return '"' + "".join(escaped(c) for c in text) + '"'


MOUNT_MAX_M = 10.0   # sonarmap.h's SM_MOUNT_MAX_M


def _model_table(table: Any, where: str) -> dict[str, float]:
    """[model]: mapper keywords with numbers (checked by the mapper itself)."""
    from .mapper import PARAMS   # mapper imports this module
    if not isinstance(table, dict):
        raise InputError(f"{where} [model]: must be a table")
    for key, value in table.items():
        if key not in PARAMS:
            raise InputError(f"{where} [model]: unknown key {key!r} (known: {', '.join(PARAMS)})")
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(f"{where} [model] {key}: {value!r} is not a number")
    return {k: as_float(v) for k, v in table.items()}


@dataclass(frozen=True)
class Rig:
    """An ordered ring of sensors; range arrays follow this order."""

    sensors: tuple[Sensor, ...]
    name: str = "custom"
    # Protocol tables of the rig file ([arcos], [mavlink]): how a robot's
    # own messages name these sensors. Read by arcos.py and mavlink.py.
    protocols: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)
    # The rig file's [model] table: mapper keywords fitted with the sensors
    # (sonarbridge calibrate writes sigma_m there); the CLI's mappers start
    # from them.
    model: dict[str, float] = field(default_factory=dict, compare=False, repr=False)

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
            data = _load_toml(path)
        except OSError as exc:
            raise InputError(f"rig file {path}: {exc.strerror}") from None
        except UnicodeDecodeError:
            raise InputError(f"rig file {path}: not a TOML file (binary data)") from None
        except tomllib.TOMLDecodeError as exc:
            raise InputError(f"rig file {path}: {exc}") from None
        except ValueError:
            # int()'s refusal, which tomllib lets out, of an integer of more
            # than sys.get_int_max_str_digits() digits.
            raise InputError(f"rig file {path}: an integer of too many digits") from None
        except RecursionError:
            raise InputError(f"rig file {path}: arrays or tables nested too deeply") from None
        return cls.from_dict(data, where=str(path))

    @classmethod
    def from_dict(cls, data: Any, where: str = "rig") -> "Rig":
        """A rig from a parsed rig file (see from_toml); every malformed
        table or key is an InputError naming ``where`` and the key."""
        if not isinstance(data, dict):
            raise InputError(f"{where}: a rig must be a table of keys, not {_kind(data)}")
        unknown = sorted(set(data) - _TOP_KEYS)
        if unknown:
            raise InputError(f"{where}: unknown key {unknown[0]!r} (known: "
                             f"{', '.join(sorted(_TOP_KEYS))})")
        name = data.get("name", Path(where).stem)
        if not isinstance(name, str):
            raise InputError(f"{where}: name must be a string (name = \"my-robot\"), "
                             f"not {_kind(name)}")
        try:    # a JSON sidecar's "\ud800": no TOML or UTF-8 file can hold it
            name.encode()
        except UnicodeEncodeError:
            raise InputError(f"{where}: name holds a lone surrogate (\\ud800-\\udfff)") from None
        defaults = _sensor_fields(_table(data.get("defaults", {}), where, "defaults"),
                                  f"{where} [defaults]")
        tables = list(_sensor_tables(data.get("sensor", []), where))
        if "ring" in data:
            tables += _ring_tables(_table(data["ring"], where, "ring"), where)
        if not 1 <= len(tables) <= MAX_SENSORS:
            raise InputError(f"{where}: a rig needs 1..{MAX_SENSORS} sensors ([[sensor]] tables "
                             f"or a [ring]), got {len(tables)}")
        sensors = []
        for k, t in enumerate(tables):
            fields_k = {**defaults, **_sensor_fields(t, f"{where} sensor {k}")}
            missing = [key for key in ("x_m", "y_m", "yaw_deg") if
                       _DEGREE_KEYS.get(key, key) not in fields_k]
            if missing:
                raise InputError(f"{where} sensor {k}: needs {missing[0]}")
            sensors.append(Sensor(**fields_k))
            status, blamed = sensor_fault(sensors[-1], _FIELD_CHECK_RESOLUTION_M)
            if status == lib.SM_ERR_ARG:   # the library's word for a bad mount pose
                raise InputError(f"{where} sensor {k}: {blamed}: the mount must be finite "
                                 f"and within {MOUNT_MAX_M:g} m")
            if status == lib.SM_ERR_CONE_ANGLE:    # the library's words are in radians
                raise InputError(f"{where} sensor {k}: {blamed}: cone angle (full opening) must be "
                                 f"in (0, 180] degrees")
            if status < 0 and status != lib.SM_ERR_CONE_TOO_BIG:
                check(status, f"{where} sensor {k}: {blamed}")
        protocols = {key: _table(data[key], where, key) for key in PROTOCOL_TABLES if key in data}
        return cls(tuple(sensors), name, protocols,
                   _model_table(data.get("model", {}), where))

    @classmethod
    def named(cls, name: str) -> "Rig":
        """``paper12``, a rig shipped with sonarbridge (``pioneer-p3dx``), or a TOML path."""
        source = rig_source(name)
        if source == "paper12":
            return cls.paper12()
        if source != name:      # a shipped rig, named by its name in messages
            return cls.from_dict(_load_toml(Path(source)), where=name)
        if not Path(name).exists() and Path(name).suffix != ".toml":
            raise InputError(f"unknown rig {name!r}: give one of "
                             f"{', '.join(shipped_rigs())} or the path of a RIG.toml")
        return cls.from_toml(name)

    @staticmethod
    def file_of(name: str) -> str:
        """What firmware_sim's --rig takes for a name (see rig_source)."""
        return rig_source(name)

    def with_sensors(self, **changes: float) -> "Rig":
        """The same rig with fields changed on every sensor."""
        return Rig(tuple(replace(s, **changes) for s in self.sensors), self.name, self.protocols,
                   self.model)

    def to_toml(self, comment: str = "") -> str:
        """The rig as a TOML file that ``from_toml`` reads back exactly:
        every field of every sensor, floats written in full."""
        head = [f"# {line}" for line in comment.splitlines()]
        lines = [*head, f"name = {_toml_string(self.name)}"]
        for s in self.sensors:
            lines += ["", "[[sensor]]"] + [f"{f.name} = {getattr(s, f.name)!r}" for f in fields(Sensor)]
        if self.model:
            lines += ["", "[model]"] + [f"{k} = {v!r}" for k, v in self.model.items()]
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
        if status >= 0:
            return
        where = f"rig {self.name!r} sensor {bad[0]}" if bad[0] >= 0 else f"rig {self.name!r}"
        if bad[0] >= 0:
            s = self.sensors[bad[0]]
            if status == lib.SM_ERR_CONE_TOO_BIG:
                cells = lib.sm_cone_cells_bound(s.cone_rad, s.z_max_m, resolution_m)
                check(status, f"{where}: a {math.degrees(s.cone_rad):g} degree cone to "
                              f"{s.z_max_m:g} m holds up to {cells} cells at {resolution_m:g} m, "
                              f"more than SM_MAX_CONE_CELLS ({lib.SM_MAX_CONE_CELLS}): use a coarser "
                              f"resolution or a shorter z_max_m")
            _, blamed = sensor_fault(s, resolution_m)
            if blamed:
                where = f"{where}: {blamed}"
        check(status, where)
