"""Forecast files written through ecCodes (GRIB2, GRIB1) and xarray (ERA5 NetCDF), read back
and sampled along random trajectories against the analytic fields they were made from."""

from __future__ import annotations

import os
from pathlib import Path

import eccodes
import numpy as np
import pytest
import xarray as xr
from ambiance import Atmosphere
from scipy.integrate import solve_ivp
from test_forecast_analytic import LEVELS_HPA, TIMES, AnalyticForecast, random_trajectory

from vairdata.atmosphere.forecast_field import height_to_geopotential, wgs84_radius
from vairdata.atmosphere.gravity import normal_gravity_ellipsoid
from vairdata.constants import G0, R_AIR
from vairdata.errors import InputError
from vairdata.io.forecast import (
    canonical_grid,
    detect_format,
    grid_from_profiles,
    open_forecast,
    read_forecast_grid,
    write_era5_netcdf,
    write_grib,
)


@pytest.fixture(scope="module")
def grid() -> xr.Dataset:
    return AnalyticForecast().grid()


def _check_against_analytic(path: Path, rng: np.random.Generator, wind_atol: float = 1e-6) -> None:
    field = open_forecast(path)
    t, lat, lon, alt = random_trajectory(rng, 5000)
    s = field.sample(t, lat, lon, alt)
    ref = AnalyticForecast().at(t, lat, lon, alt)
    assert np.max(np.abs(s.wind_e - ref["u"])) < wind_atol
    assert np.max(np.abs(s.wind_n - ref["v"])) < wind_atol
    assert np.max(np.abs(s.pressure / ref["p"] - 1)) < 5e-4
    assert np.max(np.abs(s.temperature - ref["t"])) < 1e-4


@pytest.mark.parametrize("edition", [2, 1])
@pytest.mark.parametrize("geopotential", ["z", "gh"])
def test_grib_round_trip(
    tmp_path: Path, grid: xr.Dataset, rng: np.random.Generator, edition: int, geopotential: str
) -> None:
    path = tmp_path / f"fc.grib{edition}"
    write_grib(grid, path, edition=edition, geopotential=geopotential, bits_per_value=48)
    assert detect_format(path) == "grib"
    # what ecCodes itself sees in the file
    with open(path, "rb") as handle:
        h = eccodes.codes_grib_new_from_file(handle)
        assert eccodes.codes_get(h, "edition") == edition
        assert eccodes.codes_get(h, "typeOfLevel") == "isobaricInhPa"
        assert eccodes.codes_get(h, "gridType") == "regular_ll"
        eccodes.codes_release(h)
        n = 1
        while (h := eccodes.codes_grib_new_from_file(handle)) is not None:
            n += 1
            eccodes.codes_release(h)
    assert n == TIMES.size * LEVELS_HPA.size * 4
    field = open_forecast(path)
    assert field.kind == f"grib{edition}"
    assert field.info()["geopotential_variable"] == geopotential
    _check_against_analytic(path, rng)
    assert sorted(os.listdir(tmp_path)) == [path.name]  # no .idx left beside the file


def test_grib_default_packing_is_accurate_enough(
    tmp_path: Path, grid: xr.Dataset, rng: np.random.Generator
) -> None:
    path = tmp_path / "fc.grib2"
    write_grib(grid, path)  # 24-bit simple packing
    _check_against_analytic(path, rng, wind_atol=1e-3)


def test_grib_ieee_packing(tmp_path: Path, grid: xr.Dataset, rng: np.random.Generator) -> None:
    path = tmp_path / "fc.grib2"
    write_grib(grid, path, packing="grid_ieee")
    _check_against_analytic(path, rng)


@pytest.mark.parametrize("layout", ["cds", "legacy"])
def test_era5_netcdf_round_trip(
    tmp_path: Path, grid: xr.Dataset, rng: np.random.Generator, layout: str
) -> None:
    path = tmp_path / "era5.nc"
    write_era5_netcdf(grid, path, layout=layout, dtype="float64")
    with xr.open_dataset(path) as ds:
        if layout == "cds":
            assert {"valid_time", "pressure_level", "latitude", "longitude"} <= set(ds.dims)
        else:
            assert {"time", "level", "latitude", "longitude"} <= set(ds.dims)
            assert "valid_time" not in ds.dims
        assert ds.latitude.values[0] > ds.latitude.values[-1]
    field = open_forecast(path)
    assert field.kind == f"era5-{layout}"
    _check_against_analytic(path, rng)


def test_era5_packed_int16(tmp_path: Path, grid: xr.Dataset, rng: np.random.Generator) -> None:
    path = tmp_path / "era5.nc"
    write_era5_netcdf(grid, path, layout="legacy", packed=True)
    with xr.open_dataset(path, mask_and_scale=False) as ds:
        assert ds["u"].dtype == np.int16 and "scale_factor" in ds["u"].attrs
    # int16 packing: wind quantum ~ range / 65532
    _check_against_analytic(path, rng, wind_atol=5e-3)


def test_era5_float32_cds_default(tmp_path: Path, grid: xr.Dataset, rng: np.random.Generator) -> None:
    path = tmp_path / "era5.nc"
    write_era5_netcdf(grid, path)
    _check_against_analytic(path, rng, wind_atol=1e-4)


def test_provider_names_are_mapped(grid: xr.Dataset) -> None:
    """CF-style names, 'lat'/'lon', Pa levels, gh in gpm and degC map to the canonical grid."""
    other = grid.rename(
        {
            "u": "eastward_wind",
            "v": "northward_wind",
            "t": "air_temperature",
            "latitude": "lat",
            "longitude": "lon",
        }
    )
    other = other.rename({"pressure_level": "plev", "valid_time": "time"})
    other = other.assign_coords(plev=("plev", grid.pressure_level.values * 100.0, {"units": "Pa"}))
    other["air_temperature"] = (other["air_temperature"] - 273.15).assign_attrs(units="degC")
    other["gh"] = (other["z"] / G0).assign_attrs(units="gpm")
    other = other.drop_vars("z")
    canon = canonical_grid(other, "other.nc")
    for name in ("u", "v", "t", "z"):
        np.testing.assert_allclose(canon[name].values, grid[name].values, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(canon.pressure_level.values, LEVELS_HPA)


def test_cfgrib_style_time_and_step(grid: xr.Dataset) -> None:
    """Two runs (time) x steps: stacked to valid times, the latest run kept for duplicates."""
    steps = np.array([0, 3], dtype="timedelta64[h]").astype("timedelta64[ns]")
    runs = TIMES[:2]
    data = np.stack([grid.isel(valid_time=[0, 1]).u.values, grid.isel(valid_time=[1, 2]).u.values])
    dims = ("time", "step", "isobaricInhPa", "latitude", "longitude")
    vt = runs[:, None] + steps[None, :]
    ds = xr.Dataset(
        {name: (dims, data) for name in ("u", "v", "t")} | {"z": (dims, np.stack([grid.z.values[:2]] * 2))},
        coords={
            "time": runs,
            "step": steps,
            "isobaricInhPa": LEVELS_HPA,
            "latitude": grid.latitude.values,
            "longitude": grid.longitude.values,
            "valid_time": (("time", "step"), vt),
        },
    )
    canon = canonical_grid(ds)
    np.testing.assert_array_equal(canon.valid_time.values, TIMES)
    np.testing.assert_array_equal(canon.u.values[1], data[1, 0])  # the later run wins


def test_grid_from_profiles_recovers_the_profile(rng: np.random.Generator, tmp_path: Path) -> None:
    """Writer helper for the simulator: US 1976 profile -> GRIB2 -> sampled back."""
    z = np.linspace(-500.0, 36000.0, 366)
    atm = Atmosphere(z)
    wind_e = 20.0 * np.sin(z / 8000.0)
    wind_n = np.linspace(-5.0, 15.0, z.size)
    g = grid_from_profiles(
        z,
        atm.temperature,
        wind_e,
        wind_n,
        valid_time=np.array(["2007-02-24T10:00"], dtype="datetime64[ns]"),
        latitude=[40.0, 41.0, 42.0],
        longitude=[9.0, 10.0, 11.0],
        pressure=atm.pressure,
    )
    assert g.pressure_level.values[0] == 1000.0
    path = tmp_path / "issued.grib2"
    write_grib(g, path)
    field = open_forecast(path)
    n = 3000
    alt = rng.uniform(0.0, 35000.0, n)
    lat = rng.uniform(40.0, 42.0, n)
    s = field.sample(np.repeat(g.valid_time.values, n), lat, rng.uniform(9, 11, n), alt)
    # the profile was put on geopotential at the grid's mean latitude (41)
    alt_41 = np.interp(height_to_geopotential(alt, lat), height_to_geopotential(z, 41.0), z)
    ref = Atmosphere(alt_41)
    assert np.max(np.abs(s.pressure / ref.pressure - 1)) < 5e-4
    # wind linear between levels up to 4.8 km apart (20 -> 10 hPa): |w''| dz^2 / 8 < 0.9 m/s
    assert np.max(np.abs(s.wind_e - np.interp(alt_41, z, wind_e))) < 1.0
    # hydrostatic mode (from the bottom pressure) against an ODE solution of
    # d ln p / dz = -g(z) / (R T(z)), g = g0(41) (R41 / (R41 + z))^2
    g2 = grid_from_profiles(
        z,
        atm.temperature,
        wind_e,
        wind_n,
        valid_time=g.valid_time.values,
        latitude=[40.0, 42.0],
        longitude=[9.0, 11.0],
        pressure_bottom_pa=float(atm.pressure[0]),
    )
    g0 = float(normal_gravity_ellipsoid(np.deg2rad(41.0)))
    r41 = float(wgs84_radius(41.0))

    def rhs(zz: float, y: np.ndarray) -> np.ndarray:
        return np.array([-g0 * (r41 / (r41 + zz)) ** 2 / (R_AIR * np.interp(zz, z, atm.temperature))])

    alt_sorted = np.sort(rng.uniform(0.0, 35000.0, 200))
    sol = solve_ivp(
        rhs,
        (z[0], alt_sorted[-1]),
        [np.log(atm.pressure[0])],
        t_eval=alt_sorted,
        rtol=1e-11,
        atol=1e-12,
        max_step=100.0,
    )
    s2 = open_forecast(g2).sample(np.repeat(g.valid_time.values, 200), 41.0, 10.0, alt_sorted)
    assert np.max(np.abs(s2.pressure / np.exp(sol.y[0]) - 1)) < 5e-4


def test_sounding_csv(tmp_path: Path, rng: np.random.Generator) -> None:
    z = np.linspace(0.0, 30000.0, 121)
    atm = Atmosphere(z)
    speed = 10.0 + z / 1000.0
    direction = np.full(z.size, 270.0)  # wind from the west: blowing towards the east
    path = tmp_path / "sounding.csv"
    with open(path, "w") as handle:
        handle.write("# latitude: 41.8\n# longitude: 12.3\n")
        handle.write("height,pressure_hpa,temperature_c,wind_speed,wind_direction\n")
        for row in zip(z, atm.pressure / 100.0, atm.temperature - 273.15, speed, direction, strict=True):
            handle.write(",".join(f"{x:.6f}" for x in row) + "\n")
    field = open_forecast(path)
    assert field.kind == "sounding"
    alt = rng.uniform(0.0, 29900.0, 500)
    s = field.sample(np.repeat(np.datetime64("2031-05-01T12:00", "ns"), alt.size), 0.0, 100.0, alt)
    np.testing.assert_allclose(s.wind_e, np.interp(alt, z, speed), atol=0.05)
    np.testing.assert_allclose(s.wind_n, 0.0, atol=1e-9)
    np.testing.assert_allclose(s.pressure, Atmosphere(alt).pressure, rtol=5e-4)


def test_sounding_without_pressure_warns(tmp_path: Path) -> None:
    path = tmp_path / "sounding.txt"
    z = np.linspace(0.0, 20000.0, 41)
    atm = Atmosphere(z)
    lines = ["alt temperature u v"] + [f"{a} {t} 5.0 -2.0" for a, t in zip(z, atm.temperature, strict=True)]
    path.write_text("\n".join(lines) + "\n")
    with pytest.warns(UserWarning, match="without pressure"):
        field = open_forecast(path)
    s = field.sample(np.array(["2020-01-01"], dtype="datetime64[ns]"), 45.0, 0.0, np.array([10000.0]))
    np.testing.assert_allclose(s.pressure, Atmosphere([10000.0]).pressure, rtol=2e-3)


def test_none_forecast_warns() -> None:
    with pytest.warns(UserWarning, match="standard atmosphere"):
        field = open_forecast(None)
    assert field.kind == "none" and field.wind_error_model is not None
    with pytest.warns(UserWarning):
        assert open_forecast("none").kind == "none"


def test_bad_files(tmp_path: Path, grid: xr.Dataset) -> None:
    with pytest.raises(InputError, match="no such"):
        open_forecast(tmp_path / "missing.grib2")
    empty = tmp_path / "empty.grib2"
    empty.write_bytes(b"")
    with pytest.raises(InputError, match="empty"):
        open_forecast(empty)
    good = tmp_path / "good.grib2"
    write_grib(grid.isel(valid_time=[0]), good)
    truncated = tmp_path / "truncated.grib2"
    truncated.write_bytes(good.read_bytes()[: good.stat().st_size // 2 + 100])
    with pytest.raises(InputError) as info:
        open_forecast(truncated)
    assert "truncated.grib2" in str(info.value) and "\n" not in str(info.value)
    garbage = tmp_path / "garbage.grib2"
    garbage.write_bytes(b"GRIB" + bytes(range(256)) * 20)
    with pytest.raises(InputError, match=r"garbage\.grib2"):
        open_forecast(garbage)
    binary = tmp_path / "binary.dat"
    binary.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(InputError, match="unrecognised"):
        open_forecast(binary)
    nc = tmp_path / "no_v.nc"
    write_era5_netcdf(grid.drop_vars("v").assign(v=grid.u), nc)
    with xr.open_dataset(nc) as ds:
        without_v = ds.drop_vars("v").load()
    nc2 = tmp_path / "no_v2.nc"
    without_v.to_netcdf(nc2)
    with pytest.raises(InputError) as info:
        open_forecast(nc2)
    assert info.value.field == "v" and "no_v2.nc" in str(info.value)
    with pytest.raises(InputError, match="exists"):
        write_grib(grid, good)


def test_writer_refuses_irregular_grids(tmp_path: Path, grid: xr.Dataset) -> None:
    irregular = grid.isel(latitude=[0, 1, 3, 4])
    with pytest.raises(InputError, match="uniform"):
        write_grib(irregular, tmp_path / "x.grib2")
    half = grid.assign_coords(pressure_level=grid.pressure_level.values + 0.5)
    with pytest.raises(InputError, match="whole hPa"):
        write_grib(half, tmp_path / "y.grib2")


def test_read_forecast_grid_attrs(tmp_path: Path, grid: xr.Dataset) -> None:
    path = tmp_path / "fc.grib2"
    write_grib(grid.isel(valid_time=[0, 1]), path, reference_time=np.datetime64("2007-02-23T12:00"))
    g = read_forecast_grid(path)
    assert g.attrs["format"] == "grib2"
    np.testing.assert_array_equal(g.valid_time.values, TIMES[:2])


@pytest.mark.parametrize("fmt", ["grib2", "nc"])
def test_region_crop_of_a_global_file(tmp_path: Path, rng: np.random.Generator, fmt: str) -> None:
    """A global 2-deg file read for a region across the 0 meridian: same values, fewer cells."""
    lons = np.arange(0.0, 360.0, 2.0)
    lats = np.arange(60.0, 19.0, -2.0)
    levels = np.array([1000.0, 850.0, 500.0, 200.0, 50.0])
    times = np.array(["2020-06-01T00"], dtype="datetime64[ns]")
    shape = (1, levels.size, lats.size, lons.size)
    t = 230.0 + rng.uniform(0, 20, shape)
    from vairdata.atmosphere.forecast_field import hydrostatic_geopotential

    dims = ("valid_time", "pressure_level", "latitude", "longitude")
    grid = xr.Dataset(
        {
            "u": (dims, rng.normal(0, 10, shape)),
            "v": (dims, rng.normal(0, 10, shape)),
            "t": (dims, t),
            "z": (dims, hydrostatic_geopotential(t, levels)),
        },
        coords={"valid_time": times, "pressure_level": levels, "latitude": lats, "longitude": lons},
    )
    path = tmp_path / f"global.{fmt}"
    if fmt == "grib2":
        write_grib(grid, path, bits_per_value=32)
    else:
        write_era5_netcdf(grid, path, dtype="float64")
    full = open_forecast(path)
    assert full.info()["global_in_longitude"]
    region = (40.0, 45.0, -3.0, 3.0)
    part = open_forecast(path, region=region)
    shape_part = part.info()["shape"]
    assert shape_part["longitude"] < 8 and shape_part["latitude"] < 6
    n = 500
    lat, lon = rng.uniform(40.0, 45.0, n), rng.uniform(-3.0, 3.0, n)
    alt = rng.uniform(1000.0, 15000.0, n)
    a, b = full.sample(np.repeat(times, n), lat, lon, alt), part.sample(np.repeat(times, n), lat, lon, alt)
    np.testing.assert_allclose(b.wind_e, a.wind_e, rtol=0, atol=1e-9)
    np.testing.assert_allclose(b.pressure, a.pressure, rtol=1e-12)
    with pytest.raises(InputError, match="longitude"):
        part.sample(times, 42.0, 10.0, 5000.0)


def test_grib_with_other_parameters_as_ecmwf_open_data(
    tmp_path: Path, grid: xr.Dataset, rng: np.random.Generator
) -> None:
    """Extra isobaric parameters on other level sets and surface fields are ignored."""
    path = tmp_path / "open_data.grib2"
    write_grib(grid, path, geopotential="gh", bits_per_value=48)
    lats, lons = grid.latitude.values, grid.longitude.values
    extra = []
    with open(path, "rb") as handle:
        template = eccodes.codes_grib_new_from_file(handle)
    try:
        for param, levels in ((157, LEVELS_HPA[:9]), (135, LEVELS_HPA)):  # r on 9 levels, w on all
            for level in levels:
                h = eccodes.codes_clone(template)
                eccodes.codes_set(h, "paramId", param)
                eccodes.codes_set(h, "level", int(level))
                eccodes.codes_set_values(h, rng.normal(size=lats.size * lons.size))
                extra.append(eccodes.codes_get_message(h))
                eccodes.codes_release(h)
        h = eccodes.codes_clone(template)
        eccodes.codes_set(h, "typeOfLevel", "heightAboveGround")
        eccodes.codes_set(h, "level", 2)
        eccodes.codes_set(h, "paramId", 167)  # 2 m temperature
        eccodes.codes_set_values(h, np.full(lats.size * lons.size, 288.0))
        extra.append(eccodes.codes_get_message(h))
        eccodes.codes_release(h)
    finally:
        eccodes.codes_release(template)
    with open(path, "ab") as handle:
        handle.write(b"".join(extra))
    field = open_forecast(path)
    assert field.info()["shape"]["pressure_level"] == LEVELS_HPA.size
    _check_against_analytic(path, rng)


def test_grib_variables_on_different_levels(
    tmp_path: Path, grid: xr.Dataset, rng: np.random.Generator
) -> None:
    """gh on more levels than u, v, t (cfgrib cannot build one hypercube): common levels used."""
    path = tmp_path / "mixed.grib1"
    write_grib(grid, path, edition=1, geopotential="gh", bits_per_value=48)
    extra_levels = grid.interp(pressure_level=[875.0, 775.0]).pressure_level  # levels not in the grid
    more = tmp_path / "more.grib1"
    g2 = grid.isel(pressure_level=[0, 1]).assign_coords(pressure_level=extra_levels.values)
    write_grib(g2, more, edition=1, geopotential="gh", bits_per_value=48)
    gh_only = []
    with open(more, "rb") as handle:
        while (h := eccodes.codes_grib_new_from_file(handle)) is not None:
            if eccodes.codes_get(h, "shortName") == "gh":
                gh_only.append(eccodes.codes_get_message(h))
            eccodes.codes_release(h)
    with open(path, "ab") as handle:
        handle.write(b"".join(gh_only))
    field = open_forecast(path)
    assert field.info()["shape"]["pressure_level"] == LEVELS_HPA.size
    _check_against_analytic(path, rng)


def test_grib_as_analyses_like_era5(tmp_path: Path, grid: xr.Dataset, rng: np.random.Generator) -> None:
    """Each valid time its own run at step 0 (ERA5 GRIB from the CDS)."""
    path = tmp_path / "era5.grib1"
    write_grib(grid, path, edition=1, reference_time="valid", bits_per_value=48)
    with open(path, "rb") as handle:
        dates = set()
        while (h := eccodes.codes_grib_new_from_file(handle)) is not None:
            dates.add((eccodes.codes_get(h, "dataTime"), eccodes.codes_get(h, "step")))
            eccodes.codes_release(h)
    assert dates == {(600, 0), (900, 0), (1200, 0)}
    _check_against_analytic(path, rng)
    path2 = tmp_path / "run.grib2"
    write_grib(grid, path2, reference_time="2007-02-24T00:00:00Z")
    with open(path2, "rb") as handle:
        h = eccodes.codes_grib_new_from_file(handle)
        assert (eccodes.codes_get(h, "dataTime"), eccodes.codes_get(h, "step")) == (0, 6)
        eccodes.codes_release(h)


@pytest.mark.parametrize(("j_positive", "i_negative"), [(1, 0), (0, 1), (1, 1)])
def test_grib_scanning_modes(
    tmp_path: Path, grid: xr.Dataset, rng: np.random.Generator, j_positive: int, i_negative: int
) -> None:
    """South-to-north and east-to-west scanning (rewritten through ecCodes) read the same."""
    src = tmp_path / "src.grib2"
    write_grib(grid, src, bits_per_value=48)
    out = []
    with open(src, "rb") as handle:
        while (h := eccodes.codes_grib_new_from_file(handle)) is not None:
            ni, nj = eccodes.codes_get(h, "Ni"), eccodes.codes_get(h, "Nj")
            values = eccodes.codes_get_values(h).reshape(nj, ni)
            lat0, lat1 = (eccodes.codes_get(h, f"latitudeOf{k}GridPointInDegrees") for k in ("First", "Last"))
            lon0, lon1 = (
                eccodes.codes_get(h, f"longitudeOf{k}GridPointInDegrees") for k in ("First", "Last")
            )
            if j_positive:
                values = values[::-1]
                eccodes.codes_set(h, "jScansPositively", 1)
                eccodes.codes_set(h, "latitudeOfFirstGridPointInDegrees", lat1)
                eccodes.codes_set(h, "latitudeOfLastGridPointInDegrees", lat0)
            if i_negative:
                values = values[:, ::-1]
                eccodes.codes_set(h, "iScansNegatively", 1)
                eccodes.codes_set(h, "longitudeOfFirstGridPointInDegrees", lon1)
                eccodes.codes_set(h, "longitudeOfLastGridPointInDegrees", lon0)
            eccodes.codes_set_values(h, np.ascontiguousarray(values).ravel())
            out.append(eccodes.codes_get_message(h))
            eccodes.codes_release(h)
    path = tmp_path / "scanned.grib2"
    path.write_bytes(b"".join(out))
    _check_against_analytic(path, rng)


def test_sounding_pressure_only_and_bad_tables(tmp_path: Path) -> None:
    p_hpa = np.array([1000.0, 850.0, 700.0, 500.0, 400.0, 300.0])  # troposphere: T linear in Phi
    atm = Atmosphere.from_pressure(p_hpa * 100.0)
    path = tmp_path / "pres.csv"
    rows = ["pres;temp;u;v"] + [
        f"{p};{t - 273.15};3.0;4.0" for p, t in zip(p_hpa, atm.temperature, strict=True)
    ]
    path.write_text("\n".join(rows) + "\n")
    with pytest.warns(UserWarning, match="without heights"):
        field = open_forecast(path)
    z = np.asarray(atm.h)[[2, 5]]  # geometric heights of 700 and 300 hPa in US 1976
    s = field.sample(np.array(["2020-01-01", "2020-01-01"], dtype="datetime64[ns]"), 45.0, 0.0, z)
    np.testing.assert_allclose(s.pressure, [70000.0, 30000.0], rtol=2e-4)  # US 1976 vs WGS84 gravity
    np.testing.assert_allclose(s.wind_e, 3.0) and np.testing.assert_allclose(s.wind_n, 4.0)
    bad = tmp_path / "bad.csv"
    bad.write_text("height,temperature,u,v\n0,288,1,1\n1000,x,1,1\n2000,275,1,1\n")
    with pytest.raises(InputError, match="row 2"):
        open_forecast(bad)
    nowind = tmp_path / "nowind.csv"
    nowind.write_text("height,temperature\n0,288\n1000,281\n2000,275\n")
    with pytest.raises(InputError, match="wind"):
        open_forecast(nowind)


def test_sounding_university_of_wyoming_listing(tmp_path: Path) -> None:
    """The UWyo text listing: fixed-width, units line, missing values at the ends."""
    atm = Atmosphere.from_pressure(np.array([1000.0, 925.0, 850.0, 700.0, 500.0, 300.0, 250.0, 200.0]) * 100)
    rows = []
    for k, (p, h, t) in enumerate(zip(atm.pressure / 100, atm.H, atm.temperature - 273.15, strict=True)):
        if k == 0:  # below ground: pressure and height only
            rows.append(f"{p:7.1f}{h:7.0f}")
        else:
            rows.append(f"{p:7.1f}{h:7.0f}{t:7.1f}{t - 5:7.1f}{50:7d}{1.0:7.2f}{270:7d}{20:7d}")
    text = "\n".join(
        [
            "<PRE>",
            "-" * 56,
            "   PRES   HGHT   TEMP   DWPT   RELH   MIXR   DRCT   SKNT",
            "    hPa     m      C      C      %    g/kg    deg   knot",
            "-" * 56,
            *rows,
            "</PRE><H3>Station information and sounding indices</H3>",
        ]
    )
    path = tmp_path / "16560.txt"
    path.write_text(text + "\n")
    field = open_forecast(path)
    assert field.info()["shape"]["pressure_level"] == 7
    z = np.asarray(Atmosphere.geop2geom_height(atm.H[3]))  # 700 hPa
    s = field.sample(np.array(["2007-02-24T06:00"], dtype="datetime64[ns]"), 45.0, 0.0, np.array([z]))
    np.testing.assert_allclose(s.pressure, 70000.0, rtol=2e-4)
    np.testing.assert_allclose(s.wind_e, 20 * 1852 / 3600, rtol=1e-9)  # from the west, 20 kt
    np.testing.assert_allclose(s.wind_n, 0.0, atol=1e-9)
