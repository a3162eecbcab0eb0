"""A mapper configuration under test: method, library parameters, the
mapper rig's sensor model (p_hit and failure terms) and the map filter;
the tuning search spaces; and the scenarios they are scored in: the sonar
conditions and the worlds kept for evaluation only."""
from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from typing import Any, Callable

import numpy as np

from ..mapper import Mapper
from ..rig import Rig
from .truth import Truth


# Sonar conditions: the firmware_sim options of each, and its title in RESULTS.md.
SONAR_CONDITIONS: dict[str, list[str]] = {
    "paper": [],
    "hard": ["--specular-deg", "60", "--crosstalk", "0.02", "--dropout", "0.05"],
    "realistic": ["--sonar", "realistic"],
}
SONAR_TITLES: dict[str, str] = {
    "paper": "the paper's simulator",
    "hard": "harder sonar: specular walls beyond 60° incidence, 2% cross-talk spikes, "
            "5% dropped readings",
    "realistic": "realistic sonar (firmware_sim --sonar realistic, docs/sonar.md): specular "
                 "escape rising past 20° incidence with multipath, neighbour cross-talk, random "
                 "and streak dropouts, 10 mm steps, per-sensor bias",
}

# Worlds never used for tuning or for choosing defaults: for final checks.
EVAL_WORLDS: dict[str, str] = {"eval_corridor": "eval_corridor", "eval_office": "eval_office",
                               "eval_hall": "eval_hall"}


_P12 = Rig.paper12().sensors[0]

# Rig fields that describe how a sonar fails, not its beam's geometry: a
# configuration tuned on paper12 carries them into a real log's rig.
FAILURE_FIELDS = ("p_miss", "p_random")


@dataclass
class Config:
    label: str
    method: str                                     # "fm" or "ism"
    params: dict[str, float] = field(default_factory=dict)   # Mapper keywords
    p_max: float = _P12.p_max                        # the mapper rig's p_hit model
    sigma_phi_rad: float = _P12.sigma_phi_rad
    filt: str = "none"
    p_miss: float = _P12.p_miss                      # and its failure terms
    p_random: float = _P12.p_random
    falloff_per_m: float = _P12.falloff_per_m

    def rig(self) -> Rig:
        return Rig.paper12().with_sensors(p_max=self.p_max, sigma_phi_rad=self.sigma_phi_rad,
                                          falloff_per_m=self.falloff_per_m, **self.failure())

    def failure(self) -> dict[str, float]:
        return {k: getattr(self, k) for k in FAILURE_FIELDS}

    def mapper(self, truth: Truth, rig: Rig | None = None) -> Mapper:
        """A fresh mapper on the truth's grid, with this configuration's
        rig or `rig` (a calibrated one, say)."""
        width, height = truth.size_m
        return Mapper(width, height, truth.resolution_m, truth.origin_m, rig or self.rig(),
                      method=self.method, **self.params)

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> "Config":
        return cls(**d)


_NON_FINITE = {"inf": math.inf, "-inf": -math.inf, "nan": math.nan}


def _finite_only(doc: Any) -> Any:
    if isinstance(doc, float) and not math.isfinite(doc):
        return str(doc)
    if isinstance(doc, dict):
        return {k: _finite_only(v) for k, v in doc.items()}
    if isinstance(doc, (list, tuple)):
        return [_finite_only(v) for v in doc]
    return doc


def _non_finite_back(doc: Any) -> Any:
    if isinstance(doc, str):
        return _NON_FINITE.get(doc, doc)
    if isinstance(doc, dict):
        return {k: _non_finite_back(v) for k, v in doc.items()}
    if isinstance(doc, list):
        return [_non_finite_back(v) for v in doc]
    return doc


def json_text(doc: Any) -> str:
    """doc as standard JSON for the experiments' files. JSON has no
    infinity (Python writes a bare Infinity, which jq, JavaScript and serde
    reject), so a non-finite float is written as the string "inf", "-inf"
    or "nan"; json_load reads them back as floats."""
    return json.dumps(_finite_only(doc), indent=1, allow_nan=False) + "\n"


def json_load(text: str) -> Any:
    """The document of json_text (or any JSON): a string "inf", "-inf" or
    "nan" is read as that float. Raises ValueError on text that is not JSON."""
    return _non_finite_back(json.loads(text))


def defaults(method: str) -> Config:
    """The library's defaults for a method: sample 0 of every search."""
    return Config(f"{method} (library defaults)", method)


def _log_uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


def _caps_m(rng: np.random.Generator, caps: dict[str, tuple[float, float]]) -> dict[str, float]:
    """Range caps: each left out (the library's +inf, no cap) half the
    time, else uniform in [lo, hi] metres; JSON has no infinity."""
    return {k: float(rng.uniform(lo, hi)) for k, (lo, hi) in caps.items() if rng.random() >= 0.5}


def _fm_sample(rng: np.random.Generator) -> Config:
    # falloff_per_m is not searched here: the paper's and both simulators'
    # p_hit have none, so world A cannot inform it (the corridor does).
    return Config("fm", "fm", {"learning_rate": _log_uniform(rng, 3.0, 100.0),
                               "grad_max": _log_uniform(rng, 0.01, 1.0),
                               "sigma_m": float(rng.uniform(0.05, 0.2))},
                  p_max=float(rng.uniform(0.5, 0.95)),
                  sigma_phi_rad=float(rng.uniform(0.2, 0.7)),
                  p_miss=float(rng.uniform(0.02, 0.4)),
                  p_random=_log_uniform(rng, 0.005, 0.1))


def _ism_sample(rng: np.random.Generator) -> Config:
    # p_max and the failure terms play no part in the inverse model:
    # sigma_phi weights its cone.
    return Config("ism", "ism", {"l_occ": _log_uniform(rng, 0.1, 2.0),
                                 "l_free": -_log_uniform(rng, 0.05, 1.5),
                                 "hit_width_m": float(rng.uniform(0.05, 0.4)),
                                 "ism_logit_min": float(rng.uniform(-5.0, -0.5)),
                                 "ism_logit_max": float(rng.uniform(1.0, 5.0)),
                                 "clear_on_no_echo": int(rng.integers(0, 2)),
                                 **_caps_m(rng, {"no_echo_clear_m": (0.5, 3.0),
                                                 "free_max_m": (1.0, 3.0)})},
                  sigma_phi_rad=float(rng.uniform(0.2, 0.7)))


SPACES: dict[str, Callable[[np.random.Generator], Config]] = {"fm": _fm_sample, "ism": _ism_sample}


def search_samples(method: str, budget: int, seed: int) -> list[Config]:
    """Random search: the defaults, then budget - 1 draws from the space."""
    rng = np.random.default_rng(seed)
    return [defaults(method)] + [SPACES[method](rng) for _ in range(budget - 1)]


__all__ = ["Config", "EVAL_WORLDS", "FAILURE_FIELDS", "SONAR_CONDITIONS", "SONAR_TITLES", "SPACES",
           "defaults", "search_samples"]
