"""Analytic derivatives of the force coefficients (Eq. 26-28) against central differences."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from vairdata.aero import AeroState, Vehicle, load_vehicle
from vairdata.aero.surrogate import train

STEP = {"alpha": 1e-6, "beta": 1e-6, "mach": 1e-6, "tas": 1e-4}


def _states(vehicle: Vehicle, rng: np.random.Generator, n: int, mach: tuple[float, float]) -> AeroState:
    return AeroState(
        alpha=rng.uniform(np.radians(-4), np.radians(14), n),
        beta=rng.uniform(np.radians(-5), np.radians(5), n),
        mach=rng.uniform(*mach, n),
        tas=rng.uniform(60.0, 600.0, n),
        altitude=rng.uniform(2000.0, 18000.0, n),
        p=rng.uniform(-0.3, 0.3, n),
        q=rng.uniform(-0.3, 0.3, n),
        r=rng.uniform(-0.3, 0.3, n),
        controls={c: rng.uniform(-0.2, 0.2, n) for c in vehicle.control_names},
    )


def _check(vehicle: Vehicle, state: AeroState, representation: str) -> None:
    coeffs = vehicle.force_coefficients(state, representation)
    for name, h in STEP.items():
        x = getattr(state, name)
        plus = vehicle.force_coefficients(dataclasses.replace(state, **{name: x + h}), representation)
        minus = vehicle.force_coefficients(dataclasses.replace(state, **{name: x - h}), representation)
        fd = (plus.c_body - minus.c_body) / (2 * h)
        an = getattr(coeffs, f"d_{name}")
        # relative to the size of this derivative over the sample (a component may be ~0)
        scale = np.maximum(np.abs(an), np.max(np.abs(an), axis=0))
        scale = np.where(scale > 0, scale, 1.0)
        rel = np.abs(fd - an) / scale
        assert np.max(rel) < 1e-6, (representation, name, float(np.max(rel)))


@pytest.fixture(scope="module")
def x15() -> Vehicle:
    return load_vehicle("X15")  # the shipped, trained ADB


@pytest.fixture(scope="module")
def f16() -> Vehicle:
    v = load_vehicle("f16", use_bundled=False)
    for tid, e in v.tables.items():  # quick networks: the derivative check is about the algebra
        e.net, e.fit = train(e.grid, key=tid, neurons=8, grow=(), restarts=1, max_nfev=30)
    return v


@pytest.mark.parametrize("representation", ["surrogate", "spline"])
def test_x15_derivatives(x15: Vehicle, representation: str, rng: np.random.Generator) -> None:
    _check(x15, _states(x15, rng, 200, (0.3, 4.0)), representation)


@pytest.mark.parametrize("representation", ["surrogate", "spline"])
def test_f16_derivatives_including_rate_terms(
    f16: Vehicle, representation: str, rng: np.random.Generator
) -> None:
    state = _states(f16, rng, 200, (0.2, 0.9))
    _check(f16, state, representation)
    # rate terms (b/2V p, c/2V q) make c_body depend on TAS
    assert np.max(np.abs(f16.force_coefficients(state, representation).d_tas)) > 0


def test_cl_squared_chain_rule(x15: Vehicle, rng: np.random.Generator) -> None:
    """X15 drag uses C_L^2: d C_D / d alpha contains 2 C_L dC_L/dalpha."""
    state = _states(x15, rng, 50, (0.5, 3.0))
    c, g = x15.native_coefficients(state, "spline")
    state2 = dataclasses.replace(state, others={"aero/cl-squared": c[:, 2] ** 2})
    c2, g2 = x15.native_coefficients(state2, "spline")
    np.testing.assert_allclose(c2, c, rtol=1e-12, atol=1e-15)
    # with C_L^2 frozen as an input, the drag derivative misses exactly the chain term
    cdi_factor = g[:, 0, 0] - g2[:, 0, 0]
    assert np.all(np.abs(cdi_factor) > 0)


def test_scalars_broadcast_like_arrays(x15: Vehicle) -> None:
    one = x15.force_coefficients(
        AeroState(0.05, 0.01, 1.5, 450.0, 12000.0, 0.0, 0.1, 0.0, {"delta_elevator": 0.02})
    )
    arr = x15.force_coefficients(
        AeroState(
            *(np.full(3, v) for v in (0.05, 0.01, 1.5, 450.0, 12000.0, 0.0, 0.1, 0.0)),
            controls={"delta_elevator": np.full(3, 0.02)},
        )
    )
    assert one.c_body.shape == (1, 3)
    np.testing.assert_allclose(arr.c_body, np.repeat(one.c_body, 3, axis=0), rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(arr.d_mach, np.repeat(one.d_mach, 3, axis=0), rtol=1e-10, atol=1e-14)


def test_stability_axes_of_eq_11(x15: Vehicle, rng: np.random.Generator) -> None:
    """c_body = M_s2b(alpha) c_stability; for wind axes at beta = 0, c_stability = (-C_D, 0, -C_L)."""
    s = _states(x15, rng, 30, (0.5, 3.0))
    s.beta = np.zeros_like(s.alpha)
    c = x15.force_coefficients(s, "table")
    assert c.c_stability is not None
    np.testing.assert_allclose(c.c_stability[:, 0], -c.c_native[:, 0], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(c.c_stability[:, 2], -c.c_native[:, 2], rtol=1e-12, atol=1e-15)
    ca, sa = np.cos(s.alpha), np.sin(s.alpha)
    m_s2b = np.array([[ca, 0 * ca, -sa], [0 * ca, 1 + 0 * ca, 0 * ca], [sa, 0 * ca, ca]]).transpose(2, 0, 1)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", m_s2b, c.c_stability), c.c_body, atol=1e-14)
