"""Sensor models: pitot-static formulas, vane dynamics, INS error, bias statistics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vairdata.simulation.scenario import load_scenario
from vairdata.simulation.sensors import (
    impact_pressure_ratio,
    mach_from_impact_ratio,
    measure,
    vane_response,
)


def test_impact_pressure_published_values() -> None:
    # Isentropic (1 + 0.2 M^2)^3.5 - 1 and the Rayleigh pitot formula (NACA 1135):
    # p_t2 / p = 1.8929 at M = 1 (both branches), 5.6404 at M = 2.
    assert float(impact_pressure_ratio(np.array(0.5))) == pytest.approx(1.05**3.5 - 1.0)
    assert float(impact_pressure_ratio(np.array(1.0))) == pytest.approx(0.8929, abs=1e-4)
    assert float(impact_pressure_ratio(np.array(1.0 + 1e-9))) == pytest.approx(0.8929, abs=1e-4)
    assert float(impact_pressure_ratio(np.array(2.0))) == pytest.approx(4.6404, abs=2e-4)
    m = np.linspace(0.05, 3.0, 200)
    np.testing.assert_allclose(mach_from_impact_ratio(impact_pressure_ratio(m)), m, atol=2e-4)


def test_vane_is_a_lightly_damped_second_order_system() -> None:
    dt, n = 0.01, 2000
    omega = np.full(n, 2.0 * math.pi * 1.0)
    zeta = 0.1
    x = vane_response(np.zeros(n), omega, zeta, x0=0.2, limit=1.0, dt=dt)
    t = np.arange(n) * dt
    wd = omega[0] * math.sqrt(1 - zeta**2)
    # Free response from x0 with zero rate (analytic).
    ref = (
        0.2 * np.exp(-zeta * omega[0] * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t))
    )
    np.testing.assert_allclose(x, ref, atol=5e-3)
    # Steady input: settles on it.
    y = vane_response(np.full(n, 0.05), omega, 0.7, x0=0.0, limit=1.0, dt=dt)
    assert y[-1] == pytest.approx(0.05, abs=1e-6)
    # Stops hold it.
    z = vane_response(np.full(n, 2.0), omega, 0.1, x0=0.0, limit=0.5, dt=dt)
    assert z.max() <= 0.5 + 1e-12


def _truth(n: int) -> dict[str, np.ndarray]:
    t = np.arange(n) * 0.01
    mach = np.linspace(0.1, 1.2, n)
    tas = mach * 300.0
    alpha = np.full(n, 0.05)
    return {
        "t": t,
        "lat": np.full(n, 40.0),
        "lon": np.full(n, 10.0),
        "alt": np.linspace(20000.0, 15000.0, n),
        "v_n": np.zeros(n),
        "v_e": tas,
        "v_d": np.zeros(n),
        "roll": np.zeros(n),
        "pitch": np.full(n, -0.3),
        "yaw": np.full(n, 1.0),
        "p": np.zeros(n),
        "q": np.zeros(n),
        "r": np.zeros(n),
        "f_x": np.full(n, -2.0),
        "f_y": np.zeros(n),
        "f_z": np.full(n, -9.0),
        "mass": np.full(n, 6600.0),
        "delta_elevator": np.zeros(n),
        "u_air": tas * np.cos(alpha),
        "v_air": np.zeros(n),
        "w_air": tas * np.sin(alpha),
        "qbar": 0.7 * 5000.0 * mach**2,
        "mach": mach,
        "pressure": np.full(n, 5000.0),
        "temperature": np.full(n, 216.65),
    }


def test_perfect_sensors_return_the_truth() -> None:
    sensors = load_scenario("dtft1").to_dict()["sensors"]
    for group in sensors.values():
        for key in list(group):
            if "sigma" in key:
                group[key] = 0.0
    sensors["mach_probe"].update(transonic_static_error=0.0, lag_s=0.0, min_qc_pa=0.0, qc_noise_pa=0.0)
    sensors["vanes"].update(initial_alpha_deg=math.degrees(0.05), initial_beta_deg=0.0, arm_m=0.0)
    truth = _truth(1500)
    out, realised = measure(truth, sensors, 0.01, np.random.default_rng(0))
    for name in ("v_n", "v_e", "v_d", "f_x", "f_z", "roll", "pitch", "p", "alt", "delta_elevator"):
        np.testing.assert_allclose(out[name], truth[name], atol=1e-9, err_msg=name)
    np.testing.assert_allclose(out["alpha_meas"], 0.05, atol=1e-6)
    np.testing.assert_allclose(out["mach_meas"], truth["mach"], atol=2e-4)
    assert realised["accelerometer_bias_m_s2"].tolist() == [0.0, 0.0, 0.0]


def test_biases_have_the_configured_spread_and_ins_drifts() -> None:
    sensors = load_scenario("dtft1").to_dict()["sensors"]
    truth = _truth(1000)
    biases = []
    drift = []
    for seed in range(60):
        out, realised = measure(truth, sensors, 0.01, np.random.default_rng(seed))
        biases.append(realised["accelerometer_bias_m_s2"])
        drift.append(out["v_e"][-1] - truth["v_e"][-1])
    assert np.std(biases) == pytest.approx(sensors["accelerometer"]["bias_sigma_m_s2"], rel=0.3)
    # 10 s of integrated accelerometer and attitude errors: a drift of a few cm/s to dm/s.
    assert 0.01 < np.std(drift) < 1.0


def test_mach_probe_is_worse_outside_its_calibrated_range() -> None:
    sensors = load_scenario("dtft1").to_dict()["sensors"]
    truth = _truth(3000)
    errors = []
    for seed in range(6):
        out, _ = measure(truth, sensors, 0.01, np.random.default_rng(seed))
        errors.append(out["mach_meas"] - truth["mach"])
    err = np.abs(np.array(errors))
    mach = truth["mach"]
    inside = (mach > 0.3) & (mach < 0.85)
    transonic = (mach > 0.95) & (mach < 1.1)
    assert np.quantile(err[:, inside], 0.99) < 0.015
    assert err[:, transonic].mean() > 3 * err[:, inside].mean()
