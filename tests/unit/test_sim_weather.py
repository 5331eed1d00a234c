"""True weather of a simulation: forecast grid, sampler, error profiles, turbulence field."""

from __future__ import annotations

from datetime import UTC, datetime

import numpy as np
import pytest

from vairdata.atmosphere.standard import pressure_altitude, standard_atmosphere
from vairdata.constants import FT_TO_M, PSF_TO_PA, RANKINE_TO_K
from vairdata.simulation.scenario import load_scenario
from vairdata.simulation.weather import (
    EARTH_RADIUS_US1976_M,
    ERA5_LEVELS_HPA,
    TURBULENCE_STEP_M,
    ForecastProfile,
    GridSampler,
    build_weather,
    hydrostatic_levels,
)

LAUNCH = datetime(2007, 2, 24, 10, 0, tzinfo=UTC)


def _geometric(z_geop: np.ndarray) -> np.ndarray:
    return EARTH_RADIUS_US1976_M * z_geop / (EARTH_RADIUS_US1976_M - z_geop)


def test_hydrostatic_levels_reproduce_us1976() -> None:
    levels = np.array(ERA5_LEVELS_HPA, dtype=float)

    def t_std(z: np.ndarray) -> np.ndarray:
        return standard_atmosphere(_geometric(z)).temperature

    z, t = hydrostatic_levels(t_std, levels, 101325.0)
    reference = pressure_altitude(levels * 100.0)  # US 1976 geopotential altitude (ambiance)
    np.testing.assert_allclose(z, reference, atol=2.0)
    np.testing.assert_allclose(t, t_std(z), atol=1e-9)


def test_forecast_pressure_matches_jsbsim_when_errors_are_zero() -> None:
    """Level heights of the issued forecast are where JSBSim's atmosphere has that pressure."""
    import jsbsim

    sc = load_scenario("dtft1").with_overrides(
        {"weather.temperature_error.sigma_k": 0.0, "weather.forecast.temperature_offset_k": -4.0}
    )
    weather = build_weather(sc, LAUNCH, np.random.default_rng(0))
    fdm = jsbsim.FGFDMExec(None)
    fdm.set_debug_level(0)
    fdm.load_model("X15")
    fdm["atmosphere/delta-T"] = weather.delta_t_k / RANKINE_TO_K
    z_levels = weather.sampler.z_levels
    levels_pa = np.sort(np.asarray(weather.grid["pressure_level"].values))[::-1] * 100.0
    for z, p in zip(z_levels, levels_pa, strict=True):
        if not 1000.0 < z < 30000.0:
            continue
        fdm["ic/h-sl-ft"] = float(_geometric(np.array(z))) / FT_TO_M
        fdm["ic/mach"] = 0.3
        fdm.run_ic()
        assert fdm["atmosphere/P-psf"] * PSF_TO_PA == pytest.approx(p, rel=1e-4)


def test_sampler_reproduces_profile_on_the_grid_and_interpolates_linearly() -> None:
    sc = load_scenario("dtft2")
    weather = build_weather(sc, LAUNCH, np.random.default_rng(1))
    grid = weather.grid
    sampler = GridSampler(grid, LAUNCH)
    profile = ForecastProfile(sc["weather.forecast"], sc["launch.lat_deg"], sc["launch.lon_deg"])
    hours = sampler.hours[1]
    lat, lon = float(grid.latitude[3]), float(grid.longitude[4])
    for k in (5, 20, 28):
        z = float(sampler.z_levels[k])
        east, north = sampler.wind(hours, lat, lon, float(_geometric(np.array(z))))
        ref_e, ref_n = profile.wind(np.array(z), np.array(lat), np.array(lon), np.array(hours))
        assert east == pytest.approx(float(ref_e), abs=1e-9)
        assert north == pytest.approx(float(ref_n), abs=1e-9)
    # Half-way between two levels, the sample is the mean of the two.
    z0, z1 = sampler.z_levels[20], sampler.z_levels[21]
    mid = sampler.wind(hours, lat, lon, float(_geometric(np.array(0.5 * (z0 + z1)))))
    lo = sampler.wind(hours, lat, lon, float(_geometric(np.array(z0))))
    hi = sampler.wind(hours, lat, lon, float(_geometric(np.array(z1))))
    assert mid[0] == pytest.approx(0.5 * (lo[0] + hi[0]), abs=1e-6)


def test_turbulence_field_is_unit_dryden() -> None:
    sc = load_scenario("dtft2")
    weather = build_weather(sc, LAUNCH, np.random.default_rng(2))
    field = weather.turbulence_unit
    assert field.shape[1] == 3
    np.testing.assert_allclose(field.std(axis=0), 1.0, atol=0.2)
    # u channel: first-order, autocorrelation exp(-d / L) in distance (Eq. 4).
    lag = round(sc["weather.turbulence.length_m"] / TURBULENCE_STEP_M)
    u = field[:, 0] - field[:, 0].mean()
    rho = float(np.mean(u[:-lag] * u[lag:]) / np.var(u))
    assert rho == pytest.approx(np.exp(-1.0), abs=0.12)


def test_weather_is_deterministic_per_seed() -> None:
    sc = load_scenario("dtft1")
    a = build_weather(sc, LAUNCH, np.random.default_rng(5))
    b = build_weather(sc, LAUNCH, np.random.default_rng(5))
    c = build_weather(sc, LAUNCH, np.random.default_rng(6))
    np.testing.assert_array_equal(a.wind_error_east, b.wind_error_east)
    np.testing.assert_array_equal(a.grid["t"].values, b.grid["t"].values)
    assert not np.array_equal(a.wind_error_east, c.wind_error_east)
    # The Gauss-Markov error has the scenario's RMS (one long profile: loose bound).
    assert 0.3 * 2.5 < float(np.std(a.wind_error_east)) < 2.0 * 2.5
