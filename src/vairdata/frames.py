"""Reference frames and air data from the true-airspeed vector.

Frames (paper, Sec. IV): NED, the local horizontal frame; body, x forward, z down
in the plane of symmetry, y to the right wing; stability, the body frame rotated
about y by the angle of attack.

All functions broadcast over leading dimensions: angles of shape ``(...)`` give
matrices of shape ``(..., 3, 3)``, vectors are ``(..., 3)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vairdata.constants import GAMMA_AIR, R_AIR

FloatArray = NDArray[np.float64]


def C_ned_from_body(roll: ArrayLike, pitch: ArrayLike, yaw: ArrayLike) -> FloatArray:
    """Rotation from body to NED axes, ``M_b2n`` of Eq. 10 (3-2-1 Euler angles).

    Parameters
    ----------
    roll, pitch, yaw
        Euler angles phi, theta, psi in rad.

    Returns
    -------
    ndarray, shape (..., 3, 3)
        ``v_ned = C_ned_from_body @ v_body``.
    """
    phi, theta, psi = np.broadcast_arrays(
        np.asarray(roll, dtype=float), np.asarray(pitch, dtype=float), np.asarray(yaw, dtype=float)
    )
    c_phi, s_phi = np.cos(phi), np.sin(phi)
    c_th, s_th = np.cos(theta), np.sin(theta)
    c_psi, s_psi = np.cos(psi), np.sin(psi)
    m = np.empty((*phi.shape, 3, 3))
    m[..., 0, 0] = c_th * c_psi
    m[..., 0, 1] = -s_psi * c_phi + c_psi * s_th * s_phi
    m[..., 0, 2] = s_psi * s_phi + c_psi * s_th * c_phi
    m[..., 1, 0] = s_psi * c_th
    m[..., 1, 1] = c_psi * c_phi + s_psi * s_th * s_phi
    m[..., 1, 2] = -c_psi * s_phi + s_psi * s_th * c_phi
    m[..., 2, 0] = -s_th
    m[..., 2, 1] = c_th * s_phi
    m[..., 2, 2] = c_th * c_phi
    return m


def C_body_from_ned(roll: ArrayLike, pitch: ArrayLike, yaw: ArrayLike) -> FloatArray:
    """Rotation from NED to body axes, ``M_n2b = M_b2n^T`` (Eq. 10)."""
    return np.swapaxes(C_ned_from_body(roll, pitch, yaw), -1, -2)


def C_body_from_stab(alpha: ArrayLike) -> FloatArray:
    """Rotation from stability to body axes, ``M_s2b`` of Eq. 11.

    The stability frame is the body frame rotated about y by the angle of attack.
    """
    a = np.asarray(alpha, dtype=float)
    c, s = np.cos(a), np.sin(a)
    m = np.zeros((*a.shape, 3, 3))
    m[..., 0, 0] = c
    m[..., 0, 2] = -s
    m[..., 1, 1] = 1.0
    m[..., 2, 0] = s
    m[..., 2, 2] = c
    return m


def C_body_from_wind(alpha: ArrayLike, beta: ArrayLike) -> FloatArray:
    """Rotation from wind to body axes (wind x along the TAS vector).

    ``C_body_from_wind = C_body_from_stab(alpha) @ R_z(-beta)^T``; the wind x axis
    maps to the body TAS direction (cos a cos b, sin b, sin a cos b).
    """
    a, b = np.broadcast_arrays(np.asarray(alpha, dtype=float), np.asarray(beta, dtype=float))
    ca, sa, cb, sb = np.cos(a), np.sin(a), np.cos(b), np.sin(b)
    m = np.empty((*a.shape, 3, 3))
    m[..., 0, 0] = ca * cb
    m[..., 0, 1] = -ca * sb
    m[..., 0, 2] = -sa
    m[..., 1, 0] = sb
    m[..., 1, 1] = cb
    m[..., 1, 2] = 0.0
    m[..., 2, 0] = sa * cb
    m[..., 2, 1] = -sa * sb
    m[..., 2, 2] = ca
    return m


def speed_of_sound(temperature: ArrayLike) -> FloatArray:
    """Speed of sound ``sqrt(gamma R T_s)``, m/s (denominator of Eq. 17)."""
    return np.sqrt(GAMMA_AIR * R_AIR * np.asarray(temperature, dtype=float))


def air_data_from_tas_body(
    tas_body: ArrayLike, temperature: ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Air data from the body true-airspeed vector, Eq. 17.

    Parameters
    ----------
    tas_body
        ``(u, v, w)`` in m/s, shape ``(..., 3)``.
    temperature
        Static temperature T_s in K, shape ``(...)``.

    Returns
    -------
    tas, alpha, beta, mach
        ``TAS = |(u, v, w)|``, ``alpha = atan2(w, u)``, ``beta = asin(v / TAS)``,
        ``M = TAS / sqrt(gamma R T_s)``. ``atan2`` replaces the printed ``arctan(w/u)``
        so that the angle stays right when u < 0.
    """
    uvw = np.asarray(tas_body, dtype=float)
    u, v, w = uvw[..., 0], uvw[..., 1], uvw[..., 2]
    tas = np.sqrt(u * u + v * v + w * w)
    alpha = np.arctan2(w, u)
    with np.errstate(invalid="ignore", divide="ignore"):
        beta = np.arcsin(np.clip(np.where(tas > 0, v / tas, 0.0), -1.0, 1.0))
    mach = tas / speed_of_sound(temperature)
    return tas, alpha, beta, mach


def tas_body_from_air_data(tas: ArrayLike, alpha: ArrayLike, beta: ArrayLike) -> FloatArray:
    """Inverse of Eq. 17: ``(u, v, w) = TAS (cos a cos b, sin b, sin a cos b)``."""
    V, a, b = np.broadcast_arrays(
        np.asarray(tas, dtype=float), np.asarray(alpha, dtype=float), np.asarray(beta, dtype=float)
    )
    out = np.empty((*V.shape, 3))
    out[..., 0] = V * np.cos(a) * np.cos(b)
    out[..., 1] = V * np.sin(b)
    out[..., 2] = V * np.sin(a) * np.cos(b)
    return out


def air_data_jacobian(tas_body: ArrayLike) -> FloatArray:
    """Jacobian of ``(TAS, alpha, beta)`` with respect to ``(u, v, w)``, shape (..., 3, 3).

    Used to carry the covariance of the body TAS vector to the 1-sigma bounds of
    the air data (Eq. 17). Mach's row is ``d TAS / d(u, v, w)`` divided by the speed
    of sound.
    """
    uvw = np.asarray(tas_body, dtype=float)
    u, v, w = uvw[..., 0], uvw[..., 1], uvw[..., 2]
    V2 = u * u + v * v + w * w
    V = np.sqrt(V2)
    uw2 = u * u + w * w
    uw = np.sqrt(uw2)
    J = np.empty((*u.shape, 3, 3))
    J[..., 0, 0] = u / V
    J[..., 0, 1] = v / V
    J[..., 0, 2] = w / V
    J[..., 1, 0] = -w / uw2
    J[..., 1, 1] = 0.0
    J[..., 1, 2] = u / uw2
    # beta = asin(v / V): d beta = (dv V - v dV) / (V^2 cos beta), cos beta = uw / V
    J[..., 2, 0] = -v * u / (V2 * uw)
    J[..., 2, 1] = uw / V2
    J[..., 2, 2] = -v * w / (V2 * uw)
    return J
