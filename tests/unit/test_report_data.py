"""Reading run directories and computing the report's statistics (vairdata.report.data, .stats)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from vairdata.errors import InputError
from vairdata.report.data import load_run, parse_time_units, series_on
from vairdata.report.sample import write_sample_run
from vairdata.report.stats import TABLE1_BOUNDS, error_statistics, measurement_statistics, truth_statistics


def _series(t: np.ndarray, attrs: dict[str, str] | None = None, **variables: np.ndarray) -> xr.Dataset:
    return xr.Dataset({k: ("time", v) for k, v in variables.items()}, coords={"time": t}, attrs=attrs or {})


def test_parse_time_units_cf_and_plain() -> None:
    scale, origin = parse_time_units("seconds since 2007-02-24T10:00:00Z", Path("f.nc"))
    assert scale == 1.0
    assert origin is not None and origin.isoformat() == "2007-02-24T10:00:00"
    scale, origin = parse_time_units("minutes since 2010-04-11 08:30:00", Path("f.nc"))
    assert scale == 60.0 and origin is not None and origin.hour == 8
    assert parse_time_units("s", Path("f.nc")) == (1.0, None)
    with pytest.raises(InputError, match="'time'"):
        parse_time_units("metres", Path("f.nc"))
    with pytest.raises(InputError, match="ISO"):
        parse_time_units("seconds since yesterday-ish", Path("f.nc"))


def test_load_full_run(tmp_path: Path) -> None:
    write_sample_run(tmp_path, duration=20.0)
    run = load_run(tmp_path)
    assert list(run.estimates) == ["zero-wind", "basic", "ekf", "smoother"]
    assert run.flight is not None and run.truth is not None
    assert run.time_origin == "2007-02-24T10:00:00Z"
    assert run.notes == []
    t = run.estimates["ekf"]["time"].values
    assert t.dtype == np.float64 and t[0] == 0.0 and t[-1] == pytest.approx(20.0)
    assert run.estimates["ekf"].attrs["time_origin"] == "2007-02-24T10:00:00Z"


def test_load_shifts_estimates_onto_the_flight_origin(tmp_path: Path) -> None:
    # estimates written with an origin 90 s earlier: the same instants carry numbers 90 s larger
    write_sample_run(tmp_path, duration=10.0, methods=("ekf",), estimate_origin="2007-02-24T09:58:30Z")
    with xr.open_dataset(tmp_path / "estimate_ekf.nc", decode_times=False) as raw:
        assert float(raw["time"].values[0]) == pytest.approx(90.0)
    run = load_run(tmp_path)
    assert run.flight is not None
    np.testing.assert_allclose(run.estimates["ekf"]["time"].values, run.flight["time"].values)
    assert any("shifted by -90.000 s" in note for note in run.notes)


def test_load_subset_without_truth_or_flight(tmp_path: Path) -> None:
    write_sample_run(tmp_path, duration=10.0, methods=("basic",), flight=False, truth=False)
    run = load_run(tmp_path)
    assert run.flight is None and run.truth is None
    assert list(run.estimates) == ["basic"]
    assert any("truth.nc" in note for note in run.notes)
    assert any("flight.nc" in note for note in run.notes)


def test_method_from_attribute_and_other_estimate_names(tmp_path: Path) -> None:
    write_sample_run(tmp_path, duration=5.0, methods=("ekf",), flight=False, truth=False)
    (tmp_path / "estimate_ekf.nc").rename(tmp_path / "ekf.nc")  # the contract's CLI example name
    run = load_run(tmp_path)
    assert list(run.estimates) == ["ekf"]
    assert run.estimate_paths["ekf"].name == "ekf.nc"


def test_missing_directory_and_no_estimate(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such run directory"):
        load_run(tmp_path / "nope")
    write_sample_run(tmp_path, duration=5.0, methods=())
    with pytest.raises(InputError, match="no estimate") as info:
        load_run(tmp_path)
    assert info.value.path == str(tmp_path)
    (tmp_path / "file").write_text("x")
    with pytest.raises(InputError, match="not a directory"):
        load_run(tmp_path / "file")


def test_unreadable_estimate_names_the_file(tmp_path: Path) -> None:
    (tmp_path / "estimate_ekf.nc").write_bytes(b"this is not netcdf")
    with pytest.raises(InputError, match="cannot read as NetCDF") as info:
        load_run(tmp_path)
    assert info.value.path is not None and info.value.path.endswith("estimate_ekf.nc")


def test_decreasing_time_is_bad_input(tmp_path: Path) -> None:
    ds = _series(np.array([0.0, 2.0, 1.0]), {"method": "ekf"}, alpha=np.zeros(3))
    ds["time"].attrs["units"] = "seconds since 2007-02-24T10:00:00Z"
    ds.to_netcdf(tmp_path / "estimate_ekf.nc")
    with pytest.raises(InputError, match="strictly increasing") as info:
        load_run(tmp_path)
    assert info.value.field == "time"


def test_series_on_interpolates_onto_another_axis() -> None:
    ds = _series(np.array([0.0, 1.0, 2.0]), alpha=np.array([0.0, 10.0, 30.0]))
    out = series_on(ds, "alpha", np.array([0.5, 1.5, 3.0]))
    assert out is not None
    np.testing.assert_allclose(out[:2], [5.0, 20.0])
    assert np.isnan(out[2])
    assert series_on(ds, "beta", np.array([0.0])) is None
    assert series_on(None, "alpha", np.array([0.0])) is None


def test_error_statistics_by_hand() -> None:
    t = np.arange(6.0)
    truth = _series(t, alpha=np.zeros(6), mach=np.full(6, 0.5))
    # errors after t_from=2: [1, -3, 0.5, 2]; sigma 1 -> |e| <= 2 for 1, 0.5, 2 -> 3 of 4
    est = _series(
        t,
        alpha=np.array([100.0, 100.0, 1.0, -3.0, 0.5, 2.0]),
        alpha_std=np.ones(6),
        mach=np.full(6, 0.52),
    )
    stats = error_statistics(est, truth, t_from=2.0)
    assert set(stats) == {"alpha", "mach"}
    assert stats["alpha"].rms == pytest.approx(np.sqrt((1 + 9 + 0.25 + 4) / 4))
    assert stats["alpha"].max_abs == pytest.approx(3.0)
    assert stats["alpha"].within == pytest.approx(0.75)
    assert stats["alpha"].n == 4
    assert stats["alpha"].bias == pytest.approx(0.125)
    assert stats["alpha"].sigma_rms == pytest.approx(1.0)
    assert stats["mach"].rms == pytest.approx(0.02)
    assert np.isnan(stats["mach"].within)  # no mach_std: no 2-sigma share


def test_error_statistics_skip_nan_samples() -> None:
    t = np.arange(4.0)
    truth = _series(t, beta=np.zeros(4))
    est = _series(t, beta=np.array([np.nan, 1.0, -1.0, 4.0]), beta_std=np.array([1.0, 1.0, np.nan, 1.0]))
    stats = error_statistics(est, truth, t_from=0.0)
    assert stats["beta"].n == 3  # t=0 (nan estimate) left out
    assert stats["beta"].rms == pytest.approx(np.sqrt((1 + 1 + 16) / 3))
    assert stats["beta"].within == pytest.approx(0.5)  # of t=1 and t=3; t=2 has no sigma


def test_measurement_statistics_against_table1() -> None:
    t = np.arange(4.0)
    deg = np.pi / 180.0
    flight = _series(t, alpha_meas=np.zeros(4), tas_meas=np.full(4, 100.0))
    est = _series(t, alpha=np.array([0.1, 0.4, 0.6, -0.7]) * deg, tas=np.full(4, 103.0))
    stats = measurement_statistics(est, flight, t_from=0.0)
    assert TABLE1_BOUNDS["alpha"] == pytest.approx(0.5 * deg)
    assert stats["alpha"].within == pytest.approx(0.5)
    assert stats["alpha"].max_abs == pytest.approx(0.7 * deg)
    assert stats["tas"].rms == pytest.approx(3.0)
    assert np.isnan(stats["tas"].within)  # Table 1 declares no TAS accuracy


def test_own_statistics_agree_with_evaluate(tmp_path: Path) -> None:
    metrics = pytest.importorskip("vairdata.estimation.metrics")
    run = load_run(write_sample_run(tmp_path, duration=30.0, rate_hz=5.0, methods=("basic", "ekf")))
    assert run.truth is not None
    for est in run.estimates.values():
        ours = error_statistics(est, run.truth, t_from=15.0)
        theirs = metrics.evaluate(est, run.truth, t_start=15.0)
        used, source = truth_statistics(est, run.truth, t_from=15.0)
        assert source == "evaluate"
        for name in ("alpha", "beta", "mach", "tas"):
            for key, attr in (
                ("rms", "rms"),
                ("max", "max_abs"),
                ("bias", "bias"),
                ("within_2sigma", "within"),
            ):
                assert getattr(ours[name], attr) == pytest.approx(theirs[name][key]), (name, key)
                assert getattr(used[name], attr) == pytest.approx(theirs[name][key]), (name, key)
            assert ours[name].n == theirs[name]["n"]


def test_truth_statistics_falls_back_when_evaluate_refuses() -> None:
    # no tas in the estimate: evaluate (if present) refuses; the report still scores alpha
    t = np.arange(20.0)
    truth = _series(t, alpha=np.zeros(20), tas=np.full(20, 100.0))
    est = _series(t, alpha=np.full(20, 0.01), alpha_std=np.full(20, 0.01))
    stats, source = truth_statistics(est, truth, t_from=0.0)
    assert source == "report"
    assert set(stats) == {"alpha"}
    assert stats["alpha"].rms == pytest.approx(0.01)
    assert stats["alpha"].within == pytest.approx(1.0)


def test_air_data_must_be_a_numeric_time_series(tmp_path: Path) -> None:
    t = np.arange(3.0)
    ds = xr.Dataset(
        {"alpha": (("time", "k"), np.zeros((3, 2)))},
        coords={"time": ("time", t, {"units": "seconds since 2007-02-24T10:00:00Z"})},
        attrs={"method": "ekf"},
    )
    ds.to_netcdf(tmp_path / "estimate_ekf.nc")
    with pytest.raises(InputError, match="time series") as info:
        load_run(tmp_path)
    assert info.value.field == "alpha"
    ds = xr.Dataset(
        {"alpha": ("time", np.zeros(3)), "mach": ("time", np.array(["a", "b", "c"]))},
        coords={"time": ("time", t, {"units": "seconds since 2007-02-24T10:00:00Z"})},
        attrs={"method": "ekf"},
    )
    ds.to_netcdf(tmp_path / "estimate_ekf.nc")
    with pytest.raises(InputError, match="numeric") as info:
        load_run(tmp_path)
    assert info.value.field == "mach"
