"""``vairdata adb calibrate``: the fusion of flights, the calibrated ADB file, its prior, bad input."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import xarray as xr
from tests.cli_run import run as cli

from vairdata.adb_calibration import FlightCorrection, calibration_config, combine, consistency
from vairdata.aero import AeroState, load_vehicle
from vairdata.aero.adb_file import from_dataset, read_adb, to_dataset, write_adb
from vairdata.aero.calibration import AdbCalibration, apply_scale_factors, fuse_flights
from vairdata.errors import InputError
from vairdata.estimation.config import FilterConfig


@pytest.fixture(scope="module")
def x15() -> Any:
    return load_vehicle("X15")


# ----------------------------------------------------------------------------- fusion algebra


def _kalman(
    m: np.ndarray, P: np.ndarray, H: np.ndarray, R: np.ndarray, y: np.ndarray
) -> tuple[np.ndarray, ...]:
    """Covariance-form Kalman update (the independent reference)."""
    S = H @ P @ H.T + R
    K = P @ H.T @ np.linalg.inv(S)
    return m + K @ (y - H @ m), (np.eye(m.size) - K @ H) @ P


def test_fusion_equals_the_batch_posterior_of_all_flights(rng: np.random.Generator) -> None:
    """Each flight's posterior from the common prior, fused, is the posterior of all the data at
    once (a stacked covariance-form update: no information matrices, no prior removal)."""
    m0 = np.array([0.01, -0.02, 0.03])
    A = rng.standard_normal((3, 3))
    P0 = A @ A.T * 1e-3 + np.eye(3) * 1e-3
    k_true = m0 + np.linalg.cholesky(P0) @ rng.standard_normal(3)
    posts, Hs, Rs, ys = [], [], [], []
    for i in range(4):
        H = rng.standard_normal((5, 3))
        if i == 1:
            H[:, 1] = 0.0  # this flight says nothing about the side force
        R = np.diag(rng.uniform(0.5, 2.0, 5)) * 1e-4
        y = H @ k_true + np.sqrt(np.diag(R)) * rng.standard_normal(5)
        posts.append(_kalman(m0, P0, H, R, y))
        Hs.append(H)
        Rs.append(R)
        ys.append(y)
    m_ref, P_ref = _kalman(m0, P0, np.vstack(Hs), np.diag(np.concatenate([np.diag(r) for r in Rs])),
                           np.concatenate(ys))  # fmt: skip
    m, P, clipped = fuse_flights([p[0] for p in posts], [p[1] for p in posts], m0, P0)
    np.testing.assert_allclose(m, m_ref, rtol=0, atol=1e-10)
    np.testing.assert_allclose(P, P_ref, rtol=1e-7, atol=1e-14)
    assert np.all(clipped < 1e-6 * np.trace(np.linalg.inv(P0)))


def test_a_flight_without_information_adds_none() -> None:
    """A flight whose posterior is its prior, or wider (a re-opened covariance), changes nothing."""
    P0 = np.diag([0.1, 0.1, 0.07]) ** 2
    good = (np.array([0.02, 0.0, -0.03]), np.diag([0.004, 0.1, 0.006]) ** 2)
    m1, P1, _ = fuse_flights([good[0]], [good[1]], np.zeros(3), P0)
    np.testing.assert_allclose(m1, good[0], atol=1e-14)
    np.testing.assert_allclose(P1, good[1], rtol=1e-12)
    wider = (np.array([0.5, -0.3, 0.2]), np.diag([0.2, 0.1, 0.07]) ** 2)
    m2, P2, clipped = fuse_flights([good[0], wider[0], np.zeros(3)], [good[1], wider[1], P0], np.zeros(3), P0)
    np.testing.assert_allclose(m2, m1, atol=1e-12)
    np.testing.assert_allclose(P2, P1, rtol=1e-10)
    assert clipped[1] > 0 and clipped[0] == 0 and clipped[2] == 0


def test_fused_errors_are_chi_square_distributed(rng: np.random.Generator) -> None:
    """Honesty of the algebra: over many draws of a shared error and independent flights, the
    fused error's normalised square has the chi-square mean (3 dof), and four flights of one
    kind bring each 1-sigma down by the information they add (prior counted once)."""
    P0 = np.diag([0.05, 0.05, 0.05]) ** 2
    sig = np.array([0.01, 0.03, 0.02])
    z2 = []
    for _ in range(400):
        k = np.sqrt(np.diag(P0)) * rng.standard_normal(3)
        means, covs = [], []
        for _f in range(4):
            y = k + sig * rng.standard_normal(3)  # a flight's direct measurement of k
            m, P = _kalman(np.zeros(3), P0, np.eye(3), np.diag(sig**2), y)
            means.append(m)
            covs.append(P)
        m, P, _ = fuse_flights(means, covs, np.zeros(3), P0)
        e = m - k
        z2.append(e @ np.linalg.solve(P, e))
    assert 2.6 < np.mean(z2) < 3.4  # chi-square(3) mean over 400 draws: 3 +- 0.12
    expected = 1.0 / np.sqrt(1.0 / np.diag(P0) + 4.0 / sig**2)
    np.testing.assert_allclose(np.sqrt(np.diag(P)), expected, rtol=1e-10)


def test_combine_turns_the_fused_error_into_factors_and_their_covariance(x15: Any) -> None:
    """Two flights of the lift (sigma 1 %, 2 %) and drag; the side force never learnt."""
    veh = x15
    cfg = calibration_config(FilterConfig(), veh)
    prior = np.asarray(cfg.sigma_aero_scale)
    a = FlightCorrection("a", np.array([0.03, 0.0, -0.05]), np.array([0.005, prior[1], 0.01]), "fuse", 10)
    b = FlightCorrection("b", np.array([0.02, 0.0, -0.04]), np.array([0.005, prior[1], 0.02]), "off", 10)
    new, cal = combine([a, b], veh, cfg)
    info_lift = 1 / prior[2] ** 2 + (1 / 0.01**2 - 1 / prior[2] ** 2) + (1 / 0.02**2 - 1 / prior[2] ** 2)
    k_lift = (-0.05 / 0.01**2 - 0.04 / 0.02**2) / info_lift
    assert cal.scale[2] == pytest.approx(1 + k_lift, rel=1e-12)
    assert cal.sigma[2] == pytest.approx(info_lift**-0.5 / (1 + k_lift), rel=1e-12)
    assert cal.scale[1] == pytest.approx(1.0, abs=1e-15)
    assert cal.sigma[1] == pytest.approx(prior[1], rel=1e-12)
    assert set(cal.consistency) == {"drag", "lift"}  # the side force was learnt by neither flight
    chi2_lift = ((-0.05 - k_lift) / 0.01) ** 2 + ((-0.04 - k_lift) / 0.02) ** 2
    assert cal.consistency["lift"]["chi2"] == pytest.approx(chi2_lift, rel=1e-9)
    assert cal.consistency["lift"]["scale_factor"] == 1.0  # chi2 < dof: the 1-sigma is not scaled
    # the drags disagree (0.03, 0.02 with 0.005 each): chi2 = 2 on 1 dof, the fused 1-sigma times sqrt(2)
    info_drag = 1 / prior[0] ** 2 + 2 * (1 / 0.005**2 - 1 / prior[0] ** 2)
    k_drag = 0.05 / 0.005**2 / info_drag
    chi2_drag = ((0.03 - k_drag) ** 2 + (0.02 - k_drag) ** 2) / 0.005**2
    assert cal.consistency["drag"]["chi2"] == pytest.approx(chi2_drag, rel=1e-9)
    assert cal.sigma[0] == pytest.approx(np.sqrt(chi2_drag) * info_drag**-0.5 / (1 + k_drag), rel=1e-9)
    _, unscaled = combine([a, b], veh, cfg, scale_factor=False)
    assert unscaled.sigma[0] == pytest.approx(info_drag**-0.5 / (1 + k_drag), rel=1e-9)
    assert consistency([a], np.zeros(3), prior) == {}
    assert new.calibration is cal and veh.calibration is None


# ----------------------------------------------------------------------------- the calibrated ADB


def _states(rng: np.random.Generator, n: int = 50) -> AeroState:
    return AeroState(
        alpha=rng.uniform(-0.05, 0.25, n), beta=rng.uniform(-0.03, 0.03, n), mach=rng.uniform(0.3, 2.5, n),
        tas=rng.uniform(100, 700, n), altitude=rng.uniform(3000, 20000, n), p=rng.uniform(-0.2, 0.2, n),
        q=rng.uniform(-0.2, 0.2, n), r=rng.uniform(-0.2, 0.2, n),
        controls={"delta_elevator": rng.uniform(-0.1, 0.1, n)},
    )  # fmt: skip


def _calibration(scale: tuple[float, float, float] = (1.04, 0.97, 0.92)) -> AdbCalibration:
    cov = np.array([[0.004**2, 0.0, 1e-6], [0.0, 0.1**2, 0.0], [1e-6, 0.0, 0.006**2]])
    return AdbCalibration(np.array(scale), cov, [{"flight": "f.nc"}], "test")


def test_calibrated_adb_scales_the_coefficients_and_round_trips(
    tmp_path: Path, rng: np.random.Generator, x15: Any
) -> None:
    """Lift and side force times their factors; the drag times its factor with the induced
    drag of the corrected lift (X15: C_Di proportional to C_L^2, as JSBSim's aero/cl-squared);
    the same after writing and reading the file, and in the filter's compiled program."""
    from vairdata.estimation.aero_program import compile_vehicle
    from vairdata.estimation.aero_program import force_coefficients as compiled

    src = x15
    cal = _calibration()
    s_d, s_y, s_l = cal.scale
    path = write_adb(apply_scale_factors(src, cal), tmp_path / "cal.nc")
    veh = load_vehicle(str(path))
    st = _states(rng)
    ref = src.force_coefficients(st, "table")
    out = veh.force_coefficients(st, "table")
    assert ref.c_induced is not None
    np.testing.assert_allclose(out.c_native[:, 2], s_l * ref.c_native[:, 2], rtol=1e-12)
    np.testing.assert_allclose(out.c_native[:, 1], s_y * ref.c_native[:, 1], rtol=1e-12, atol=1e-15)
    drag = s_d * (ref.c_native[:, 0] + (s_l**2 - 1.0) * ref.c_induced)
    np.testing.assert_allclose(out.c_native[:, 0], drag, rtol=1e-10)
    np.testing.assert_allclose(veh.calibration.scale, cal.scale, rtol=0)
    np.testing.assert_allclose(veh.calibration.covariance, cal.covariance, rtol=0)
    assert veh.calibration.flights == [{"flight": "f.nc"}]
    prog = compile_vehicle(veh, "table")
    for i in range(5):
        row = [st.alpha[i], st.beta[i], st.mach[i], st.tas[i], st.altitude[i], st.p[i], st.q[i], st.r[i],
               np.array([st.controls["delta_elevator"][i]])]  # fmt: skip
        np.testing.assert_allclose(compiled(prog, *row)[0], out.c_body[i], rtol=1e-9, atol=1e-12)
    # a reader that ignores the calibration still evaluates the corrected coefficients
    ds = to_dataset(veh).drop_vars(["calibration_scale", "calibration_covariance"])
    plain = from_dataset(ds)
    assert plain.calibration is None
    np.testing.assert_allclose(plain.force_coefficients(st, "table").c_body, out.c_body, rtol=1e-12)


def test_calibrated_adb_sets_the_filter_prior(x15: Any) -> None:
    veh = apply_scale_factors(x15, _calibration())
    cfg = FilterConfig().with_adb_prior(veh)
    np.testing.assert_allclose(cfg.sigma_aero_scale, [0.004, 0.1, 0.006], rtol=1e-12)
    assert FilterConfig().with_adb_prior(x15) == FilterConfig()
    # a calibration run starts from that prior, unless the settings name their own
    assert calibration_config(FilterConfig(), veh).sigma_aero_scale == cfg.sigma_aero_scale
    own = FilterConfig(sigma_aero_scale=(0.2, 0.2, 0.2))
    assert calibration_config(own, veh, {"sigma_aero_scale"}).sigma_aero_scale == (0.2, 0.2, 0.2)


def test_a_monte_carlo_run_takes_the_calibrated_prior(x15: Any) -> None:
    """A campaign's filter, like `vairdata estimate`, starts from a calibrated ADB's
    covariance unless its settings name their own sigma_aero_scale."""
    from vairdata.montecarlo.runner import filter_config

    veh = apply_scale_factors(x15, _calibration())
    assert filter_config({}, veh).sigma_aero_scale == FilterConfig().with_adb_prior(veh).sigma_aero_scale
    assert filter_config({}, x15) == FilterConfig()
    own = {"config": {"sigma_aero_scale": [0.2, 0.2, 0.2]}}
    assert filter_config(own, veh).sigma_aero_scale == (0.2, 0.2, 0.2)
    assert filter_config({"config": {"sigma_v_meas": 0.2}}, veh).sigma_v_meas == 0.2


def test_recalibration_replaces_the_factors(rng: np.random.Generator, x15: Any) -> None:
    src = x15
    once = apply_scale_factors(src, _calibration((1.1, 1.0, 1.2)))
    twice = apply_scale_factors(once, _calibration((1.0, 1.0, 0.9)))
    st = _states(rng)
    lift = twice.force_coefficients(st, "table").c_native[:, 2]
    np.testing.assert_allclose(lift, 0.9 * src.force_coefficients(st, "table").c_native[:, 2], rtol=1e-12)


def test_bad_calibration_in_a_file_names_the_field(tmp_path: Path, x15: Any) -> None:
    ds = to_dataset(apply_scale_factors(x15, _calibration()))
    bad = ds.copy()
    bad["calibration_covariance"] = bad["calibration_covariance"] * np.array([1.0, -1.0, 1.0])
    with pytest.raises(InputError, match="calibration_covariance"):
        from_dataset(bad, "x.nc")
    bad = ds.copy()
    bad["calibration_scale"] = xr.DataArray([1.0, 1.0, 1.5], dims=("calibration_axis",))
    with pytest.raises(InputError, match=r"calibration_scale.*does not hold"):
        from_dataset(bad, "x.nc")
    with pytest.raises(InputError, match="calibration_covariance"):
        from_dataset(ds.drop_vars("calibration_covariance"), "x.nc")
    bad = ds.copy()
    bad.attrs["calibration_flights"] = "{not json"
    with pytest.raises(InputError, match="calibration_flights"):
        from_dataset(bad, "x.nc")
    path = tmp_path / "nan.nc"
    bad = ds.copy()
    bad["calibration_scale"] = xr.DataArray([np.nan, 1.0, 1.0], dims=("calibration_axis",))
    bad.to_netcdf(path)
    with pytest.raises(InputError, match="calibration_scale"):
        read_adb(path)


def test_a_body_axis_adb_is_refused() -> None:
    from tests.synthetic import toy_vehicle

    with pytest.raises(InputError, match="force_frame"):
        apply_scale_factors(toy_vehicle(), _calibration())


# ----------------------------------------------------------------------------- command line: bad input


def _one_line_exit_2(capsys: pytest.CaptureFixture[str], args: list[str], *words: str) -> None:
    rc = cli(args)
    err = capsys.readouterr().err.strip()
    assert rc == 2, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    for w in words:
        assert w in err, err


def test_cli_bad_input_one_line_exit_2_nothing_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], x15: Any
) -> None:
    out = tmp_path / "cal.nc"
    flight = tmp_path / "flight.nc"
    xr.Dataset({"v_n": ("time", np.zeros(3))}, coords={"time": [0.0, 0.1, 0.2]}).to_netcdf(flight)
    base = ["adb", "calibrate", "--vehicle", "X15", "--out", str(out)]
    _one_line_exit_2(capsys, [*base, str(flight), str(flight), "--forecast", "a", "--forecast", "b",
                              "--forecast", "c"], "--forecast")  # fmt: skip
    _one_line_exit_2(capsys, [*base, str(tmp_path / "missing.nc"), "--forecast", "none"], "missing.nc")
    _one_line_exit_2(capsys, [*base, str(flight), "--forecast", "none"], "flight.nc", "'")  # fields missing
    cfg = tmp_path / "bad.toml"
    cfg.write_text("no_such_setting = 1\n")
    _one_line_exit_2(capsys, [*base, str(flight), "--forecast", "none", "--config", str(cfg)],
                     "bad.toml", "no_such_setting")  # fmt: skip
    _one_line_exit_2(capsys, [*base, str(flight), "--forecast", "none", "--vane-arm", "nan"], "--vane-arm")
    assert not out.exists()
    before = flight.read_bytes()
    _one_line_exit_2(capsys, ["adb", "calibrate", str(flight), "--forecast", "none", "--vehicle", "X15",
                              "--out", str(flight), "--force"], "--out", "never overwritten")  # fmt: skip
    assert flight.read_bytes() == before
    adb = tmp_path / "adb.nc"
    bad = to_dataset(apply_scale_factors(x15, _calibration()))
    bad["calibration_covariance"] = bad["calibration_covariance"] * -1.0
    bad.to_netcdf(adb)
    _one_line_exit_2(capsys, ["adb", "calibrate", str(flight), "--forecast", "none", "--vehicle", str(adb),
                              "--out", str(out)], "adb.nc", "calibration_covariance")  # fmt: skip
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["adb.nc", "bad.toml", "flight.nc"]


# ----------------------------------------------------------------------------- end to end (slow)


@pytest.mark.slow
def test_calibrate_then_estimate_with_the_calibrated_adb(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Simulate a dtft1 flight, calibrate from it with its ADS, then ``vairdata estimate
    --vehicle cal.nc`` starts from the calibrated prior (the consider lift's 1-sigma)."""
    assert cli(["simulate", "--scenario", "dtft1", "--seed", "2", "--out", str(tmp_path / "run")]) == 0
    run = tmp_path / "run"
    cal = tmp_path / "cal.nc"
    args = ["adb", "calibrate", str(run / "flight.nc"), "--forecast", str(run / "forecast.grib2"),
            "--vehicle", "X15", "--vane-arm", "8", "--out", str(cal), "--json"]  # fmt: skip
    capsys.readouterr()
    assert cli(args) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["flights"][0]["air_data"] == "fuse"
    veh = read_adb(cal)
    np.testing.assert_allclose(veh.calibration.scale, result["scale"], rtol=1e-12)
    # the simulated X15 has the source ADB: the corrections are small and within 3 sigma
    err = np.asarray(result["scale"]) - 1.0
    assert np.all(np.abs(err) <= 3 * np.asarray(result["sigma"]))
    assert result["sigma"][2] < 0.02 and result["sigma"][0] < 0.02
    est_path = tmp_path / "est.nc"
    assert cli(["estimate", str(run / "flight.nc"), "--forecast", str(run / "forecast.grib2"), "--vehicle",
                str(cal), "--out", str(est_path)]) == 0  # fmt: skip
    est = xr.load_dataset(est_path)
    assert float(est["state_k_z_std"].values[0]) == pytest.approx(result["sigma"][2], rel=0.02)
    # the Python API takes the same default prior from the calibrated vehicle
    from vairdata.estimation import estimate
    from vairdata.io.flight_log import read_flight_log
    from vairdata.io.forecast import open_forecast

    log = read_flight_log(run / "flight.nc").isel(time=slice(0, 400))
    est_api = estimate(log, open_forecast(run / "forecast.grib2"), veh, "ekf")
    assert float(est_api["state_k_z_std"].values[0]) == pytest.approx(result["sigma"][2], rel=0.02)
