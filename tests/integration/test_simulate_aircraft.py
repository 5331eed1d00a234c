"""Missions of JSBSim aircraft other than the X15: guidance flown, truth, controls, estimators.

Each flight is ~1-2 s of JSBSim; the estimator runs ~2-5 s each. Tolerances:

- alpha: each phase's error to its scheduled command, after the phase's first 3 s (the
  command is rate-limited to 5 deg/s and the loop settles in ~2 s), RMS < 0.8 deg and
  max < 2 deg. The flights are in moderate turbulence (MIL-F-8785C, sigma ~1.5 m/s at
  these heights: about 0.35 deg of alpha at 250 m/s) and include a 1 deg/s alpha ramp,
  which the PI loop follows with a lag of up to ~1 deg. A loop of the wrong sign
  diverges by tens of degrees within seconds.
- bank: the mean roll angle over the second half of each turn within 3 deg of the
  command and no more than 6 deg of overshoot.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from vairdata.simulation.guidance import schedule_value
from vairdata.simulation.scenario import Scenario, load_scenario
from vairdata.simulation.simulate import SimulationResult, simulate, write_result


def _airliner() -> Scenario:
    """The f16-glide phases flown by JSBSim's 737 from an airliner's cruise (10.5 km, Mach 0.78)."""
    return load_scenario("f16-glide").with_overrides(
        {
            "name": "737-glide",
            "vehicle.name": "737",
            "launch.alt_m": 10500.0,
            "launch.mach": 0.78,
            "stop.max_time_s": 60.0,
        }
    )


@pytest.fixture(scope="module")
def flights(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[SimulationResult, Path]]:
    out: dict[str, tuple[SimulationResult, Path]] = {}
    for name, scenario in (("f16", load_scenario("f16-glide")), ("737", _airliner())):
        result = simulate(scenario, 1)
        folder = tmp_path_factory.mktemp(name)
        write_result(result, folder)
        out[name] = (result, folder)
    return out


@pytest.mark.parametrize("aircraft", ["f16", "737"])
def test_the_guidance_is_flown(flights: dict[str, tuple[SimulationResult, Path]], aircraft: str) -> None:
    result, _folder = flights[aircraft]
    truth = result.truth
    t = truth["time"].values
    phase = truth["phase"].values.astype(int)
    starts = np.atleast_1d(truth.attrs["phase_start_s"])
    phases = result.scenario.phases
    turns = 0
    for i, ph in enumerate(phases):
        in_phase = phase == i
        if not in_phase.any():
            continue
        t_phase = t[in_phase] - starts[i]
        command = np.array([schedule_value(ph["alpha_deg"], x) for x in t_phase])
        error = np.degrees(truth["alpha"].values[in_phase]) - command
        settled = t_phase > 3.0
        assert np.sqrt(np.mean(error[settled] ** 2)) < 0.8, (aircraft, ph["name"])
        assert np.abs(error[settled]).max() < 2.0, (aircraft, ph["name"])
        bank = float(schedule_value(ph["bank_deg"], 0.0))
        if bank != 0.0:
            turns += 1
            roll = np.degrees(truth["roll"].values[in_phase])
            late = t_phase > 0.5 * t_phase[-1]
            assert abs(roll[late].mean() - bank) < 3.0, (aircraft, ph["name"])
            assert np.max(np.sign(bank) * roll) < abs(bank) + 6.0, (aircraft, ph["name"])
    assert turns == 2
    # A glide at high subsonic speed, well above the ground.
    assert truth["mach"].values[0] == pytest.approx(result.scenario["launch.mach"], abs=0.01)
    assert truth["mach"].max() < 0.95 and truth["alt"].values[-1] > 5000.0


@pytest.mark.parametrize("aircraft", ["f16", "737"])
def test_truth_reproduces_jsbsim_air_data(
    flights: dict[str, tuple[SimulationResult, Path]], aircraft: str
) -> None:
    from vairdata.frames import C_body_from_ned, air_data_from_tas_body

    truth = flights[aircraft][0].truth
    C = C_body_from_ned(truth["roll"].values, truth["pitch"].values, truth["yaw"].values)
    v = np.stack([truth[k].values for k in ("v_n", "v_e", "v_d")], axis=-1)
    w = np.stack([truth[k].values for k in ("wind_n", "wind_e", "wind_d")], axis=-1)
    tas, alpha, beta, mach = air_data_from_tas_body(
        np.einsum("kij,kj->ki", C, v - w), truth["temperature"].values
    )
    np.testing.assert_allclose(alpha, truth["alpha_jsbsim"].values, atol=1e-6)
    np.testing.assert_allclose(beta, truth["beta_jsbsim"].values, atol=1e-6)
    np.testing.assert_allclose(mach, truth["mach_jsbsim"].values, atol=1e-6)
    np.testing.assert_allclose(tas, truth["tas_jsbsim"].values, rtol=1e-6)


@pytest.mark.parametrize("aircraft", ["f16", "737"])
def test_log_has_the_controls_the_vehicle_reads(
    flights: dict[str, tuple[SimulationResult, Path]], aircraft: str
) -> None:
    from vairdata.aero.vehicle import load_vehicle_path
    from vairdata.io.flight_log import read_flight_log

    result, folder = flights[aircraft]
    vehicle = load_vehicle_path(aircraft)
    flight = read_flight_log(folder / "flight.nc")
    logged = {str(n) for n in flight.data_vars if str(n).startswith("delta_")}
    assert logged == set(vehicle.control_names)
    for name, prop in vehicle.control_properties.items():
        assert f"{name}={prop}" in flight.attrs["control_properties"]
    # The truth carries every surface the aerodynamics read, driven ones moving.
    truth_controls = {str(n) for n in result.truth.data_vars if str(n).startswith("delta_")}
    assert logged <= truth_controls
    assert {"delta_elevator", "delta_rudder"} <= truth_controls
    roll_surface = "delta_aileron" if aircraft == "f16" else "delta_left_aileron"
    for name in ("delta_elevator", roll_surface, "delta_rudder"):
        assert np.ptp(result.truth[name].values) > math.radians(0.5), name


@pytest.mark.parametrize("aircraft", ["f16", "737"])
@pytest.mark.parametrize("method", ["basic", "ekf"])
def test_estimators_run_on_the_flight(
    flights: dict[str, tuple[SimulationResult, Path]], aircraft: str, method: str, tmp_path: Path
) -> None:
    import xarray as xr

    from vairdata.cli.main import main

    _result, folder = flights[aircraft]
    out = tmp_path / f"{method}.nc"
    flight, forecast = str(folder / "flight.nc"), str(folder / "forecast.grib2")
    main(
        [
            "estimate",
            flight,
            "--forecast",
            forecast,
            "--vehicle",
            aircraft,
            "--method",
            method,
            "--out",
            str(out),
        ]
    )
    with xr.open_dataset(out) as est:
        for name in ("alpha", "beta", "mach", "tas"):
            assert np.all(np.isfinite(est[name].values)), name
    main(["evaluate", str(out), "--truth", str(folder / "truth.nc")])


def test_an_aircraft_the_importer_refuses_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from vairdata.cli.main import main

    for name in ("F450", "no-such-aircraft"):
        scenario = tmp_path / f"{name}.toml"
        scenario.write_text(f'name = "x"\n[vehicle]\nname = "{name}"\n[[guidance.phases]]\nalpha_deg = 2.0\n')
        capsys.readouterr()
        with pytest.raises(SystemExit) as info:
            main(["simulate", "--scenario", str(scenario), "--seed", "1", "--out", str(tmp_path / "out")])
        assert info.value.code == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and str(scenario) in err and "vehicle.name" in err, err
        assert not (tmp_path / "out").exists()


def test_an_aircraft_without_roll_control_cannot_turn(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """c172x: its rolling moment reads fcs/effective-aileron-pos, not a surface position."""
    from vairdata.cli.main import main

    scenario = tmp_path / "c172x.toml"
    scenario.write_text(
        'name = "x"\n[vehicle]\nname = "c172x"\n[launch]\nalt_m = 3000.0\nmach = 0.2\npitch_deg = 0.0\n'
        "[stop]\nmin_alt_m = 500.0\n[[guidance.phases]]\nalpha_deg = 2.0\nbank_deg = 20.0\n"
    )
    with pytest.raises(SystemExit) as info:
        main(["simulate", "--scenario", str(scenario), "--seed", "1", "--out", str(tmp_path / "out")])
    assert info.value.code == 2
    assert "no roll control" in capsys.readouterr().err


def test_probe_signs_and_trim_slope() -> None:
    """X15: the probe finds its surfaces, limits and signs as hard-coded before; T38: the right
    aileron is driven opposite to the left; every trim slope is that of the moments."""
    from vairdata.simulation.guidance import X15_ELEVATOR_PER_ALPHA, X15_SURFACES
    from vairdata.simulation.jsbsim_flight import flight_controls

    base = load_scenario("f16-glide")
    _model, probe, slope = flight_controls(base.with_overrides({"vehicle.name": "X15"}))
    assert slope == X15_ELEVATOR_PER_ALPHA
    assert probe.elevator_per_alpha == pytest.approx(X15_ELEVATOR_PER_ALPHA, rel=0.05)
    driven = [s for s in probe.surfaces if s.pitch or s.roll or s.yaw]
    assert [(s.prop, s.lo, s.hi, s.pitch, s.roll, s.yaw) for s in driven] == [
        (s.prop, s.lo, s.hi, s.pitch, s.roll, s.yaw) for s in X15_SURFACES
    ]
    _model, probe, slope = flight_controls(base.with_overrides({"vehicle.name": "T38"}))
    roll = {s.key: s.roll for s in probe.surfaces if s.roll}
    assert roll == {"left-aileron": 1.0, "right-aileron": -1.0}
    d = probe.derivatives
    pitch_control = sum(s.pitch * d[s.key][1] for s in probe.surfaces if s.pitch)
    assert pitch_control < 0.0  # a positive pitch command pitches nose down
    assert slope == pytest.approx(d["alpha"][1] / -pitch_control)
    assert all(s.forms for s in probe.surfaces if s.roll)  # T38's ailerons are read as -pos-norm


def test_surface_forms_engines_and_gear_on_the_truth_aircraft() -> None:
    from vairdata.simulation import jsbsim_flight as jf

    scenario = _airliner().with_overrides({"vehicle.name": "global5000"})
    model = jf.aircraft_model("global5000")
    fdm = jf._make_fdm(scenario, 100.0, model)
    elevator = next(s for s in model.surfaces if s.key == "elevator")
    assert ("norm", "fcs/elevator-pos-norm") in elevator.forms
    jf._hold_inputs(fdm, model)
    fdm["ic/h-sl-ft"] = 30000.0
    fdm["ic/u-fps"] = 700.0
    assert fdm.run_ic()
    jf._cut_engines(fdm)
    jf._set_surface(fdm, elevator, -0.1)
    for _ in range(100):
        assert fdm.run()
    assert fdm["fcs/elevator-pos-rad"] == pytest.approx(-0.1)
    assert fdm["fcs/mag-elevator-pos-rad"] == pytest.approx(0.1)
    assert fdm["fcs/elevator-pos-norm"] == pytest.approx(-0.1 / -elevator.lo)
    assert fdm["gear/gear-pos-norm"] == 0.0
    n = fdm.get_propulsion().get_num_engines()
    assert n == 2
    for i in range(n):
        assert fdm[f"propulsion/engine[{i}]/set-running"] == 0
        assert abs(fdm[f"propulsion/engine[{i}]/thrust-lbs"]) < 50.0
