"""The drift of the EKF along the weak lift-drag-dynamic-pressure direction in turbulence.

The cleanest case found (docs/estimation.md, "The force Jacobian and the drift of the
along-track wind"): JSBSim's F-16 glides through 1.5 m/s Dryden turbulence with every
sensor, control, forecast and aerodynamic error set to zero, and the filter is told that
turbulence exactly. A
consistent filter stays at the truth to within its gust-limited scatter. With the force
Jacobian taken at the estimate (the textbook EKF, ``force_jacobian = "estimate"``), the gain
moves with the gust estimate, correlates with the innovation, and the along-track
wind-error state walks: the true airspeed ends about 1.8 m/s low. With the Jacobian at the
mean flow (``force_jacobian = "mean-flow"``) and with the default (mean flow plus the
low-passed force-proportional terms, ``jacobian_lowpass_s``) the drift is gone. The last
test shows that the check can fail.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from vairdata.aero import load_vehicle
from vairdata.atmosphere.forecast_field import GridForecastField
from vairdata.estimation import FilterConfig, estimate, evaluate
from vairdata.simulation.scenario import NO_SENSOR_OR_FORECAST_ERRORS, load_scenario
from vairdata.simulation.simulate import simulate

SIGMA_TURB = 1.5
EXACT_DATA: dict[str, Any] = {
    **NO_SENSOR_OR_FORECAST_ERRORS,
    "sensors.altimeter.noise_sigma_m": 0.0,
    "sensors.controls.noise_sigma_deg": 0.0,
    "weather.turbulence.sigma_m_s": SIGMA_TURB,
}


@pytest.fixture(scope="module")
def case() -> tuple[Any, Any, Any]:
    res = simulate(load_scenario("f16-glide").with_overrides(EXACT_DATA), seed=2)
    vehicle = load_vehicle(str(res.flight.attrs["vehicle"]))
    return res, GridForecastField.from_grid(res.forecast_grid), vehicle


def _tas_bias(case: tuple[Any, Any, Any], **settings: Any) -> dict[str, Any]:
    res, forecast, vehicle = case
    config = FilterConfig(turbulence_sigma=SIGMA_TURB, turbulence_fit=False, **settings)
    return evaluate(estimate(res.flight, forecast, vehicle, "ekf", config), res.truth, t_start=15.0)


def test_mean_flow_jacobian_does_not_drift_in_turbulence(case: tuple[Any, Any, Any]) -> None:
    r = _tas_bias(case, jacobian_lowpass_s=0.0)
    assert abs(r["tas"]["bias"]) < 0.6, r["tas"]
    assert r["mach"]["rms"] < 0.005 and r["mach"]["within_2sigma"] > 0.95, r["mach"]


def test_default_filter_does_not_drift_in_turbulence(case: tuple[Any, Any, Any]) -> None:
    r = _tas_bias(case)  # mean flow and the low-passed force-proportional terms
    assert abs(r["tas"]["bias"]) < 0.8, r["tas"]
    assert r["mach"]["rms"] < 0.005 and r["mach"]["within_2sigma"] > 0.95, r["mach"]


@pytest.mark.slow
def test_jacobian_at_the_estimate_drifts(case: tuple[Any, Any, Any]) -> None:
    """The textbook EKF (Jacobian at the estimate; the numpy oracle, the package has no such
    option since 22 Dec 2026) with the aero-error priors of 13 Dec, when the drift was measured
    (-1.85 m/s). The drift depends on the consider priors: with the 10 % side-force prior of the
    current default it is -0.75 m/s in this case (measured 21 Dec 2026)."""
    from oracle.filter import VadEkf, run_ekf
    from oracle.model import VehicleAero, step_inputs
    from vairdata.estimation.airdata import tas_from_states
    from vairdata.estimation.inputs import prepare_inputs
    from vairdata.estimation.run import input_matrix

    res, forecast, vehicle = case
    cfg = FilterConfig(turbulence_sigma=SIGMA_TURB, turbulence_fit=False, jacobian_lowpass_s=0.0,
                       sigma_aero_scale=(0.1, 0.15, 0.07))  # fmt: skip
    inp = prepare_inputs(res.flight, forecast, vehicle, cfg)
    ekf = VadEkf(
        cfg, VehicleAero(vehicle, cfg.representation), inp.wind_sigma, inp.wind_scale_m, mean_flow=False
    )
    run = run_ekf(ekf, inp.time, step_inputs(inp), inp.v_meas, inp.f_meas, inp.turb_sigma, False)
    tas_b, _ = tas_from_states(run.x, run.P, input_matrix(inp, tuple(vehicle.control_names)))
    err = np.linalg.norm(tas_b, axis=1) - res.truth["tas"].values
    bias = float(np.mean(err[inp.time >= inp.time[0] + 15.0]))
    assert bias < -1.2, bias
