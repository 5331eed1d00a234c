"""Forecast wind-error fit (Eq. 1) from synthetic forecast/analysis pairs of known sigma and H."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from click.testing import CliRunner

from vairdata.atmosphere.forecast_error import GaussMarkovWindError
from vairdata.errors import InputError
from vairdata.montecarlo.forecast_error_fit import experimental_autocorrelation, fit_exponential, fit_profiles

TRUE = GaussMarkovWindError(sigma_east=2.0, sigma_north=3.0, scale_east_m=2000.0, scale_north_m=3500.0)


def test_fit_of_the_exact_autocorrelation_is_exact() -> None:
    xi = np.arange(0.0, 15000.0, 250.0)
    r = TRUE.autocorrelation(xi)
    assert fit_exponential(xi, r[:, 0]) == pytest.approx((2.0, 2000.0), rel=1e-6)
    assert fit_exponential(xi, r[:, 1]) == pytest.approx((3.0, 3500.0), rel=1e-6)


def test_experimental_autocorrelation_skips_missing_samples() -> None:
    e = np.array([[1.0, 2.0, np.nan, 4.0]])
    r, count = experimental_autocorrelation(e, 2)
    assert list(count) == [3, 1, 1]
    assert r == pytest.approx([(1 + 4 + 16) / 3, 1 * 2, 2 * 4])  # lag 1: (1,2); lag 2: (2,4)


# The least-squares fit of the experimental autocorrelation (the paper's method) has a
# relative spread of H of about 7 % with 300 profiles of 25 km at H ~ 2-3.5 km (measured
# over 20 seeds); 1600 profiles bring it near 3 %, so 10 % is a > 3-sigma check.
N_PROFILES = 1600


def test_fit_recovers_sigma_and_h_from_sampled_profiles(rng: np.random.Generator) -> None:
    alt = np.arange(1000.0, 26001.0, 250.0)
    draws = [TRUE.sample_profile(alt, rng) for _ in range(N_PROFILES)]
    fit = fit_profiles([d[0] for d in draws], [d[1] for d in draws], 250.0)
    assert fit.profiles == N_PROFILES
    assert fit.sigma_east == pytest.approx(2.0, rel=0.1) and fit.scale_east_m == pytest.approx(
        2000.0, rel=0.1
    )
    assert fit.sigma_north == pytest.approx(3.0, rel=0.1) and fit.scale_north_m == pytest.approx(
        3500.0, rel=0.1
    )


def _grid(alt: np.ndarray, times: np.ndarray, u: np.ndarray, v: np.ndarray) -> xr.Dataset:
    """Canonical grid whose pressure levels lie exactly at the altitudes ``alt``."""
    from vairdata.atmosphere.forecast_field import height_to_geopotential
    from vairdata.atmosphere.standard import standard_atmosphere

    lat = 35.0 + 0.5 * np.arange(u.shape[2])
    lon = 5.0 + 0.5 * np.arange(u.shape[3])
    atm = standard_atmosphere(alt)
    shape = (times.size, alt.size, lat.size, lon.size)
    z = np.broadcast_to(height_to_geopotential(alt[None, :, None, None], lat[None, None, :, None]), shape)
    t = np.broadcast_to(np.asarray(atm.temperature)[None, :, None, None], shape)
    dims = ("valid_time", "pressure_level", "latitude", "longitude")
    return xr.Dataset(
        {"u": (dims, u), "v": (dims, v), "t": (dims, t.copy()), "z": (dims, z.copy())},
        coords={
            "valid_time": times,
            "pressure_level": np.asarray(atm.pressure) / 100.0,
            "latitude": lat,
            "longitude": lon,
        },
    )


def test_forecast_error_fit_command_on_synthetic_pairs(tmp_path: Path, rng: np.random.Generator) -> None:
    from vairdata.cli.main import cli
    from vairdata.io.forecast import write_era5_netcdf

    alt = np.arange(1000.0, 26001.0, 250.0)
    times = np.array(["2007-02-24T06:00", "2007-02-24T12:00"], dtype="datetime64[ns]")
    args = []
    side = 20  # 2 pairs x 2 times x 20 x 20 columns = N_PROFILES profiles
    for k in range(2):
        shape = (times.size, alt.size, side, side)
        base_u = np.broadcast_to(
            30.0 * np.exp(-(((alt - 11500.0) / 3500.0) ** 2))[None, :, None, None], shape
        )
        base_v = np.full(shape, 2.0)
        de, dn = np.empty(shape), np.empty(shape)
        for idx in np.ndindex(times.size, side, side):
            e, n = TRUE.sample_profile(alt, rng)
            de[idx[0], :, idx[1], idx[2]] = e
            dn[idx[0], :, idx[1], idx[2]] = n
        analysis = _grid(alt, times, base_u.copy(), base_v.copy())
        forecast = _grid(alt, times, base_u - de, base_v - dn)  # analysis - forecast = delta
        fc, an = tmp_path / f"fc{k}.nc", tmp_path / f"an{k}.nc"
        write_era5_netcdf(forecast, fc, dtype="float64")
        write_era5_netcdf(analysis, an, dtype="float64")
        args += ["--pair", str(fc), str(an)]
    (tmp_path / "pairs.txt").write_text("# forecast analysis\nfc0.nc an0.nc\nfc1.nc, an1.nc\n")
    out = tmp_path / "fit.json"
    common = ["--alt-min", "1000", "--alt-max", "26000", "--alt-step", "250", "--max-columns", "400",
              "--out", str(out)]  # fmt: skip
    res = CliRunner().invoke(cli, ["forecast-error", "fit", *args, *common])
    assert res.exit_code == 0, res.output
    data = json.loads(out.read_text())
    assert data["profiles"] == N_PROFILES
    assert data["sigma_east_m_s"] == pytest.approx(2.0, rel=0.1)
    assert data["scale_east_m"] == pytest.approx(2000.0, rel=0.1)
    assert data["sigma_north_m_s"] == pytest.approx(3.0, rel=0.1)
    assert data["scale_north_m"] == pytest.approx(3500.0, rel=0.1)
    assert (tmp_path / "fit.png").stat().st_size > 10_000
    # the same pairs from a list file give the same fit
    listed = ["forecast-error", "fit", "--pairs", str(tmp_path / "pairs.txt"), *common[:-2]]
    res = CliRunner().invoke(cli, [*listed, "--out", str(tmp_path / "fit2.json")])
    assert res.exit_code == 0, res.output
    assert json.loads((tmp_path / "fit2.json").read_text())["sigma_east_m_s"] == data["sigma_east_m_s"]


def test_bad_input_is_exit_2(tmp_path: Path) -> None:
    from vairdata.cli.main import main

    with pytest.raises(SystemExit) as exit_:
        main(["forecast-error", "fit", "--pair", str(tmp_path / "no.grib2"), str(tmp_path / "no2.grib2"),
              "--out", str(tmp_path / "x.json")])  # fmt: skip
    assert exit_.value.code == 2
    with pytest.raises(InputError):
        fit_profiles(np.zeros((1, 2)), np.zeros((1, 2)), 250.0)
