"""Frames and Eq. 17 air data."""

from __future__ import annotations

import numpy as np

from vairdata import frames


def test_rotations_are_orthonormal_with_unit_determinant(rng: np.random.Generator) -> None:
    n = 500
    roll, pitch, yaw = rng.uniform(-np.pi, np.pi, n), rng.uniform(-1.5, 1.5, n), rng.uniform(-np.pi, np.pi, n)
    for m in (
        frames.C_body_from_ned(roll, pitch, yaw),
        frames.C_body_from_stab(pitch),
        frames.C_body_from_wind(roll, pitch),
    ):
        np.testing.assert_allclose(
            m @ np.swapaxes(m, -1, -2), np.broadcast_to(np.eye(3), m.shape), atol=1e-14
        )
        np.testing.assert_allclose(np.linalg.det(m), 1.0, atol=1e-14)


def test_body_from_ned_is_the_3_2_1_sequence(rng: np.random.Generator) -> None:
    """Eq. 10 against the product of elementary rotations R_x(phi) R_y(theta) R_z(psi)."""

    def rx(a: float) -> np.ndarray:
        return np.array([[1, 0, 0], [0, np.cos(a), np.sin(a)], [0, -np.sin(a), np.cos(a)]])

    def ry(a: float) -> np.ndarray:
        return np.array([[np.cos(a), 0, -np.sin(a)], [0, 1, 0], [np.sin(a), 0, np.cos(a)]])

    def rz(a: float) -> np.ndarray:
        return np.array([[np.cos(a), np.sin(a), 0], [-np.sin(a), np.cos(a), 0], [0, 0, 1]])

    for _ in range(20):
        phi, theta, psi = rng.uniform(-3, 3), rng.uniform(-1.5, 1.5), rng.uniform(-3, 3)
        expected = rx(phi) @ ry(theta) @ rz(psi)
        np.testing.assert_allclose(frames.C_body_from_ned(phi, theta, psi), expected, atol=1e-14)


def test_level_flight_nose_north_gives_identity() -> None:
    np.testing.assert_allclose(frames.C_body_from_ned(0.0, 0.0, 0.0), np.eye(3))
    # Pitching up 90 deg: body x points up (-down).
    m = frames.C_ned_from_body(0.0, np.pi / 2, 0.0)
    np.testing.assert_allclose(m @ [1, 0, 0], [0, 0, -1], atol=1e-15)


def test_wind_x_axis_is_the_tas_direction(rng: np.random.Generator) -> None:
    a, b = rng.uniform(-0.5, 0.5, 50), rng.uniform(-0.3, 0.3, 50)
    direction = frames.tas_body_from_air_data(1.0, a, b)
    np.testing.assert_allclose(frames.C_body_from_wind(a, b)[..., :, 0], direction, atol=1e-15)


def test_eq17_round_trip(rng: np.random.Generator) -> None:
    n = 1000
    tas = rng.uniform(10, 600, n)
    alpha = rng.uniform(-1.2, 1.2, n)
    beta = rng.uniform(-1.2, 1.2, n)
    temperature = rng.uniform(200, 300, n)
    uvw = frames.tas_body_from_air_data(tas, alpha, beta)
    tas2, alpha2, beta2, mach = frames.air_data_from_tas_body(uvw, temperature)
    np.testing.assert_allclose(tas2, tas, rtol=1e-13)
    np.testing.assert_allclose(alpha2, alpha, atol=1e-13)
    np.testing.assert_allclose(beta2, beta, atol=1e-13)
    np.testing.assert_allclose(mach, tas / np.sqrt(1.4 * 287.05 * temperature), rtol=1e-13)


def test_mach_one_at_sea_level_standard_temperature() -> None:
    # a0 = sqrt(1.4 * 287.05 * 288.15) = 340.29 m/s (the US 1976 sea-level speed of sound).
    np.testing.assert_allclose(frames.speed_of_sound(288.15), 340.29, atol=0.01)


def test_air_data_jacobian_matches_complex_step(rng: np.random.Generator) -> None:
    for _ in range(50):
        uvw = frames.tas_body_from_air_data(rng.uniform(20, 500), rng.uniform(-1, 1), rng.uniform(-1, 1))
        J = frames.air_data_jacobian(uvw)
        h = 1e-30
        for j in range(3):
            x = uvw.astype(complex)
            x[j] += 1j * h
            V = np.sqrt(x[0] ** 2 + x[1] ** 2 + x[2] ** 2)
            col = np.array([V, np.arctan(x[2] / x[0]), np.arcsin(x[1] / V)]).imag / h
            np.testing.assert_allclose(J[:, j], col, rtol=1e-9, atol=1e-12)
