"""The algebraic estimators: zero-wind and basic VAD (paper Sec. II.A).

- ``zero-wind``: ``TAS_NED = V_NED`` (the inertial-only estimate).
- ``basic``: ``TAS_NED = V_NED - W_forecast`` (Eq. 15 with delta = 0, Delta = 0).

``TAS_body = C_body_from_ned TAS_NED`` (Eq. 16), air data by Eq. 17.

Stated 1-sigma: the TAS-vector covariance is that of the neglected terms: the INS
velocity error, the horizontal wind error (the forecast's Gauss-Markov sigma for
``basic``; ``climatological_wind_sigma`` for ``zero-wind``, which ignores the wind)
and the Dryden turbulence intensity on each body axis. The INS velocity error is the
filter's own model of it (:class:`~vairdata.estimation.config.FilterConfig`): white noise
``sigma_v_meas``, an initial error ``sigma_ins_v0`` and the integral of an accelerometer
bias ``sigma_accel_bias`` (the INS is not aided, paper Sec. V), ``sigma_ins_v0^2 +
(sigma_accel_bias t)^2`` with ``t`` the time since the log's first sample. Without it the
basic VAD's TAS bound left out up to 2 m/s of INS drift at the end of a 140 s drop.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from vairdata.estimation.inputs import FlightInputs

FloatArray = NDArray[np.float64]


def algebraic_tas(
    inp: FlightInputs, use_forecast: bool, wind_sigma_ne: tuple[FloatArray, FloatArray], sigma_v: float,
    sigma_v0: float = 0.0, sigma_bias: float = 0.0,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:  # fmt: skip
    """Body TAS vector and covariance of the zero-wind or basic estimate (``wind_sigma_ne``:
    the wind error's 1-sigma north and east, per sample (N,) or one value; ``sigma_v``,
    ``sigma_v0``, ``sigma_bias``: the INS velocity's white noise, initial error and
    accelerometer bias, module docstring).

    Returns
    -------
    tas_body, P_tas, wind_n, wind_e
        (N, 3), (N, 3, 3), and the wind used (N,) each.
    """
    N = inp.time.shape[0]
    if use_forecast:
        wind_n, wind_e = inp.wind_n.copy(), inp.wind_e.copy()
    else:
        wind_n, wind_e = np.zeros(N), np.zeros(N)
    tas_ned = inp.v_meas.copy()
    tas_ned[:, 0] -= wind_n
    tas_ned[:, 1] -= wind_e
    tas_b = np.einsum("kij,kj->ki", inp.C_bn, tas_ned)
    t = inp.time - inp.time[0]
    var_v = sigma_v**2 + sigma_v0**2 + (sigma_bias * t) ** 2
    P_ned = np.zeros((N, 3, 3))
    P_ned[:, 0, 0] = np.asarray(wind_sigma_ne[0]) ** 2 + var_v
    P_ned[:, 1, 1] = np.asarray(wind_sigma_ne[1]) ** 2 + var_v
    P_ned[:, 2, 2] = var_v
    P_tas = np.einsum("kij,kjl,kml->kim", inp.C_bn, P_ned, inp.C_bn)
    P_tas += np.eye(3)[None] * (inp.turb_sigma**2)[:, None, None]
    return tas_b, P_tas, wind_n, wind_e
