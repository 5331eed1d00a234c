"""Simulate a mission: scenario + seed -> flight log, truth, issued forecast.

``simulate(scenario, seed)`` runs in memory; ``write_result(result, out_dir)`` writes
the contract's files: ``flight.nc``, ``truth.nc``, ``forecast.grib2`` (and, on request,
``forecast.nc`` as ERA5 from the CDS), and ``scenario.toml`` (resolved, with the seed).

Randomness: one :class:`numpy.random.SeedSequence` from the seed, spawned into two
independent streams, weather (forecast error, temperature error, turbulence) and
sensors, so that changing a sensor parameter does not change the weather of a seed.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from vairdata.frames import C_body_from_ned, air_data_from_tas_body
from vairdata.io.variables import FLIGHT_LOG_OPTIONAL, FLIGHT_LOG_REQUIRED, TRUTH_VARIABLES
from vairdata.simulation.ads_faults import inject_ads_faults
from vairdata.simulation.jsbsim_flight import fly
from vairdata.simulation.scenario import Scenario, load_scenario, parse_utc
from vairdata.simulation.sensors import measure
from vairdata.simulation.weather import build_weather

FloatArray = np.ndarray

#: Extra truth variables (beyond the contract's), with units and meaning.
TRUTH_EXTRA: dict[str, tuple[str, str]] = {
    "lat": ("deg", "true geodetic latitude"),
    "lon": ("deg", "true longitude"),
    "alt": ("m", "true height above mean sea level"),
    "v_n": ("m/s", "true inertial velocity, north"),
    "v_e": ("m/s", "true inertial velocity, east"),
    "v_d": ("m/s", "true inertial velocity, down"),
    "roll": ("rad", "true roll angle"),
    "pitch": ("rad", "true pitch angle"),
    "yaw": ("rad", "true yaw angle"),
    "p": ("rad/s", "true roll rate"),
    "q": ("rad/s", "true pitch rate"),
    "r": ("rad/s", "true yaw rate"),
    "f_x": ("m/s^2", "true specific force, body x"),
    "f_y": ("m/s^2", "true specific force, body y"),
    "f_z": ("m/s^2", "true specific force, body z"),
    "mass": ("kg", "true mass"),
    "tas_u": ("m/s", "body TAS vector u = C_body_from_ned (V_NED - W)"),
    "tas_v": ("m/s", "body TAS vector v"),
    "tas_w": ("m/s", "body TAS vector w"),
    "wind_forecast_n": ("m/s", "issued forecast wind interpolated at the vehicle, north"),
    "wind_forecast_e": ("m/s", "issued forecast wind interpolated at the vehicle, east"),
    "wind_error_n": ("m/s", "Gauss-Markov forecast error delta_n (Eq. 1)"),
    "wind_error_e": ("m/s", "Gauss-Markov forecast error delta_e (Eq. 1)"),
    "turbulence_u": ("m/s", "Dryden turbulence Delta u, body axes, added to the body TAS (Eq. 16)"),
    "turbulence_v": ("m/s", "Dryden turbulence Delta v"),
    "turbulence_w": ("m/s", "Dryden turbulence Delta w"),
    "temperature_forecast": (
        "K",
        "issued forecast temperature at the vehicle (linear in height between levels)",
    ),
    "air_distance": ("m", "distance flown through the air"),
    "alpha_jsbsim": ("rad", "JSBSim's aero/alpha-rad"),
    "beta_jsbsim": ("rad", "JSBSim's aero/beta-rad"),
    "mach_jsbsim": ("1", "JSBSim's velocities/mach"),
    "tas_jsbsim": ("m/s", "JSBSim's velocities/vtrue-fps"),
}


@dataclass
class SimulationResult:
    """Everything one simulated mission produced (in memory).

    Attributes
    ----------
    flight
        Flight log (contract names; ``time`` in s since ``attrs['time_origin']``).
    truth
        True air data and weather on the same time axis.
    forecast_grid
        The issued forecast (canonical grid ``u``, ``v``, ``t``, ``z``).
    scenario
        The resolved scenario (its ``seed`` is the seed used).
    seed
        The seed.
    """

    flight: xr.Dataset
    truth: xr.Dataset
    forecast_grid: xr.Dataset
    scenario: Scenario
    seed: int
    realised: dict[str, Any] = field(default_factory=dict)
    forecast_source: Path | None = None
    """The user's forecast file the truth was drawn around, if any."""


def _dataset(
    t: FloatArray, variables: dict[str, tuple[FloatArray, str, str]], attrs: dict[str, Any]
) -> xr.Dataset:
    data = {
        name: ("time", np.asarray(values, dtype=np.float64), {"units": units, "long_name": meaning})
        for name, (values, units, meaning) in variables.items()
    }
    return xr.Dataset(
        data, coords={"time": ("time", np.asarray(t, dtype=np.float64), {"units": "s"})}, attrs=attrs
    )


def _flatten(prefix: str, value: Any, out: dict[str, Any]) -> None:
    if isinstance(value, dict):
        for k, v in value.items():
            _flatten(f"{prefix}_{k}" if prefix else k, v, out)
    else:
        arr = np.asarray(value, dtype=np.float64)
        out[prefix] = float(arr) if arr.ndim == 0 else arr


def simulate(scenario: Scenario | str, seed: int | None = None) -> SimulationResult:
    """Simulate a mission without touching the disk.

    Parameters
    ----------
    scenario
        A :class:`Scenario`, a built-in name or a TOML path.
    seed
        Seed of every random draw; ``None`` takes the scenario's ``seed``.
    """
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    seed = int(scenario["seed"] if seed is None else seed)
    if seed < 0:
        from vairdata.errors import InputError

        raise InputError("must be >= 0", None, "seed")
    scenario = scenario.with_overrides({"seed": seed})
    launch_time = parse_utc(scenario["launch.time_utc"])
    # A third stream for the ADS faults (issue 21): spawn(3) gives the same first two children.
    weather_seq, sensor_seq, fault_seq = np.random.SeedSequence(seed).spawn(3)
    weather = build_weather(scenario, launch_time, np.random.default_rng(weather_seq))
    raw = fly(scenario, weather, launch_time)
    if isinstance(scenario["guidance.elevator_per_alpha"], str):
        # "auto": the resolved scenario records the trim slope flown (rerunnable as is).
        scenario = scenario.with_overrides({"guidance.elevator_per_alpha": raw.elevator_per_alpha})
    d = raw.data
    n = d["t"].size
    dt = 1.0 / scenario["simulation.rate_hz"]
    t = np.round(np.arange(n) * dt, 9)

    # Self-consistent truth: TAS_body = C_body_from_ned (V_NED - W) (Eq. 15-16).
    C = C_body_from_ned(d["roll"], d["pitch"], d["yaw"])
    v_ned = np.stack([d["v_n"], d["v_e"], d["v_d"]], axis=-1)
    w_ned = np.stack([d["wind_n"], d["wind_e"], d["wind_d"]], axis=-1)
    tas_body = np.einsum("kij,kj->ki", C, v_ned - w_ned)
    tas, alpha, beta, mach = air_data_from_tas_body(tas_body, d["temperature"])
    turb_body = -np.einsum("kij,kj->ki", C, d["turbulence_ned"])
    truth_vals = dict(d)
    if weather.follows_file:  # the file's 4-D field along the trajectory
        sampler: Any = weather.sampler
        issued = getattr(sampler.field, "upper", None)
        if issued is not None:
            # a reentry: JSBSim flew the perturbed truth atmosphere; what was issued is the
            # forecast continued by NRLMSIS, unperturbed (what estimate --upper-atmosphere gets)
            sampler = type(sampler)(issued, launch_time, sampler.path)
        fc = sampler.along(d["t"], d["lat"], d["lon"], d["alt"])
        t_forecast = np.asarray(fc.temperature, dtype=float)
        if issued is not None:
            truth_vals["wind_forecast_n"] = np.asarray(fc.wind_n, dtype=float)
            truth_vals["wind_forecast_e"] = np.asarray(fc.wind_e, dtype=float)
    else:
        t_forecast = weather.sampler.temperature(d["alt"])
    truth_vals.update(
        {
            "alpha": alpha,
            "beta": beta,
            "mach": mach,
            "tas": tas,
            "tas_u": tas_body[:, 0],
            "tas_v": tas_body[:, 1],
            "tas_w": tas_body[:, 2],
            "u_air": tas_body[:, 0],
            "v_air": tas_body[:, 1],
            "w_air": tas_body[:, 2],
            "turbulence_u": turb_body[:, 0],
            "turbulence_v": turb_body[:, 1],
            "turbulence_w": turb_body[:, 2],
            "temperature_forecast": t_forecast,
        }
    )

    # The sensors measure the controls the vehicle's ADB reads (the flight log's delta_*);
    # the truth keeps every surface position recorded.
    logged = set(raw.logged_controls)
    sensed = {k: v for k, v in truth_vals.items() if not k.startswith("delta_") or k in logged}
    meas, realised = measure(sensed, scenario["sensors"], dt, np.random.default_rng(sensor_seq))
    injected = inject_ads_faults(  # on the log's time axis (t, not JSBSim's accumulated time)
        meas,
        {"t": t, "pressure": truth_vals["pressure"]},
        scenario["faults"],
        scenario["sensors"],
        np.random.default_rng(fault_seq),
    )

    origin = launch_time.strftime("%Y-%m-%dT%H:%M:%SZ")
    common = {
        "time_origin": origin,
        "scenario": scenario.name,
        "seed": seed,
        "vehicle": scenario["vehicle.name"],
        "source": "vairdata simulate (JSBSim)",
    }
    flight_vars: dict[str, tuple[FloatArray, str, str]] = {}
    for name, units in FLIGHT_LOG_REQUIRED.items():
        flight_vars[name] = (meas[name], units, "measured")
    for name in sorted(k for k in meas if k.startswith("delta_")):
        flight_vars[name] = (meas[name], "rad", f"measured position of {raw.control_properties[name]}")
    for name, units in FLIGHT_LOG_OPTIONAL.items():
        flight_vars[name] = (meas[name], units, "measured")
    flight = _dataset(t, flight_vars, dict(common))
    flight.attrs["control_properties"] = ", ".join(
        f"{k}={v}" for k, v in sorted(raw.control_properties.items()) if k in logged
    )

    truth_vars: dict[str, tuple[FloatArray, str, str]] = {}
    for name, units in TRUTH_VARIABLES.items():
        truth_vars[name] = (truth_vals[name], units, "true")
    for name, (units, meaning) in TRUTH_EXTRA.items():
        truth_vars[name] = (truth_vals[name], units, meaning)
    for name in sorted(k for k in d if k.startswith("delta_")):
        truth_vars[name] = (d[name], "rad", f"true position of {raw.control_properties[name]}")
    phase_index = np.zeros(n)
    names = [name for _t, name in raw.phases]
    for i, (t_start, _name) in enumerate(raw.phases):
        phase_index[t >= t_start - 0.5 * dt] = i
    truth_vars["phase"] = (phase_index, "1", "guidance phase index (see attribute phase_names)")
    truth_vars["ads_fault"] = (
        injected.mask.astype(np.float64), "1",
        "ADS columns faulted on this sample, bits alpha_meas 1, beta_meas 2, pt_meas 4, ps_meas 8",
    )  # fmt: skip
    truth_attrs = dict(common)
    truth_attrs.update(injected.attrs)
    truth_attrs["phase_names"] = ", ".join(names)
    truth_attrs["phase_start_s"] = np.array([ts for ts, _ in raw.phases], dtype=np.float64)
    flat: dict[str, Any] = {}
    _flatten("", realised, flat)
    for k, v in flat.items():
        truth_attrs[f"realised_{k}"] = v
    truth_attrs["jsbsim_delta_T_K"] = weather.delta_t_k
    truth = _dataset(t, truth_vars, truth_attrs)
    return SimulationResult(
        flight=flight,
        truth=truth,
        forecast_grid=weather.grid,
        scenario=scenario,
        seed=seed,
        realised=realised,
        forecast_source=weather.source_file,
    )


def write_result(
    result: SimulationResult, out_dir: str | Path, force: bool = False, era5: bool | None = None
) -> dict[str, Path]:
    """Write a simulation's files into ``out_dir``; returns name -> path.

    Files: ``flight.nc``, ``truth.nc``, ``forecast.grib2``, ``scenario.toml`` and, if
    ``era5`` (default: the scenario's ``weather.era5_netcdf``), ``forecast.nc``.
    Existing files are replaced only with ``force`` (otherwise
    :class:`~vairdata.errors.OutputExistsError`, exit status 2, before anything is written).
    """
    from vairdata.io.flight_log import write_flight_log
    from vairdata.io.netcdf import check_can_write, write_bytes_atomic, write_netcdf_atomic

    out = Path(out_dir)
    want_era5 = bool(result.scenario["weather.era5_netcdf"] if era5 is None else era5)
    source = result.forecast_source
    forecast_name = "forecast.grib2" if source is None else "forecast" + "".join(source.suffixes[-1:])
    paths = {
        "flight": out / "flight.nc",
        "truth": out / "truth.nc",
        "forecast": out / forecast_name,
        "scenario": out / "scenario.toml",
    }
    if want_era5:
        era5_name = "forecast.nc" if forecast_name != "forecast.nc" else "forecast_era5.nc"
        paths["forecast_era5"] = out / era5_name
    for path in paths.values():
        check_can_write(path, force)
    write_flight_log(result.flight, paths["flight"], force=force)
    write_netcdf_atomic(result.truth, paths["truth"], force=force)
    if source is None:
        _write_forecast(result.forecast_grid, paths["forecast"], force)
    else:  # the user's own forecast: copied byte for byte
        write_bytes_atomic(source.read_bytes(), paths["forecast"], force=force)
    if want_era5:
        _write_era5(result.forecast_grid, paths["forecast_era5"], force)
    header = (
        f"# Resolved scenario written by vairdata simulate (seed {result.seed}).\n"
        f"# Rerun: vairdata simulate --scenario scenario.toml --seed {result.seed} --out DIR\n"
    )
    resolved = result.scenario
    if source is not None:  # rerunnable from the output folder: point at the copy
        resolved = resolved.with_overrides({"weather.forecast_file": forecast_name})
    write_bytes_atomic((header + resolved.to_toml()).encode("utf-8"), paths["scenario"], force=force)
    return paths


def _write_forecast(grid: xr.Dataset, path: Path, force: bool) -> None:
    from vairdata.io.forecast import write_grib

    if path.exists() and force:
        path.unlink()
    write_grib(grid, path, edition=2)


def _write_era5(grid: xr.Dataset, path: Path, force: bool) -> None:
    from vairdata.io.forecast import write_era5_netcdf

    if path.exists() and force:
        path.unlink()
    write_era5_netcdf(grid, path, layout="cds")


__all__ = ["SimulationResult", "simulate", "write_result"]
