"""The algebraic estimators: zero-wind and basic VAD (paper Sec. II.A).

- ``zero-wind``: ``TAS_NED = V_NED`` (the inertial-only estimate).
- ``basic``: ``TAS_NED = V_NED - W_forecast`` (Eq. 15 with delta = 0, Delta = 0).

``TAS_body = C_body_from_ned TAS_NED`` (Eq. 16), air data by Eq. 17.

Stated 1-sigma: the TAS-vector covariance is that of the neglected terms: the INS
velocity noise, the horizontal wind error (the forecast's Gauss-Markov sigma for
``basic``; ``climatological_wind_sigma`` for ``zero-wind``, which ignores the wind)
and the Dryden turbulence intensity on each body axis.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from vairdata.estimation.inputs import FlightInputs

FloatArray = NDArray[np.float64]


def algebraic_tas(
    inp: FlightInputs, use_forecast: bool, wind_sigma_ne: tuple[FloatArray, FloatArray], sigma_v: float
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Body TAS vector and covariance of the zero-wind or basic estimate (``wind_sigma_ne``:
    the wind error's 1-sigma north and east, per sample (N,) or one value).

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
    P_ned = np.zeros((N, 3, 3))
    P_ned[:, 0, 0] = np.asarray(wind_sigma_ne[0]) ** 2 + sigma_v**2
    P_ned[:, 1, 1] = np.asarray(wind_sigma_ne[1]) ** 2 + sigma_v**2
    P_ned[:, 2, 2] = sigma_v**2
    P_tas = np.einsum("kij,kjl,kml->kim", inp.C_bn, P_ned, inp.C_bn)
    P_tas += np.eye(3)[None] * (inp.turb_sigma**2)[:, None, None]
    return tas_b, P_tas, wind_n, wind_e
