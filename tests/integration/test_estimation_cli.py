"""`vairdata estimate` / `vairdata evaluate` end to end on a JSBSim dtft1 flight."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from cli_run import run
from vairdata.io.netcdf import open_time_series, write_netcdf_atomic
from vairdata.simulation.simulate import simulate, write_result


@pytest.fixture(scope="module")
def mission(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("dtft1")
    result = simulate("dtft1", 2)
    write_result(result, out)
    # A 30 s log keeps the filter runs short.
    short = result.flight.isel(time=slice(0, 3001))
    write_netcdf_atomic(short, out / "flight30.nc")
    return out


@pytest.mark.parametrize("method", ["zero-wind", "basic", "ekf"])
def test_estimate_writes_the_contract_estimate(mission: Path, method: str) -> None:
    out = mission / f"{method}.nc"
    code = run(["estimate", str(mission / "flight30.nc"), "--forecast", str(mission / "forecast.grib2"),
                "--vehicle", "X15", "--method", method, "--out", str(out)])
    assert code == 0
    est = open_time_series(out)
    assert est.attrs["method"] == method
    for name in ("alpha", "beta", "mach", "tas", "wind_n", "wind_e"):
        assert np.all(np.isfinite(est[name].values)) and np.all(est[f"{name}_std"].values > 0)
    for name in ("temperature", "pressure", "total_pressure", "qbar", "pressure_altitude", "quality"):
        assert name in est
    assert est.sizes["time"] == 3001


def test_evaluate_json_and_table(mission: Path, capsys: pytest.CaptureFixture[str]) -> None:
    est = mission / "basic_eval.nc"
    assert run(["estimate", str(mission / "flight30.nc"), "--forecast", str(mission / "forecast.grib2"),
                "--vehicle", "X15", "--method", "basic", "--out", str(est)]) == 0
    capsys.readouterr()
    assert run(["evaluate", str(est), "--truth", str(mission / "truth.nc"), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    for q in ("alpha", "beta", "mach", "tas"):
        assert set(result[q]) >= {"rms", "max", "within_2sigma", "sigma_rms"}
    # the basic VAD is within a degree of the truth on this flight (forecast error 2.5 m/s)
    assert result["alpha"]["rms"] < np.radians(1.0)
    assert run(["evaluate", str(est), "--truth", str(mission / "truth.nc")]) == 0
    assert "alpha" in capsys.readouterr().out


def test_bad_input_exits_2(mission: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    base = ["estimate", str(mission / "flight30.nc"), "--forecast", str(mission / "forecast.grib2"),
            "--vehicle", "X15", "--method", "basic"]
    out = tmp_path / "e.nc"
    assert run([*base, "--out", str(out)]) == 0
    assert run([*base, "--out", str(out)]) == 2  # exists, no --force
    assert run([*base, "--out", str(out), "--force"]) == 0
    cfg = tmp_path / "bad.toml"
    cfg.write_text("no_such_setting = 1\n")
    capsys.readouterr()
    assert run([*base, "--out", str(tmp_path / "f.nc"), "--config", str(cfg)]) == 2
    err = capsys.readouterr().err
    assert "bad.toml" in err and "no_such_setting" in err and "Traceback" not in err
    missing = ["estimate", str(tmp_path / "missing.nc"), "--vehicle", "X15", "--out", str(tmp_path / "g.nc")]
    assert run(missing) == 2
    assert run(["evaluate", str(out), "--truth", str(tmp_path / "missing.nc")]) == 2


@pytest.mark.slow
def test_ekf_and_smoother_beat_the_basic_vad_on_dtft1(mission: Path) -> None:
    from vairdata.aero import load_vehicle
    from vairdata.estimation import estimate, evaluate
    from vairdata.io.flight_log import read_flight_log
    from vairdata.io.forecast import open_forecast

    flight = read_flight_log(mission / "flight.nc")
    truth = open_time_series(mission / "truth.nc")
    fc = open_forecast(mission / "forecast.grib2")
    veh = load_vehicle("X15")
    res = {m: evaluate(estimate(flight, fc, veh, m), truth) for m in ("basic", "ekf", "smoother")}
    assert res["ekf"]["beta"]["rms"] < 0.5 * res["basic"]["beta"]["rms"]
    assert res["smoother"]["alpha"]["rms"] < res["basic"]["alpha"]["rms"]
    for m in ("ekf", "smoother"):
        for q in ("alpha", "beta"):
            assert res[m][q]["within_2sigma"] >= 0.85, (m, q, res[m][q])
