"""Filter mechanics on a synthetic drop with a toy aero model (no JSBSim, no forecast files)."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from synthetic import SyntheticForecast, ToyAero, forecast_wind, simulate_drop, toy_vehicle
from vairdata.errors import InputError
from vairdata.estimation import FilterConfig, estimate, evaluate
from vairdata.estimation import state as st
from vairdata.estimation.airdata import total_pressure
from vairdata.estimation.inputs import prepare_inputs
from vairdata.estimation.layout import Q_GATE_F, new_memory, new_work, settings_from_config
from vairdata.estimation.run import CompiledModel, input_matrix, prior, run_filter
from vairdata.estimation.smoother import rts_smooth
from vairdata.frames import C_body_from_ned, air_data_from_tas_body

BASE = {"coriolis": False, "turbulence_sigma": 1.0, "sigma_v_meas": 0.05, "sigma_f_meas": 0.03}
TOY = toy_vehicle()
"""The toy aerodynamics of the drop (:class:`synthetic.ToyAero`) as the filter's vehicle."""


@pytest.fixture(scope="module")
def drop() -> tuple[xr.Dataset, xr.Dataset]:
    return simulate_drop(ToyAero(), np.random.default_rng(7), duration=25.0)


@pytest.fixture(scope="module")
def drop_aero_error() -> tuple[xr.Dataset, xr.Dataset]:
    return simulate_drop(ToyAero(scales=(1.08, 0.92, 0.93)), np.random.default_rng(8), duration=25.0)


def test_ten_state_filter_is_consistent_with_exact_model(drop: tuple[xr.Dataset, xr.Dataset]) -> None:
    flight, truth = drop
    # No low-pass of the Jacobian terms: the default's lag the fast acceleration of this
    # 25 s toy drop (Mach 81 % inside 2 sigma, docs/estimation.md).
    cfg = FilterConfig(aero_error=False, f_model_rel=0.0, jacobian_lowpass_s=0.0, **BASE)
    est = estimate(flight, SyntheticForecast(), TOY, "ekf", cfg)
    res = evaluate(est, truth, t_start=8.0)
    for q in ("alpha", "beta", "mach", "tas"):
        assert res[q]["within_2sigma"] >= 0.85, (q, res[q])
        assert res[q]["rms"] >= 0.5 * res[q]["sigma_rms"] * 0.5, (q, res[q])  # not wildly inflated
    assert res["alpha"]["rms"] < np.radians(0.1)
    # NIS of each 3-dof group averages about 3 on a consistent filter.
    assert 2.0 < float(np.nanmean(est["nis_force"].values)) < 4.0
    assert 1.5 < float(np.nanmean(est["nis_velocity"].values)) < 4.0


def test_consider_aero_states_keep_bounds_honest(drop_aero_error: tuple[xr.Dataset, xr.Dataset]) -> None:
    flight, truth = drop_aero_error
    fc = SyntheticForecast()
    honest = evaluate(estimate(flight, fc, TOY, "ekf", FilterConfig(**BASE)), truth, 8.0)
    naive = evaluate(
        estimate(flight, SyntheticForecast(), TOY, "ekf", FilterConfig(aero_error=False, **BASE)),
        truth,
        8.0,
    )
    for q in ("alpha", "mach", "tas"):
        assert honest[q]["within_2sigma"] >= 0.85, (q, honest[q])
    # Without the aero-error states the same filter is overconfident on this flight.
    assert naive["alpha"]["within_2sigma"] < honest["alpha"]["within_2sigma"]


@pytest.mark.parametrize(
    "mode", ["estimate,consider,consider", "consider", "estimate", "estimate,consider,partial"]
)
def test_covariance_stays_symmetric_positive_definite(drop: tuple[xr.Dataset, xr.Dataset], mode: str) -> None:
    flight, _ = drop
    cfg = FilterConfig(**BASE, aero_error_mode=mode)
    inp = prepare_inputs(flight, SyntheticForecast(), TOY, cfg)
    model = CompiledModel(TOY, cfg, inp.wind_sigma, inp.wind_scale_m)
    run = run_filter(
        model, inp.time, input_matrix(inp, model.control_names), inp.v_meas, inp.f_meas, keep=True
    )
    np.testing.assert_array_equal(run.P, np.swapaxes(run.P, 1, 2))
    assert np.all(np.linalg.eigvalsh(run.P[::50]) > 0)
    if "consider" in mode and mode != "consider":
        # An RTS pass over a filter with some consider states is not guaranteed PD (the
        # ``smoother`` method does not use one: docs/estimation.md); the all-consider and
        # all-estimate cases below are.
        return
    consider_rows = np.array([st.K_X + i for i, c in enumerate(cfg.aero_consider_axes) if c], dtype=np.intp)
    _, Ps = rts_smooth(run, consider_rows)
    assert np.all(np.linalg.eigvalsh(Ps[::50]) > 0)
    # The smoother never knows less than the filter.
    assert np.all(np.trace(Ps, axis1=1, axis2=2) <= np.trace(run.P, axis1=1, axis2=2) * (1 + 1e-3))


def test_partial_update_covariance_is_that_of_its_estimation_error() -> None:
    """Joseph form of the partial-update gain against the Monte Carlo error covariance.

    For a prior error ``e ~ N(0, P)`` and a measurement ``y = H e + v``, the update with
    the gain rows of ``k_x, k_y, k_z`` scaled by (1, 0, 0.3) (estimate, consider, partial)
    leaves the error ``(I - K H) e - K v``; its sample covariance over 200,000 draws must
    be the filter's ``P``, and the consider row must not move.
    """
    from vairdata.estimation.update import apply_group

    rng = np.random.default_rng(11)
    cfg = FilterConfig(
        aero_error_mode="estimate,consider,partial", aero_partial_weight=(0.3, 0.2, 0.3), gate_probability=0.0
    )
    settings = settings_from_config(cfg, np.array([2.5, 2.5]), np.array([3000.0, 3000.0]))
    n = st.StateLayout(True).n
    mem, wk = new_memory(n), new_work(n)
    A = rng.standard_normal((n, n))
    P = A @ A.T / n + 0.1 * np.eye(n)
    H = rng.standard_normal((3, n))
    R = np.diag([0.2, 0.3, 0.5])
    draws = 200_000
    e = rng.multivariate_normal(np.zeros(n), P, draws)
    v = rng.multivariate_normal(np.zeros(3), R, draws)
    y = e @ H.T + v
    S_inv = np.linalg.inv(H @ P @ H.T + R)
    K = np.empty((n, 3))  # the compiled update's gain, column by column from unit innovations
    for j in range(3):
        P_post, x = P.copy(), np.zeros(n)
        wk.Hm[:] = H
        wk.R[:] = R
        wk.y[:] = np.eye(3)[j]
        assert apply_group(1, 3, 0.01, x, P_post, settings, mem, wk) == (True, 0)
        K[:, j] = x
    e_post = e - y @ K.T
    sample = np.cov(e_post.T)
    scale = np.sqrt(np.outer(np.diag(P_post), np.diag(P_post)))
    assert np.max(np.abs(sample - P_post) / scale) < 0.015
    K_opt = P @ H.T @ S_inv
    np.testing.assert_allclose(K[n - 3 :], K_opt[n - 3 :] * np.array([[1.0], [0.0], [0.3]]), atol=1e-12)
    # the optimal-gain form P - K H P is not the covariance of this gain
    assert np.max(np.abs((P - K_opt @ H @ P) - sample) / scale) > 0.05


def test_smoother_improves_on_filter(drop: tuple[xr.Dataset, xr.Dataset]) -> None:
    flight, truth = drop
    fc = SyntheticForecast()
    cfg = FilterConfig(**BASE)
    ekf = evaluate(estimate(flight, fc, TOY, "ekf", cfg), truth, 8.0)
    rts = evaluate(estimate(flight, fc, TOY, "smoother", cfg), truth, 8.0)
    assert rts["beta"]["rms"] <= ekf["beta"]["rms"] * 1.05
    assert rts["alpha"]["within_2sigma"] >= 0.85 and rts["beta"]["within_2sigma"] >= 0.85
    # Without consider states the plain RTS smoother knows more than its filter.
    cfg = FilterConfig(aero_error=False, **BASE)
    ekf = evaluate(estimate(flight, fc, TOY, "ekf", cfg), truth, 8.0)
    rts = evaluate(estimate(flight, fc, TOY, "smoother", cfg), truth, 8.0)
    assert rts["alpha"]["sigma_rms"] < ekf["alpha"]["sigma_rms"]
    assert rts["alpha"]["rms"] <= ekf["alpha"]["rms"] * 1.05


def test_smoother_with_partial_update_states(drop_aero_error: tuple[xr.Dataset, xr.Dataset]) -> None:
    """Partial axes are smoothed like consider axes: bounds kept, no worse than the filter."""
    flight, truth = drop_aero_error
    cfg = FilterConfig(
        **BASE, aero_error_mode="estimate,consider,partial", aero_partial_weight=(0.1, 0.1, 0.2)
    )
    ekf = evaluate(estimate(flight, SyntheticForecast(), TOY, "ekf", cfg), truth, 8.0)
    rts = evaluate(estimate(flight, SyntheticForecast(), TOY, "smoother", cfg), truth, 8.0)
    for q in ("alpha", "beta", "mach"):
        assert ekf[q]["within_2sigma"] >= 0.85 and rts[q]["within_2sigma"] >= 0.85, (q, ekf[q], rts[q])
    assert rts["beta"]["rms"] <= ekf["beta"]["rms"] * 1.05
    # The lift fully estimated is confidently wrong on this drop (docs/estimation.md,
    # "Which k are estimated"): the same check fails.
    full = evaluate(
        estimate(flight, SyntheticForecast(), TOY, "smoother", cfg.replace(aero_error_mode="estimate")),
        truth, 8.0,
    )  # fmt: skip
    assert full["alpha"]["within_2sigma"] < 0.85


def test_nis_gate_flags_exactly_the_spikes(drop: tuple[xr.Dataset, xr.Dataset]) -> None:
    flight, _ = drop
    spiked = flight.copy(deep=True)
    idx = [900, 1500, 2100]
    fz = spiked["f_z"].values.copy()
    fz[idx] += 30.0
    spiked["f_z"] = ("time", fz, {"units": "m/s^2"})
    est = estimate(spiked, SyntheticForecast(), TOY, "ekf", FilterConfig(**BASE))
    flagged = np.flatnonzero(est["quality"].values & Q_GATE_F)
    np.testing.assert_array_equal(flagged, idx)
    assert np.all(np.isfinite(est["alpha"].values))


def test_basic_and_zero_wind_are_the_algebraic_compositions(drop: tuple[xr.Dataset, xr.Dataset]) -> None:
    flight, _ = drop
    fc = SyntheticForecast()
    C = C_body_from_ned(flight["roll"].values, flight["pitch"].values, flight["yaw"].values)
    v = np.stack([flight["v_n"].values, flight["v_e"].values, flight["v_d"].values], axis=1)
    wn, we = forecast_wind(flight["alt"].values)
    T = fc.sample(None, flight["lat"].values, flight["lon"].values, flight["alt"].values).temperature
    for method, w in (("zero-wind", (0 * wn, 0 * we)), ("basic", (wn, we))):
        tas_ned = v - np.stack([w[0], w[1], 0 * wn], axis=1)
        tas, alpha, beta, mach = air_data_from_tas_body(np.einsum("kij,kj->ki", C, tas_ned), T)
        est = estimate(flight, fc, TOY, method, FilterConfig(**BASE))
        assert est.attrs["method"] == method
        np.testing.assert_allclose(est["alpha"].values, alpha, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(est["beta"].values, beta, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(est["mach"].values, mach, rtol=1e-12)
        np.testing.assert_allclose(est["tas"].values, tas, rtol=1e-12)


def test_output_has_the_contract_variables(drop: tuple[xr.Dataset, xr.Dataset]) -> None:
    flight, _ = drop
    est = estimate(flight, SyntheticForecast(), TOY, "ekf", FilterConfig(**BASE))
    for name in ("alpha", "beta", "mach", "tas", "wind_n", "wind_e"):
        assert name in est and f"{name}_std" in est
        assert np.all(np.isfinite(est[f"{name}_std"].values)) and np.all(est[f"{name}_std"].values > 0)
    for name in ("temperature", "pressure", "total_pressure", "qbar", "pressure_altitude", "quality"):
        assert name in est
    assert est["alpha"].attrs["units"] == "rad"
    np.testing.assert_allclose(est["qbar"].values, 0.7 * est["pressure"].values * est["mach"].values ** 2)


def test_total_pressure_isentropic_and_rayleigh_pitot() -> None:
    p = np.array([1e4, 1e4, 1e4, 1e4])
    M = np.array([0.5, 1.0 - 1e-12, 1.0, 2.0])
    p0 = total_pressure(p, M)
    assert p0[0] == pytest.approx(1e4 * (1 + 0.2 * 0.25) ** 3.5)
    assert p0[1] == pytest.approx(p0[2], rel=1e-9)  # continuous at Mach 1
    assert p0[3] / 1e4 == pytest.approx(5.6404, rel=1e-4)  # NACA 1135 normal-shock tables, M = 2


def test_evaluate_counts_and_rms() -> None:
    t = np.arange(0.0, 30.0, 0.5)
    truth = xr.Dataset(
        {q: ("time", np.zeros_like(t)) for q in ("alpha", "beta", "mach", "tas")}, coords={"time": t}
    )
    err = np.where(np.arange(t.size) % 2 == 0, 1.0, -3.0)
    est = xr.Dataset({q: ("time", err) for q in ("alpha", "beta", "mach", "tas")}, coords={"time": t})
    for q in ("alpha", "beta", "mach", "tas"):
        est[f"{q}_std"] = ("time", np.full_like(t, 1.0))
    res = evaluate(est, truth, t_start=15.0)
    assert res["tas"]["n"] == 30
    assert res["tas"]["rms"] == pytest.approx(np.sqrt(5.0))
    assert res["tas"]["max"] == 3.0
    assert res["tas"]["within_2sigma"] == pytest.approx(0.5)


def test_config_from_toml(tmp_path) -> None:  # type: ignore[no-untyped-def]
    good = tmp_path / "f.toml"
    good.write_text("[estimation]\naccel_noise_psd = 0.02\nsigma_aero_scale = [0.1, 0.2, 0.1]\n")
    cfg = FilterConfig.from_toml(good)
    assert cfg.accel_noise_psd == 0.02 and cfg.sigma_aero_scale == (0.1, 0.2, 0.1)
    bad = tmp_path / "bad.toml"
    bad.write_text("accel_noise = 1\n")
    with pytest.raises(InputError, match="accel_noise"):
        FilterConfig.from_toml(bad)
    neg = tmp_path / "neg.toml"
    neg.write_text("sigma_f_meas = -1\n")
    with pytest.raises(InputError, match="sigma_f_meas"):
        FilterConfig.from_toml(neg)


def test_aero_update_weights_and_their_bad_input() -> None:
    cfg = FilterConfig(aero_error_mode="partial,consider,estimate", aero_partial_weight=(0.2, 0.5, 0.5))
    assert cfg.aero_update_weights == (0.2, 0.0, 1.0)
    assert cfg.aero_consider_axes == (True, True, False)
    assert FilterConfig(aero_error_mode="partial").aero_update_weights == (0.1, 0.1, 0.1)
    with pytest.raises(InputError, match="aero_partial_weight"):
        FilterConfig(aero_error_mode="partial", aero_partial_weight=(1.0, 0.1, 0.1))
    with pytest.raises(InputError, match="aero_partial_weight"):
        FilterConfig(aero_partial_weight=(0.1, 0.1))  # type: ignore[arg-type]
    with pytest.raises(InputError, match="aero_error_mode"):
        FilterConfig(aero_error_mode="estimate,learn,consider")


def test_wind_error_inflation_scales_the_filters_gauss_markov_model(
    drop: tuple[xr.Dataset, xr.Dataset],
) -> None:
    """``wind_error_inflation``: the EKF's wind-error prior and its stationary variance under
    prediction (the exact Gauss-Markov transition of Eq. 1-3) are those of ``c sigma``; the
    compiled configuration carries the same; the basic VAD's bounds keep ``sigma``."""
    from vairdata.estimation.process import predict

    flight, _ = drop
    sigma = np.array([2.5, 2.0])
    inp = prepare_inputs(flight, SyntheticForecast(), TOY, FilterConfig(**BASE))
    for c in (1.0, 1.4):
        cfg = FilterConfig(**BASE, wind_error_inflation=c)
        model = CompiledModel(TOY, cfg, sigma, np.array([3000.0, 3000.0]))
        U = input_matrix(inp, model.control_names)
        x, P = prior(cfg, sigma, inp.v_meas[0], float(inp.turb_sigma[0]))
        d = [st.DELTA_E, st.DELTA_N]
        np.testing.assert_allclose(np.diag(P)[d], (c * sigma) ** 2, rtol=1e-12)
        mem, aw, wk = model.scratch()
        for k in range(600):  # predictions only, through 6 s of the descent
            predict(float(inp.time[k + 1] - inp.time[k]), U[k], x, P, model.settings, mem, model.prog, aw, wk)
        # cross-covariances of the prediction leave the wind-error block stationary
        np.testing.assert_allclose(np.diag(P)[d], (c * sigma) ** 2, rtol=1e-9)
        settings = model.settings
        np.testing.assert_allclose([settings.wind_sigma_e, settings.wind_sigma_n], c * sigma)
    basic = [
        estimate(flight, SyntheticForecast(), TOY, "basic", cfg_c)
        for cfg_c in (FilterConfig(**BASE, wind_error_inflation=c) for c in (1.0, 1.4))
    ]
    np.testing.assert_array_equal(basic[0]["alpha_std"].values, basic[1]["alpha_std"].values)
    with pytest.raises(InputError, match="wind_error_inflation"):
        FilterConfig(wind_error_inflation=0.0)


def test_wind_error_rms_growing_with_altitude_stays_the_gauss_markov_variance(
    drop: tuple[xr.Dataset, xr.Dataset],
) -> None:
    """Above a forecast's top the wind error's RMS grows with height (``wind_sigma_scale``
    ``s(alt)``, inputs ``U_WSCALE``/``U_WGROW``): the filter's wind error is then ``s z``
    with ``z`` a unit Gauss-Markov process, so, predicting only, its variance must follow
    ``(s sigma)^2`` along the descent exactly (here ``ln s`` linear in height, for which the
    growth step is exact), and the prior starts at it; the density error ``e_rho`` the same
    with its own 1-sigma (``U_RSIG``/``U_RGROW``)."""
    from vairdata.estimation.layout import U_ALT, U_RGROW, U_RSIG, U_VD, U_WGROW, U_WSCALE
    from vairdata.estimation.process import predict

    flight, _ = drop
    sigma = np.array([2.5, 2.0])
    cfg = FilterConfig(**BASE, density_error=True)
    inp = prepare_inputs(flight, SyntheticForecast(), TOY, cfg)
    model = CompiledModel(TOY, cfg, sigma, np.array([3000.0, 3000.0]))
    U = input_matrix(inp, model.control_names)
    np.testing.assert_array_equal(U[:, U_WSCALE], 1.0)  # within a forecast: the forecast's RMS
    np.testing.assert_array_equal(U[:, U_WGROW], 0.0)
    c = 2e-3  # 1/m: the RMS halves every 350 m of the descent
    n_steps = 600
    # the filter's own height along the prediction: h_{k+1} = h_k - v_down dt
    dh = -U[:n_steps, U_VD] * np.diff(inp.time[: n_steps + 1])
    h = U[0, U_ALT] + np.concatenate([[0.0], np.cumsum(dh)])
    s = np.exp(c * (h - h[0])) * 1.5
    U[: n_steps + 1, U_WSCALE], U[:, U_WGROW] = s, c
    np.testing.assert_array_equal(U[:, U_RSIG], cfg.density_sigma)  # the density error's, likewise
    U[: n_steps + 1, U_RSIG], U[:, U_RGROW] = 0.03 * s, c
    x, P = model.prior(inp.v_meas[0], U[0])
    d = [st.DELTA_E, st.DELTA_N]
    ir = model.n - 1
    np.testing.assert_allclose(np.diag(P)[d], (s[0] * sigma) ** 2, rtol=1e-12)
    np.testing.assert_allclose(P[ir, ir], (0.03 * s[0]) ** 2, rtol=1e-12)
    x[d] = (3.0, -2.0)
    mem, aw, wk = model.scratch()
    rate = np.abs(U[:n_steps, U_VD]) * np.diff(inp.time[: n_steps + 1])
    for k in range(n_steps):
        predict(float(inp.time[k + 1] - inp.time[k]), U[k], x, P, model.settings, mem, model.prog, aw, wk)
    assert s[-1] / s[0] < 0.6  # the test spans a real change (a descent: the RMS shrinks)
    np.testing.assert_allclose(np.diag(P)[d], (s[-1] * sigma) ** 2, rtol=1e-9)
    np.testing.assert_allclose(P[ir, ir], (0.03 * s[-1]) ** 2, rtol=1e-9)
    # the mean: the unit process decays, the RMS scales it (s_end / s_0 exp(-sum rate / H))
    np.testing.assert_allclose(x[d], np.array([3.0, -2.0]) * s[-1] / s[0] * np.exp(-rate.sum() / 3000.0),
                               rtol=1e-9)


def test_temperature_sigma_per_sample_reaches_the_mach_bound(
    drop: tuple[xr.Dataset, xr.Dataset], monkeypatch: pytest.MonkeyPatch
) -> None:
    """The static temperature's 1-sigma is an input per sample (``temperature_sigma``, grown
    above a forecast's top): Mach's bound is ``(sigma_M/M)^2 = (sigma_TAS/TAS)^2 +
    (sigma_T/2T)^2`` with it, on the EKF's and the basic VAD's outputs alike."""
    from vairdata.estimation import inputs as inputs_mod

    flight, _ = drop
    cfg = FilterConfig(**BASE)
    real = inputs_mod.atmosphere_sigmas
    grown = 1.0 + 9.0 * np.linspace(0.0, 1.0, flight.sizes["time"])

    def fake(*args: object, **kwargs: object) -> tuple[np.ndarray, ...]:
        scale, growth, t_sigma, rho_sigma, rho_growth = real(*args, **kwargs)  # type: ignore[arg-type]
        return scale, growth, t_sigma * grown, rho_sigma, rho_growth

    for method in ("ekf", "basic"):
        est = estimate(flight, SyntheticForecast(), TOY, method, cfg)
        with monkeypatch.context() as mp:
            mp.setattr(inputs_mod, "atmosphere_sigmas", fake)
            est_t = estimate(flight, SyntheticForecast(), TOY, method, cfg)
        np.testing.assert_allclose(est_t["temperature_std"].values, cfg.sigma_temperature * grown)
        m, T = est["mach"].values, est["temperature"].values
        rel_tas = est["tas_std"].values / est["tas"].values
        expect = m * np.sqrt(rel_tas**2 + (cfg.sigma_temperature * grown / (2 * T)) ** 2)
        np.testing.assert_allclose(est_t["mach_std"].values, expect, rtol=1e-9)
        np.testing.assert_array_equal(est_t["alpha_std"].values, est["alpha_std"].values)


def test_unknown_method_is_bad_input(drop: tuple[xr.Dataset, xr.Dataset]) -> None:
    with pytest.raises(InputError):
        estimate(drop[0], SyntheticForecast(), TOY, "kalman")
