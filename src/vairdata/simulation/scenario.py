"""Mission scenarios: a TOML file, validated against a schema with defaults.

A scenario holds everything a simulated mission needs: the vehicle (a JSBSim aircraft,
optionally with perturbed aerodynamics), the release point, time and state, the
guidance phases, the weather (forecast profile, forecast error, turbulence), the
sensors and the stop condition. Every numeric parameter has a default here; a
scenario file gives only what differs. Unknown keys and impossible values raise
:class:`~vairdata.errors.InputError` naming the file and the dotted key.

Built-in scenarios live in ``vairdata/data/scenarios/<name>.toml`` (``dtft1``, ``dtft2``).
Units are SI except where the key says otherwise (``_deg``, ``_deg_h``, ``_hz``,
``_hpa``, ``_h``); angles given in degrees are converted to radians by the code that
uses them, never stored converted here, so that a resolved scenario reads like its source.
"""

from __future__ import annotations

import copy
import math
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from datetime import UTC, datetime
from importlib import resources
from pathlib import Path
from typing import Any

import tomli_w

from vairdata.errors import InputError

Check = Callable[[Any], str | None]


def _finite(v: Any) -> str | None:
    return None if math.isfinite(v) else "must be finite"


def _ge(lo: float) -> Check:
    def check(v: Any) -> str | None:
        return _finite(v) or (None if v >= lo else f"must be >= {lo:g}, got {v:g}")

    return check


def _gt(lo: float) -> Check:
    def check(v: Any) -> str | None:
        return _finite(v) or (None if v > lo else f"must be > {lo:g}, got {v:g}")

    return check


def _within(lo: float, hi: float) -> Check:
    def check(v: Any) -> str | None:
        return _finite(v) or (None if lo <= v <= hi else f"must be within [{lo:g}, {hi:g}], got {v:g}")

    return check


def _choice(*options: str) -> Check:
    def check(v: Any) -> str | None:
        return None if v in options else f"must be one of {', '.join(options)}, got {v!r}"

    return check


def _auto_or_within(lo: float, hi: float) -> Check:
    within = _within(lo, hi)

    def check(v: Any) -> str | None:
        if isinstance(v, str):
            return None if v == "auto" else f"must be a number or 'auto', got {v!r}"
        return within(v)

    return check


def _jsbsim_aircraft(v: Any) -> str | None:
    """A bundled JSBSim aircraft whose aerodynamics the importer accepts."""
    from vairdata.simulation.jsbsim_flight import aircraft_model

    try:
        aircraft_model(v)
    except ValueError as exc:
        return str(exc)
    return None


def _mach_table(lo: float, hi: float) -> Check:
    """A ``[[Mach, value], ...]`` table: Mach finite, >= 0 and increasing, values in [lo, hi]."""

    def check(v: Any) -> str | None:
        if not isinstance(v, list):
            return f"must be a list of [Mach, value] pairs, got {v!r}"
        if not v:
            return None
        last = -math.inf
        for pair in v:
            if (
                not isinstance(pair, list)
                or len(pair) != 2
                or not all(isinstance(x, int | float) and not isinstance(x, bool) for x in pair)
            ):
                return f"each breakpoint must be [Mach, value], got {pair!r}"
            mach, value = float(pair[0]), float(pair[1])
            if not (math.isfinite(mach) and mach >= 0.0 and mach > last):
                return "breakpoint Mach numbers must be finite, >= 0 and increasing"
            if not (math.isfinite(value) and lo <= value <= hi):
                return f"breakpoint values must be within [{lo:g}, {hi:g}], got {value:g}"
            last = mach
        return None

    return check


def _number_or_mach_table(lo: float, hi: float) -> Check:
    """A constant in [lo, hi] or a non-empty ``[[Mach, value], ...]`` table (see :func:`_mach_table`)."""
    within, table = _within(lo, hi), _mach_table(lo, hi)

    def check(v: Any) -> str | None:
        if isinstance(v, list):
            return "must not be an empty list" if not v else table(v)
        return within(v)

    return check


def _utc_time(v: Any) -> str | None:
    try:
        parse_utc(v)
    except ValueError as exc:
        return str(exc)
    return None


def _any(_v: Any) -> str | None:
    return None


@dataclass(frozen=True)
class Param:
    """One scenario parameter: default, type and check."""

    default: Any
    kind: type | tuple[type, ...]
    check: Check = _any
    doc: str = ""


@dataclass(frozen=True)
class Schedule:
    """A guidance quantity: a constant, or a list of ``[t, value]`` breakpoints.

    ``t`` is seconds since the start of the phase; values are linearly interpolated
    and the end values hold outside the breakpoints.
    """

    default: Any
    check: Check = _any
    doc: str = ""


F = (int, float)

#: Keys of one guidance phase (``[[guidance.phases]]``).
PHASE_SCHEMA: dict[str, Param | Schedule] = {
    "name": Param("phase", str),
    "alpha_deg": Schedule(2.0, _within(-10.0, 25.0), "angle-of-attack command, deg"),
    "bank_deg": Schedule(0.0, _within(-80.0, 80.0), "bank-angle command, deg"),
    "duration_s": Param(math.inf, F, _gt(0.0), "phase ends after this time (s)"),
    "until_mach_above": Param(math.inf, F, _gt(0.0), "phase ends when Mach >= this"),
    "until_mach_below": Param(0.0, F, _ge(0.0), "phase ends when Mach <= this"),
    "until_alt_below_m": Param(-math.inf, F, _any, "phase ends below this altitude (m)"),
    "until_flight_path_above_deg": Param(math.inf, F, _within(-90.0, 90.0), "phase ends above this gamma"),
    "alpha_vs_mach": Param(
        [], list, _mach_table(-10.0, 25.0),
        "[[Mach, alpha_deg], ...]: if given, the alpha command follows the flown Mach (linear, end values "
        "hold) instead of alpha_deg",
    ),
}

SCHEMA: dict[str, Any] = {
    "name": Param("custom", str),
    "description": Param("", str),
    "seed": Param(0, int, _ge(0), "default seed; --seed overrides"),
    "vehicle": {
        "name": Param("X15", str, _jsbsim_aircraft, "bundled JSBSim aircraft standing in for the vehicle"),
        "mass_scale": Param(1.0, F, _within(0.5, 2.0), "true mass = scale x the model's empty mass"),
        "pitch_moment_offset": Param(
            0.0, (int, float, list), _number_or_mach_table(-1.0, 1.0),
            "pitching-moment coefficient (on qbar S cbar) added to the truth aircraft, a constant or "
            "[[Mach, dCm], ...]: a pure moment (trim device), no force",
        ),
        "aero_scale": {
            "lift": Param(1.0, F, _within(0.0, 5.0), "scale of every lift term of the truth aircraft"),
            "drag": Param(1.0, F, _within(0.0, 5.0)),
            "side": Param(1.0, F, _within(0.0, 5.0)),
            "roll": Param(1.0, F, _within(0.0, 5.0)),
            "pitch": Param(1.0, F, _within(0.0, 5.0)),
            "yaw": Param(1.0, F, _within(0.0, 5.0)),
        },
    },
    "launch": {
        "time_utc": Param("2007-02-24T10:00:00Z", str, _utc_time, "release time, ISO 8601 UTC"),
        "lat_deg": Param(39.9, F, _within(-89.0, 89.0)),
        "lon_deg": Param(9.7, F, _within(-180.0, 360.0)),
        "alt_m": Param(20200.0, F, _within(3000.0, 150000.0), "release altitude above MSL"),
        "mach": Param(0.1, F, _within(0.05, 10.0), "release Mach (relative to the air)"),
        "pitch_deg": Param(-60.0, F, _within(-90.0, 90.0)),
        "roll_deg": Param(0.0, F, _within(-180.0, 180.0)),
        "heading_deg": Param(90.0, F, _within(-360.0, 360.0)),
        "alpha_deg": Param(0.0, F, _within(-30.0, 30.0)),
        "beta_deg": Param(0.0, F, _within(-30.0, 30.0)),
    },
    "stop": {
        "max_time_s": Param(70.0, F, _within(1.0, 1000.0)),
        "min_alt_m": Param(5000.0, F, _within(0.0, 30000.0)),
        "min_mach": Param(0.0, F, _within(0.0, 10.0), "stop (parachute) below this Mach in the last phase"),
    },
    "simulation": {
        "rate_hz": Param(100.0, F, _within(10.0, 1000.0), "JSBSim step and log rate"),
    },
    "guidance": {
        "elevator_per_alpha": Param(
            "auto",
            (int, float, str),
            _auto_or_within(-5.0, 5.0),
            "trim slope Cm_alpha / -Cm_de; auto: X15 -0.75, else probed from JSBSim's moments",
        ),
        "alpha_gain": Param(2.0, F, _ge(0.0), "elevator per alpha error, rad/rad"),
        "alpha_integral_gain": Param(0.5, F, _ge(0.0), "elevator per integrated alpha error, 1/s"),
        "pitch_rate_gain": Param(0.8, F, _ge(0.0), "elevator per pitch rate, s"),
        "bank_gain": Param(1.0, F, _ge(0.0), "aileron per bank error, rad/rad"),
        "roll_rate_gain": Param(0.3, F, _ge(0.0), "aileron per roll rate, s"),
        "yaw_rate_gain": Param(0.3, F, _ge(0.0), "rudder per yaw rate, s"),
        "sideslip_gain": Param(0.0, F, _ge(0.0), "rudder per sideslip, rad/rad"),
        "alpha_rate_limit_deg_s": Param(5.0, F, _gt(0.0), "rate limit of the alpha command"),
        "bank_rate_limit_deg_s": Param(20.0, F, _gt(0.0), "rate limit of the bank command"),
        "max_load_factor": Param(4.0, F, _gt(1.0), "alpha command cut above this normal load factor"),
        "schedule_qbar_pa": Param(3000.0, F, _ge(0.0), "gains x clip(this / qbar, 1, 5)"),
        "schedule_min_factor": Param(1.0, F, _within(0.01, 1.0),
                                     "lower bound of that clip (below 1: gains fall as 1/qbar at high qbar)"),
        "integrator_min_qbar_pa": Param(500.0, F, _ge(0.0), "alpha integrator frozen below this qbar"),
        "actuator_time_constant_s": Param(0.03, F, _within(0.0, 1.0)),
        "actuator_rate_limit_deg_s": Param(60.0, F, _gt(0.0)),
        "phases": [PHASE_SCHEMA],
    },
    "weather": {
        "forecast_file": Param("", str, _any, "if set, the truth is drawn around this forecast"),
        "era5_netcdf": Param(False, bool, _any, "also write the forecast as an ERA5-style NetCDF"),
        "upper_atmosphere": {
            "enabled": Param(False, bool, _any, "truth above the forecast's top: NRLMSIS + perturbations"),
            "f107": Param(150.0, F, _within(50.0, 400.0), "NRLMSIS daily F10.7 (previous day), sfu"),
            "f107a": Param(150.0, F, _within(50.0, 400.0), "NRLMSIS 81-day mean F10.7, sfu"),
            "ap": Param(4.0, F, _within(0.0, 400.0), "NRLMSIS daily Ap"),
            "ramp_m": Param(5000.0, F, _gt(0.0), "perturbations ramp in over this height above the top"),
            "density_bias_sigma": Param(0.08, F, _within(0.0, 0.5), "relative density bias, 1 sigma"),
            "density_wave_amplitude": Param(0.04, F, _within(0.0, 0.3),
                                            "relative amplitude of each of 3 density waves (6, 12, 24 km)"),
            "temperature_sigma": Param(0.03, F, _within(0.0, 0.3), "relative temperature error, GM"),
            "temperature_scale_m": Param(8000.0, F, _gt(0.0)),
            "wind_sigma_fraction": Param(0.7, F, _within(0.0, 2.0),
                                         "wind profile RMS / the climatology's sigma(h)"),
            "wind_scale_m": Param(10000.0, F, _gt(0.0)),
        },
        "forecast": {
            "lead_time_h": Param(18.0, F, _within(0.0, 240.0), "age of the issued forecast (paper: -18 h)"),
            "step_h": Param(1.0, F, _within(0.25, 24.0)),
            "grid_resolution_deg": Param(0.25, F, _within(0.05, 2.0)),
            "grid_half_width_deg": Param(1.5, F, _within(0.1, 10.0)),
            "surface_wind_east_m_s": Param(2.0, F, _within(-80.0, 80.0)),
            "surface_wind_north_m_s": Param(1.0, F, _within(-80.0, 80.0)),
            "jet_speed_m_s": Param(35.0, F, _within(0.0, 120.0)),
            "jet_direction_deg": Param(80.0, F, _within(-360.0, 360.0), "direction the jet blows towards"),
            "jet_alt_m": Param(11500.0, F, _within(3000.0, 20000.0)),
            "jet_width_m": Param(3500.0, F, _within(500.0, 15000.0)),
            "stratosphere_wind_east_m_s": Param(-8.0, F, _within(-80.0, 80.0), "wind above ~20 km"),
            "stratosphere_wind_north_m_s": Param(2.0, F, _within(-80.0, 80.0)),
            "stratosphere_alt_m": Param(21000.0, F, _within(12000.0, 40000.0)),
            "wind_gradient_per_deg_lat": Param(0.04, F, _within(-1.0, 1.0), "relative wind change per deg"),
            "wind_gradient_per_deg_lon": Param(-0.02, F, _within(-1.0, 1.0)),
            "wind_trend_per_h": Param(0.03, F, _within(-1.0, 1.0), "relative wind change per hour"),
            "temperature_offset_k": Param(-2.0, F, _within(-40.0, 40.0), "forecast minus standard, K"),
            "sea_level_pressure_pa": Param(101325.0, F, _within(90000.0, 110000.0)),
        },
        "wind_error": {
            "sigma_east_m_s": Param(2.5, F, _ge(0.0)),
            "sigma_north_m_s": Param(2.5, F, _ge(0.0)),
            "scale_east_m": Param(2500.0, F, _gt(0.0)),
            "scale_north_m": Param(2500.0, F, _gt(0.0)),
        },
        "temperature_error": {
            "bias_k": Param(0.0, F, _within(-20.0, 20.0), "true minus forecast, constant part, K"),
            "sigma_k": Param(0.7, F, _ge(0.0), "Gauss-Markov part in altitude, K"),
            "scale_m": Param(2000.0, F, _gt(0.0)),
        },
        "turbulence": {
            "severity": Param("moderate", str, _choice("none", "light", "moderate", "severe")),
            "sigma_m_s": Param(-1.0, F, _any, "if >= 0, a constant intensity replacing MIL-F-8785C"),
            "min_sigma_m_s": Param(0.0, F, _ge(0.0), "floor under the MIL-F-8785C intensity"),
            "length_m": Param(533.4, F, _gt(0.0), "Dryden scale length (1750 ft)"),
        },
    },
    "sensors": {
        "accelerometer": {
            "bias_sigma_m_s2": Param(0.015, F, _ge(0.0)),
            "noise_sigma_m_s2": Param(0.01, F, _ge(0.0)),
        },
        "gyro": {
            "bias_sigma_deg_h": Param(3.0, F, _ge(0.0)),
            "noise_sigma_deg_s": Param(0.01, F, _ge(0.0)),
        },
        "ahrs": {
            "bias_sigma_deg": Param(0.05, F, _ge(0.0)),
            "noise_sigma_deg": Param(0.02, F, _ge(0.0)),
        },
        "ins": {
            "initial_velocity_sigma_m_s": Param(0.05, F, _ge(0.0)),
            "noise_sigma_m_s": Param(0.02, F, _ge(0.0)),
        },
        "altimeter": {
            "bias_sigma_m": Param(5.0, F, _ge(0.0)),
            "noise_sigma_m": Param(1.0, F, _ge(0.0)),
        },
        "controls": {
            "noise_sigma_deg": Param(0.05, F, _ge(0.0)),
            "bias_sigma_deg": Param(0.0, F, _ge(0.0)),
        },
        "vanes": {
            "natural_frequency_hz": Param(8.0, F, _gt(0.0), "at the reference dynamic pressure"),
            "reference_qbar_pa": Param(10000.0, F, _gt(0.0)),
            "damping_ratio": Param(0.08, F, _within(0.0, 2.0)),
            "arm_m": Param(8.0, F, _within(-30.0, 30.0), "vane ahead of the CG (nose boom)"),
            "initial_alpha_deg": Param(20.0, F, _within(-90.0, 90.0), "vane angle at release"),
            "initial_beta_deg": Param(-10.0, F, _within(-90.0, 90.0)),
            "limit_deg": Param(30.0, F, _gt(0.0), "mechanical stops"),
            "bias_sigma_deg": Param(0.2, F, _ge(0.0), "positioning error"),
            "noise_sigma_deg": Param(0.1, F, _ge(0.0)),
            "upwash_scale_sigma": Param(0.01, F, _within(0.0, 0.5), "residual upwash scale error (fraction)"),
        },
        "pitot": {
            "lag_s": Param(0.1, F, _within(0.0, 5.0), "pneumatic lag of pt_meas"),
            "bias_sigma_pa": Param(10.0, F, _ge(0.0), "transducer bias of pt_meas"),
            "noise_sigma_pa": Param(3.0, F, _ge(0.0)),
        },
        "static_port": {
            "lag_s": Param(0.1, F, _within(0.0, 5.0), "pneumatic lag of ps_meas"),
            "bias_sigma_pa": Param(10.0, F, _ge(0.0), "transducer bias of ps_meas"),
            "noise_sigma_pa": Param(2.0, F, _ge(0.0)),
            "position_error_sigma": Param(
                0.005, F, _within(0.0, 0.5), "residual position error dp/qbar, constant part (1-sigma)"
            ),
            "transonic_error_sigma": Param(
                0.01, F, _within(0.0, 0.5), "residual position error dp/qbar at Mach 1 (1-sigma)"
            ),
            "calibrated_max_mach": Param(0.9, F, _gt(0.0), "the transonic part starts above this Mach"),
        },
        "mach_probe": {
            "calibrated_min_mach": Param(0.2, F, _ge(0.0)),
            "calibrated_max_mach": Param(0.9, F, _gt(0.0)),
            "bias_sigma": Param(0.002, F, _ge(0.0)),
            "noise_sigma": Param(0.002, F, _ge(0.0)),
            "lag_s": Param(0.1, F, _within(0.0, 5.0), "pneumatic lag of the pressures"),
            "transonic_static_error": Param(0.04, F, _within(-0.5, 0.5), "peak static-source error dp/p"),
            "min_qc_pa": Param(100.0, F, _ge(0.0), "impact-pressure transducer floor"),
            "qc_noise_pa": Param(3.0, F, _ge(0.0), "impact-pressure noise"),
            "temperature_sigma_k": Param(1.0, F, _ge(0.0), "error of the temperature used for tas_meas"),
        },
        "mass": {
            "bias_fraction": Param(0.0, F, _within(-0.5, 0.5), "logged mass = true x (1 + this)"),
        },
    },
    # Air-data-system faults (issue 21, vairdata.simulation.ads_faults): each starts at
    # start_s (s since release); the default, infinity, injects nothing.
    "faults": {
        "vane_stuck": {
            "start_s": Param(math.inf, F, _ge(0.0), "the vane keeps its angle from here on"),
            "vane": Param("alpha", str, _choice("alpha", "beta")),
        },
        "vane_bias_ramp": {
            "start_s": Param(math.inf, F, _ge(0.0)),
            "vane": Param("alpha", str, _choice("alpha", "beta")),
            "rate_deg_s": Param(0.2, F, _within(-100.0, 100.0), "bias growth, deg/s"),
        },
        "pitot_blocked_drain_open": {
            "start_s": Param(math.inf, F, _ge(0.0), "pt_meas bleeds to the static pressure"),
            "time_constant_s": Param(1.0, F, _within(0.01, 100.0), "drain time constant"),
        },
        "pitot_blocked_drain_closed": {
            "start_s": Param(math.inf, F, _ge(0.0), "pt_meas frozen (acts as an altimeter)"),
        },
        "static_blocked": {
            "start_s": Param(math.inf, F, _ge(0.0), "ps_meas frozen"),
        },
        "spikes": {
            "start_s": Param(math.inf, F, _ge(0.0)),
            "duration_s": Param(10.0, F, _gt(0.0), "spikes at random times in [start_s, start_s + this)"),
            "column": Param("alpha_meas", str, _choice("alpha_meas", "beta_meas", "pt_meas", "ps_meas")),
            "count": Param(5, int, _within(1, 10000)),
            "magnitude_deg": Param(5.0, F, _gt(0.0), "spike size on a vane column"),
            "magnitude_pa": Param(500.0, F, _gt(0.0), "spike size on a pressure column"),
        },
        "noise_burst": {
            "start_s": Param(math.inf, F, _ge(0.0)),
            "duration_s": Param(2.0, F, _gt(0.0)),
            "column": Param("alpha_meas", str, _choice("alpha_meas", "beta_meas", "pt_meas", "ps_meas")),
            "sigma_deg": Param(1.0, F, _gt(0.0), "extra noise on a vane column"),
            "sigma_pa": Param(100.0, F, _gt(0.0), "extra noise on a pressure column"),
        },
    },
}


#: Overrides that set every sensor bias and noise (except the control deflections' and the
#: altimeter's noise) and the forecast's wind and temperature errors to zero: the exact-data
#: reproduction cases of docs/estimation.md ("The force Jacobian and the drift of the
#: along-track wind") start from it.
NO_SENSOR_OR_FORECAST_ERRORS: dict[str, float] = {
    "sensors.accelerometer.bias_sigma_m_s2": 0.0,
    "sensors.accelerometer.noise_sigma_m_s2": 0.0,
    "sensors.gyro.bias_sigma_deg_h": 0.0,
    "sensors.gyro.noise_sigma_deg_s": 0.0,
    "sensors.ahrs.bias_sigma_deg": 0.0,
    "sensors.ahrs.noise_sigma_deg": 0.0,
    "sensors.ins.initial_velocity_sigma_m_s": 0.0,
    "sensors.ins.noise_sigma_m_s": 0.0,
    "sensors.altimeter.bias_sigma_m": 0.0,
    "weather.wind_error.sigma_east_m_s": 0.0,
    "weather.wind_error.sigma_north_m_s": 0.0,
    "weather.temperature_error.sigma_k": 0.0,
}


def parse_utc(text: str) -> datetime:
    """Parse an ISO 8601 UTC time ``YYYY-MM-DDTHH:MM:SSZ`` (the ``Z`` or ``+00:00`` required)."""
    if not isinstance(text, str):
        raise ValueError(f"must be an ISO 8601 UTC time string, got {text!r}")
    t = text.strip()
    if t.endswith("Z"):
        t = t[:-1] + "+00:00"
    try:
        value = datetime.fromisoformat(t)
    except ValueError:
        raise ValueError(f"not an ISO 8601 time: {text!r}") from None
    if value.tzinfo is None or value.utcoffset() != UTC.utcoffset(None):
        raise ValueError(f"must be UTC (end with Z): {text!r}")
    return value.astimezone(UTC)


@dataclass(frozen=True)
class Scenario:
    """A validated scenario with every default filled in.

    Attributes
    ----------
    name
        Scenario name.
    params
        The resolved nested parameters (plain TOML types), including ``phases``.
    source
        The file (or built-in name) it came from, used in error messages.
    """

    name: str
    params: dict[str, Any] = field(repr=False)
    source: str = "<dict>"

    def __getitem__(self, key: str) -> Any:
        """Dotted access: ``scenario["sensors.vanes.damping_ratio"]``."""
        node: Any = self.params
        for part in key.split("."):
            node = node[part]
        return node

    @property
    def phases(self) -> list[dict[str, Any]]:
        """The guidance phases, in order."""
        return list(self.params["guidance"]["phases"])

    def to_dict(self) -> dict[str, Any]:
        """A deep copy of the resolved parameters (TOML-serialisable)."""
        return copy.deepcopy(self.params)

    def to_toml(self) -> str:
        """The resolved scenario as TOML text (infinite values are left out)."""
        return tomli_w.dumps(_drop_inf(self.params))

    def with_overrides(self, overrides: Mapping[str, Any]) -> Scenario:
        """A copy with dotted keys replaced (``{"weather.wind_error.sigma_east_m_s": 3.0}``).

        Intended for Monte Carlo dispersions; the result is validated again.
        """
        data = self.to_dict()
        for key, value in overrides.items():
            parts = key.split(".")
            node = data
            for part in parts[:-1]:
                if not isinstance(node, dict) or part not in node:
                    raise InputError("unknown scenario key", self.source, key)
                node = node[part]
            if not isinstance(node, dict) or parts[-1] not in node:
                raise InputError("unknown scenario key", self.source, key)
            node[parts[-1]] = value
        return scenario_from_dict(data, self.source)


def _drop_inf(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _drop_inf(v) for k, v in value.items() if not (isinstance(v, float) and math.isinf(v))}
    if isinstance(value, list):
        return [_drop_inf(v) for v in value]
    return value


def _check_value(spec: Param, value: Any, source: str, key: str) -> Any:
    kinds = spec.kind if isinstance(spec.kind, tuple) else (spec.kind,)
    if isinstance(value, bool) and bool not in kinds:
        raise InputError(f"must be a {_kind_name(kinds)}, got {value!r}", source, key)
    if not isinstance(value, kinds):
        raise InputError(f"must be a {_kind_name(kinds)}, got {value!r}", source, key)
    if float in kinds and isinstance(value, int | float) and not isinstance(value, bool):
        value = float(value)
    if value == spec.default:  # defaults are valid (some are +-inf: "no limit")
        return value
    problem = spec.check(value)
    if problem:
        raise InputError(problem, source, key)
    if isinstance(value, list):  # a [[Mach, value], ...] table, checked: as floats
        value = [[float(x) for x in pair] for pair in value]
    return value


def _kind_name(kinds: tuple[type, ...]) -> str:
    if list in kinds:
        return "number or a list of [Mach, value] pairs" if float in kinds else "list of [Mach, value] pairs"
    if float in kinds and str in kinds:
        return "number or string"
    if float in kinds:
        return "number"
    return " or ".join(k.__name__ for k in kinds)


def _check_schedule(spec: Schedule, value: Any, source: str, key: str) -> Any:
    if isinstance(value, bool):
        raise InputError(f"must be a number or a list of [t, value] pairs, got {value!r}", source, key)
    if isinstance(value, int | float):
        value = float(value)
        problem = spec.check(value)
        if problem:
            raise InputError(problem, source, key)
        return value
    if not isinstance(value, list) or not value:
        raise InputError(f"must be a number or a list of [t, value] pairs, got {value!r}", source, key)
    out = []
    last_t = -math.inf
    for pair in value:
        if (
            not isinstance(pair, list)
            or len(pair) != 2
            or not all(isinstance(x, int | float) and not isinstance(x, bool) for x in pair)
        ):
            raise InputError(f"each breakpoint must be [t_s, value], got {pair!r}", source, key)
        t, v = float(pair[0]), float(pair[1])
        if not math.isfinite(t) or t < 0 or t <= last_t:
            raise InputError("breakpoint times must be finite, >= 0 and increasing", source, key)
        problem = spec.check(v)
        if problem:
            raise InputError(problem, source, key)
        last_t = t
        out.append([t, v])
    return out


def _resolve(schema: dict[str, Any], data: Mapping[str, Any], source: str, prefix: str) -> dict[str, Any]:
    if not isinstance(data, Mapping):
        raise InputError("must be a table", source, prefix.rstrip(".") or None)
    unknown = sorted(set(data) - set(schema))
    if unknown:
        raise InputError("unknown scenario key", source, prefix + unknown[0])
    out: dict[str, Any] = {}
    for key, spec in schema.items():
        dotted = prefix + key
        if isinstance(spec, Param):
            out[key] = (
                copy.deepcopy(spec.default)
                if key not in data
                else _check_value(spec, data[key], source, dotted)
            )
        elif isinstance(spec, Schedule):
            out[key] = (
                copy.deepcopy(spec.default)
                if key not in data
                else _check_schedule(spec, data[key], source, dotted)
            )
        elif isinstance(spec, list):
            items = data.get(key, [])
            if not isinstance(items, list):
                raise InputError("must be an array of tables", source, dotted)
            out[key] = [_resolve(spec[0], item, source, f"{dotted}[{i}].") for i, item in enumerate(items)]
        else:
            out[key] = _resolve(spec, data.get(key, {}), source, dotted + ".")
    return out


def _cross_checks(params: dict[str, Any], source: str) -> None:
    probe = params["sensors"]["mach_probe"]
    if probe["calibrated_max_mach"] <= probe["calibrated_min_mach"]:
        raise InputError(
            "must be above sensors.mach_probe.calibrated_min_mach",
            source,
            "sensors.mach_probe.calibrated_max_mach",
        )
    for kind, fault in params["faults"].items():
        if fault["start_s"] != math.inf and fault["start_s"] >= params["stop"]["max_time_s"]:
            raise InputError("must be before stop.max_time_s", source, f"faults.{kind}.start_s")
    if params["stop"]["min_alt_m"] >= params["launch"]["alt_m"]:
        raise InputError("must be below launch.alt_m", source, "stop.min_alt_m")
    phases = params["guidance"]["phases"]
    if not phases:
        raise InputError("at least one [[guidance.phases]] is needed", source, "guidance.phases")
    for i, phase in enumerate(phases):
        if i < len(phases) - 1 and (
            math.isinf(phase["duration_s"])
            and math.isinf(phase["until_mach_above"])
            and phase["until_mach_below"] <= 0.0
            and math.isinf(phase["until_alt_below_m"])
            and math.isinf(phase["until_flight_path_above_deg"])
        ):
            raise InputError(
                "phase never ends (give duration_s, until_mach_above, until_mach_below or until_alt_below_m)",
                source,
                f"guidance.phases[{i}]",
            )


def scenario_from_dict(data: Mapping[str, Any], source: str = "<dict>") -> Scenario:
    """Validate a nested mapping (as read from TOML) and fill in defaults."""
    params = _resolve(SCHEMA, data, source, "")
    _cross_checks(params, source)
    return Scenario(name=params["name"], params=params, source=source)


def builtin_scenarios() -> list[str]:
    """Names of the scenarios shipped with vairdata."""
    folder = resources.files("vairdata") / "data" / "scenarios"
    return sorted(p.name[: -len(".toml")] for p in folder.iterdir() if p.name.endswith(".toml"))


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a built-in scenario by name (``dtft1``, ``dtft2``) or a TOML file by path."""
    text_name = str(name_or_path)
    path = Path(text_name)
    if path.suffix != ".toml" and not path.exists() and text_name in builtin_scenarios():
        resource = resources.files("vairdata") / "data" / "scenarios" / f"{text_name}.toml"
        return _parse(resource.read_text(encoding="utf-8"), f"scenario:{text_name}")
    if not path.exists():
        known = ", ".join(builtin_scenarios())
        raise InputError(f"no such scenario file or built-in name (built-in: {known})", text_name, "scenario")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read: {exc}", path, "scenario") from None
    return _parse(text, str(path))


def _parse(text: str, source: str) -> Scenario:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"not valid TOML: {exc}", source, "scenario") from None
    return scenario_from_dict(data, source)
