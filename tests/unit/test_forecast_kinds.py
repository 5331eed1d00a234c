"""Forecast files of the kinds users have: ensembles, Gaussian grids, spectral fields,
model levels, no geopotential; crop on read. Fixtures: tests/forecast_fixtures.py
(ecCodes samples); references: a direct ecCodes read of the same file."""

from __future__ import annotations

import importlib.util
import warnings
from pathlib import Path
from typing import Any

import eccodes
import numpy as np
import pytest
import xarray as xr

from vairdata.atmosphere.forecast_field import geopotential_to_height
from vairdata.errors import InputError
from vairdata.io.forecast import (
    flight_extent,
    grid_from_profiles,
    open_forecast,
    read_forecast_grid,
    write_grib,
)

_spec = importlib.util.spec_from_file_location(
    "forecast_fixtures", Path(__file__).parents[1] / "forecast_fixtures.py"
)
assert _spec is not None and _spec.loader is not None
fx: Any = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fx)


def direct_read(path: Path) -> dict[tuple[str, int, int, int], dict[str, np.ndarray]]:
    """(shortName, level, step, number) -> latitudes, longitudes, values: ecCodes as is."""
    out = {}
    with open(path, "rb") as f:
        while (h := eccodes.codes_grib_new_from_file(f)) is not None:
            try:
                number = int(eccodes.codes_get(h, "number")) if eccodes.codes_is_defined(h, "number") else 0
                key = (
                    eccodes.codes_get(h, "shortName"),
                    int(eccodes.codes_get(h, "level")),
                    int(eccodes.codes_get(h, "step")),
                    number,
                )
                out[key] = {
                    k: np.asarray(eccodes.codes_get_double_array(h, k))
                    for k in ("latitudes", "longitudes", "values")
                }
            finally:
                eccodes.codes_release(h)
    return out


def _on_grid(ref: dict[str, np.ndarray], grid: xr.Dataset) -> np.ndarray:
    """The reference values at the grid's (lat, lon) nodes, reshaped like one grid level."""
    lat = np.round(ref["latitudes"], 6)
    lon = np.round(np.mod(ref["longitudes"], 360.0), 6)
    index = {(a, b): i for i, (a, b) in enumerate(zip(lat, lon, strict=True))}
    glat = np.round(grid["latitude"].values, 6)
    glon = np.round(np.mod(grid["longitude"].values, 360.0), 6)
    return np.array([[ref["values"][index[(a, b)]] for b in glon] for a in glat])


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    out: dict[str, Path] = fx.write_all(tmp_path_factory.mktemp("kinds"))
    return out


@pytest.mark.parametrize("which", ["ensemble", "ensemble_grib1"])
def test_ensemble_members_mean_and_spread_equal_a_direct_read(files: dict[str, Path], which: str) -> None:
    path = files[which]
    ref = direct_read(path)
    with pytest.warns(UserWarning, match="5 ensemble members"):
        mean = read_forecast_grid(path)
    one = read_forecast_grid(path, member=3)
    spread = read_forecast_grid(path, member="spread")
    assert mean.attrs["members"] == 5 and one.attrs["members"] == 1
    for it, step in enumerate((0, 6)):
        for level in (850, 250, 50):
            for short, name in (("u", "u"), ("t", "t"), ("z", "z")):
                members = np.stack([_on_grid(ref[(short, level, step, n)], mean) for n in range(5)])
                sel = {"valid_time": it, "pressure_level": level}
                assert (
                    _rel(
                        mean[name].isel(valid_time=it).sel(pressure_level=level).values, members.mean(axis=0)
                    )
                    < 1e-4
                )
                assert _rel(one[name].isel(valid_time=it).sel(pressure_level=level).values, members[3]) < 1e-4
                if name == "u":
                    got = (
                        spread["u_spread"].isel(valid_time=sel["valid_time"]).sel(pressure_level=level).values
                    )
                    assert _rel(got, members.std(axis=0, ddof=1)) < 1e-4


def test_ensemble_member_not_in_file_and_spread_of_one_member(files: dict[str, Path], tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"no ensemble member 9; the file holds members 0, 1, 2, 3, 4"):
        read_forecast_grid(files["ensemble"], member=9)
    single = tmp_path / "det.grib2"
    write_grib(fx.base_grid(), single)
    with pytest.raises(InputError, match="spread needs an ensemble"):
        read_forecast_grid(single, member="spread")


def test_spread_gives_a_flight_specific_wind_error_sigma(files: dict[str, Path]) -> None:
    """Members were perturbed by N(0, 2 m/s): the spread along a flight is ~2 m/s."""
    n = 400
    t = np.datetime64("2007-02-24T06:30", "ns") + np.arange(n) * np.timedelta64(1, "s")
    lat, lon = np.linspace(40.5, 39.5, n), np.linspace(8.5, 9.5, n)
    alt = np.linspace(20000.0, 2000.0, n)
    field = open_forecast(files["ensemble"], member="spread", crop_to=(t, lat, lon, alt))
    model = field.wind_error_model
    assert model is not None
    assert 1.5 < model.sigma_east < 2.5 and 1.5 < model.sigma_north < 2.5
    # the mean field is the plain mean: same samples as member="mean"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mean = open_forecast(files["ensemble"], member="mean")
    assert np.allclose(field.sample(t, lat, lon, alt).wind_e, mean.sample(t, lat, lon, alt).wind_e, atol=1e-9)


def test_reduced_gaussian_grid_keeps_every_row_value(files: dict[str, Path]) -> None:
    path = files["reduced_gg"]
    ref = direct_read(path)
    region = (35.0, 45.0, 355.0, 15.0)  # across the 0 meridian
    grid = read_forecast_grid(path, region=region)
    assert grid.attrs["grid_type"] == "reduced_gg"
    for (short, level, step, _n), r in ref.items():
        if level not in (1000, 300, 10):
            continue
        it = 0 if step == 0 else 1
        got = grid[short].isel(valid_time=it).sel(pressure_level=level)
        glat = np.round(grid["latitude"].values, 6)
        glon = np.round(np.mod(grid["longitude"].values, 360.0), 6)
        lat, lon = np.round(r["latitudes"], 6), np.round(np.mod(r["longitudes"], 360.0), 6)
        inside = np.isin(lat, glat) & np.isin(lon, glon)
        assert inside.sum() > 40  # the rows' own points inside the crop
        j = np.searchsorted(glat[::-1], lat[inside])
        j = glat.size - 1 - j if glat[0] > glat[-1] else np.searchsorted(glat, lat[inside])
        i = np.array([int(np.flatnonzero(glon == x)[0]) for x in lon[inside]])
        assert _rel(got.values[j, i], r["values"][inside]) < 1e-4


def test_reduced_gaussian_interpolates_row_by_row(files: dict[str, Path]) -> None:
    """Between rows, the field is linear in latitude of the rows' own linear interpolations."""
    path = files["reduced_gg"]
    ref = direct_read(path)[("t", 500, 0, 0)]
    grid = read_forecast_grid(path, region=(30.0, 50.0, 0.0, 20.0))
    lat_rows = np.unique(np.round(ref["latitudes"], 6))[::-1]
    j = int(np.flatnonzero(lat_rows < 40.0)[0])  # rows north and south of 40 N
    q_lat, q_lon = 40.0, 7.3
    vals = []
    for row_lat in (lat_rows[j - 1], lat_rows[j]):
        on = np.round(ref["latitudes"], 6) == row_lat
        vals.append(np.interp(q_lon, ref["longitudes"][on], ref["values"][on], period=360.0))
    w = (q_lat - lat_rows[j]) / (lat_rows[j - 1] - lat_rows[j])
    expected = w * vals[0] + (1 - w) * vals[1]
    got = grid["t"].isel(valid_time=0).sel(pressure_level=500).interp(latitude=q_lat, longitude=q_lon)
    assert abs(float(got) - expected) < 1e-4 * expected


@pytest.mark.parametrize(
    ("which", "words"),
    [
        ("spectral", ("gridType=sh", "grid=0.25/0.25", "t, u, v, z on isobaricInhPa")),
        ("model_levels", ("typeOfLevel=hybrid", "levtype=pl", "t, u, v, z on hybrid")),
    ],
)
def test_spectral_and_model_levels_refused_with_what_to_ask(
    files: dict[str, Path], which: str, words: tuple[str, ...], capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(InputError) as info:
        read_forecast_grid(files[which])
    text = str(info.value)
    assert "\n" not in text and str(files[which]) in text
    for word in words:
        assert word in text
    from vairdata.cli.main import main

    capsys.readouterr()
    with pytest.raises(SystemExit) as stop:
        main(["forecast", "info", str(files[which])])
    err = [x for x in capsys.readouterr().err.splitlines() if x.strip()]
    assert stop.value.code == 2 and len(err) == 1 and words[0] in err[0]


def test_missing_variable_lists_what_the_file_holds(tmp_path: Path) -> None:
    g = fx.base_grid()
    nc = tmp_path / "no_t.nc"
    g.drop_vars("t").to_netcdf(nc)
    with pytest.raises(InputError, match=r"the file holds u\(valid_time, pressure_level"):
        read_forecast_grid(nc)
    grib = tmp_path / "no_t.grib2"
    fx.write_without_geopotential(grib, g)
    data = b""
    with open(grib, "rb") as f:
        while (h := eccodes.codes_grib_new_from_file(f)) is not None:
            if eccodes.codes_get(h, "shortName") != "t":
                data += eccodes.codes_get_message(h)
            eccodes.codes_release(h)
    grib.write_bytes(data)
    with pytest.raises(
        InputError, match=r"t missing on pressure levels; the file holds u, v on isobaricInhPa"
    ):
        read_forecast_grid(grib)


def test_heights_integrated_without_geopotential(tmp_path: Path) -> None:
    """t, u, v only: level thicknesses match those integrated from the true profile."""
    alt = np.linspace(-500.0, 32000.0, 400)
    from vairdata.atmosphere.standard import standard_atmosphere

    t_prof = standard_atmosphere(alt).temperature + 4.0 * np.sin(alt / 3000.0)
    g = grid_from_profiles(
        alt,
        t_prof,
        np.full(alt.size, 5.0),
        np.zeros(alt.size),
        valid_time=fx.TIMES[:1],
        latitude=[41.0, 40.0],
        longitude=[8.0, 9.0],
        levels_hpa=fx.LEVELS_HPA,
    )
    path = fx.write_without_geopotential(tmp_path / "no_z.grib2", g)
    with pytest.warns(UserWarning, match="integrated hypsometrically"):
        got = read_forecast_grid(path)
    z_true = g["z"].sel(pressure_level=got["pressure_level"]).values
    thick_true = z_true - z_true[:, :1]
    thick = got["z"].values - got["z"].values[:, :1]
    assert np.max(np.abs(thick - thick_true)) / 9.80665 < 15.0  # m, over 31 km (T curved inside layers)
    assert np.max(np.abs(thick - thick_true)) / np.max(thick_true) < 1e-3


@pytest.mark.parametrize("fmt", ["grib2", "nc"])
def test_crop_to_a_flight_keeps_the_interpolated_values(tmp_path: Path, fmt: str) -> None:
    """A global file across the 0 meridian: cropped to the flight, the samples are the same."""
    lat = np.arange(90.0, -90.1, -2.0)
    lon = np.arange(0.0, 360.0, 2.5)
    g = fx.base_grid(lat=lat, lon=lon)
    times = np.array(
        ["2007-02-24T00", "2007-02-24T06", "2007-02-24T12", "2007-02-24T18"], dtype="datetime64[ns]"
    )
    g = xr.concat(
        [g.isel(valid_time=0), g.isel(valid_time=1), g.isel(valid_time=0), g.isel(valid_time=1)],
        dim="valid_time",
    ).assign_coords(valid_time=times)
    g["u"] = g["u"] + g["valid_time"].dt.hour * 0.5
    path = tmp_path / f"global.{fmt}"
    if fmt == "grib2":
        write_grib(g, path, bits_per_value=32)
    else:
        g.to_netcdf(path)
    n = 300
    t = np.datetime64("2007-02-24T07:10", "ns") + np.arange(n) * np.timedelta64(10, "s")
    la, lo = np.linspace(41.0, 39.0, n), np.linspace(-1.5, 1.7, n)
    alt = np.linspace(20000.0, 3000.0, n)
    full = open_forecast(path)
    crop = open_forecast(path, crop_to=(t, la, lo, alt))
    assert crop.info()["shape"]["longitude"] < 10 and crop.info()["shape"]["valid_time"] == 2
    a, b = full.sample(t, la, lo, alt), crop.sample(t, la, lo, alt)
    for name in ("wind_n", "wind_e", "temperature", "pressure", "dpressure_dalt", "dwind_e_dalt"):
        np.testing.assert_allclose(getattr(b, name), getattr(a, name), rtol=1e-12, atol=1e-12)
    ext = flight_extent((t, la, lo, alt))
    assert ext.lon_min == pytest.approx(-1.5) and ext.lon_max == pytest.approx(1.7)


@pytest.mark.parametrize("which", ["uwyo_text", "uwyo_csv", "igra2"])
def test_soundings_in_three_formats(files: dict[str, Path], which: str) -> None:
    """Station latitude, longitude and time from the file; incomplete levels dropped with a
    warning (one in the middle, a blank wind at the top); values as listed."""
    with pytest.warns(UserWarning, match=r"2 level\(s\) with a missing value dropped"):
        g = read_forecast_grid(files[which])
    assert g.attrs["site_latitude"] == pytest.approx(fx.STATION["lat"])
    assert g.attrs["site_longitude"] == pytest.approx(fx.STATION["lon"])
    assert g.attrs["observation_time"].replace(" ", "T").startswith(fx.STATION["time"])
    rows = [r for r in fx.SOUNDING_ROWS if None not in r]
    p = np.array([r[0] for r in rows])
    gh = np.array([r[1] for r in rows])
    t = np.array([r[2] for r in rows]) + 273.15
    d = np.deg2rad([r[3] for r in rows])
    speed = np.array([r[4] for r in rows]) * 1852.0 / 3600.0
    np.testing.assert_allclose(g["pressure_level"].values, p, rtol=1e-6)
    np.testing.assert_allclose(g["t"].values.ravel(), t, rtol=1e-6)
    np.testing.assert_allclose(g["z"].values.ravel(), gh * 9.80665, rtol=1e-6)
    tol = {"uwyo_text": 1e-9, "uwyo_csv": 0.006, "igra2": 0.06}[which]  # rounded to 0.01, 0.1 m/s
    np.testing.assert_allclose(g["u"].values.ravel(), -speed * np.sin(d), atol=tol)
    np.testing.assert_allclose(g["v"].values.ravel(), -speed * np.cos(d), atol=tol)
    # the site's latitude converts heights: at 1.36 N, not 45 N
    field = open_forecast(files[which])
    z = float(geopotential_to_height(gh[5] * 9.80665, fx.STATION["lat"]))
    s = field.sample(np.array(["2007-02-24T12:00"], dtype="datetime64[ns]"), 0.0, 0.0, np.array([z]))
    np.testing.assert_allclose(s.pressure, p[5] * 100.0, rtol=1e-9)


def test_sounding_missing_column_lists_the_columns(tmp_path: Path) -> None:
    path = tmp_path / "nowind.csv"
    path.write_text("height,temperature,rh\n0,288,50\n1000,281,40\n2000,275,30\n")
    with pytest.raises(InputError, match=r"wind columns missing .*has columns height, temperature, rh"):
        read_forecast_grid(path)
