"""Dispersions of a Monte Carlo campaign: which scenario parameters vary, and how.

A campaign varies two kinds of things from run to run:

* **Random realisations** drawn by the simulation itself from the run's seed: the
  forecast-error profile (Eq. 1), the Dryden turbulence (Eq. 4-7), the sensor biases
  and noise. They need no declaration: every run gets its own seed.
* **Parameters** of the scenario that are fixed within one simulation: aerodynamic
  scale factors of the truth aircraft, mass, initial conditions, error intensities.
  They are declared in the scenario file's ``[dispersions]`` table, one entry per
  dotted scenario key::

      [dispersions]
      "vehicle.aero_scale.lift" = { dist = "normal", sigma = 0.05 }        # mean: nominal
      "vehicle.mass_scale"      = { dist = "uniform", half_width = 0.03 }  # nominal +- 0.03
      "launch.alt_m"            = { dist = "normal", mean = 20200.0, sigma = 150.0, low = 19500.0 }
      "weather.turbulence.severity" = { dist = "choice", values = ["light", "moderate"] }

  ``normal`` takes ``sigma`` (and optional ``mean``, default the scenario's nominal
  value; optional ``low``/``high`` clip the draw); ``uniform`` takes ``low`` and
  ``high``, or ``half_width`` around the nominal value; ``choice`` takes ``values``
  (and optional ``weights``).

Each key is drawn from its own stream, seeded by the run's seed and the key's name, so
adding or removing one dispersion leaves the draws of the others unchanged.
"""

from __future__ import annotations

import copy
import math
import zlib
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from vairdata.errors import InputError

#: Dispersions used when a scenario declares none (keys of the simulation's scenario
#: schema; nominal values come from the scenario). 1-sigma values are engineering
#: judgement: ~5 % on each aerodynamic force and moment (the paper's ADB uncertainty
#: is of that order), 2 % on mass, and modest scatter of the release state.
DEFAULT_DISPERSIONS: dict[str, dict[str, Any]] = {
    "vehicle.aero_scale.lift": {"dist": "normal", "sigma": 0.05, "low": 0.5, "high": 1.5},
    "vehicle.aero_scale.drag": {"dist": "normal", "sigma": 0.05, "low": 0.5, "high": 1.5},
    "vehicle.aero_scale.side": {"dist": "normal", "sigma": 0.05, "low": 0.5, "high": 1.5},
    "vehicle.aero_scale.roll": {"dist": "normal", "sigma": 0.05, "low": 0.5, "high": 1.5},
    "vehicle.aero_scale.pitch": {"dist": "normal", "sigma": 0.05, "low": 0.5, "high": 1.5},
    "vehicle.aero_scale.yaw": {"dist": "normal", "sigma": 0.05, "low": 0.5, "high": 1.5},
    "vehicle.mass_scale": {"dist": "normal", "sigma": 0.02, "low": 0.9, "high": 1.1},
    "launch.alt_m": {"dist": "normal", "sigma": 100.0},
    "launch.pitch_deg": {"dist": "normal", "sigma": 2.0},
    "launch.heading_deg": {"dist": "normal", "sigma": 5.0},
}

_KNOWN = {
    "normal": ({"sigma"}, {"mean", "low", "high"}),
    "uniform": (set(), {"low", "high", "half_width"}),
    "choice": ({"values"}, {"weights"}),
}


@dataclass(frozen=True)
class Dispersion:
    """One dispersed scenario parameter.

    Attributes
    ----------
    key
        Dotted scenario key (``"vehicle.aero_scale.lift"``).
    dist
        ``normal``, ``uniform`` or ``choice``.
    spec
        The distribution's parameters as declared.
    """

    key: str
    dist: str
    spec: Mapping[str, Any]

    @property
    def sigma(self) -> float | None:
        """1-sigma of the values :meth:`draw` gives (normal: ``sigma``, before clipping to
        ``low``/``high``; uniform: width / sqrt(12)); ``None`` for ``choice``."""
        s = self.spec
        if self.dist == "normal":
            return float(s["sigma"])
        if self.dist == "uniform":
            if "half_width" in s:
                return float(s["half_width"]) / math.sqrt(3.0)
            return (float(s["high"]) - float(s["low"])) / math.sqrt(12.0)
        return None

    def draw(self, nominal: Any, rng: np.random.Generator) -> Any:
        """One value of the parameter; ``nominal`` is the scenario's own value."""
        s = self.spec
        if self.dist == "choice":
            values = list(s["values"])
            weights = s.get("weights")
            p = None if weights is None else np.asarray(weights, float) / float(np.sum(weights))
            return values[int(rng.choice(len(values), p=p))]
        if self.dist == "normal":
            mean = float(s.get("mean", nominal))
            value = mean + float(s["sigma"]) * float(rng.standard_normal())
            value = min(max(value, float(s.get("low", -math.inf))), float(s.get("high", math.inf)))
            return value
        # uniform
        if "half_width" in s:
            lo, hi = float(nominal) - float(s["half_width"]), float(nominal) + float(s["half_width"])
        else:
            lo, hi = float(s["low"]), float(s["high"])
        return float(rng.uniform(lo, hi))


def parse_dispersions(table: Mapping[str, Any], source: str = "<dict>") -> list[Dispersion]:
    """Validate a ``[dispersions]`` table.

    Raises
    ------
    InputError
        Unknown distribution, missing or impossible parameter (naming ``dispersions.<key>``).
    """
    if not isinstance(table, Mapping):
        raise InputError("must be a table of dotted scenario keys", source, "dispersions")
    out = []
    for key in sorted(table):
        field = f"dispersions.{key}"
        spec = table[key]
        if not isinstance(spec, Mapping):
            raise InputError('must be an inline table like { dist = "normal", sigma = 0.05 }', source, field)
        dist = spec.get("dist", "normal")
        if dist not in _KNOWN:
            raise InputError(f"unknown dist {dist!r} (normal|uniform|choice)", source, field)
        required, optional = _KNOWN[dist]
        keys = set(spec) - {"dist"}
        missing = required - keys
        if missing:
            raise InputError(f"{dist} needs {', '.join(sorted(missing))}", source, field)
        unknown = keys - required - optional
        if unknown:
            raise InputError(
                f"unknown parameter {sorted(unknown)[0]!r} of a {dist} dispersion", source, field
            )
        _check_spec(dist, spec, source, field)
        out.append(Dispersion(key=key, dist=dist, spec=dict(spec)))
    return out


def _number(value: Any, source: str, field: str, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise InputError(f"{name} must be a finite number, got {value!r}", source, field)
    return float(value)


def _check_spec(dist: str, spec: Mapping[str, Any], source: str, field: str) -> None:
    if dist == "normal":
        if _number(spec["sigma"], source, field, "sigma") < 0:
            raise InputError("sigma must be >= 0", source, field)
        for name in ("mean", "low", "high"):
            if name in spec:
                _number(spec[name], source, field, name)
        if "low" in spec and "high" in spec and spec["low"] > spec["high"]:
            raise InputError("low must be <= high", source, field)
    elif dist == "uniform":
        if "half_width" in spec:
            if "low" in spec or "high" in spec:
                raise InputError("give either half_width or low and high", source, field)
            if _number(spec["half_width"], source, field, "half_width") < 0:
                raise InputError("half_width must be >= 0", source, field)
        else:
            if "low" not in spec or "high" not in spec:
                raise InputError("uniform needs low and high, or half_width", source, field)
            if _number(spec["low"], source, field, "low") > _number(spec["high"], source, field, "high"):
                raise InputError("low must be <= high", source, field)
    else:
        values = spec["values"]
        if not isinstance(values, list) or not values:
            raise InputError("values must be a non-empty list", source, field)
        weights = spec.get("weights")
        if weights is not None:
            if not isinstance(weights, list) or len(weights) != len(values):
                raise InputError("weights must be a list as long as values", source, field)
            w = [_number(x, source, field, "weights") for x in weights]
            if min(w) < 0 or sum(w) <= 0:
                raise InputError("weights must be >= 0 with a positive sum", source, field)


def get_dotted(data: Mapping[str, Any], key: str, source: str = "<dict>") -> Any:
    """The value at a dotted key of a nested mapping (``InputError`` if absent)."""
    node: Any = data
    for part in key.split("."):
        if not isinstance(node, Mapping) or part not in node:
            raise InputError("not a key of the scenario", source, f"dispersions.{key}")
        node = node[part]
    return node


def set_dotted(data: dict[str, Any], key: str, value: Any, source: str = "<dict>") -> None:
    """Set the value at a dotted key of a nested mapping, creating no new keys."""
    parts = key.split(".")
    node: Any = data
    for part in parts[:-1]:
        if not isinstance(node, dict) or part not in node:
            raise InputError("not a key of the scenario", source, f"dispersions.{key}")
        node = node[part]
    if not isinstance(node, dict) or parts[-1] not in node:
        raise InputError("not a key of the scenario", source, f"dispersions.{key}")
    node[parts[-1]] = value


def key_rng(seed: np.random.SeedSequence, key: str) -> np.random.Generator:
    """The stream of one dispersed key in one run: seeded by the run's seed and the key."""
    words = [int(w) for w in seed.generate_state(4, np.uint32)]
    return np.random.default_rng([*words, zlib.crc32(key.encode("utf-8"))])


def apply_dispersions(
    scenario: Mapping[str, Any],
    dispersions: list[Dispersion],
    seed: np.random.SeedSequence,
    source: str = "<dict>",
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Draw every dispersion for one run and apply it to a copy of the scenario.

    Parameters
    ----------
    scenario
        Nested scenario parameters (the nominal values).
    dispersions
        From :func:`parse_dispersions`.
    seed
        The run's dispersion seed.

    Returns
    -------
    scenario, drawn
        The dispersed scenario (a deep copy) and ``{key: value}`` of the draws.
    """
    data = copy.deepcopy(dict(scenario))
    drawn: dict[str, Any] = {}
    for disp in dispersions:
        nominal = get_dotted(data, disp.key, source)
        value = disp.draw(nominal, key_rng(seed, disp.key))
        if isinstance(nominal, int) and not isinstance(nominal, bool) and disp.dist != "choice":
            value = round(value)
        set_dotted(data, disp.key, value, source)
        drawn[disp.key] = value
    return data, drawn
