"""End-to-end missions on JSBSim: contract files, self-consistent truth, mission shape, determinism."""

from __future__ import annotations

import hashlib
import re
from pathlib import Path

import numpy as np
import pytest

from vairdata.aero.names import control_name_from_property
from vairdata.io.flight_log import read_flight_log
from vairdata.io.netcdf import absolute_time, open_time_series
from vairdata.io.variables import FLIGHT_LOG_REQUIRED, TRUTH_VARIABLES
from vairdata.simulation.simulate import SimulationResult, simulate, write_result


@pytest.fixture(scope="module")
def dtft1(tmp_path_factory: pytest.TempPathFactory) -> tuple[SimulationResult, Path]:
    result = simulate("dtft1", 1)
    out = tmp_path_factory.mktemp("dtft1")
    write_result(result, out)
    return result, out


@pytest.fixture(scope="module")
def dtft2() -> SimulationResult:
    return simulate("dtft2", 1)


def _digest(folder: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())}


def test_files_follow_the_contract(dtft1: tuple[SimulationResult, Path]) -> None:
    _result, out = dtft1
    assert {p.name for p in out.iterdir()} == {"flight.nc", "truth.nc", "forecast.grib2", "scenario.toml"}
    flight = read_flight_log(out / "flight.nc")
    for name, units in FLIGHT_LOG_REQUIRED.items():
        assert flight[name].attrs["units"] == units
    assert np.all(np.diff(flight["time"].values) > 0)
    truth = open_time_series(out / "truth.nc")
    for name, units in TRUTH_VARIABLES.items():
        assert truth[name].attrs["units"] == units, name
    np.testing.assert_array_equal(truth["time"].values, flight["time"].values)
    np.testing.assert_allclose(np.diff(flight["time"].values), 0.01, atol=1e-9)
    assert flight.attrs["time_origin"] == "2007-02-24T10:00:00Z"
    for name in ("alpha_meas", "beta_meas", "mach_meas", "tas_meas", "mass"):
        assert name in flight


def test_controls_are_the_ones_the_x15_aerodynamics_read(dtft1: tuple[SimulationResult, Path]) -> None:
    import jsbsim

    xml = (Path(jsbsim.get_default_root_dir()) / "aircraft" / "X15" / "X15.xml").read_text()
    aero = xml[xml.index("<aerodynamics>") :]
    props = set(re.findall(r"<property>\s*(fcs/[^<\s]+)\s*</property>", aero))
    expected = {control_name_from_property(p) for p in props}
    logged = {name for name in dtft1[0].flight.data_vars if name.startswith("delta_")}
    assert logged == expected


def test_truth_is_self_consistent_with_jsbsim(
    dtft1: tuple[SimulationResult, Path], dtft2: SimulationResult
) -> None:
    from vairdata.frames import C_body_from_ned, air_data_from_tas_body

    for truth in (open_time_series(dtft1[1] / "truth.nc"), dtft2.truth):
        C = C_body_from_ned(truth["roll"].values, truth["pitch"].values, truth["yaw"].values)
        v = np.stack([truth[k].values for k in ("v_n", "v_e", "v_d")], axis=-1)
        w = np.stack([truth[k].values for k in ("wind_n", "wind_e", "wind_d")], axis=-1)
        tas_body = np.einsum("kij,kj->ki", C, v - w)
        tas, alpha, beta, mach = air_data_from_tas_body(tas_body, truth["temperature"].values)
        np.testing.assert_allclose(alpha, truth["alpha_jsbsim"].values, atol=1e-6)
        np.testing.assert_allclose(beta, truth["beta_jsbsim"].values, atol=1e-6)
        np.testing.assert_allclose(mach, truth["mach_jsbsim"].values, atol=1e-6)
        np.testing.assert_allclose(tas, truth["tas_jsbsim"].values, rtol=1e-6)
        # qbar = gamma/2 p M^2 (Eq. 13) with the truth's own pressure and Mach.
        np.testing.assert_allclose(truth["qbar"].values, 0.7 * truth["pressure"].values * mach**2, rtol=1e-6)
        # The wind is the sum of its parts (forecast + Gauss-Markov error + turbulence).
        turb = np.stack([truth[k].values for k in ("turbulence_u", "turbulence_v", "turbulence_w")], axis=-1)
        w_turb = -np.einsum("kji,kj->ki", C, turb)
        np.testing.assert_allclose(
            truth["wind_n"].values,
            truth["wind_forecast_n"].values + truth["wind_error_n"].values + w_turb[:, 0],
            atol=1e-9,
        )


def test_dtft1_mission_shape(dtft1: tuple[SimulationResult, Path]) -> None:
    truth = dtft1[0].truth
    assert truth["mach"].max() >= 1.05
    assert truth["alt"].values[-1] > 5000.0
    assert 60.0 <= truth["time"].values[-1] <= 80.0
    assert truth["alt"].values[0] == pytest.approx(20200.0, abs=1.0)
    # Low airspeed just after release: the vanes swing far more than later on.
    flight = dtft1[0].flight
    err = np.abs(flight["alpha_meas"].values - truth["alpha"].values)
    t = truth["time"].values
    assert err[t < 10].max() > 5 * np.quantile(err[t > 20], 0.99)
    assert np.quantile(err[t > 20], 0.99) < np.radians(1.0)


def test_dtft2_mission_shape(dtft2: SimulationResult) -> None:
    truth = dtft2.truth
    names = truth.attrs["phase_names"].split(", ")
    sweep = truth["phase"].values == names.index("alpha sweep")
    alpha = np.degrees(truth["alpha"].values[sweep])
    mach = truth["mach"].values[sweep]
    assert alpha.max() - alpha.min() >= 6.0
    assert mach.max() - mach.min() <= 0.1
    assert 1.1 < mach.mean() < 1.35
    roll = np.degrees(truth["roll"].values[truth["time"].values > 40])
    assert roll.max() >= 25.0 and roll.min() <= -25.0
    assert truth["alt"].values[-1] > 5000.0
    assert truth["alt"].values[0] == pytest.approx(24000.0, abs=1.0)
    assert 110.0 <= truth["time"].values[-1] <= 150.0
    late = truth["time"].values > 0.8 * truth["time"].values[-1]
    assert truth["mach"].values[late].min() < 0.4


def test_forecast_file_is_what_the_truth_was_drawn_around(dtft1: tuple[SimulationResult, Path]) -> None:
    from vairdata.io.forecast import open_forecast

    result, out = dtft1
    truth = result.truth
    field = open_forecast(out / "forecast.grib2")
    s = field.sample(absolute_time(truth), truth["lat"].values, truth["lon"].values, truth["alt"].values)
    # Interpolation schemes differ slightly (ln p vs height); GRIB packing is ~1e-5.
    np.testing.assert_allclose(s.wind_n, truth["wind_forecast_n"].values, atol=0.2)
    np.testing.assert_allclose(s.wind_e, truth["wind_forecast_e"].values, atol=0.2)
    # Pressure: the forecast's differs from the truth only through the temperature error.
    assert np.max(np.abs(s.pressure / truth["pressure"].values - 1.0)) < 0.03


def test_same_seed_same_bytes_other_seed_differs(
    dtft1: tuple[SimulationResult, Path], tmp_path: Path
) -> None:
    again = tmp_path / "again"
    write_result(simulate("dtft1", 1), again)
    assert _digest(again) == _digest(dtft1[1])
    other = tmp_path / "other"
    write_result(simulate("dtft1", 2), other)
    first, second = _digest(dtft1[1]), _digest(other)
    for name in ("flight.nc", "truth.nc", "forecast.grib2", "scenario.toml"):
        assert first[name] != second[name], name


def test_perturbed_aerodynamics_change_the_flight() -> None:
    from vairdata.simulation.scenario import load_scenario

    base = load_scenario("dtft1").with_overrides({"stop.max_time_s": 30.0})
    a = simulate(base, 3).truth
    b = simulate(base.with_overrides({"vehicle.aero_scale.drag": 1.3}), 3).truth
    # 30 % more drag: about 0.015 less Mach after 30 s of dive.
    assert b["mach"].values[-1] < a["mach"].values[-1] - 0.008


def test_cli_simulate_and_its_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from vairdata.cli.main import main

    scenario = tmp_path / "mission.toml"
    scenario.write_text('name = "short"\n[stop]\nmax_time_s = 5.0\n[[guidance.phases]]\nalpha_deg = 2.0\n')
    out = tmp_path / "run"
    main(["simulate", "--scenario", str(scenario), "--seed", "4", "--out", str(out)])
    assert (out / "flight.nc").is_file() and (out / "scenario.toml").is_file()
    with pytest.raises(SystemExit) as info:
        main(["simulate", "--scenario", str(scenario), "--seed", "4", "--out", str(out)])
    assert info.value.code == 2
    main(["simulate", "--scenario", str(scenario), "--seed", "4", "--out", str(out), "--force"])
    bad = tmp_path / "bad.toml"
    bad.write_text("[sensors.vanes]\ndamping = 0.1\n")
    capsys.readouterr()
    with pytest.raises(SystemExit) as info:
        main(["simulate", "--scenario", str(bad), "--seed", "1", "--out", str(tmp_path / "x")])
    assert info.value.code == 2
    message = capsys.readouterr().err
    assert str(bad) in message and "sensors.vanes.damping" in message
    # The resolved scenario reruns to the same flight.
    rerun = tmp_path / "rerun"
    main(["simulate", "--scenario", str(out / "scenario.toml"), "--seed", "4", "--out", str(rerun)])
    assert _digest(rerun)["flight.nc"] == _digest(out)["flight.nc"]


def test_truth_drawn_around_a_users_forecast_file(
    dtft1: tuple[SimulationResult, Path], tmp_path: Path
) -> None:
    import shutil

    from vairdata.io.forecast import open_forecast

    shutil.copy(dtft1[1] / "forecast.grib2", tmp_path / "issued.grib2")
    scenario = tmp_path / "mission.toml"
    scenario.write_text(
        'name = "own-forecast"\n[weather]\nforecast_file = "issued.grib2"\n'
        "[stop]\nmax_time_s = 15.0\n[[guidance.phases]]\nalpha_deg = 2.0\n"
    )
    result = simulate(str(scenario), 2)
    paths = write_result(result, tmp_path / "out", era5=True)
    assert paths["forecast"].read_bytes() == (tmp_path / "issued.grib2").read_bytes()
    truth = result.truth
    field = open_forecast(paths["forecast"])
    s = field.sample(absolute_time(truth), truth["lat"].values, truth["lon"].values, truth["alt"].values)
    np.testing.assert_allclose(s.wind_e, truth["wind_forecast_e"].values, atol=0.2)
    # JSBSim's pressure is pinned to the file's at the release altitude.
    assert s.pressure[0] == pytest.approx(truth["pressure"].values[0], rel=1e-3)
    era5 = open_forecast(paths["forecast_era5"])
    s5 = era5.sample(absolute_time(truth), truth["lat"].values, truth["lon"].values, truth["alt"].values)
    np.testing.assert_allclose(s5.wind_e, s.wind_e, atol=1e-3)
    # The resolved scenario in the output folder points at the copy and reruns.
    rerun = simulate(str(tmp_path / "out" / "scenario.toml"), 2)
    np.testing.assert_array_equal(rerun.flight["alpha_meas"].values, result.flight["alpha_meas"].values)


@pytest.mark.slow
@pytest.mark.parametrize("draw", range(6))
def test_missions_keep_their_shape_under_dispersions(draw: int) -> None:
    """Aerodynamic scales 5 %, mass 2 %, release altitude 100 m, pitch 2 deg, heading 5 deg."""
    from vairdata.simulation.scenario import load_scenario

    rng = np.random.default_rng(1000 + draw)
    for name in ("dtft1", "dtft2"):
        base = load_scenario(name)
        overrides: dict[str, object] = {
            f"vehicle.aero_scale.{k}": float(np.clip(rng.normal(1.0, 0.05), 0.8, 1.2))
            for k in ("lift", "drag", "side", "roll", "pitch", "yaw")
        }
        overrides["vehicle.mass_scale"] = float(rng.normal(1.0, 0.02))
        overrides["launch.alt_m"] = base["launch.alt_m"] + float(rng.normal(0.0, 100.0))
        overrides["launch.pitch_deg"] = base["launch.pitch_deg"] + float(rng.normal(0.0, 2.0))
        overrides["launch.heading_deg"] = base["launch.heading_deg"] + float(rng.normal(0.0, 5.0))
        truth = simulate(base.with_overrides(overrides), 200 + draw).truth
        assert truth["alt"].values[-1] > 5000.0
        if name == "dtft1":
            assert truth["mach"].max() >= 1.05
            continue
        names = truth.attrs["phase_names"].split(", ")
        sweep = truth["phase"].values == names.index("alpha sweep")
        alpha = np.degrees(truth["alpha"].values[sweep])
        mach = truth["mach"].values[sweep]
        assert alpha.max() - alpha.min() >= 6.0
        assert mach.max() - mach.min() <= 0.1
        roll = np.degrees(truth["roll"].values[truth["time"].values > 40])
        assert roll.max() >= 25.0 and roll.min() <= -25.0
