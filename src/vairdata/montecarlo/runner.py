"""The run of a real campaign: simulate -> estimate (every method) -> evaluate.

``run_one(scenario, run_index, seed, options)`` is a pure function of its arguments
(the engine, :mod:`vairdata.montecarlo.campaign`, maps it over the runs). Its
RunResult (:mod:`vairdata.montecarlo.aggregate`) holds

* ``metrics``: ``evaluate()`` of each method against the truth (alpha, beta, mach, tas);
* ``consistency``: for the filters (``ekf``, ``smoother``), the NEES of the air data
  ``(alpha, beta, tas)`` (3 dof), and for ``ekf`` the NIS of the INS velocity and of the
  specific force (3 dof each), every ``consistency_step_s`` after ``t_start``;
* ``samples``: every ``consistency_step_s`` after ``t_start``, each method's error
  (estimate minus truth) and 1-sigma of alpha, beta, mach, tas, and the truth's Mach
  number and altitude (``samples["truth"]``), for the campaign report's error against
  Mach and altitude;
* ``accel_error``: the zero-frequency spectrum of the acceleration-model error along
  north, east, down (:mod:`vairdata.montecarlo.tuning`).

The NEES uses the 1-sigma values the estimator publishes (``alpha_std``, ``beta_std``,
``tas_std``) as if the three errors were uncorrelated: the estimate carries no
cross-covariances. For a TAS vector whose covariance is near-isotropic the cross terms
are small; otherwise this is an approximation of the full-covariance NEES.

The acceleration-model error is ``e = dV_true/dt - a_model`` where ``a_model`` is the
filter's own velocity dynamics (Eq. 8, :mod:`vairdata.estimation.process`) evaluated at
the *true* air data: ``C_ned_from_body(measured Euler angles) qbar S / m c_body(ADB
representation of the config, measured rates and deflections) + g_WGS84 - omega_c x V``
with the forecast's pressure and temperature and the logged mass. It therefore gathers
the aerodynamic-database error of the truth aircraft (the dispersed aero scale
factors), the surrogate's approximation error, the gravity model, the forecast's
temperature and pressure errors, and the errors of the measured angular rates, Euler
angles and deflections (paper Sec. IV.C). The true acceleration is the central
difference of JSBSim's inertial velocity.
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np
import xarray as xr

from vairdata.montecarlo.tuning import zero_frequency_psd

log = logging.getLogger(__name__)

METHODS = ("ekf", "smoother", "basic", "zero-wind")
FILTER_METHODS = ("ekf", "smoother")
NEES_QUANTITIES = ("alpha", "beta", "tas")

_VEHICLES: dict[str, Any] = {}  # per worker process: load (and train) each vehicle once


def _vehicle(name: str) -> Any:
    if name not in _VEHICLES:
        from vairdata.aero import load_vehicle

        _VEHICLES[name] = load_vehicle(name)
    return _VEHICLES[name]


def filter_config(options: dict[str, Any], vehicle: Any) -> Any:
    """The filter settings of a run: ``options["config"]`` (a FilterConfig mapping), with a
    calibrated ADB's covariance as the aero-error prior unless the mapping sets
    ``sigma_aero_scale`` (as ``vairdata estimate`` does: ``FilterConfig.with_adb_prior``)."""
    from vairdata.estimation.config import FilterConfig

    mapping = dict(options.get("config") or {})
    config = FilterConfig.from_mapping(mapping)
    return config if "sigma_aero_scale" in mapping else config.with_adb_prior(vehicle)


def _series(t: np.ndarray, values: np.ndarray, t0: float, step: float) -> dict[str, Any]:
    """Samples of ``values`` at the first sample at or after each ``t0 + k step``."""
    if t.size == 0:
        return {"time": [], "values": []}
    grid = np.arange(t0, t[-1] + 1e-9, step)
    idx = np.searchsorted(t, grid - 1e-9)
    idx = idx[idx < t.size]
    return {"time": np.round(grid[: idx.size], 6).tolist(), "values": values[idx].tolist()}


def nees_air_data(est: xr.Dataset, truth: xr.Dataset) -> np.ndarray:
    """Per-sample NEES of ``(alpha, beta, tas)`` with the published 1-sigma values (3 dof)."""
    total = np.zeros(est.sizes["time"])
    for q in NEES_QUANTITIES:
        err = np.asarray(est[q].values, float) - np.asarray(truth[q].values, float)
        std = np.asarray(est[f"{q}_std"].values, float)
        with np.errstate(invalid="ignore", divide="ignore"):
            total = total + (err / std) ** 2
    return total


def error_samples(
    est: xr.Dataset, truth: xr.Dataset, t: np.ndarray, t0: float, step: float
) -> dict[str, Any]:
    """Estimate minus truth of alpha, beta, mach, tas and the estimate's 1-sigma, every ``step`` s.

    With the truth's Mach number and altitude at the same instants (``samples["truth"]``
    of the RunResult) the campaign report pools them into error against Mach and altitude.
    """
    out: dict[str, Any] = {}
    for q in ("alpha", "beta", "mach", "tas"):
        if q not in est or q not in truth:
            continue
        err = np.asarray(est[q].values, float) - np.asarray(truth[q].values, float)
        out[q] = _series(t, err, t0, step)["values"]
        if f"{q}_std" in est:
            out[f"{q}_std"] = _series(t, np.asarray(est[f"{q}_std"].values, float), t0, step)["values"]
    return out


def accel_model_error(
    flight: xr.Dataset, truth: xr.Dataset, forecast: Any, vehicle: Any, config: Any
) -> np.ndarray:
    """``dV_true/dt - a_model`` (N, 3) NED, m/s^2 (see the module docstring)."""
    from vairdata.aero import AeroState
    from vairdata.estimation.inputs import prepare_inputs

    inp = prepare_inputs(flight, forecast, vehicle, config)
    t = np.asarray(truth["time"].values, float)
    v_true = np.stack([np.asarray(truth[n].values, float) for n in ("v_n", "v_e", "v_d")], axis=1)
    a_true = np.gradient(v_true, t, axis=0)
    tas = np.asarray(truth["tas"].values, float)
    a_sound = np.sqrt(1.4 * 287.05 * inp.temperature)
    state = AeroState(
        alpha=np.asarray(truth["alpha"].values, float),
        beta=np.asarray(truth["beta"].values, float),
        mach=tas / a_sound,
        tas=tas,
        altitude=inp.alt,
        p=inp.rates[:, 0],
        q=inp.rates[:, 1],
        r=inp.rates[:, 2],
        controls=dict(inp.controls),
    )
    c_body = np.asarray(vehicle.force_coefficients(state, config.representation).c_body, float)
    rho_half = 0.5 * inp.pressure / (287.05 * inp.temperature)
    f_body = (inp.s_over_m * rho_half * tas**2)[:, None] * c_body
    a_model = np.einsum("kji,kj->ki", inp.C_bn, f_body)  # C_ned_from_body = C_bn^T
    a_model[:, 2] += inp.g
    a_model -= np.cross(inp.omega_c, inp.v_meas)
    err = a_true - a_model
    err[tas < config.tas_min] = np.nan
    return np.asarray(err, dtype=float)


KERNEL_OUTPUTS = (
    "alpha", "beta", "mach", "tas", "alpha_std", "beta_std", "mach_std", "tas_std",
    "wind_n", "wind_e", "wind_n_std", "wind_e_std", "quality",
)  # fmt: skip


def kernel_ekf(flight: xr.Dataset, forecast: Any, vehicle: Any, config: Any) -> xr.Dataset:
    """The EKF estimate through the compiled forward pass (:mod:`vairdata.estimation.batch`).

    The filter step of ``estimate(..., "ekf")`` (one compiled implementation) with the
    configured turbulence curve (no fit), and only the air data, winds, their 1-sigma and
    the quality flags: no NIS.
    """
    from vairdata.estimation.batch import prepare_run, run_long

    res = run_long(prepare_run(flight, forecast, vehicle, config), vehicle, config)
    data = {name: ("time", np.asarray(res[name], dtype=float)) for name in KERNEL_OUTPUTS}
    attrs = {"method": "ekf", "backend": "kernel", "time_origin": flight.attrs.get("time_origin", "")}
    return xr.Dataset(data, coords={"time": ("time", np.asarray(res.time, dtype=float))}, attrs=attrs)


def run_one(scenario: dict[str, Any], run_index: int, seed: int, options: dict[str, Any]) -> dict[str, Any]:
    """One campaign run: simulate the dispersed scenario, estimate with every method, evaluate.

    Parameters
    ----------
    scenario
        Scenario parameters (nested, as read from TOML; dispersions applied).
    run_index
        Index of the run in the campaign (for messages only).
    seed
        Simulation seed.
    options
        ``methods`` (default all four), ``config`` (a FilterConfig mapping),
        ``t_start`` (s, default 15), ``consistency_step_s`` (default 0.5),
        ``vehicle`` (default the scenario's vehicle name), ``accel_error`` (default
        true), ``wind_error_model_from_scenario`` (default true: the filter is given the
        scenario's forecast-error statistics), ``ekf_backend`` (``python``, default: the
        public ``estimate``, with the turbulence fit and the NIS series; ``kernel``: the
        compact forward pass of the same compiled filter, with the configured turbulence
        curve and without the NIS series), ``trajectory_summary`` (default false: add
        ``trajectory``, :func:`trajectory_summary` of the truth, to the result).
    """
    from vairdata.atmosphere.forecast_error import GaussMarkovWindError
    from vairdata.estimation.api import estimate
    from vairdata.estimation.metrics import evaluate
    from vairdata.io.forecast import open_forecast
    from vairdata.simulation.scenario import scenario_from_dict
    from vairdata.simulation.simulate import simulate

    methods = list(options.get("methods") or METHODS)
    t_start = float(options.get("t_start", 15.0))
    step = float(options.get("consistency_step_s", 0.5))

    scen = scenario_from_dict(scenario, f"run {run_index}")
    sim = simulate(scen, seed)
    # The filter knows the statistics of the forecast error (paper Sec. III.A: characterised
    # from historical data), i.e. the scenario's wind-error model, unless told otherwise.
    model = None
    if options.get("wind_error_model_from_scenario", True):
        model = GaussMarkovWindError(
            scen["weather.wind_error.sigma_east_m_s"],
            scen["weather.wind_error.sigma_north_m_s"],
            scen["weather.wind_error.scale_east_m"],
            scen["weather.wind_error.scale_north_m"],
        )
    forecast = open_forecast(sim.forecast_grid, wind_error_model=model)
    vehicle = _vehicle(str(options.get("vehicle") or scen["vehicle.name"]))
    config = filter_config(options, vehicle)

    t = np.asarray(sim.flight["time"].values, float)
    t0 = float(t[0]) + t_start
    metrics: dict[str, Any] = {}
    consistency: dict[str, Any] = {}
    samples: dict[str, Any] = {}
    backend = str(options.get("ekf_backend", "python"))
    for method in methods:
        if method == "ekf" and backend == "kernel":
            est = kernel_ekf(sim.flight, forecast, vehicle, config)
        else:
            est = estimate(sim.flight, forecast, vehicle, method, config)
        stats = evaluate(est, sim.truth, t_start)
        metrics[method] = {
            q: {k: v for k, v in s.items() if k != "units"} for q, s in stats.items() if isinstance(s, dict)
        }
        samples[method] = error_samples(est, sim.truth, t, t0, step)
        if method in FILTER_METHODS:
            consistency[f"nees_{method}"] = {"dof": 3, **_series(t, nees_air_data(est, sim.truth), t0, step)}
            if method == "ekf":
                for name in ("nis_velocity", "nis_force"):
                    if name in est:
                        values = np.asarray(est[name].values, float)
                        consistency[name] = {"dof": 3, **_series(t, values, t0, step)}
    truth_at = _series(t, np.asarray(sim.truth["mach"].values, float), t0, step)
    alt_at = _series(t, np.asarray(sim.truth["alt"].values, float), t0, step)
    samples["truth"] = {"time": truth_at["time"], "mach": truth_at["values"], "alt": alt_at["values"]}
    result: dict[str, Any] = {"metrics": metrics, "consistency": consistency, "samples": samples}
    if options.get("accel_error", True):
        err = accel_model_error(sim.flight, sim.truth, forecast, vehicle, config)
        dt = float(np.median(np.diff(t)))
        result["accel_error"] = zero_frequency_psd(err, dt).to_dict()
    result["flight_duration_s"] = float(t[-1] - t[0])
    if options.get("trajectory_summary", False):
        result["trajectory"] = trajectory_summary(
            sim.truth, [str(p["name"]) for p in scen["guidance.phases"]]
        )
    return result


def trajectory_summary(truth: xr.Dataset, phase_names: list[str]) -> dict[str, Any]:
    """What a flight flew: guidance phases entered, Mach, altitude, alpha and bank ranges.

    ``phases_entered`` counts the guidance phases the flight reached of the scenario's
    ``phases`` (``phase_names``); a flight that stops early (minimum altitude, end time)
    enters fewer. Angles in degrees, altitude in metres.
    """
    names = list(phase_names)
    phase = np.asarray(truth["phase"].values, float) if "phase" in truth else np.zeros(1)
    mach = np.asarray(truth["mach"].values, float)
    alpha = np.degrees(np.asarray(truth["alpha"].values, float))
    out: dict[str, Any] = {
        "phases": len(names),
        "phase_names": names,
        "phases_entered": int(np.nanmax(phase)) + 1 if phase.size else 0,
        "mach_min": float(np.nanmin(mach)),
        "mach_max": float(np.nanmax(mach)),
        "alpha_min_deg": float(np.nanmin(alpha)),
        "alpha_max_deg": float(np.nanmax(alpha)),
    }
    if "roll" in truth:
        out["bank_max_deg"] = float(np.degrees(np.nanmax(np.abs(np.asarray(truth["roll"].values, float)))))
    if "alt" in truth:
        alt = np.asarray(truth["alt"].values, float)
        out["alt_start_m"], out["alt_end_m"] = float(alt[0]), float(alt[-1])
    return out
