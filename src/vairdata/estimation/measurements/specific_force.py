"""Specific-force measurement unit (Eq. 12-14, 19): the accelerometers through the ADB.

Model::

    f_meas = f_aero(x) + b,
    f_aero = qbar S / m * C_body_from_stab(alpha) diag(1 + k) C_stab_from_body(alpha) c_body

with ``c_body`` the ADB's body-axis force coefficient (``F_body = qbar S c_body``),
``qbar = rho/2 TAS^2`` from the forecast ``p_s, T_s`` (Eq. 13), times ``1 + e_rho`` where the
density error is carried (:mod:`vairdata.estimation.state`), and
``TAS_body = C_body_from_ned (V_NED - W_forecast - delta) + Delta`` (Eq. 15-16). ``k`` are
the relative errors of the stability-axis coefficients (drag, side force, lift side;
:mod:`vairdata.estimation.state`). Where the ADB's drag reads ``aero/cl-squared`` the lift
error acts on that induced drag too (``FilterConfig.aero_error_induced_drag``): a lift
``1 + k_z`` times the ADB's changes the drag by ``C_Di ((1 + k_z)^2 - 1)`` along the
wind-axis drag direction.

Linearisation (``FilterConfig.jacobian_lowpass_s``): the Jacobian is taken at the mean
flow (the estimate with the Dryden gust states set to zero; the gusts enter as a
perturbation of the mean flow), and its force-proportional terms (the coefficient in the
dynamic-pressure part of the airspeed columns, the aero-error columns) are low-passed
over the previous samples, so that the gain does not share the current prediction's noise
with the innovation (docs/estimation.md). The predicted force is the full nonlinear model
at the estimate.

Noise: ``R = sigma_f^2 + (f_model_rel |f_pred|)^2`` per axis. A non-finite axis (a
dropout, or a frozen axis withheld by the screening) is left out: the update uses the
others, its NIS with as many degrees of freedom.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from vairdata.estimation import state as st
from vairdata.estimation.aero_eval import SC_IND, eval_force_coefficients
from vairdata.estimation.airdata import tas_from_state
from vairdata.estimation.jitcall import call
from vairdata.estimation.layout import (
    M_CACHE,
    M_LP_SET,
    U_A,
    U_ALT,
    U_CTRL,
    U_P,
    U_Q,
    U_R,
    U_RHO,
    U_SM,
    U_T,
    U_TSIG,
    U_WE,
    U_WN,
)


@njit(cache=True, inline="always")
def tas_body(x: Any, u: Any, out: Any) -> None:
    """Body TAS vector of Eq. 15-16 into ``out`` (3,)."""
    tn = x[st.V_N] - u[U_WN] - x[st.DELTA_N]
    te = x[st.V_E] - u[U_WE] - x[st.DELTA_E]
    td = x[st.V_D]
    for i in range(3):
        out[i] = u[3 * i] * tn + u[3 * i + 1] * te + u[3 * i + 2] * td + x[st.DU + i]


@njit(cache=True)
def specific_force(
    x: Any, u: Any, n_aero: int, v_min: float, prog: Any, aw: Any, f: Any, H: Any,
    jacobian: bool | np.bool_, i_rho: int, induced_scaled: int, dmach: float, dfdm: Any,
) -> None:  # fmt: skip
    """Predicted aerodynamic specific force into f (3,) and, with ``jacobian``, d f / d x into H (3, n)
    and the force's Mach derivative at fixed airspeed into ``dfdm`` (3,).

    Denominators of the air-data Jacobian are held at ``v_min`` (finite at release);
    ``i_rho``: the index of the density error ``e_rho`` (-1: not carried); ``induced_scaled``
    (``FilterConfig.aero_error_induced_drag_scaled``): the induced drag's change is times
    ``1 + k_x`` too; ``dmach``: added to the Mach number the ADB is evaluated at (the Mach
    linearisation's points, :func:`measure`; 0 otherwise).
    """
    uvw, J, ao, sc = aw.uvw, aw.J, aw.coef, aw.scratch
    tas_body(x, u, uvw)
    uu, vv, ww = uvw[0], uvw[1], uvw[2]
    V2 = uu * uu + vv * vv + ww * ww
    V = math.sqrt(V2)
    alpha = math.atan2(ww, uu)
    beta = math.asin(max(-1.0, min(1.0, vv / V))) if V > 0 else 0.0
    V2r = max(V2, v_min * v_min)
    Vr = math.sqrt(V2r)
    uw2 = max(uu * uu + ww * ww, v_min * v_min)
    uw = math.sqrt(uw2)
    # d (TAS, alpha, beta) / d (u, v, w) (Eq. 17)
    J[0, 0], J[0, 1], J[0, 2] = uu / Vr, vv / Vr, ww / Vr
    J[1, 0], J[1, 1], J[1, 2] = -ww / uw2, 0.0, uu / uw2
    J[2, 0], J[2, 1], J[2, 2] = -vv * uu / (V2r * uw), uw / V2r, -vv * ww / (V2r * uw)
    a_s = u[U_A]
    call(eval_force_coefficients, (
        prog.code, prog.pool, prog.ipool, prog.frame, prog.term_scale, prog.span, prog.chord,
        prog.uses_clsq, alpha, beta, V / a_s + dmach, V, u[U_ALT], u[U_P], u[U_Q], u[U_R], u[U_CTRL:],
        prog.others, aw.regs, aw.grads, aw.vars, sc, aw.iscratch, ao, 4 if jacobian else 0,
    ))  # fmt: skip
    rho_half = u[U_RHO] * (1.0 + x[i_rho]) if i_rho >= 0 else u[U_RHO]
    qbar = rho_half * V * V
    sm = u[U_SM]
    ca, sa = math.cos(alpha), math.sin(alpha)
    c0, c1, c2 = ao[0, 0], ao[0, 1], ao[0, 2]
    dva = ao[4, 0] + ao[3, 0] / a_s
    dvb = ao[4, 1] + ao[3, 1] / a_s
    dvc = ao[4, 2] + ao[3, 2] / a_s
    if n_aero:
        # stability axes: C_stab = M^T c, M = C_body_from_stab(alpha) (Eq. 11)
        cs0, cs1, cs2 = ca * c0 + sa * c2, c1, -sa * c0 + ca * c2
        k0, k1, k2 = x[st.K_X], x[st.K_Y], x[st.K_Z]
        s0, s1, s2 = 1.0 + k0, 1.0 + k1, 1.0 + k2
        e0, e1, e2 = s0 * cs0, s1 * cs1, s2 * cs2
        # induced drag of the corrected lift: the program left C_Di and its derivatives in
        # sc[SC_IND:] (zero without aero/cl-squared terms)
        cdi = sc[SC_IND]
        lam = 1.0 + k2
        fac = lam * lam - 1.0
        fac_x = fac  # the unscaled change: its k_x derivative with induced_scaled
        if induced_scaled:
            fac = s0 * fac
        cbt, sbt = math.cos(beta), math.sin(beta)
        dd = cdi * fac
        e0 -= cbt * dd
        e1 -= sbt * dd
        ce0, ce1, ce2 = ca * e0 - sa * e2, e1, sa * e0 + ca * e2
        # dM @ c_err and dM^T @ c, dM = d M / d alpha
        m0, m2 = -sa * e0 - ca * e2, ca * e0 - sa * e2
        t0, t2 = -sa * c0 + ca * c2, -ca * c0 - sa * c2
        # M diag(s) (dM^T c + M^T d_alpha) etc.
        a0 = t0 + (ca * ao[1, 0] + sa * ao[1, 2])
        a2 = t2 + (-sa * ao[1, 0] + ca * ao[1, 2])
        dca0 = m0 + (ca * s0 * a0 - sa * s2 * a2)
        dca1 = s1 * ao[1, 1]
        dca2 = m2 + (sa * s0 * a0 + ca * s2 * a2)
        b0 = ca * ao[2, 0] + sa * ao[2, 2]
        b2 = -sa * ao[2, 0] + ca * ao[2, 2]
        dcb0, dcb1, dcb2 = ca * s0 * b0 - sa * s2 * b2, s1 * ao[2, 1], sa * s0 * b0 + ca * s2 * b2
        w0 = ca * dva + sa * dvc
        w2 = -sa * dva + ca * dvc
        dcv0, dcv1, dcv2 = ca * s0 * w0 - sa * s2 * w2, s1 * dvb, sa * s0 * w0 + ca * s2 * w2
        # + M (drag_dir fac dC_Di/d.) and the beta derivative of drag_dir
        va = -fac * sc[SC_IND + 1]
        dca0 += ca * cbt * va
        dca1 += sbt * va
        dca2 += sa * cbt * va
        vb = -fac * sc[SC_IND + 2]
        vb0, vb1 = cbt * vb + sbt * dd, sbt * vb - cbt * dd
        dcb0 += ca * vb0
        dcb1 += vb1
        dcb2 += sa * vb0
        vv = -fac * (sc[SC_IND + 4] + sc[SC_IND + 3] / a_s)
        dcv0 += ca * cbt * vv
        dcv1 += sbt * vv
        dcv2 += sa * cbt * vv
        # the Mach part alone (airspeed fixed), as the airspeed's above
        w0 = ca * ao[3, 0] + sa * ao[3, 2]
        w2 = -sa * ao[3, 0] + ca * ao[3, 2]
        vv = -fac * sc[SC_IND + 3]
        dcm0 = ca * s0 * w0 - sa * s2 * w2 + ca * cbt * vv
        dcm1 = s1 * ao[3, 1] + sbt * vv
        dcm2 = sa * s0 * w0 + ca * s2 * w2 + sa * cbt * vv
    else:
        ce0, ce1, ce2 = c0, c1, c2
        dca0, dca1, dca2 = ao[1, 0], ao[1, 1], ao[1, 2]
        dcb0, dcb1, dcb2 = ao[2, 0], ao[2, 1], ao[2, 2]
        dcv0, dcv1, dcv2 = dva, dvb, dvc
        dcm0, dcm1, dcm2 = ao[3, 0], ao[3, 1], ao[3, 2]
    sq = sm * qbar
    f[0], f[1], f[2] = sq * ce0, sq * ce1, sq * ce2
    if not jacobian:
        return
    dfdm[0], dfdm[1], dfdm[2] = sq * dcm0, sq * dcm1, sq * dcm2
    dq = 2.0 * rho_half * V
    H[:, :] = 0.0
    ce = (ce0, ce1, ce2)
    dcv = (dcv0, dcv1, dcv2)
    dca = (dca0, dca1, dca2)
    dcb = (dcb0, dcb1, dcb2)
    for i in range(3):
        g0 = ce[i] * dq + qbar * dcv[i]
        g1 = qbar * dca[i]
        g2 = qbar * dcb[i]
        D0 = sm * (g0 * J[0, 0] + g1 * J[1, 0] + g2 * J[2, 0])
        D1 = sm * (g0 * J[0, 1] + g1 * J[1, 1] + g2 * J[2, 1])
        D2 = sm * (g0 * J[0, 2] + g1 * J[1, 2] + g2 * J[2, 2])
        for j in range(3):
            H[i, j] = D0 * u[j] + D1 * u[3 + j] + D2 * u[6 + j]
        H[i, st.DELTA_N] = -H[i, 0]
        H[i, st.DELTA_E] = -H[i, 1]
        H[i, st.DU] = D0
        H[i, st.DV] = D1
        H[i, st.DW] = D2
    if n_aero:
        H[0, st.K_X], H[0, st.K_Y], H[0, st.K_Z] = sq * ca * cs0, 0.0, -sq * sa * cs2
        H[1, st.K_X], H[1, st.K_Y], H[1, st.K_Z] = 0.0, sq * cs1, 0.0
        H[2, st.K_X], H[2, st.K_Y], H[2, st.K_Z] = sq * sa * cs0, 0.0, sq * ca * cs2
        kz = sq * cdi * 2.0 * lam  # d(dC_drag)/dk_z along M @ drag_dir
        if induced_scaled:
            kz *= s0
            kx = sq * cdi * fac_x  # d(dC_drag)/dk_x along M @ drag_dir
            H[0, st.K_X] -= kx * ca * cbt
            H[1, st.K_X] -= kx * sbt
            H[2, st.K_X] -= kx * sa * cbt
        H[0, st.K_Z] -= kz * ca * cbt
        H[1, st.K_Z] -= kz * sbt
        H[2, st.K_Z] -= kz * sa * cbt
    if i_rho >= 0:  # f is proportional to 1 + e_rho
        for i in range(3):
            H[i, i_rho] = sq * ce[i] / (1.0 + x[i_rho])


@njit(cache=True, inline="always")
def _lowpass_terms(
    x_j: Any, u: Any, f_j: Any, H: Any, dt: float, cfg: Any, mem: Any, update: bool, aw: Any, now: Any
) -> None:
    """H (taken at ``x_j``, where the force is ``f_j``) with its force-proportional terms from
    the low-pass ``mem.lowpass`` of the previous samples'; with ``update`` this sample's terms
    (``now``, (12,): force / (qbar S/m), then the aero-error columns / (qbar S/m)) folded in."""
    uvw = aw.uvw
    tas_body(x_j, u, uvw)
    V = math.sqrt(uvw[0] ** 2 + uvw[1] ** 2 + uvw[2] ** 2)
    Vr = math.sqrt(max(V * V, cfg.tas_min * cfg.tas_min))
    sq = u[U_SM] * u[U_RHO] * V * V
    low = mem.lowpass
    for m in range(12):
        now[m] = 0.0
    if sq > 0.0:
        for i in range(3):
            now[i] = f_j[i] / sq
            if cfg.n_aero:
                for c in range(3):
                    now[3 + 3 * i + c] = H[i, st.K_X + c] / sq
    if mem.status[M_LP_SET] == 0:
        for m in range(12):
            low[m] = now[m]
    dq = 2.0 * u[U_RHO] * V
    for i in range(3):
        d = u[U_SM] * dq * (low[i] - now[i]) / Vr
        D0, D1, D2 = d * uvw[0], d * uvw[1], d * uvw[2]
        for j in range(3):
            H[i, j] += D0 * u[j] + D1 * u[3 + j] + D2 * u[6 + j]
        H[i, st.DELTA_N] = -H[i, 0]
        H[i, st.DELTA_E] = -H[i, 1]
        H[i, st.DU] += D0
        H[i, st.DV] += D1
        H[i, st.DW] += D2
        if cfg.n_aero:
            for c in range(3):
                H[i, st.K_X + c] = sq * low[3 + 3 * i + c]
        if cfg.i_rho >= 0:  # the density column is the force over (1 + e_rho)
            H[i, cfg.i_rho] = sq * low[i] / (1.0 + x_j[cfg.i_rho])
    if update:
        a = math.exp(-dt / cfg.lowpass_s)
        for m in range(12):
            low[m] = a * low[m] + (1.0 - a) * now[m]
        mem.status[M_LP_SET] = 1


@njit(cache=True)
def linearise(
    x: Any, u: Any, cfg: Any, mem: Any, dt: float, update_lowpass: bool, prog: Any, aw: Any, wk: Any,
    f: Any, H: Any,
) -> None:  # fmt: skip
    """The aerodynamic force at x into f and its Jacobian at the mean flow into H (the
    force-proportional terms low-passed where ``cfg.lowpass_s > 0``)."""
    xm, fm = wk.x_mean, wk.f_mean
    for i in range(x.shape[0]):
        xm[i] = x[i]
    for i in range(5):
        xm[st.DU + i] = 0.0
    # through its address (jitcall.call): one compilation of specific_force, not one in each caller
    call(
        specific_force,
        (xm, u, cfg.n_aero, cfg.tas_min, prog, aw, fm, H, np.bool_(True), cfg.i_rho, cfg.induced_scaled,
         0.0, wk.dfdm),
    )
    if cfg.lowpass_s > 0.0:
        _lowpass_terms(xm, u, fm, H, dt, cfg, mem, update_lowpass, aw, wk.terms)
    call(
        specific_force,
        (x, u, cfg.n_aero, cfg.tas_min, prog, aw, f, H, np.bool_(False), cfg.i_rho, cfg.induced_scaled,
         0.0, wk.dfdm),
    )


@njit(cache=True, inline="always")
def _mach_linearisation(
    u: Any, P: Any, cfg: Any, prog: Any, aw: Any, wk: Any, H: Any, var: Any
) -> None:  # fmt: skip
    """The Mach column of ``H`` (at the mean flow ``wk.x_mean``, force ``wk.f_mean``) by
    statistical linear regression over the Mach uncertainty, and each axis's linearisation
    error variance into ``var`` (3,) (``FilterConfig.mach_statistical_linearisation``).

    ``sigma_M^2 = g^T P g / a^2 + (M sigma_T / 2T)^2`` (``g = d TAS / d x``; the forecast
    temperature's sigma moves the Mach lookup too); with ``h = sqrt(3) sigma_M`` the 3-point
    Gauss-Hermite rule gives the slope ``(f(M+h) - f(M-h)) / 2h``, which replaces the
    analytic ``d f / d M`` along ``d M / d x = g / a``, and the residual variance
    ``(f(M+h) + f(M-h) - 2 f(M))^2 / 18``.
    """
    xm, tas, J = wk.x_mean, wk.tas_vec, wk.tas_jac
    tas_from_state(xm, P, u, tas, wk.tas_cov, J)  # Eq. 15-16, its Jacobian and covariance
    V = math.sqrt(tas[0] ** 2 + tas[1] ** 2 + tas[2] ** 2)
    for i in range(3):
        var[i] = 0.0
    if V < cfg.tas_min:
        return
    a_s = u[U_A]
    var_v = 0.0  # g^T P g, g = d |TAS| / d x = TAS^T J / V
    for i in range(3):
        for j in range(3):
            var_v += tas[i] * wk.tas_cov[i, j] * tas[j]
    var_v /= V * V
    mach = V / a_s
    sig_m2 = max(var_v, 0.0) / (a_s * a_s) + (0.5 * mach * u[U_TSIG] / u[U_T]) ** 2
    h = math.sqrt(3.0 * sig_m2)
    if not h > 1e-9:
        return
    fp, fm_, f0, dfdm = wk.f_plus, wk.f_minus, wk.f_mean, wk.dfdm
    d0, d1, d2 = dfdm[0], dfdm[1], dfdm[2]  # the next calls do not touch dfdm (no Jacobian)
    no, na, vmin, ir, ind = np.bool_(False), cfg.n_aero, cfg.tas_min, cfg.i_rho, cfg.induced_scaled
    call(specific_force, (xm, u, na, vmin, prog, aw, fp, H, no, ir, ind, h, dfdm))
    call(specific_force, (xm, u, na, vmin, prog, aw, fm_, H, no, ir, ind, -h, dfdm))
    d = (d0, d1, d2)
    for i in range(3):
        c = fp[i] + fm_[i] - 2.0 * f0[i]
        var[i] = c * c / 18.0
        ds = ((fp[i] - fm_[i]) / (2.0 * h) - d[i]) / a_s  # slope change, per m/s of TAS
        if ds != 0.0:
            for a in range(J.shape[1]):
                H[i, a] += ds * (tas[0] * J[0, a] + tas[1] * J[1, a] + tas[2] * J[2, a]) / V


@njit(cache=True, inline="always")
def measure(
    x: Any, P: Any, u: Any, f_meas: Any, dt: float, cfg: Any, mem: Any, prog: Any, aw: Any, wk: Any
) -> int:  # fmt: skip
    """Innovation, Jacobian and noise of the finite accelerometer axes into ``wk.y``, ``wk.Hm``,
    ``wk.R`` (rows ``wk.rows``); returns their number.

    The linearisation is kept in ``mem.cache_f``, ``mem.cache_H`` for the next prediction
    (:func:`vairdata.estimation.update.apply_group` moves the force to the posterior).
    """
    n = x.shape[0]
    m = 0
    for i in range(3):
        if math.isfinite(f_meas[i]):
            wk.rows[m] = i
            m += 1
    if m == 0:
        return 0
    fa, Hc = mem.cache_f, mem.cache_H
    for i in range(n):
        wk.x_prior[i] = x[i]
    call(linearise, (x, u, cfg, mem, dt, True, prog, aw, wk, fa, Hc))
    mem.status[M_CACHE] = 1
    var = wk.f_var  # the Mach linearisation's error variance per axis (0 without it)
    for i in range(3):
        var[i] = 0.0
    if cfg.mach_slr:
        _mach_linearisation(u, P, cfg, prog, aw, wk, Hc, var)
    fp0, fp1, fp2 = fa[0] + x[st.B_X], fa[1] + x[st.B_Y], fa[2] + x[st.B_Z]
    rf = cfg.sigma_f**2 + (cfg.f_model_rel * math.sqrt(fp0 * fp0 + fp1 * fp1 + fp2 * fp2)) ** 2
    fp = (fp0, fp1, fp2)
    for i in range(3):
        mem.innovation[3 + i] = f_meas[i] - fp[i]
    wk.Hm[:, :] = 0.0
    wk.R[:, :] = 0.0
    for r in range(m):
        i = wk.rows[r]
        for j in range(n):
            wk.Hm[r, j] = Hc[i, j]
        wk.Hm[r, st.B_X + i] = 1.0
        wk.R[r, r] = rf + var[i]
        wk.y[r] = f_meas[i] - fp[i]
    return m
