"""`vairdata estimate --air-data monitor` end to end on a simulated dtft1 flight with a blocked pitot."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cli_run import run
from vairdata.io.netcdf import open_time_series, write_netcdf_atomic
from vairdata.simulation.scenario import load_scenario
from vairdata.simulation.simulate import simulate, write_result


@pytest.fixture(scope="module")
def mission(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("dtft1-ads")
    scenario = load_scenario("dtft1").with_overrides({"faults.pitot_blocked_drain_closed.start_s": 40.0})
    write_result(simulate(scenario, 3), out)
    return out


def _estimate(mission: Path, name: str, *extra: str) -> Path:
    out = mission / name
    code = run(["estimate", str(mission / "flight.nc"), "--forecast", str(mission / "forecast.grib2"),
                "--vehicle", "X15", "--out", str(out), *extra])  # fmt: skip
    assert code == 0
    return out


def test_truth_records_the_injected_fault(mission: Path) -> None:
    truth = open_time_series(mission / "truth.nc")
    assert truth.attrs["fault_pitot_blocked_drain_closed_start_s"] == pytest.approx(40.0)
    assert truth.attrs["fault_pitot_blocked_drain_closed_column"] == "pt_meas"
    t = truth["time"].values
    assert np.all(truth["ads_fault"].values[t >= 40.0] == 4) and not truth["ads_fault"].values[t < 40.0].any()
    flight = open_time_series(mission / "flight.nc")
    pt = flight["pt_meas"].values[t >= 40.0]
    assert np.std(pt) < 10.0  # frozen (the transducer's 3 Pa noise)


def test_monitor_names_the_pitot_and_off_is_the_default(mission: Path) -> None:
    est = open_time_series(_estimate(mission, "monitor.nc", "--air-data", "monitor", "--vane-arm", "8"))
    t_fault = est.attrs["ads_fault_time_pt_meas"]
    assert 40.0 < t_fault < 44.0
    for other in ("alpha_meas", "beta_meas", "ps_meas"):
        assert f"ads_fault_time_{other}" not in est.attrs
        assert est.attrs[f"ads_checked_{other}"] > 200
    t = est["time"].values
    assert np.all(est["ads_quality"].values[t >= t_fault] == 4)
    assert not est["ads_quality"].values[t < t_fault - 1e-6].any()
    # --air-data off writes what the plain command writes, byte for byte.
    plain = _estimate(mission, "plain.nc")
    off = _estimate(mission, "off.nc", "--air-data", "off")
    assert plain.read_bytes() == off.read_bytes()
    assert "ads_quality" not in open_time_series(off)


def test_monitor_without_ads_columns_is_bad_input(
    mission: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    flight = open_time_series(mission / "flight.nc")
    bare = flight.drop_vars(["alpha_meas", "beta_meas", "pt_meas", "ps_meas"]).isel(time=slice(0, 500))
    path = write_netcdf_atomic(bare, tmp_path / "bare.nc")
    out = tmp_path / "est.nc"
    code = run(["estimate", str(path), "--vehicle", "X15", "--method", "basic", "--out", str(out),
                "--air-data", "monitor"])  # fmt: skip
    assert code == 2
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(err) == 1 and "bare.nc" in err[0] and "alpha_meas" in err[0]
    assert not out.exists()


def test_fuse_names_and_excludes_the_pitot_and_beats_the_pure_vad(mission: Path) -> None:
    """`--air-data fuse` on the same flight (issue 21): the blocked pitot is excluded soon after
    the frozen reading departs, nothing else is flagged, and while the ADS is healthy the fused
    filter is more accurate than the pure VAD and honest (2-sigma coverage)."""
    fused = open_time_series(_estimate(mission, "fuse.nc", "--air-data", "fuse", "--vane-arm", "8"))
    assert fused.attrs["air_data"] == "fuse"
    t_fault = fused.attrs["ads_fault_time_pt_meas"]
    assert 40.0 < t_fault < 44.0
    for other in ("alpha_meas", "beta_meas", "ps_meas"):
        assert f"ads_fault_time_{other}" not in fused.attrs
    t = fused["time"].values
    assert np.all(fused["ads_quality"].values[t >= t_fault] == 4)
    assert not fused["ads_quality"].values[t < t_fault - 1e-6].any()
    assert np.all(np.isnan(fused["nis_pt_meas"].values[t > t_fault + 0.01]))  # never fused again
    truth = open_time_series(mission / "truth.nc")
    vad = open_time_series(mission / "plain.nc") if (mission / "plain.nc").exists() else open_time_series(
        _estimate(mission, "plain.nc"))  # fmt: skip
    healthy = (t >= 20.0) & (t < 40.0)
    for name, scale in (("alpha", np.degrees(1.0)), ("mach", 1.0)):
        e_f = (fused[name].values - truth[name].values)[healthy]
        e_v = (vad[name].values - truth[name].values)[healthy]
        assert np.sqrt(np.mean(e_f**2)) < 0.8 * np.sqrt(np.mean(e_v**2)), name
        inside = np.mean(np.abs(e_f) <= 2 * fused[f"{name}_std"].values[healthy])
        assert inside > 0.8, (name, inside, scale)
    assert "state_ads_b_alpha" in fused and "state_ads_b_alpha" not in vad


def test_fuse_needs_the_ekf_method(mission: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "est.nc"
    code = run(["estimate", str(mission / "flight.nc"), "--vehicle", "X15", "--method", "smoother",
                "--out", str(out), "--air-data", "fuse"])  # fmt: skip
    assert code == 2
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(err) == 1 and "--air-data" in err[0] and "ekf" in err[0]
    assert not out.exists()
