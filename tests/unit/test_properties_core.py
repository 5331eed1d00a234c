"""Property-based and fuzz tests (hypothesis) of the flight-log reader and the models."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vairdata import frames
from vairdata.atmosphere.forecast_error import GaussMarkovWindError
from vairdata.atmosphere.turbulence import DrydenTurbulence
from vairdata.errors import InputError
from vairdata.io.flight_log import read_flight_log

FUZZ = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@FUZZ
@given(data=st.binary(max_size=2048), suffix=st.sampled_from([".nc", ".csv", ".parquet"]))
def test_reader_never_crashes_on_random_bytes(data: bytes, suffix: str) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"log{suffix}"
        path.write_bytes(data)
        try:
            read_flight_log(path, t0="2007-02-24T10:00:00Z")
        except InputError as exc:
            assert "\n" not in str(exc)
            assert str(path) in str(exc)


@FUZZ
@given(
    text=st.text(alphabet=st.sampled_from(list("0123456789.,-e\nabcnatimefxyzvlop_ ")), max_size=400),
)
def test_reader_never_crashes_on_csv_like_text(text: str) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "log.csv"
        path.write_text("time,lat,lon,alt,v_n\n" + text)
        try:
            read_flight_log(path, t0="2007-02-24T10:00:00Z")
        except InputError as exc:
            assert "\n" not in str(exc)


angles = st.floats(-3.1, 3.1, allow_nan=False)


@given(roll=angles, pitch=st.floats(-1.5, 1.5), yaw=angles)
def test_rotation_inverse_is_transpose(roll: float, pitch: float, yaw: float) -> None:
    m = frames.C_body_from_ned(roll, pitch, yaw)
    np.testing.assert_allclose(m @ frames.C_ned_from_body(roll, pitch, yaw), np.eye(3), atol=1e-13)


@given(
    tas=st.floats(1.0, 3000.0),
    alpha=st.floats(-1.5, 1.5),
    beta=st.floats(-1.5, 1.5),
    temperature=st.floats(150.0, 350.0),
)
def test_air_data_round_trip(tas: float, alpha: float, beta: float, temperature: float) -> None:
    uvw = frames.tas_body_from_air_data(tas, alpha, beta)
    tas2, alpha2, beta2, mach = frames.air_data_from_tas_body(uvw, temperature)
    assert np.isclose(tas2, tas, rtol=1e-12)
    assert np.isclose(alpha2, alpha, atol=1e-9) and np.isclose(beta2, beta, atol=1e-9)
    assert mach > 0


@given(
    sigma=st.floats(0.0, 20.0),
    scale=st.floats(1.0, 1e5),
    dt=st.floats(1e-4, 10.0),
    v_down=st.floats(-2000.0, 2000.0),
)
def test_gauss_markov_transition_bounds(sigma: float, scale: float, dt: float, v_down: float) -> None:
    model = GaussMarkovWindError(sigma, sigma, scale, scale)
    phi, q = model.transition(dt, v_down)
    assert np.all((phi >= 0) & (phi <= 1))
    assert np.all((q >= 0) & (q <= sigma**2 + 1e-12))


@given(sigma=st.floats(0.01, 30.0), tas=st.floats(5.0, 3000.0), dt=st.floats(1e-4, 5.0))
def test_dryden_discrete_noise_is_a_covariance(sigma: float, tas: float, dt: float) -> None:
    Phi, Qd = DrydenTurbulence(sigma).discrete(dt, tas)
    np.testing.assert_allclose(Qd, Qd.T, atol=0)
    assert np.linalg.eigvalsh(Qd).min() >= -1e-12 * sigma**2
    # Discrete Lyapunov: the stationary covariance is preserved by one step.
    P = DrydenTurbulence(sigma).stationary_covariance()
    np.testing.assert_allclose(Phi @ P @ Phi.T + Qd, P, atol=1e-10 * sigma**2)
