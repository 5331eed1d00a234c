"""The guard against the basic VAD (issue 20): the EKF must not stay confidently wrong.

The basic VAD's TAS error has a known bound: the forecast's wind error (Eq. 1), the
turbulence and the INS noise. The EKF improves on it only through its model (the ADB,
the wind-error and aero-error states). If the two disagree along the airspeed for longer
than ``basic_guard_s`` by more than ``basic_guard_sigma`` times their combined sigma,
the EKF's model has absorbed something it should not, most likely into the aero-error
states (a drag or lift error learnt from a forecast error, or the other way round), and
their learnt covariance claims more than the data support. The guard then re-opens the
covariance of every estimated aero-error state to its prior (the mean is kept, its cross
covariances are cleared), so that the forecast's wind-error prior and the force data
weigh them again, and flags the sample (``quality`` bit 128).

The disagreement, along the EKF's air-relative direction ``e`` (NED)::

    d = e . (TAS_ned^EKF - TAS_ned^basic) = e . (V - V_meas - delta + C_nb turb)
    sigma_d^2 = g^T P g  +  e_n^2 sigma_dn^2 + e_e^2 sigma_de^2 + sigma_v^2 + sigma_turb^2

with ``g = d d / d x`` (the EKF's own TAS sigma along ``e``) and the second group the
basic VAD's stated variance along ``e`` (:mod:`vairdata.estimation.basic`). Both TAS are
estimates of the same air speed, so the test is conservative: for a consistent EKF the
variance of ``d`` is ``sigma_basic^2 - sigma_EKF^2``, below ``sigma_d^2``.
"""

from __future__ import annotations

import math
from typing import Any

from numba import njit

from vairdata.estimation import state as st
from vairdata.estimation.layout import Q_GUARD, U_TURB, U_WE, U_WN, U_WSCALE


@njit(cache=True, inline="always")
def check(dt: float, u: Any, v_meas: Any, x: Any, P: Any, cfg: Any, mem: Any, wk: Any) -> int:
    """Run the guard after the updates of a sample; returns its quality bits (0 or ``Q_GUARD``)."""
    if cfg.guard_s <= 0.0 or cfg.n_aero == 0:
        return 0
    for i in range(3):
        if not math.isfinite(v_meas[i]):
            mem.guard[0] = 0.0
            return 0
    n = x.shape[0]
    g = wk.x_mean  # scratch: d d / d x
    for j in range(n):
        g[j] = 0.0
    # the EKF's NED air velocity: V - W - delta + C_nb turb (C_nb = C_bn^T; u holds C_bn by rows)
    air = wk.acc
    air[0] = x[st.V_N] - u[U_WN] - x[st.DELTA_N]
    air[1] = x[st.V_E] - u[U_WE] - x[st.DELTA_E]
    air[2] = x[st.V_D]
    for j in range(3):
        for i in range(3):
            air[j] += u[3 * i + j] * x[st.DU + i]
    V = math.sqrt(air[0] ** 2 + air[1] ** 2 + air[2] ** 2)
    if V < cfg.tas_min:
        mem.guard[0] = 0.0
        return 0
    e0, e1, e2 = air[0] / V, air[1] / V, air[2] / V
    d = e0 * (x[st.V_N] - v_meas[0] - x[st.DELTA_N]) + e1 * (x[st.V_E] - v_meas[1] - x[st.DELTA_E])
    d += e2 * (x[st.V_D] - v_meas[2])
    g[st.V_N], g[st.V_E], g[st.V_D] = e0, e1, e2
    g[st.DELTA_N], g[st.DELTA_E] = -e0, -e1
    for i in range(3):
        c = u[3 * i] * e0 + u[3 * i + 1] * e1 + u[3 * i + 2] * e2
        d += c * x[st.DU + i]
        g[st.DU + i] = c
    var_ekf = 0.0
    for i in range(n):
        if g[i] != 0.0:
            for j in range(n):
                var_ekf += g[i] * P[i, j] * g[j]
    var_basic = (
        (e0 * e0 * cfg.wind_sigma_n**2 + e1 * e1 * cfg.wind_sigma_e**2) * u[U_WSCALE] ** 2
        + cfg.sigma_v**2
        + u[U_TURB] ** 2
    )
    if abs(d) <= cfg.guard_sigma * math.sqrt(max(var_ekf, 0.0) + var_basic):
        mem.guard[0] = 0.0
        return 0
    mem.guard[0] += dt
    if mem.guard[0] < cfg.guard_s:
        return 0
    mem.guard[0] = 0.0
    for a in range(3):
        if cfg.gain_weight[a] > 0.0:  # estimated (or partial): re-open to the prior
            k = st.K_X + a
            for j in range(n):
                P[k, j] = 0.0
                P[j, k] = 0.0
            P[k, k] = cfg.aero_sigma[a] ** 2
    return Q_GUARD
