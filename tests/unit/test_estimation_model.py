"""Jacobians, discretisation and kernels of the advanced-VAD model (independent references)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from oracle.model import (
    StepInput,
    dryden_discrete,
    dryden_stationary,
    force_linearisation,
    gauss_markov_transition,
    mean_flow,
    ned_acceleration,
    specific_force,
)
from synthetic import ToyAero
from vairdata.estimation import state as st
from vairdata.frames import C_body_from_ned


def _random_case(rng: np.random.Generator, n_aero: int) -> tuple[np.ndarray, StepInput]:
    n = st.N_CORE + n_aero
    x = np.zeros(n)
    x[st.VEL] = rng.normal([60.0, -40.0, 150.0], 30.0)
    x[st.WIND_ERR] = rng.normal(0.0, 2.5, 2)
    x[st.TURB] = rng.normal(0.0, 1.0, 5)
    if n_aero:
        x[st.AERO] = rng.normal(0.0, 0.08, 3)
    C_bn = C_body_from_ned(*rng.uniform([-0.6, -1.2, -3.0], [0.6, 0.2, 3.0]))
    u = StepInput(
        C_bn=C_bn, wind_n=float(rng.normal(5, 10)), wind_e=float(rng.normal(10, 10)), temperature=220.0,
        pressure=8000.0, g=9.78, altitude=15000.0, p=float(rng.normal(0, 0.2)), q=float(rng.normal(0, 0.2)),
        r=float(rng.normal(0, 0.2)), controls={"delta_elevator": float(rng.normal(0, 0.05))},
        s_over_m=3.6 / 1250.0, omega_c=rng.normal(0, 1e-4, 3), v_down_meas=150.0,
    )
    return x, u


def _central_jacobian(fun, x: np.ndarray, rel: float = 1e-6) -> np.ndarray:
    cols = []
    for j in range(x.size):
        h = rel * max(1.0, abs(x[j]))
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] -= h
        cols.append((fun(xp) - fun(xm)) / (2 * h))
    return np.stack(cols, axis=1)


@pytest.mark.parametrize(("n_aero", "form"), [(0, None), (3, "scale"), (3, "bias")])
def test_force_and_dynamics_jacobians_match_central_differences(
    rng: np.random.Generator, n_aero: int, form: str | None
) -> None:
    aero = ToyAero()
    for _ in range(20):
        x, u = _random_case(rng, n_aero)
        c_ref = np.abs(rng.normal(0.0, 0.3, 3)) if form == "bias" else None
        _, Hf = specific_force(x, u, aero, n_aero, 5.0, c_ref=c_ref)

        def force(z: np.ndarray, u: StepInput = u, c_ref: np.ndarray | None = c_ref) -> np.ndarray:
            return specific_force(z, u, aero, n_aero, 5.0, jacobian=False, c_ref=c_ref)[0]

        def accel(z: np.ndarray, u: StepInput = u, c_ref: np.ndarray | None = c_ref) -> np.ndarray:
            return ned_acceleration(z, u, aero, n_aero, 5.0, c_ref)[0]

        num = _central_jacobian(force, x)
        np.testing.assert_allclose(Hf, num, rtol=1e-6, atol=1e-6 * np.max(np.abs(num)))
        _, A, _ = ned_acceleration(x, u, aero, n_aero, 5.0, c_ref)
        numA = _central_jacobian(accel, x)
        np.testing.assert_allclose(A, numA, rtol=1e-6, atol=1e-6 * np.max(np.abs(numA)))


def test_mean_flow_jacobian_is_the_derivative_at_the_gust_free_state(rng: np.random.Generator) -> None:
    """``force_jacobian = "mean-flow"``: the force at x, its central-difference Jacobian at x
    with the Dryden gust states zeroed (and, with gusts, not the Jacobian at x)."""
    aero = ToyAero()
    for _ in range(10):
        x, u = _random_case(rng, 3)
        x[st.TURB_BODY] = rng.normal(0.0, 8.0, 3)  # strong gusts: the two points differ clearly
        f, H, _, _ = force_linearisation(x, u, aero, 3, 5.0, True)
        f_ref = specific_force(x, u, aero, 3, 5.0, jacobian=False)[0]
        np.testing.assert_allclose(f, f_ref, rtol=1e-12)
        xm = mean_flow(x)
        others = np.ones(x.size, dtype=bool)
        others[st.TURB] = False
        assert np.all(xm[st.TURB] == 0.0) and np.all(xm[others] == x[others])

        def force(z: np.ndarray, u: StepInput = u) -> np.ndarray:
            return specific_force(z, u, aero, 3, 5.0, jacobian=False)[0]

        num_mean = _central_jacobian(force, xm)
        np.testing.assert_allclose(H, num_mean, rtol=1e-6, atol=1e-6 * np.max(np.abs(num_mean)))
        num_x = _central_jacobian(force, x)
        assert np.max(np.abs(H - num_x)) > 1e-3 * np.max(np.abs(num_x))
        _, H_est, _, _ = force_linearisation(x, u, aero, 3, 5.0, False)
        np.testing.assert_allclose(H_est, num_x, rtol=1e-6, atol=1e-6 * np.max(np.abs(num_x)))
        _, A, _ = ned_acceleration(x, u, aero, 3, 5.0, mean_flow_jacobian=True)
        np.testing.assert_allclose(A[:, 3:], (u.C_bn.T @ H)[:, 3:], rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("form", ["scale", "bias"])
def test_induced_drag_coupling_jacobian_matches_central_differences(
    rng: np.random.Generator, form: str
) -> None:
    """X15 (its drag reads aero/cl-squared): the lift error acts on the induced drag too."""
    from oracle.model import VehicleAero
    from vairdata.aero import load_vehicle

    aero = VehicleAero(load_vehicle("X15"), "surrogate")  # smooth, for differences
    n_aero = 3
    checked = 0
    for _ in range(12):
        x, u = _random_case(rng, n_aero)
        u.controls = {name: 0.0 for name in aero.vehicle.control_names}
        c_ref = np.abs(rng.normal(0.0, 0.3, 3)) if form == "bias" else None
        f, Hf = specific_force(x, u, aero, n_aero, 5.0, c_ref=c_ref, induced_drag=True)
        induced = aero.coefficients_and_induced(0.1, 0.0, 0.8, 250.0, 1e4, 0.0, 0.0, 0.0, u.controls)[5]
        assert induced is not None and induced[0] != 0.0
        f_plain, _ = specific_force(x, u, aero, n_aero, 5.0, jacobian=False, c_ref=c_ref)
        assert np.max(np.abs(f - f_plain)) > 0  # the coupling changes the force when k_z != 0

        def force(z: np.ndarray, u: StepInput = u, c_ref: np.ndarray | None = c_ref) -> np.ndarray:
            return specific_force(z, u, aero, n_aero, 5.0, jacobian=False, c_ref=c_ref, induced_drag=True)[0]

        num = _central_jacobian(force, x)
        np.testing.assert_allclose(Hf, num, rtol=1e-5, atol=1e-5 * np.max(np.abs(num)))
        checked += 1
    assert checked == 12


def test_toy_aero_derivatives_match_central_differences(rng: np.random.Generator) -> None:
    aero = ToyAero()
    for _ in range(10):
        a, b = rng.uniform(-0.2, 0.3), rng.uniform(-0.1, 0.1)
        m, v = rng.uniform(0.3, 1.3), rng.uniform(80, 400)
        args = (10000.0, 0.1, 0.2, -0.1, {"delta_elevator": 0.02})
        _, da, db, dm, dv = aero.coefficients(a, b, m, v, *args)
        for k, d in enumerate((da, db, dm, dv)):
            point = [a, b, m, v]
            h = 1e-6 * max(1.0, abs(point[k]))
            pp, pm = list(point), list(point)
            pp[k] += h
            pm[k] -= h
            num = (aero.coefficients(*pp, *args)[0] - aero.coefficients(*pm, *args)[0]) / (2 * h)
            np.testing.assert_allclose(d, num, rtol=1e-6, atol=1e-9)


def _dryden_continuous(tas: float, sigma: float, L: float) -> tuple[np.ndarray, np.ndarray]:
    """Independent continuous Dryden model from the transfer functions of Eq. 7."""
    tau = L / tas
    A = -np.eye(5) / tau
    A[1, 3] = A[2, 4] = (1 - np.sqrt(3)) / tau
    B = np.zeros((5, 3))
    B[0, 0] = 1 / tau
    B[1, 1] = B[2, 2] = np.sqrt(3) / tau
    B[3, 1] = B[4, 2] = 1 / tau
    Qn = np.diag([2 * tau * sigma**2, tau * sigma**2, tau * sigma**2])
    return A, B @ Qn @ B.T


@pytest.mark.parametrize(("dt", "tas"), [(0.01, 300.0), (0.01, 20.0), (0.5, 250.0), (3.0, 400.0)])
def test_dryden_discrete_equals_van_loan(dt: float, tas: float) -> None:
    sigma, L = 1.7, 533.4
    A, Qc = _dryden_continuous(tas, sigma, L)
    n = 5
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = -A
    M[:n, n:] = Qc
    M[n:, n:] = A.T
    E = expm(M * dt)
    Phi_ref = E[n:, n:].T
    Q_ref = Phi_ref @ E[:n, n:]
    Phi, Q = dryden_discrete(dt, tas, sigma, L)
    np.testing.assert_allclose(Phi, Phi_ref, rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(Q, Q_ref, rtol=1e-8, atol=1e-14 * sigma**2)


def test_dryden_stationary_is_fixed_point_and_has_sigma2() -> None:
    Phi, Q = dryden_discrete(0.05, 250.0, 2.0, 533.4)
    P = dryden_stationary(2.0)
    np.testing.assert_allclose(Phi @ P @ Phi.T + Q, P, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(np.diag(P)[:3], 4.0)


def test_dryden_matches_lead_model() -> None:
    turbulence = pytest.importorskip("vairdata.atmosphere.turbulence")
    model = turbulence.DrydenTurbulence(1.3, 533.4)
    Phi_ref, Q_ref = model.discrete(0.01, 280.0)
    Phi, Q = dryden_discrete(0.01, 280.0, 1.3, 533.4)
    np.testing.assert_allclose(Phi, Phi_ref, rtol=1e-12)
    np.testing.assert_allclose(Q, Q_ref, rtol=1e-9, atol=1e-16)


def test_gauss_markov_finite_in_level_flight_and_matches_lead() -> None:
    phi, q = gauss_markov_transition(0.01, 0.0, np.array([2.5, 3.0]), np.array([3000.0, 2000.0]))
    np.testing.assert_array_equal(phi, [1.0, 1.0])
    np.testing.assert_array_equal(q, [0.0, 0.0])
    fe = pytest.importorskip("vairdata.atmosphere.forecast_error")
    m = fe.GaussMarkovWindError(2.5, 3.0, 3000.0, 2000.0)
    phi_ref, q_ref = m.transition(0.5, -120.0)
    phi, q = gauss_markov_transition(0.5, -120.0, m.sigma, m.scale_m)
    np.testing.assert_allclose(phi, phi_ref, rtol=1e-14)
    np.testing.assert_allclose(q, q_ref, rtol=1e-12)
