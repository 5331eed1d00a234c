"""The process model of the advanced-VAD filter (Eq. 8, 23, 29-32), compiled: the prediction.

In continuous time::

    dV_NED/dt = C_ned_from_body f_body(x) + (0, 0, g) - (2 w_ie + w_en) x V_NED + w_a
    d delta/dt = -delta / tau_delta + w_delta,        tau_delta = H / |V_z|  (Eq. 29)
                 (+ delta d ln s/dt where the wind-error RMS s grows above a forecast's top)
    Dryden shaping filters of Eq. 30-31                tau = L / TAS
    de/dt = C_ned_from_body b,  db/dt = w_b            (INS velocity error, accelerometer bias)
    dk/dt = w_k                                        (aero-error scale factors)
    d e_rho/dt = -e_rho |V_z| / H_rho + w_rho          (density error, optional; its RMS
                                                        grows above a forecast's top as delta's)

The velocity, INS and aero-error blocks take the first-order ``Phi = I + A T_c``,
``Q_k = Q' T_c`` of Eq. 23; the Gauss-Markov and Dryden blocks their exact transition
and noise (closed-form Van Loan integrals, as
:meth:`vairdata.atmosphere.turbulence.DrydenTurbulence.discrete`).

Departures from the printed text (derived from the transfer functions):

- Eq. 8's printed Delta-v row reads ``-Du/tau + ...``. From
  ``H_v(s) = (1 + sqrt3 tau s) / (1 + tau s)^2`` (Eq. 7) with Eq. 31 it is
  ``-Dv/tau + (1 - sqrt3)/tau Dv1 + sqrt3 n / tau``; the same for w.
- The v and dv1 channels are driven by the same white noise n (Eq. 31), so their
  process noise is correlated (Eq. 32 lists only the diagonal). The intensities are
  ``2 tau sigma^2`` (u) and ``tau sigma^2`` (v, w) for two-sided white noise, which give
  the exact stationary variance sigma^2 (the printed ``/pi`` values belong to one-sided
  spectra).
- Nothing divides by V_z or by the airspeed: the Gauss-Markov rate is ``|V_z| / H``
  and the Dryden rate ``TAS / L`` (TAS held at ``tas_min`` or above).
- The dependence of the time constants on the state is not differentiated (a standard
  EKF simplification).
"""

from __future__ import annotations

import math
from typing import Any

from numba import njit

from vairdata.estimation import state as st
from vairdata.estimation.jitcall import call
from vairdata.estimation.layout import M_CACHE, U_G, U_OM, U_RGROW, U_RSIG, U_TURB, U_VD, U_WGROW, U_WSCALE
from vairdata.estimation.layout import int64 as _int64
from vairdata.estimation.measurements.air_data_sensors import propagate_vanes
from vairdata.estimation.measurements.specific_force import linearise, tas_body

SQRT3 = math.sqrt(3.0)


@njit(cache=True)
def _int_pow_exp(n: int, x: float) -> float:
    """``int_0^x t^n exp(-2 t) dt`` (series below 0.05, as atmosphere.turbulence)."""
    if x < 0.05:
        total, term = 0.0, 1.0
        for k in range(25):
            total += term * x ** (n + 1) / (n + k + 1)
            term *= -2.0 * x / (k + 1)
        return total
    e = math.exp(-2.0 * x)
    em = -math.expm1(-2.0 * x)
    if n == 0:
        return em / 2.0
    if n == 1:
        return (em - 2.0 * x * e) / 4.0
    return (em - e * (2.0 * x + 2.0 * x * x)) / 4.0


@njit(cache=True)
def dryden_discrete(dt: float, tas: float, sigma: float, length_m: float, Phi: Any, Q: Any) -> None:
    """Exact transition and noise of the Dryden block ``[du, dv, dw, dv1, dw1]`` (Eq. 30-31)."""
    x = dt * tas / length_m
    e1 = math.exp(-x)
    c = 1.0 - SQRT3
    Phi[:, :] = 0.0
    Q[:, :] = 0.0
    for i in range(5):
        Phi[i, i] = e1
    Phi[1, 3] = c * x * e1
    Phi[2, 4] = c * x * e1
    # int64, not three literals: one compilation
    i0, i1, i2 = _int_pow_exp(_int64(0), x), _int_pow_exp(_int64(1), x), _int_pow_exp(_int64(2), x)
    s2 = sigma * sigma
    Q[0, 0] = s2 * 2.0 * i0
    q_main = s2 * (3.0 * i0 + 2.0 * SQRT3 * c * i1 + c * c * i2)
    q_cross = s2 * (SQRT3 * i0 + c * i1)
    for m, a in ((1, 3), (2, 4)):
        Q[m, m] = q_main
        Q[m, a] = q_cross
        Q[a, m] = q_cross
        Q[a, a] = s2 * i0


@njit(cache=True)
def predict(dt: float, u: Any, x: Any, P: Any, cfg: Any, mem: Any, prog: Any, aw: Any, wk: Any) -> None:
    """Propagate ``x`` and ``P`` over ``dt`` with the inputs ``u`` of the start sample.

    The force and its Jacobian are those of the last force update moved to its posterior
    (``mem.cache_f``, ``mem.cache_H``: one ADB evaluation per sample), else evaluated here.
    The transition is kept in ``mem.F`` (the smoother's).
    """
    n = x.shape[0]
    F, fv, Hv, a = mem.F, wk.f, wk.H, wk.acc
    if mem.status[M_CACHE] != 0:
        for i in range(3):
            fv[i] = mem.cache_f[i]
            for j in range(n):
                Hv[i, j] = mem.cache_H[i, j]
    else:
        call(linearise, (x, u, cfg, mem, dt, False, prog, aw, wk, fv, Hv))
    # a = C_nb f + (0,0,g) - omega x V ; A_v = C_nb H - skew(omega) on VEL
    for i in range(3):
        a[i] = u[i] * fv[0] + u[3 + i] * fv[1] + u[6 + i] * fv[2]
    a[2] += u[U_G]
    om0, om1, om2 = u[U_OM], u[U_OM + 1], u[U_OM + 2]
    v0, v1, v2 = x[0], x[1], x[2]
    a[0] -= om1 * v2 - om2 * v1
    a[1] -= om2 * v0 - om0 * v2
    a[2] -= om0 * v1 - om1 * v0
    F[:, :] = 0.0
    for i in range(n):
        F[i, i] = 1.0
    for i in range(3):
        for j in range(n):
            F[i, j] += dt * (u[i] * Hv[0, j] + u[3 + i] * Hv[1, j] + u[6 + i] * Hv[2, j])
    F[0, 1] += dt * om2
    F[0, 2] -= dt * om1
    F[1, 0] -= dt * om2
    F[1, 2] += dt * om0
    F[2, 0] += dt * om1
    F[2, 1] -= dt * om0
    # Gauss-Markov wind error (exact, Eq. 1-3, 29), its RMS s(alt) times the forecast's
    # (above a forecast's top): delta = s z with z unit Gauss-Markov, so the transition
    # gains the growth s_next / s = exp(d ln s/d alt * dalt) and the noise is s_next's
    rate_e = abs(u[U_VD]) * dt / cfg.wind_scale_e
    rate_n = abs(u[U_VD]) * dt / cfg.wind_scale_n
    growth = -u[U_WGROW] * u[U_VD] * dt
    phi_e, phi_n = math.exp(-rate_e + growth), math.exp(-rate_n + growth)
    s2 = (u[U_WSCALE] * math.exp(growth)) ** 2
    q_e = cfg.wind_sigma_e**2 * s2 * -math.expm1(-2.0 * rate_e)
    q_n = cfg.wind_sigma_n**2 * s2 * -math.expm1(-2.0 * rate_n)
    F[st.DELTA_E, st.DELTA_E] = phi_e
    F[st.DELTA_N, st.DELTA_N] = phi_n
    ir = cfg.i_rho
    phi_r = q_r = 0.0
    if ir >= 0:  # density error: Gauss-Markov in altitude, its 1-sigma u[U_RSIG] growing as delta's
        rate_r = abs(u[U_VD]) * dt / cfg.rho_scale
        growth_r = -u[U_RGROW] * u[U_VD] * dt
        phi_r = math.exp(-rate_r + growth_r)
        q_r = (u[U_RSIG] * math.exp(growth_r)) ** 2 * -math.expm1(-2.0 * rate_r)
        F[ir, ir] = phi_r
    tas_body(x, u, wk.uvw)
    V = math.sqrt(wk.uvw[0] ** 2 + wk.uvw[1] ** 2 + wk.uvw[2] ** 2)
    Phi_t, Q_t = wk.Phi_t, wk.Q_t
    dryden_discrete(dt, max(V, cfg.tas_min), u[U_TURB], cfg.turb_length, Phi_t, Q_t)
    for i in range(5):
        for j in range(5):
            F[st.DU + i, st.DU + j] = Phi_t[i, j]
    for i in range(3):
        for j in range(3):
            F[st.E_N + i, st.B_X + j] = dt * u[3 * j + i]
    # mean
    xo = wk.x_old
    for i in range(n):
        xo[i] = x[i]
    for i in range(3):
        x[i] = xo[i] + dt * a[i]
    x[st.DELTA_E] = phi_e * xo[st.DELTA_E]
    x[st.DELTA_N] = phi_n * xo[st.DELTA_N]
    for i in range(5):
        acc = 0.0
        for j in range(5):
            acc += Phi_t[i, j] * xo[st.DU + j]
        x[st.DU + i] = acc
    for i in range(3):
        x[st.E_N + i] = xo[st.E_N + i] + dt * (
            u[i] * xo[st.B_X] + u[3 + i] * xo[st.B_Y] + u[6 + i] * xo[st.B_Z]
        )
    if ir >= 0:
        x[ir] = phi_r * xo[ir]
    if cfg.n_ads and cfg.ads_vane_wn > 0.0:  # the vanes' second-order response (their F rows too)
        propagate_vanes(dt, xo, x, u, cfg, F, wk)
    # P = F P F^T + Q (the zeros of F skipped; upper triangle, mirrored)
    FP = wk.FP
    FP[:, :] = 0.0
    for i in range(n):
        for k in range(n):
            fik = F[i, k]
            if fik != 0.0:
                for j in range(n):
                    FP[i, j] += fik * P[k, j]
    P[:, :] = 0.0
    for j in range(n):
        for k in range(n):
            fjk = F[j, k]
            if fjk != 0.0:
                for i in range(j + 1):
                    P[i, j] += FP[i, k] * fjk
    for j in range(n):
        for i in range(j + 1, n):
            P[i, j] = P[j, i]
    qv = cfg.accel_psd * dt
    for i in range(3):
        P[i, i] += qv
        P[st.E_N + i, st.E_N + i] += cfg.ins_rw**2 * dt
        P[st.B_X + i, st.B_X + i] += cfg.bias_rw**2 * dt
    P[st.DELTA_E, st.DELTA_E] += q_e
    P[st.DELTA_N, st.DELTA_N] += q_n
    for i in range(5):
        for j in range(5):
            P[st.DU + i, st.DU + j] += Q_t[i, j]
    if cfg.n_aero:
        for i in range(3):
            P[st.K_X + i, st.K_X + i] += cfg.aero_rw**2 * dt
    if ir >= 0:
        P[ir, ir] += q_r
