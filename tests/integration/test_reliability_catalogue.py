"""The catalogue of bad inputs (docs/reliability.md), end to end through the command line.

Each entry: exit status 2 with one line naming the file and the field, no traceback,
nothing written; or, where documented, exit 0 with a warning and a flag in the output.
One short JSBSim flight (5 s of dtft1) and its forecast, shared by the module.
"""

from __future__ import annotations

import hashlib
import logging
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import xarray as xr

from vairdata.cli.main import main
from vairdata.estimation.health import Q_GAP
from vairdata.estimation.layout import Q_MISSING
from vairdata.io.netcdf import open_time_series, write_netcdf_atomic
from vairdata.simulation.scenario import load_scenario
from vairdata.simulation.simulate import SimulationResult, simulate, write_result


@pytest.fixture(scope="module")
def mission(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, SimulationResult]:
    out = tmp_path_factory.mktemp("mission")
    result = simulate(load_scenario("dtft1").with_overrides({"stop.max_time_s": 5.0}), seed=1)
    write_result(result, out)
    return out, result


def run_cli(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    capsys.readouterr()
    try:
        main(args)
        code = 0
    except SystemExit as exc:
        code = int(exc.code or 0)
    return code, capsys.readouterr().err


def estimate(
    capsys: pytest.CaptureFixture[str], mission: tuple[Path, SimulationResult], flight: Path, out: Path,
    *extra: str, forecast: Path | str | None = None, vehicle: str = "X15", method: str = "basic",
) -> tuple[int, str]:
    run_dir, _ = mission
    fc = str(forecast) if forecast is not None else str(run_dir / "forecast.grib2")
    args = ["estimate", str(flight), "--forecast", fc, "--vehicle", vehicle, "--method", method,
            "--out", str(out), *extra]
    return run_cli(args, capsys)


def assert_bad_input(code: int, err: str, path: Path | str, field: str | None, out: Path | None) -> None:
    assert code == 2, err
    assert "Traceback" not in err
    lines = [ln for ln in err.splitlines() if ln.startswith("vairdata: error")]
    assert len(lines) == 1, err
    assert str(path) in lines[0], lines[0]
    if field is not None:
        assert f"'{field}'" in lines[0], lines[0]
    if out is not None:
        assert not out.exists()
        assert not list(out.parent.glob(f".{out.name}.*"))


def write_log(ds: xr.Dataset, path: Path) -> Path:
    write_netcdf_atomic(ds, path, force=True)
    return path


def _set(ds: xr.Dataset, name: str, values: np.ndarray) -> xr.Dataset:
    return ds.assign({name: ("time", values, dict(ds[name].attrs))})


def _at(ds: xr.Dataset, name: str, k: int, value: float) -> xr.Dataset:
    v = ds[name].values.copy()
    v[k] = value
    return _set(ds, name, v)


# ------------------------------------------------------------------ flight log
LOG_ERRORS: dict[str, tuple[Callable[[xr.Dataset], xr.Dataset], str]] = {
    "missing variable": (lambda ds: ds.drop_vars("v_e"), "v_e"),
    "wrong units": (lambda ds: ds.assign(alt=ds["alt"].assign_attrs(units="ft")), "alt"),
    "missing units": (lambda ds: ds.assign(q=("time", ds["q"].values)), "q"),
    "NaN sample": (lambda ds: _at(ds, "roll", 40, np.nan), "roll"),
    "inf sample": (lambda ds: _at(ds, "f_y", 40, np.inf), "f_y"),
    "inf INS velocity": (lambda ds: _at(ds, "v_d", 40, -np.inf), "v_d"),
    "INS velocity missing at the start": (lambda ds: _at(ds, "v_n", 0, np.nan), "v_n"),
    "duplicate time": (
        lambda ds: ds.assign_coords(time=np.r_[ds.time.values[:10], ds.time.values[9:-1]]), "time"
    ),
    "decreasing time": (
        lambda ds: ds.assign_coords(time=np.r_[ds.time.values[:10], ds.time.values[10:][::-1]]), "time"
    ),
    "long data gap": (
        lambda ds: ds.isel(time=np.flatnonzero((ds.time.values < 2.0) | (ds.time.values > 3.5))), "time"
    ),
    "latitude out of range": (lambda ds: _set(ds, "lat", ds["lat"].values + 60.0), "lat"),
    "longitude out of range": (lambda ds: _set(ds, "lon", ds["lon"].values - 400.0), "lon"),
    "altitude out of range": (lambda ds: _at(ds, "alt", 7, 2.0e5), "alt"),
    "mass zero": (lambda ds: _set(ds, "mass", np.zeros(ds.sizes["time"])), "mass"),
    "mass negative": (lambda ds: _at(ds, "mass", 3, -10.0), "mass"),
    "control in degrees": (
        lambda ds: ds.assign(delta_elevator=ds["delta_elevator"].assign_attrs(units="deg")), "delta_elevator"
    ),
}


@pytest.mark.parametrize("entry", list(LOG_ERRORS))
def test_bad_flight_log_exits_2(
    entry: str, mission: tuple[Path, SimulationResult], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    mutate, field = LOG_ERRORS[entry]
    flight = write_log(mutate(mission[1].flight), tmp_path / "bad.nc")
    out = tmp_path / "est.nc"
    code, err = estimate(capsys, mission, flight, out)
    assert_bad_input(code, err, flight, field, out)


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_table_log_missing_column_or_t0(
    fmt: str, mission: tuple[Path, SimulationResult], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    frame = mission[1].flight.to_dataframe().reset_index()
    path = tmp_path / f"log.{fmt}"
    good = tmp_path / f"good.{fmt}"
    if fmt == "csv":
        frame.drop(columns=["f_y"]).to_csv(path, index=False)
        frame.to_csv(good, index=False)
    else:
        frame.drop(columns=["f_y"]).to_parquet(path)
        frame.to_parquet(good)
    out = tmp_path / "e.nc"
    code, err = estimate(capsys, mission, path, out, "--t0", "2007-02-24T10:00:00Z")
    assert_bad_input(code, err, path, "f_y", out)
    code, err = estimate(capsys, mission, good, out)  # no --t0
    assert_bad_input(code, err, good, "time", out)
    code, err = estimate(capsys, mission, good, out, "--t0", "yesterday-ish")
    assert_bad_input(code, err, good, "time", out)
    code, err = estimate(capsys, mission, good, out, "--t0", "2007-02-24T10:00:00Z")
    assert code == 0, err


@pytest.mark.parametrize(
    ("name", "content"),
    [("empty.nc", b""), ("junk.nc", b"\x89HDF\r\n\x1a\n" + bytes(range(256)) * 8), ("empty.csv", b""),
     ("junk.csv", bytes(range(256)) * 4), ("header.csv", b"time,lat,lon\n"),
     ("junk.parquet", b"PAR1xxxxPAR1")],
)
def test_corrupted_or_empty_log_exits_2(
    name: str, content: bytes, mission: tuple[Path, SimulationResult], tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    path = tmp_path / name
    path.write_bytes(content)
    out = tmp_path / "e.nc"
    code, err = estimate(capsys, mission, path, out, "--t0", "2007-02-24T10:00:00Z")
    assert_bad_input(code, err, path, None, out)


# -------------------------------------------------- documented: warning + flag
def _estimate_ok(
    capsys: pytest.CaptureFixture[str], caplog: pytest.LogCaptureFixture,
    mission: tuple[Path, SimulationResult], ds: xr.Dataset, tmp_path: Path, method: str = "ekf",
) -> tuple[xr.Dataset, str]:
    flight = write_log(ds, tmp_path / "flight.nc")
    out = tmp_path / "est.nc"
    caplog.clear()
    with caplog.at_level(logging.WARNING):
        code, err = estimate(capsys, mission, flight, out, method=method)
    assert code == 0, err
    est = open_time_series(out)
    assert est.sizes["time"] == ds.sizes["time"]
    return est, caplog.text + err


def test_ins_dropout_is_a_warning_and_a_flag(
    mission: tuple[Path, SimulationResult], tmp_path: Path, capsys: pytest.CaptureFixture[str],
    caplog: pytest.LogCaptureFixture,
) -> None:
    ds = mission[1].flight
    t = ds["time"].values
    lost = (t >= 2.0) & (t < 2.5)
    for name in ("v_n", "v_e", "v_d"):
        v = ds[name].values.copy()
        v[lost] = np.nan
        ds = _set(ds, name, v)
    est, text = _estimate_ok(capsys, caplog, mission, ds, tmp_path)
    assert "INS velocity missing" in text and "v_n" in text
    q = est["quality"].values
    assert np.all(q[lost] & Q_MISSING) and not np.any(q[~lost] & Q_MISSING)
    assert np.all(np.isfinite(est["alpha"].values))


def test_jittered_rate_is_accepted_without_flags(
    mission: tuple[Path, SimulationResult], tmp_path: Path, capsys: pytest.CaptureFixture[str],
    caplog: pytest.LogCaptureFixture, rng: np.random.Generator,
) -> None:
    ds = mission[1].flight
    t = ds["time"].values + rng.uniform(-0.003, 0.003, ds.sizes["time"])  # +-30 % of the 10 ms step
    t[0] = 0.0
    est, text = _estimate_ok(capsys, caplog, mission, ds.assign_coords(time=t), tmp_path)
    assert "gap" not in text
    assert np.all(est["quality"].values == 0)
    assert np.all(np.isfinite(est["alpha"].values))


@pytest.mark.parametrize("method", ["ekf", "basic"])
def test_short_data_gap_is_bridged_with_a_warning_and_a_flag(
    method: str, mission: tuple[Path, SimulationResult], tmp_path: Path, capsys: pytest.CaptureFixture[str],
    caplog: pytest.LogCaptureFixture,
) -> None:
    ds = mission[1].flight
    t = ds["time"].values
    ds = ds.isel(time=np.flatnonzero((t < 2.0) | (t > 2.5)))
    est, text = _estimate_ok(capsys, caplog, mission, ds, tmp_path, method)
    assert "data gap" in text and "'time'" in text
    q = est["quality"].values
    after = int(np.flatnonzero(est["time"].values > 2.5)[0])
    assert q[after] & Q_GAP
    assert not np.any(np.delete(q, after) & Q_GAP)
    assert np.all(np.isfinite(est["alpha"].values))


def test_unknown_column_is_a_warning(
    mission: tuple[Path, SimulationResult], tmp_path: Path, capsys: pytest.CaptureFixture[str],
    caplog: pytest.LogCaptureFixture,
) -> None:
    ds = mission[1].flight
    ds = ds.assign(airspeed=("time", np.ones(ds.sizes["time"]), {}))
    _, text = _estimate_ok(capsys, caplog, mission, ds, tmp_path, method="basic")
    assert "'airspeed'" in text and "not a flight-log variable" in text


def test_unknown_control_column_is_a_warning(
    mission: tuple[Path, SimulationResult], tmp_path: Path, capsys: pytest.CaptureFixture[str],
    caplog: pytest.LogCaptureFixture,
) -> None:
    ds = mission[1].flight
    ds = ds.assign(delta_canard=("time", np.zeros(ds.sizes["time"]), {"units": "rad"}))
    _, text = _estimate_ok(capsys, caplog, mission, ds, tmp_path, method="basic")
    assert "'delta_canard'" in text and "not a control" in text


# ------------------------------------------------------------------ forecast
def test_forecast_missing_a_variable(
    mission: tuple[Path, SimulationResult], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from vairdata.io.forecast import write_era5_netcdf

    full = tmp_path / "era5.nc"
    write_era5_netcdf(mission[1].forecast_grid, full)
    with xr.open_dataset(full) as src:
        without_t = src.drop_vars("t").load()
    path = tmp_path / "no_t.nc"
    without_t.to_netcdf(path)
    out = tmp_path / "e.nc"
    code, err = estimate(capsys, mission, mission[0] / "flight.nc", out, forecast=path)
    assert_bad_input(code, err, path, "t", out)


def test_grib_forecast_missing_a_variable(
    mission: tuple[Path, SimulationResult], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import eccodes

    # Without temperature the file is bad input, and the line lists what the file holds. (A
    # file without geopotential is read since 22 Dec 2026: heights integrated from t, issue 22.)
    path = tmp_path / "no_t.grib2"
    with (mission[0] / "forecast.grib2").open("rb") as src, path.open("wb") as dst:
        while (h := eccodes.codes_grib_new_from_file(src)) is not None:
            try:
                if eccodes.codes_get(h, "shortName") != "t":
                    eccodes.codes_write(h, dst)
            finally:
                eccodes.codes_release(h)
    out = tmp_path / "e.nc"
    code, err = estimate(capsys, mission, mission[0] / "flight.nc", out, forecast=path)
    assert_bad_input(code, err, path, "t", out)
    assert "holds" in err or "u" in err


@pytest.mark.parametrize(
    ("what", "mutate"),
    [
        ("space", lambda ds: _set(ds, "lat", ds["lat"].values + 20.0)),
        ("time", lambda ds: ds.assign_attrs(time_origin="2007-03-24T10:00:00Z")),
        ("height", lambda ds: _set(ds, "alt", ds["alt"].values + 40_000.0)),
    ],
)
def test_forecast_not_covering_the_flight(
    what: str, mutate: Callable[[xr.Dataset], xr.Dataset], mission: tuple[Path, SimulationResult],
    tmp_path: Path, capsys: pytest.CaptureFixture[str],
) -> None:
    flight = write_log(mutate(mission[1].flight), tmp_path / "flight.nc")
    out = tmp_path / "e.nc"
    code, err = estimate(capsys, mission, flight, out)
    assert code == 2 and "Traceback" not in err, err
    line = next(ln for ln in err.splitlines() if ln.startswith("vairdata: error"))
    assert "forecast.grib2" in line or str(flight) in line, line
    assert {"space": "lat", "time": "time", "height": "alt"}[what] in line, line
    assert not out.exists()


@pytest.mark.parametrize(
    ("name", "content"),
    [("empty.grib2", b""), ("cut.grib2", None), ("junk.grib2", b"GRIB" + bytes(range(256)) * 8),
     ("empty_fc.nc", b""), ("junk_fc.nc", b"CDF\x01" + bytes(range(256)) * 8)],
)
def test_corrupted_or_empty_forecast(
    name: str, content: bytes | None, mission: tuple[Path, SimulationResult], tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    path = tmp_path / name
    if content is None:
        good = (mission[0] / "forecast.grib2").read_bytes()
        content = good[: len(good) // 3]
    path.write_bytes(content)
    out = tmp_path / "e.nc"
    code, err = estimate(capsys, mission, mission[0] / "flight.nc", out, forecast=path)
    assert_bad_input(code, err, path, None, out)


# ------------------------------------------------------------------ vehicle
@pytest.mark.parametrize(
    ("name", "text", "field"),
    [
        ("broken.xml", "<fdm_config name='x'><metrics><wingarea unit='FT2'>10</wingarea>", None),
        ("empty.xml", "", None),
        ("noaero.xml", "<?xml version='1.0'?><fdm_config name='x'><metrics><wingarea unit='FT2'>10"
                       "</wingarea></metrics></fdm_config>", None),
    ],
)
def test_malformed_vehicle_xml(
    name: str, text: str, field: str | None, mission: tuple[Path, SimulationResult], tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    path = tmp_path / name
    path.write_text(text)
    out = tmp_path / "e.nc"
    code, err = estimate(capsys, mission, mission[0] / "flight.nc", out, vehicle=str(path))
    assert_bad_input(code, err, path, field, out)


def test_unknown_vehicle_name(
    mission: tuple[Path, SimulationResult], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "e.nc"
    code, err = estimate(capsys, mission, mission[0] / "flight.nc", out, vehicle="NoSuchPlane")
    assert code == 2 and "NoSuchPlane" in err and "Traceback" not in err
    assert not out.exists()


# ------------------------------------------------------------------ scenario
@pytest.mark.parametrize(
    ("text", "key"),
    [
        ('name = "x"\n[launch]\naltitude_m = 20000.0\n', "launch.altitude_m"),
        ('name = "x"\n[launch]\nalt_m = -5000.0\n', "launch.alt_m"),
        ('name = "x"\n[launch]\nmach = "fast"\n', "launch.mach"),
        ('name = "x"\n[weather.turbulence]\nseverity = "apocalyptic"\n', "weather.turbulence.severity"),
        ('name = "x"\n[launch\n', None),
    ],
)
def test_bad_scenario_exits_2(
    text: str, key: str | None, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "mission.toml"
    path.write_text(text)
    out = tmp_path / "run"
    code, err = run_cli(["simulate", "--scenario", str(path), "--seed", "1", "--out", str(out)], capsys)
    assert_bad_input(code, err, path, key, None)
    assert not out.exists() or not any(out.iterdir())


# ------------------------------------------------------------------ nothing lost
def _digests(paths: list[Path]) -> dict[Path, tuple[str, float]]:
    return {p: (hashlib.sha256(p.read_bytes()).hexdigest(), p.stat().st_mtime) for p in paths}


def test_inputs_never_modified_and_outputs_never_overwritten(
    mission: tuple[Path, SimulationResult], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run_dir, _ = mission
    flight, forecast = tmp_path / "flight.nc", tmp_path / "forecast.grib2"
    flight.write_bytes((run_dir / "flight.nc").read_bytes())
    forecast.write_bytes((run_dir / "forecast.grib2").read_bytes())
    before = _digests([flight, forecast])
    out = tmp_path / "est.nc"
    assert estimate(capsys, mission, flight, out, forecast=forecast)[0] == 0
    first = out.read_bytes()
    code, err = estimate(capsys, mission, flight, out, forecast=forecast, method="zero-wind")
    assert_bad_input(code, err, out, None, None)
    assert out.read_bytes() == first  # not overwritten without --force
    assert estimate(capsys, mission, flight, out, "--force", forecast=forecast, method="zero-wind")[0] == 0
    assert open_time_series(out).attrs["method"] == "zero-wind"
    assert _digests([flight, forecast]) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["est.nc", "flight.nc", "forecast.grib2"]


@pytest.mark.parametrize("target", ["flight", "forecast"])
def test_an_input_is_never_the_output_even_with_force(
    target: str, mission: tuple[Path, SimulationResult], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run_dir, _ = mission
    flight, forecast = tmp_path / "flight.nc", tmp_path / "forecast.grib2"
    flight.write_bytes((run_dir / "flight.nc").read_bytes())
    forecast.write_bytes((run_dir / "forecast.grib2").read_bytes())
    before = _digests([flight, forecast])
    out = flight if target == "flight" else forecast
    code, err = estimate(capsys, mission, flight, out, "--force", forecast=forecast)
    assert_bad_input(code, err, out, None, None)
    assert _digests([flight, forecast]) == before


def test_a_failed_write_leaves_nothing_behind(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from vairdata.io import netcdf

    ds = xr.Dataset({"a": ("time", np.arange(3.0))}, coords={"time": np.arange(3.0)},
                    attrs={"time_origin": "2007-02-24T10:00:00Z"})
    path = tmp_path / "out.nc"
    netcdf.write_netcdf_atomic(ds, path)
    good = path.read_bytes()

    def explode(self: xr.Dataset, target: Any, *args: Any, **kwargs: Any) -> None:
        Path(target).write_bytes(b"half a file")
        raise OSError("disk full")

    monkeypatch.setattr(xr.Dataset, "to_netcdf", explode)
    # the failure becomes one line naming the path and the cause (exit 2 in the CLI)
    with pytest.raises(netcdf.WriteError, match="disk full"):
        netcdf.write_netcdf_atomic(ds, path, force=True)
    with pytest.raises(netcdf.WriteError, match="disk full"):
        netcdf.write_netcdf_atomic(ds, tmp_path / "new.nc")
    assert path.read_bytes() == good  # the old file is intact
    assert sorted(os.listdir(tmp_path)) == ["out.nc"]  # no temporary, no half file


# ------------------------------------------------------------------ determinism
def test_same_inputs_same_bytes(
    mission: tuple[Path, SimulationResult], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run_dir, _ = mission
    for method in ("ekf", "smoother"):
        a, b = tmp_path / f"a_{method}.nc", tmp_path / f"b_{method}.nc"
        assert estimate(capsys, mission, run_dir / "flight.nc", a, method=method)[0] == 0
        assert estimate(capsys, mission, run_dir / "flight.nc", b, method=method)[0] == 0
        assert a.read_bytes() == b.read_bytes(), method


def test_fault_injection_is_deterministic(mission: tuple[Path, SimulationResult]) -> None:
    from vairdata.simulation.faults import accelerometer_spikes

    flight = mission[1].flight
    copy = flight.copy(deep=True)
    a = accelerometer_spikes(flight, np.random.default_rng(5), n=3, min_separation_s=0.5)
    b = accelerometer_spikes(flight, np.random.default_rng(5), n=3, min_separation_s=0.5)
    c = accelerometer_spikes(flight, np.random.default_rng(6), n=3, min_separation_s=0.5)
    assert a.flight.identical(b.flight) and np.array_equal(a.mask, b.mask)
    assert not np.array_equal(a.mask, c.mask) or not a.flight.identical(c.flight)
    assert flight.identical(copy)  # the input is never modified


def test_a_missing_force_control_is_bad_input_unless_assumed(
    mission: tuple[Path, SimulationResult], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The X15's side force reads delta_left_aileron: a log without it is refused by the
    filters (one line naming it and the way out), accepted with --assume, and not needed by
    the algebraic methods."""
    with xr.open_dataset(mission[0] / "flight.nc", decode_times=False) as ds:
        bad = ds.load().drop_vars("delta_left_aileron")
    path = tmp_path / "no_aileron.nc"
    bad.to_netcdf(path)
    out = tmp_path / "e.nc"
    code, err = estimate(capsys, mission, path, out, method="ekf")
    assert_bad_input(code, err, path, "delta_left_aileron", out)
    assert "--assume delta_left_aileron=0" in err
    code, err = estimate(capsys, mission, path, tmp_path / "b.nc", method="basic")
    assert code == 0, err
    for wrong in ("delta_left_aileron", "delta_canard=0", "delta_left_aileron=nan"):
        code, err = estimate(capsys, mission, path, tmp_path / "w.nc", "--assume", wrong, method="ekf")
        assert code == 2 and "--assume" in err and len(err.strip().splitlines()) == 1, (wrong, err)
        assert not (tmp_path / "w.nc").exists()
    code, err = estimate(capsys, mission, path, out, "--assume", "delta_left_aileron=0", method="ekf")
    assert code == 0, err
    with xr.open_dataset(out) as est:
        assert np.all(np.isfinite(est["alpha"].values))
