"""Forecast fields: 4-D interpolation, hypsometric pressure, geopotential <-> height.

References are independent of the sampler: analytic fields whose value at any point is
known in closed form, the ``ambiance`` US 1976 atmosphere, and a numerical integral of
the WGS84 normal gravity.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import xarray as xr
from ambiance import Atmosphere
from scipy.integrate import quad
from test_forecast_analytic import (
    LEVELS_HPA,
    T0,
    AnalyticForecast,
    random_trajectory,
)

from vairdata.atmosphere.forecast_field import (
    GridForecastField,
    StandardAtmosphereField,
    geopotential_to_height,
    height_to_geopotential,
    hydrostatic_geopotential,
)
from vairdata.atmosphere.gravity import normal_gravity
from vairdata.constants import G0, R_AIR
from vairdata.errors import InputError


@pytest.fixture(scope="module")
def analytic() -> AnalyticForecast:
    return AnalyticForecast()


def test_geopotential_height_round_trip_and_against_normal_gravity() -> None:
    lat = np.array([0.0, 30.0, 45.0, 60.0, 89.0])
    z = np.array([0.0, 5000.0, 11000.0, 20000.0, 30000.0])
    for la in lat:
        phi = height_to_geopotential(z, la)
        np.testing.assert_allclose(geopotential_to_height(phi, la), z, atol=1e-8)
        # independent: Phi = int_0^z g(lat, h) dh with the WGS84 height-corrected normal gravity
        ref = np.array(
            [quad(lambda h, la=la: float(normal_gravity(np.deg2rad(la), h)), 0.0, zz)[0] for zz in z]
        )
        z_from_ref = geopotential_to_height(ref, la)
        assert np.max(np.abs(z_from_ref - z)) < 2.0  # m, at up to 30 km


def test_hydrostatic_geopotential_matches_us1976_thickness() -> None:
    """A US 1976 temperature column on levels gives its own level heights (T linear in Phi)."""
    levels = np.array([1000.0, 850.0, 700.0, 500.0, 300.0, 226.3206, 200.0, 100.0, 54.7489, 30.0, 10.0])
    atm = Atmosphere.from_pressure(levels * 100.0)
    t = np.asarray(atm.temperature)
    phi = hydrostatic_geopotential(t, levels, axis=0, phi_bottom=G0 * float(atm.H[0]))
    # the levels sit on the layer boundaries (11, 20 km), so T is linear in Phi between
    # levels; the residual is US 1976's R = 287.0528 against the paper's 287.05 (1e-5)
    np.testing.assert_allclose(phi / G0, np.asarray(atm.H), rtol=2e-5, atol=1e-6)


def test_wind_recovered_exactly_from_analytic_field(
    analytic: AnalyticForecast, rng: np.random.Generator
) -> None:
    field = GridForecastField.from_grid(analytic.grid())
    t, lat, lon, alt = random_trajectory(rng, 20000)
    s = field.sample(t, lat, lon, alt)
    ref = analytic.at(t, lat, lon, alt)
    np.testing.assert_allclose(s.wind_e, ref["u"], rtol=0, atol=1e-6)
    np.testing.assert_allclose(s.wind_n, ref["v"], rtol=0, atol=1e-6)
    np.testing.assert_allclose(s.temperature, ref["t"], rtol=0, atol=1e-6)
    np.testing.assert_allclose(s.pressure, ref["p"], rtol=5e-4)
    assert np.max(np.abs(s.pressure / ref["p"] - 1)) < 1e-9  # exact for an isothermal column


def test_longitude_conventions_and_descending_latitudes(
    analytic: AnalyticForecast, rng: np.random.Generator
) -> None:
    grid = analytic.grid()
    field = GridForecastField.from_grid(grid)
    t, lat, lon, alt = random_trajectory(rng, 2000)
    base = field.sample(t, lat, lon, alt)
    # the same points, asked in 0..360
    shifted = field.sample(t, lat, np.mod(lon, 360.0), alt)
    np.testing.assert_allclose(shifted.wind_e, base.wind_e, atol=1e-9)
    # the same grid stored in 0..360 with ascending latitudes, columns shuffled
    grid360 = grid.assign_coords(longitude=np.mod(grid.longitude.values, 360.0)).sortby("latitude")
    perm = rng.permutation(grid360.sizes["longitude"])
    field360 = GridForecastField.from_grid(grid360.isel(longitude=perm))
    np.testing.assert_allclose(field360.sample(t, lat, lon, alt).wind_e, base.wind_e, atol=1e-9)


def test_global_grid_wraps_in_longitude(rng: np.random.Generator) -> None:
    """A global grid interpolates across its seam (last column -> first)."""
    lons = np.arange(0.0, 360.0, 10.0)
    lats = np.array([-10.0, 0.0, 10.0])
    levels = np.array([1000.0, 500.0, 100.0])
    times = np.array(["2020-01-01T00"], dtype="datetime64[ns]")
    tcol = np.full((1, 3, 3, lons.size), 250.0)
    z = hydrostatic_geopotential(tcol, levels)
    # u = cos(lon): at 355 (between 350 and 0) linear interpolation gives the chord value
    u = np.broadcast_to(np.cos(np.deg2rad(lons)), tcol.shape).copy()
    dims = ("valid_time", "pressure_level", "latitude", "longitude")
    grid = xr.Dataset(
        {"u": (dims, u), "v": (dims, 0 * u), "t": (dims, tcol), "z": (dims, z)},
        coords={"valid_time": times, "pressure_level": levels, "latitude": lats, "longitude": lons},
    )
    field = GridForecastField.from_grid(grid)
    assert field.info()["global_in_longitude"]
    q = np.array([355.0, -5.0, 725.0])
    s = field.sample(np.repeat(times, 3), 0.0, q, 5000.0)
    chord = 0.5 * (np.cos(np.deg2rad(350.0)) + 1.0)
    np.testing.assert_allclose(s.wind_e, chord, atol=1e-12)


def test_pressure_within_0p05_percent_of_us1976(rng: np.random.Generator) -> None:
    """ECMWF-like levels filled with the US 1976 atmosphere: hypsometric pressure between levels."""
    levels = np.array([1000, 925, 850, 700, 600, 500, 400, 300, 250, 200, 150, 100, 70, 50, 30, 20, 10, 5.0])
    atm = Atmosphere.from_pressure(levels * 100.0)
    dims = ("valid_time", "pressure_level", "latitude", "longitude")
    shape = (1, levels.size, 2, 2)

    def col(a: np.ndarray) -> np.ndarray:
        return np.broadcast_to(np.asarray(a)[None, :, None, None], shape).copy()

    grid = xr.Dataset(
        {
            "u": (dims, col(np.zeros(levels.size))),
            "v": (dims, col(np.zeros(levels.size))),
            "t": (dims, col(atm.temperature)),
            "z": (dims, col(G0 * np.asarray(atm.H))),
        },
        coords={
            "valid_time": np.array(["2007-02-24T10"], dtype="datetime64[ns]"),
            "pressure_level": levels,
            "latitude": [40.0, 42.0],
            "longitude": [10.0, 12.0],
        },
    )
    field = GridForecastField.from_grid(grid)
    n = 5000
    lat = rng.uniform(40.0, 42.0, n)
    alt = rng.uniform(200.0, 34000.0, n)
    s = field.sample(np.repeat(grid.valid_time.values, n), lat, rng.uniform(10, 12, n), alt)
    # reference: US 1976 at the vehicle's geopotential altitude
    h_geop = height_to_geopotential(alt, lat) / G0
    ref = Atmosphere(Atmosphere.geop2geom_height(h_geop))
    rel = np.abs(s.pressure / ref.pressure - 1)
    assert rel.max() < 5e-4
    # temperature is linear between levels: off only in the layers holding the 11/20/32 km kinks
    err = np.abs(s.temperature - ref.temperature)
    assert err.max() < 4.0 and np.median(err) < 0.05


def test_vertical_derivatives(analytic: AnalyticForecast, rng: np.random.Generator) -> None:
    field = GridForecastField.from_grid(analytic.grid())
    t, lat, lon, alt = random_trajectory(rng, 3000)
    s = field.sample(t, lat, lon, alt)
    h = 0.05
    up, down = field.sample(t, lat, lon, alt + h), field.sample(t, lat, lon, alt - h)
    for name in ("wind_n", "wind_e", "temperature", "pressure"):
        fd = (getattr(up, name) - getattr(down, name)) / (2 * h)
        deriv = getattr(s, f"d{name}_dalt")
        np.testing.assert_allclose(deriv, fd, rtol=1e-5, atol=1e-9)
    # hydrostatic balance dp/dz = -rho g, g the WGS84 normal gravity at the height
    g = normal_gravity(np.deg2rad(lat), alt)
    rho = s.pressure / (R_AIR * s.temperature)
    np.testing.assert_allclose(s.dpressure_dalt, -rho * g, rtol=2e-3)


def test_outside_the_grid_raises_naming_what(analytic: AnalyticForecast) -> None:
    field = GridForecastField.from_grid(analytic.grid(), source="fc.grib2")
    t = np.array(["2007-02-24T09:00"], dtype="datetime64[ns]")
    cases = {
        "time": (np.array(["2007-02-25T09:00"], dtype="datetime64[ns]"), 40.0, 0.0, 5000.0),
        "latitude": (t, 60.0, 0.0, 5000.0),
        "longitude": (t, 40.0, 40.0, 5000.0),
        "pressure_level": (t, 40.0, 0.0, 60000.0),
    }
    for field_name, args in cases.items():
        with pytest.raises(InputError) as info:
            field.sample(*args)
        assert info.value.field == field_name
        assert "fc.grib2" in str(info.value) and "\n" not in str(info.value)
    with pytest.raises(InputError, match="below the lowest level"):
        field.sample(t, 40.0, 0.0, -3000.0)
    with pytest.raises(InputError, match="non-finite"):
        field.sample(t, 40.0, np.nan, 100.0)


def test_extrapolation_margin_is_continuous(analytic: AnalyticForecast) -> None:
    field = GridForecastField.from_grid(analytic.grid(), vertical_margin_m=1500.0)
    t = np.array(["2007-02-24T09:00"], dtype="datetime64[ns]")
    info = field.info()
    z_bottom = info["geopotential_height_range_m"][0]
    z = np.array([z_bottom - 1000.0, z_bottom - 1e-6, z_bottom + 1e-6])
    s = field.sample(np.repeat(t, 3), 40.0, 0.0, z)
    assert np.all(np.diff(s.pressure) < 0)
    assert abs(s.pressure[1] - s.pressure[2]) < 1e-3


def test_single_time_field_tolerance(analytic: AnalyticForecast) -> None:
    grid = analytic.grid().isel(valid_time=[0])
    field = GridForecastField.from_grid(grid)
    t0 = grid.valid_time.values[0]
    field.sample(np.array([t0 + np.timedelta64(2, "h")]), 40.0, 0.0, 5000.0)
    with pytest.raises(InputError, match="valid times"):
        field.sample(np.array([t0 + np.timedelta64(4, "h")]), 40.0, 0.0, 5000.0)


def test_bad_grids_are_refused(analytic: AnalyticForecast) -> None:
    grid = analytic.grid()
    with pytest.raises(InputError, match="'v'"):
        GridForecastField.from_grid(grid.drop_vars("v"), source="x.nc")
    bad = grid.copy(deep=True)
    bad["u"][0, 0, 0, 0] = np.nan
    with pytest.raises(InputError, match="non-finite"):
        GridForecastField.from_grid(bad)
    bad = grid.copy(deep=True)
    bad["z"][:, 2] = bad["z"][:, 1]
    with pytest.raises(InputError, match="geopotential"):
        GridForecastField.from_grid(bad)


def test_grid_round_trip(analytic: AnalyticForecast) -> None:
    grid = analytic.grid()
    back = GridForecastField.from_grid(grid).to_grid()
    for name in ("u", "v", "t", "z"):
        xr.testing.assert_allclose(back[name], grid[name].transpose(*back[name].dims).sortby("latitude"))


def test_standard_atmosphere_field() -> None:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        field = StandardAtmosphereField()
    assert any("standard atmosphere" in str(w.message) for w in caught)
    alt = np.array([0.0, 5000.0, 15000.0, 25000.0])
    s = field.sample(np.repeat(np.datetime64("2007-02-24T10:00", "ns"), 4), 40.0, 10.0, alt)
    ref = Atmosphere(alt)
    np.testing.assert_allclose(s.pressure, ref.pressure, rtol=1e-12)
    np.testing.assert_allclose(s.temperature, ref.temperature, rtol=1e-12)
    assert np.all(s.wind_n == 0) and np.all(s.wind_e == 0)
    np.testing.assert_allclose(
        s.dtemperature_dalt[:2], -0.0065 * (6356766 / (6356766 + alt[:2])) ** 2, rtol=1e-6
    )
    np.testing.assert_allclose(s.dpressure_dalt, -ref.density * ref.grav_accel, rtol=1e-9)
    fd = (Atmosphere(alt[1:] + 0.5).pressure - Atmosphere(alt[1:] - 0.5).pressure) / 1.0
    np.testing.assert_allclose(s.dpressure_dalt[1:], fd, rtol=1e-6)
    model = field.wind_error_model
    assert model.sigma_east >= 10.0 and model.sigma_north >= 10.0
    assert field.info()["format"] == "none"


def test_analytic_levels_are_ecmwf_like() -> None:
    assert LEVELS_HPA[0] == 1000 and T0 > 0


def test_fields_pickle(analytic: AnalyticForecast, rng: np.random.Generator) -> None:
    """Fields travel to dask workers: a pickled field samples the same."""
    import pickle

    field = GridForecastField.from_grid(analytic.grid(), source="fc.grib2")
    t, lat, lon, alt = random_trajectory(rng, 100)
    again = pickle.loads(pickle.dumps(field))
    np.testing.assert_array_equal(
        again.sample(t, lat, lon, alt).pressure, field.sample(t, lat, lon, alt).pressure
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        none = pickle.loads(pickle.dumps(StandardAtmosphereField()))
    assert none.kind == "none"


def test_random_grids_return_their_nodes(rng: np.random.Generator) -> None:
    """Any grid, sampled at a node (valid time, latitude, longitude, level height): the node's values."""
    for _ in range(5):
        nt, nk, nj, ni = rng.integers(1, 4), rng.integers(2, 12), rng.integers(2, 6), rng.integers(2, 6)
        levels = np.sort(rng.choice(np.arange(10.0, 1001.0, 5.0), nk, replace=False))[::-1]
        times = np.datetime64("2010-04-11T06:00", "ns") + np.arange(nt) * np.timedelta64(3, "h")
        lats = np.sort(rng.uniform(-60, 60, nj))
        lons = np.sort(rng.uniform(-170, 170, ni))
        shape = (nt, nk, nj, ni)
        t = rng.uniform(200.0, 300.0, shape)
        z = hydrostatic_geopotential(t, levels, phi_bottom=rng.uniform(-500.0, 3000.0, (nt, nj, ni)))
        u, v = rng.normal(0, 20, shape), rng.normal(0, 20, shape)
        dims = ("valid_time", "pressure_level", "latitude", "longitude")
        grid = xr.Dataset(
            {"u": (dims, u), "v": (dims, v), "t": (dims, t), "z": (dims, z)},
            coords={"valid_time": times, "pressure_level": levels, "latitude": lats, "longitude": lons},
        )
        field = GridForecastField.from_grid(grid)
        it, k, j, i = (rng.integers(0, n, 50) for n in shape)
        alt = geopotential_to_height(z[it, k, j, i], lats[j])
        s = field.sample(times[it], lats[j], lons[i], alt)
        np.testing.assert_allclose(s.wind_e, u[it, k, j, i], atol=1e-8)
        np.testing.assert_allclose(s.wind_n, v[it, k, j, i], atol=1e-8)
        np.testing.assert_allclose(s.temperature, t[it, k, j, i], atol=1e-8)
        np.testing.assert_allclose(s.pressure, levels[k] * 100.0, rtol=1e-10)
        # pressure decreases with height everywhere in the column
        z_col = geopotential_to_height(z[0, :, 0, 0], lats[0])
        col = field.sample(np.repeat(times[0], 200), lats[0], lons[0], np.linspace(z_col[0], z_col[-1], 200))
        assert np.all(np.diff(col.pressure) <= 0) and np.all(col.dpressure_dalt < 0)


def test_time_inputs(analytic: AnalyticForecast) -> None:
    """datetime64 of any unit, ISO strings with Z, tz-aware pandas times; numbers refused."""
    import pandas as pd

    field = GridForecastField.from_grid(analytic.grid())
    ref = field.sample(np.array(["2007-02-24T10:00:00"], dtype="datetime64[ns]"), 40.0, 1.0, 5000.0).wind_e
    for t in (
        np.array(["2007-02-24T10:00"], dtype="datetime64[m]"),
        np.array(["2007-02-24T10:00:00Z"]),
        pd.DatetimeIndex(["2007-02-24T11:00:00+01:00"]),
    ):
        np.testing.assert_array_equal(field.sample(t, 40.0, 1.0, 5000.0).wind_e, ref)
    with pytest.raises(InputError, match="datetime64"):
        field.sample(np.array([3600.0]), 40.0, 1.0, 5000.0)


def test_single_latitude_is_uniform_and_shapes_broadcast() -> None:
    levels = np.array([1000.0, 500.0, 100.0])
    times = np.array(["2020-01-01T00", "2020-01-01T06"], dtype="datetime64[ns]")
    shape = (2, 3, 1, 2)
    t = np.full(shape, 250.0)
    u = np.zeros(shape)
    u[..., 1] = 10.0
    u[1] += 2.0
    dims = ("valid_time", "pressure_level", "latitude", "longitude")
    grid = xr.Dataset(
        {
            "u": (dims, u),
            "v": (dims, 0 * u),
            "t": (dims, t),
            "z": (dims, hydrostatic_geopotential(t, levels)),
        },
        coords={"valid_time": times, "pressure_level": levels, "latitude": [45.0], "longitude": [0.0, 1.0]},
    )
    field = GridForecastField.from_grid(grid)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no FutureWarning from broadcast inputs
        s = field.sample(
            np.array(["2020-01-01T03"], dtype="datetime64[ns]"), 80.0, np.array([[0.25, 0.5]]), 5e3
        )
    assert s.wind_e.shape == (1, 2)
    np.testing.assert_allclose(s.wind_e, [[1.0 + 2.5, 1.0 + 5.0]], atol=1e-12)
