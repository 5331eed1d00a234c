"""The x15-reentry mission on JSBSim: the envelope it flies, determinism, JSBSim flying
through the truth atmosphere, and the estimators running through the whole entry."""

from __future__ import annotations

import numpy as np
import pytest

from vairdata.constants import R_AIR
from vairdata.simulation.scenario import parse_utc
from vairdata.simulation.simulate import SimulationResult, simulate
from vairdata.simulation.weather import build_weather

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def run() -> SimulationResult:
    return simulate("x15-reentry", 1)


def test_flies_from_80_km_and_mach_5_down_to_mach_0_8(run: SimulationResult) -> None:
    tr = run.truth
    alt, mach = tr["alt"].values, tr["mach"].values
    gamma = np.degrees(np.arctan2(-tr["v_d"].values, np.hypot(tr["v_n"].values, tr["v_e"].values)))
    assert alt[0] >= 80e3 and mach[0] >= 5.0
    assert -30.0 <= gamma[0] <= -10.0
    assert mach[-1] <= 0.8 + 1e-3 and alt[-1] > run.scenario["stop.min_alt_m"]
    assert np.all(np.isfinite(tr["alpha"].values)) and np.all(np.isfinite(tr["mach"].values))
    # the aero tables of the X15 reach Mach 9: the flight stays inside them
    assert mach.max() < 9.0
    # the log passes the contract's checks (the pressure transducers read nothing below their
    # floor: a fraction of a pascal at 80 km is less than their bias)
    from vairdata.io.flight_log import validate_flight_log
    from vairdata.simulation.sensors import TRANSDUCER_FLOOR_PA

    validate_flight_log(run.flight)
    ps = run.flight["ps_meas"].values
    assert np.isnan(ps[0]) and np.all(ps[np.isfinite(ps)] >= TRANSDUCER_FLOOR_PA)
    assert np.isfinite(ps[-1])


def test_is_deterministic_by_seed(run: SimulationResult) -> None:
    again = simulate("x15-reentry", 1)
    for name in ("alt", "mach", "alpha", "pressure"):
        np.testing.assert_array_equal(again.truth[name].values, run.truth[name].values)
    for name in ("f_x", "v_n", "pitch"):
        np.testing.assert_array_equal(again.flight[name].values, run.flight[name].values)


def test_jsbsim_flies_through_the_truth_atmosphere(run: SimulationResult) -> None:
    scenario = run.scenario
    launch = parse_utc(scenario["launch.time_utc"])
    weather_seq, _ = np.random.SeedSequence(run.seed).spawn(2)
    weather = build_weather(scenario, launch, np.random.default_rng(weather_seq))
    tr = run.truth
    t = np.arange(tr.sizes["time"]) / scenario["simulation.rate_hz"]
    alt = tr["alt"].values
    s = weather.sampler.along(t, tr["lat"].values, tr["lon"].values, alt)  # type: ignore[attr-defined]
    t_true = s.temperature + np.array(
        [weather.temperature_bias_k + weather._on_profile(weather._t_err, a) for a in alt]
    )
    rho_true = s.pressure / (R_AIR * t_true)
    rho_jsbsim = tr["pressure"].values / (R_AIR * tr["temperature"].values)
    assert np.max(np.abs(rho_jsbsim / rho_true - 1.0)) < 5e-4
    assert np.max(np.abs(tr["temperature"].values / t_true - 1.0)) < 5e-4
    # above the forecast the truth is not the standard atmosphere: NRLMSIS and its errors
    high = alt > 60e3
    from vairdata.atmosphere.standard import standard_atmosphere

    rho_std = standard_atmosphere(np.minimum(alt[high], 80e3)).density
    assert np.sqrt(np.mean((rho_std / rho_true[high] - 1.0) ** 2)) > 0.02
    # the truth's "forecast" columns are what was issued (the forecast continued by NRLMSIS,
    # unperturbed), not the perturbed atmosphere JSBSim flew
    sampler = weather.sampler
    issued = type(sampler)(sampler.field.upper, launch, sampler.path)  # type: ignore[attr-defined]
    fc = issued.along(t, tr["lat"].values, tr["lon"].values, alt)
    np.testing.assert_allclose(tr["wind_forecast_n"].values, fc.wind_n, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(tr["temperature_forecast"].values, fc.temperature, rtol=1e-9)
    assert np.sqrt(np.mean((tr["wind_forecast_e"].values[high] - s.wind_e[high]) ** 2)) > 5.0


def test_estimators_run_through_the_whole_entry(run: SimulationResult) -> None:
    from vairdata.aero import load_vehicle
    from vairdata.atmosphere.forecast_field import GridForecastField
    from vairdata.atmosphere.upper import SpaceWeather, UpperAtmosphereField
    from vairdata.estimation.api import estimate

    ua = run.scenario["weather.upper_atmosphere"]
    field = UpperAtmosphereField(
        GridForecastField.from_grid(run.forecast_grid),
        SpaceWeather(f107=ua["f107"], f107a=ua["f107a"], ap=ua["ap"]),
    )
    vehicle = load_vehicle("X15")
    for method in ("basic", "ekf"):
        est = estimate(run.flight, field, vehicle, method=method)
        for name in ("alpha", "beta", "mach", "alpha_std", "mach_std"):
            assert np.all(np.isfinite(est[name].values)), (method, name)
        below = run.truth["alt"].values < 40e3
        err = est["mach"].values[below] - run.truth["mach"].values[below]
        assert np.sqrt(np.mean(err**2)) < 0.05, method
