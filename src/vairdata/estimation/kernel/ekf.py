"""The advanced-VAD EKF step in nopython mode (numba), identical to the Python ``VadEkf``.

The prediction and the update are those of :class:`vairdata.estimation.vad_ekf.VadEkf`
(paper Sec. IV.A, Eq. 8, 19, 23; the model of :mod:`vairdata.estimation.model`), written
over flat arrays:

- the per-sample model inputs (Eq. 18) are one row of a float matrix (:data:`U_COLUMNS`),
  built by :func:`input_matrix` from a :class:`~vairdata.estimation.inputs.FlightInputs`
  or from a list of ``StepInput``;
- the aerodynamic model is the vehicle's ADB flattened by
  :func:`~vairdata.estimation.kernel.aero_program.compile_vehicle`;
- the filter's mutable state (``x``, ``P``, the gate counters, the cached force
  linearisation reused by the next prediction) lives in preallocated arrays, so a step
  allocates nothing.

Algebraically identical, cheaper forms (so results agree with the Python filter to
rounding, not bit for bit):

- ``F P F^T`` skips the zeros of F (the transition is the identity plus a few blocks);
- the Joseph update ``(I - K H) P (I - K H)^T + K R K^T`` is evaluated as
  ``P - K (H P) - (K (H P))^T + K S K^T`` with ``S = H P H^T + R``: the same matrix for
  any gain (so also with the consider rows of K set to zero), in O(n^2 m) instead of
  O(n^3);
- 3x3 inverses by the adjugate.

``force_iterations > 1`` (the iterated force update) is not implemented here; the
wrappers refuse such a configuration (:class:`NotImplementedError`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from vairdata.constants import GAMMA_AIR, R_AIR
from vairdata.estimation import state as st
from vairdata.estimation.kernel.aero_program import SC_IND, eval_force_coefficients

FloatArray = NDArray[np.float64]
SQRT3 = math.sqrt(3.0)

#: Columns of the per-sample input matrix.
U_COLUMNS: tuple[str, ...] = (
    *(f"C_bn_{i}{j}" for i in range(3) for j in range(3)),
    "wind_n", "wind_e", "temperature", "pressure", "g", "altitude", "p", "q", "r", "s_over_m",
    "omega_n", "omega_e", "omega_d", "v_down_meas", "a_sound", "rho_half", "turb_sigma",
)  # fmt: skip
U_WN, U_WE, U_T, U_PS, U_G, U_ALT, U_P, U_Q, U_R, U_SM = range(9, 19)
U_OM, U_VD, U_A, U_RHO, U_TURB = 19, 22, 23, 24, 25
U_CTRL = 26

# Config vector.
C_SV, C_SF, C_FREL, C_ACC, C_INSRW, C_BRW, C_AERORW, C_TASMIN, C_GATE, C_RECOV, C_LEN = range(11)
C_WSIG_E, C_WSIG_N, C_WSCALE_E, C_WSCALE_N = range(11, 15)
C_JLP = 15  # jacobian_lowpass_s
C_KW = 16  # 16-18: share of the gain of k_x, k_y, k_z (1 estimate, 0 consider, partial)
N_CFG = 19
# Flags vector.
F_NAERO, F_BIAS, F_CONSIDER, F_FORM_SCALE, F_MEAN_FLOW = range(5)
# Filter scalars: rejected (2), cache valid, quality, nis (2), innovation (6), low-pass of
# the Jacobian's force-proportional terms: set (1) and its 12 values (jacobian_lowpass_s)
S_REJ, S_CACHE, S_QUAL, S_NIS, S_INNOV, S_LP_SET, S_LP = 0, 2, 3, 4, 6, 12, 13
N_SCAL = 25

Q_GATE_V = 1
Q_GATE_F = 2
Q_LOW_TAS = 4
Q_MISSING = 8
Q_DIVERGED = 16


# --------------------------------------------------------------------------------------
# Exact discrete blocks (model.dryden_discrete, model.gauss_markov_transition)
# --------------------------------------------------------------------------------------
@njit(cache=True)
def _int_pow_exp(n: int, x: float) -> float:
    if x < 0.05:
        total, term = 0.0, 1.0
        for k in range(25):  # as atmosphere.turbulence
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
def dryden_discrete(
    dt: float, tas: float, sigma: float, length_m: float, Phi: FloatArray, Q: FloatArray
) -> None:
    """Exact Dryden transition and noise into Phi, Q (as ``DrydenTurbulence.discrete``)."""
    x = dt * tas / length_m
    e1 = math.exp(-x)
    c = 1.0 - SQRT3
    Phi[:, :] = 0.0
    Q[:, :] = 0.0
    for i in range(5):
        Phi[i, i] = e1
    Phi[1, 3] = c * x * e1
    Phi[2, 4] = c * x * e1
    i0, i1, i2 = _int_pow_exp(0, x), _int_pow_exp(1, x), _int_pow_exp(2, x)
    s2 = sigma * sigma
    Q[0, 0] = s2 * 2.0 * i0
    q_main = s2 * (3.0 * i0 + 2.0 * SQRT3 * c * i1 + c * c * i2)
    q_cross = s2 * (SQRT3 * i0 + c * i1)
    for m, a in ((1, 3), (2, 4)):
        Q[m, m] = q_main
        Q[m, a] = q_cross
        Q[a, m] = q_cross
        Q[a, a] = s2 * i0


# --------------------------------------------------------------------------------------
# Model (model.tas_body, air_data_scalar, specific_force)
# --------------------------------------------------------------------------------------
@njit(cache=True)
def _tas_body(x: FloatArray, u: FloatArray, out: FloatArray) -> None:
    tn = x[0] - u[U_WN] - x[4]
    te = x[1] - u[U_WE] - x[3]
    td = x[2]
    for i in range(3):
        out[i] = u[3 * i] * tn + u[3 * i + 1] * te + u[3 * i + 2] * td + x[5 + i]


@njit(cache=True)
def _norm3(v: FloatArray) -> float:
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


@njit(cache=True)
def specific_force(
    x: FloatArray,
    u: FloatArray,
    n_aero: int,
    scale_form: bool,
    v_min: float,
    prog: Any,
    others: FloatArray,
    aw: Any,
    f: FloatArray,
    H: FloatArray,
    jacobian: bool = True,
) -> None:
    """Predicted specific force (Eq. 12-14, 19) into f (3,) and its Jacobian into H (3, n).

    ``jacobian`` False: the force only (the ADB program without its derivatives; H untouched).

    With ``n_aero`` the aero-error states enter in the bias form with ``c_ref = |C_stab|``
    at this x (``auto_ref``) unless ``scale_form`` (``diag(1 + k) C_stab``).
    """
    code, pool, ipool, frame, term_scale, span, chord, uses_clsq = prog
    rv, rg, var, sc, si, ao, uvw, J = aw
    _tas_body(x, u, uvw)
    uu, vv, ww = uvw[0], uvw[1], uvw[2]
    V2 = uu * uu + vv * vv + ww * ww
    V = math.sqrt(V2)
    alpha = math.atan2(ww, uu)
    beta = math.asin(max(-1.0, min(1.0, vv / V))) if V > 0 else 0.0
    V2r = max(V2, v_min * v_min)
    Vr = math.sqrt(V2r)
    uw2 = max(uu * uu + ww * ww, v_min * v_min)
    uw = math.sqrt(uw2)
    J[0, 0], J[0, 1], J[0, 2] = uu / Vr, vv / Vr, ww / Vr
    J[1, 0], J[1, 1], J[1, 2] = -ww / uw2, 0.0, uu / uw2
    J[2, 0], J[2, 1], J[2, 2] = -vv * uu / (V2r * uw), uw / V2r, -vv * ww / (V2r * uw)
    a_s = u[U_A]
    mach = V / a_s
    eval_force_coefficients(
        code,
        pool,
        ipool,
        frame,
        term_scale,
        span,
        chord,
        uses_clsq,
        alpha,
        beta,
        mach,
        V,
        u[U_ALT],
        u[U_P],
        u[U_Q],
        u[U_R],
        u[U_CTRL:],
        others,
        rv,
        rg,
        var,
        sc,
        si,
        ao,
        4 if jacobian else 0,
    )
    qbar = u[U_RHO] * V * V
    sm = u[U_SM]
    ca, sa = math.cos(alpha), math.sin(alpha)
    c0, c1, c2 = ao[0, 0], ao[0, 1], ao[0, 2]
    dva = ao[4, 0] + ao[3, 0] / a_s
    dvb = ao[4, 1] + ao[3, 1] / a_s
    dvc = ao[4, 2] + ao[3, 2] / a_s
    if n_aero:
        cs0 = ca * c0 + sa * c2
        cs1 = c1
        cs2 = -sa * c0 + ca * c2
        k0, k1, k2 = x[st.K_X], x[st.K_Y], x[st.K_Z]
        if scale_form:
            r0, r1, r2 = cs0, cs1, cs2  # column factor of the aero-error Jacobian
            s0, s1, s2 = 1.0 + k0, 1.0 + k1, 1.0 + k2
            e0, e1, e2 = s0 * cs0, s1 * cs1, s2 * cs2
        else:
            r0, r1, r2 = abs(cs0), abs(cs1), abs(cs2)
            s0, s1, s2 = 1.0, 1.0, 1.0
            e0, e1, e2 = cs0 + k0 * r0, cs1 + k1 * r1, cs2 + k2 * r2
        # Induced drag of the corrected lift (model.specific_force, ``induced_drag``): the
        # program left C_Di and its derivatives in sc[SC_IND:]; zero when the ADB has no
        # aero/cl-squared terms or the program was compiled without them.
        cdi = sc[SC_IND]
        sign_cl = 1.0 if cs2 <= 0.0 else -1.0
        if scale_form:
            lam, dlam = 1.0 + k2, 1.0
        else:
            lam, dlam = 1.0 - k2 * sign_cl, -sign_cl
        fac = lam * lam - 1.0
        cbt, sbt = math.cos(beta), math.sin(beta)
        dd = cdi * fac
        e0 -= cbt * dd
        e1 -= sbt * dd
        ce0, ce1, ce2 = ca * e0 - sa * e2, e1, sa * e0 + ca * e2
        # dM @ c_err, dM = [[-sa, 0, -ca], [0, 0, 0], [ca, 0, -sa]]
        m0, m2 = -sa * e0 - ca * e2, ca * e0 - sa * e2
        # dM^T @ c: [-sa c0 + ca c2, 0, -ca c0 - sa c2]
        t0, t2 = -sa * c0 + ca * c2, -ca * c0 - sa * c2
        if scale_form:
            # MK @ (dM^T c + M^T d_a);  MK = M diag(s)
            a0 = t0 + (ca * ao[1, 0] + sa * ao[1, 2])
            a1 = ao[1, 1]
            a2 = t2 + (-sa * ao[1, 0] + ca * ao[1, 2])
            dca0 = m0 + (ca * s0 * a0 - sa * s2 * a2)
            dca1 = s1 * a1
            dca2 = m2 + (sa * s0 * a0 + ca * s2 * a2)
            b0 = ca * ao[2, 0] + sa * ao[2, 2]
            b2 = -sa * ao[2, 0] + ca * ao[2, 2]
            dcb0, dcb1, dcb2 = ca * s0 * b0 - sa * s2 * b2, s1 * ao[2, 1], sa * s0 * b0 + ca * s2 * b2
            w0 = ca * dva + sa * dvc
            w2 = -sa * dva + ca * dvc
            dcv0, dcv1, dcv2 = ca * s0 * w0 - sa * s2 * w2, s1 * dvb, sa * s0 * w0 + ca * s2 * w2
        else:
            dca0 = m0 + (ca * t0 - sa * t2) + ao[1, 0]
            dca1 = ao[1, 1]
            dca2 = m2 + (sa * t0 + ca * t2) + ao[1, 2]
            dcb0, dcb1, dcb2 = ao[2, 0], ao[2, 1], ao[2, 2]
            dcv0, dcv1, dcv2 = dva, dvb, dvc
        # + M @ (drag_dir * fac * dC_Di/d.) (and the beta derivative of drag_dir)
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
    else:
        ce0, ce1, ce2 = c0, c1, c2
        dca0, dca1, dca2 = ao[1, 0], ao[1, 1], ao[1, 2]
        dcb0, dcb1, dcb2 = ao[2, 0], ao[2, 1], ao[2, 2]
        dcv0, dcv1, dcv2 = dva, dvb, dvc
    sq = sm * qbar
    f[0], f[1], f[2] = sq * ce0, sq * ce1, sq * ce2
    if not jacobian:
        return
    dq = 2.0 * u[U_RHO] * V
    n = x.shape[0]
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
        H[0, st.K_X], H[0, st.K_Y], H[0, st.K_Z] = sq * ca * r0, 0.0, -sq * sa * r2
        H[1, st.K_X], H[1, st.K_Y], H[1, st.K_Z] = 0.0, sq * r1, 0.0
        H[2, st.K_X], H[2, st.K_Y], H[2, st.K_Z] = sq * sa * r0, 0.0, sq * ca * r2
        kz = sq * cdi * 2.0 * lam * dlam  # d(dC_drag)/dk_z along M @ drag_dir
        H[0, st.K_Z] -= kz * ca * cbt
        H[1, st.K_Z] -= kz * sbt
        H[2, st.K_Z] -= kz * sa * cbt
    _ = n


@njit(cache=True)
def _lowpass_terms(
    x_j: FloatArray, u: FloatArray, f_j: FloatArray, H: FloatArray, n_aero: int, dt: float, cfg: FloatArray,
    s: FloatArray, update_lowpass: bool, uvw: FloatArray, now: FloatArray,
) -> None:  # fmt: skip
    """``model.with_lowpassed_terms`` on H (taken at x_j, where the force is f_j), then, with
    ``update_lowpass``, this sample's terms folded into the low-pass kept in ``s[S_LP:]``
    (``uvw`` (3,) and ``now`` (12,): scratch)."""
    _tas_body(x_j, u, uvw)
    V = _norm3(uvw)
    v_min = cfg[C_TASMIN]
    Vr = math.sqrt(max(V * V, v_min * v_min))
    sq = u[U_SM] * u[U_RHO] * V * V
    for m in range(12):
        now[m] = 0.0
    if sq > 0.0:
        for i in range(3):
            now[i] = f_j[i] / sq
            if n_aero:
                for c in range(3):
                    now[3 + 3 * i + c] = H[i, st.K_X + c] / sq
    if s[S_LP_SET] == 0.0:
        for m in range(12):
            s[S_LP + m] = now[m]
    dq = 2.0 * u[U_RHO] * V
    for i in range(3):
        d = u[U_SM] * dq * (s[S_LP + i] - now[i]) / Vr
        D0, D1, D2 = d * uvw[0], d * uvw[1], d * uvw[2]
        for j in range(3):
            H[i, j] += D0 * u[j] + D1 * u[3 + j] + D2 * u[6 + j]
        H[i, st.DELTA_N] = -H[i, 0]
        H[i, st.DELTA_E] = -H[i, 1]
        H[i, st.DU] += D0
        H[i, st.DV] += D1
        H[i, st.DW] += D2
        if n_aero:
            for c in range(3):
                H[i, st.K_X + c] = sq * s[S_LP + 3 + 3 * i + c]
    if update_lowpass:
        a = math.exp(-dt / cfg[C_JLP])
        for m in range(12):
            s[S_LP + m] = a * s[S_LP + m] + (1.0 - a) * now[m]
        s[S_LP_SET] = 1.0


@njit(cache=True)
def force_and_jacobian(
    x: FloatArray,
    u: FloatArray,
    flags: Any,
    cfg: FloatArray,
    s: FloatArray,
    dt: float,
    update_lowpass: bool,
    prog: Any,
    others: FloatArray,
    aw: Any,
    w: Any,
    f: FloatArray,
    H: FloatArray,
) -> None:
    """``VadEkf._linearise``: the force at x into f, its Jacobian into H at x or, with
    ``flags[F_MEAN_FLOW]``, at the mean flow (x with the Dryden gust states zeroed; the force
    at x then from the ADB program without derivatives); with ``cfg[C_JLP] > 0`` the
    Jacobian's force-proportional terms low-passed (:func:`_lowpass_terms`)."""
    n_aero, scale_form = flags[F_NAERO], flags[F_FORM_SCALE] != 0
    v_min = cfg[C_TASMIN]
    lowpass = cfg[C_JLP] > 0.0
    if flags[F_MEAN_FLOW] == 0:
        specific_force(x, u, n_aero, scale_form, v_min, prog, others, aw, f, H)
        if lowpass:
            _lowpass_terms(x, u, f, H, n_aero, dt, cfg, s, update_lowpass, aw[6], w[19])
        return
    xr, f_r = w[18], w[20]
    for i in range(x.shape[0]):
        xr[i] = x[i]
    for i in range(5):
        xr[st.DU + i] = 0.0
    specific_force(xr, u, n_aero, scale_form, v_min, prog, others, aw, f_r, H)
    if lowpass:
        _lowpass_terms(xr, u, f_r, H, n_aero, dt, cfg, s, update_lowpass, aw[6], w[19])
    specific_force(x, u, n_aero, scale_form, v_min, prog, others, aw, f, H, False)


# --------------------------------------------------------------------------------------
# Filter step
# --------------------------------------------------------------------------------------
@njit(cache=True)
def _sym(P: FloatArray) -> None:
    n = P.shape[0]
    for i in range(n):
        for j in range(i + 1, n):
            m = 0.5 * (P[i, j] + P[j, i])
            P[i, j] = m
            P[j, i] = m


@njit(cache=True)
def _inv3(S: FloatArray, out: FloatArray) -> None:
    a, b, c = S[0, 0], S[0, 1], S[0, 2]
    d, e, f = S[1, 0], S[1, 1], S[1, 2]
    g, h, i = S[2, 0], S[2, 1], S[2, 2]
    A, B, C = e * i - f * h, -(d * i - f * g), d * h - e * g
    det = a * A + b * B + c * C
    inv = 1.0 / det
    out[0, 0], out[0, 1], out[0, 2] = A * inv, -(b * i - c * h) * inv, (b * f - c * e) * inv
    out[1, 0], out[1, 1], out[1, 2] = B * inv, (a * i - c * g) * inv, -(a * f - c * d) * inv
    out[2, 0], out[2, 1], out[2, 2] = C * inv, -(a * h - b * g) * inv, (a * e - b * d) * inv


@njit(cache=True)
def predict(
    dt: float,
    u: FloatArray,
    x: FloatArray,
    P: FloatArray,
    F: FloatArray,
    s: FloatArray,
    cache_f: FloatArray,
    cache_H: FloatArray,
    cfg: FloatArray,
    flags: Any,
    prog: Any,
    others: FloatArray,
    aw: Any,
    w: Any,
) -> None:
    """``VadEkf.predict``: propagate x, P over dt with the inputs u of the start sample."""
    n = x.shape[0]
    n_aero = flags[F_NAERO]
    fv, Hv, a, FP, Phi_t, Q_t, tmp3 = w[0], w[1], w[2], w[3], w[4], w[5], w[6]
    if s[S_CACHE] != 0.0:
        for j in range(3):
            fv[j] = cache_f[j]
        Hv[:, :] = cache_H
    else:
        force_and_jacobian(x, u, flags, cfg, s, dt, False, prog, others, aw, w, fv, Hv)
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
            A_ij = u[i] * Hv[0, j] + u[3 + i] * Hv[1, j] + u[6 + i] * Hv[2, j]
            F[i, j] += dt * A_ij
    # - skew(omega) on the velocity block
    F[0, 1] -= dt * (-om2)
    F[0, 2] -= dt * om1
    F[1, 0] -= dt * om2
    F[1, 2] -= dt * (-om0)
    F[2, 0] -= dt * (-om1)
    F[2, 1] -= dt * om0
    # Gauss-Markov wind error (exact)
    rate_e = abs(u[U_VD]) * dt / cfg[C_WSCALE_E]
    rate_n = abs(u[U_VD]) * dt / cfg[C_WSCALE_N]
    phi_e, phi_n = math.exp(-rate_e), math.exp(-rate_n)
    q_e = cfg[C_WSIG_E] ** 2 * -math.expm1(-2.0 * rate_e)
    q_n = cfg[C_WSIG_N] ** 2 * -math.expm1(-2.0 * rate_n)
    F[st.DELTA_E, st.DELTA_E] = phi_e
    F[st.DELTA_N, st.DELTA_N] = phi_n
    _tas_body(x, u, tmp3)
    V = _norm3(tmp3)
    dryden_discrete(dt, max(V, cfg[C_TASMIN]), u[U_TURB], cfg[C_LEN], Phi_t, Q_t)
    for i in range(5):
        for j in range(5):
            F[5 + i, 5 + j] = Phi_t[i, j]
    for i in range(3):
        for j in range(3):
            F[st.E_N + i, st.B_X + j] = dt * u[3 * j + i]
    # mean
    xo = w[7]
    for i in range(n):
        xo[i] = x[i]
    for i in range(3):
        x[i] = xo[i] + dt * a[i]
    x[st.DELTA_E] = phi_e * xo[st.DELTA_E]
    x[st.DELTA_N] = phi_n * xo[st.DELTA_N]
    for i in range(5):
        acc = 0.0
        for j in range(5):
            acc += Phi_t[i, j] * xo[5 + j]
        x[5 + i] = acc
    for i in range(3):
        x[st.E_N + i] = xo[st.E_N + i] + dt * (
            u[i] * xo[st.B_X] + u[3 + i] * xo[st.B_Y] + u[6 + i] * xo[st.B_Z]
        )
    # P = F P F^T + Q (zeros of F skipped)
    FP[:, :] = 0.0
    for i in range(n):
        for k in range(n):
            fik = F[i, k]
            if fik != 0.0:
                for j in range(n):
                    FP[i, j] += fik * P[k, j]
    P[:, :] = 0.0
    for j in range(n):  # upper triangle (i <= j), mirrored below
        for k in range(n):
            fjk = F[j, k]
            if fjk != 0.0:
                for i in range(j + 1):
                    P[i, j] += FP[i, k] * fjk
    for j in range(n):
        for i in range(j + 1, n):
            P[i, j] = P[j, i]
    qv = cfg[C_ACC] * dt
    for i in range(3):
        P[i, i] += qv
        P[st.E_N + i, st.E_N + i] += cfg[C_INSRW] ** 2 * dt
        P[st.B_X + i, st.B_X + i] += cfg[C_BRW] ** 2 * dt
    P[st.DELTA_E, st.DELTA_E] += q_e
    P[st.DELTA_N, st.DELTA_N] += q_n
    for i in range(5):
        for j in range(5):
            P[5 + i, 5 + j] += Q_t[i, j]
    if n_aero:
        for i in range(3):
            P[st.K_X + i, st.K_X + i] += cfg[C_AERORW] ** 2 * dt


@njit(cache=True)
def _reopen(P: FloatArray, cfg: FloatArray) -> None:
    P[st.DELTA_E, st.DELTA_E] += cfg[C_WSIG_E] ** 2
    P[st.DELTA_N, st.DELTA_N] += cfg[C_WSIG_N] ** 2
    for i in range(3):
        P[i, i] += cfg[C_SV] ** 2


@njit(cache=True)
def _gate(g: int, nis: float, dt: float, s: FloatArray, P: FloatArray, cfg: FloatArray) -> tuple[bool, int]:
    s[S_NIS + g] = nis
    if nis <= cfg[C_GATE]:
        s[S_REJ + g] = 0.0
        return True, 0
    s[S_REJ + g] += dt
    if s[S_REJ + g] < cfg[C_RECOV]:
        return False, Q_GATE_V if g == 0 else Q_GATE_F
    _reopen(P, cfg)
    s[S_REJ + g] = 0.0
    return True, Q_DIVERGED


@njit(cache=True)
def _hp_s(H: FloatArray, P: FloatArray, R: FloatArray, HP: FloatArray, S: FloatArray) -> None:
    """HP = H P (3, n) and S = HP H^T + R (3, 3)."""
    n = P.shape[0]
    HP[:, :] = 0.0
    for i in range(3):
        for k in range(n):
            h = H[i, k]
            if h != 0.0:
                for j in range(n):
                    HP[i, j] += h * P[k, j]
    for i in range(3):
        for j in range(3):
            acc = 0.0
            for k in range(n):
                acc += HP[i, k] * H[j, k]
            S[i, j] = acc + R[i, j]


@njit(cache=True)
def _joseph(
    H: FloatArray, R: FloatArray, y: FloatArray, x: FloatArray, P: FloatArray, consider: int,
    cfg: FloatArray, w: Any,
) -> None:  # fmt: skip
    """Gain from the current P, Joseph-form covariance (expanded, see module notes), mean.

    The rows of the aero-error states flagged in ``consider`` are scaled by their share
    ``cfg[C_KW + i]``: 0 for consider (Schmidt) states, between 0 and 1 for partial-update
    states; the Joseph form is the covariance of whatever gain is applied.
    """
    n = x.shape[0]
    HP, S, Si, K, KS = w[8], w[9], w[10], w[11], w[12]
    _hp_s(H, P, R, HP, S)
    _inv3(S, Si)
    # K = P H^T S^-1 = (HP)^T S^-1
    for i in range(n):
        for j in range(3):
            K[i, j] = HP[0, i] * Si[0, j] + HP[1, i] * Si[1, j] + HP[2, i] * Si[2, j]
    if consider:
        for i in range(3):
            if (consider >> i) & 1:
                for j in range(3):
                    K[st.K_X + i, j] *= cfg[C_KW + i]
    for i in range(n):
        for j in range(3):
            KS[i, j] = K[i, 0] * S[0, j] + K[i, 1] * S[1, j] + K[i, 2] * S[2, j]
    for i in range(n):
        for j in range(i, n):  # upper triangle of the symmetric result, mirrored
            khp = K[i, 0] * HP[0, j] + K[i, 1] * HP[1, j] + K[i, 2] * HP[2, j]
            khp_t = K[j, 0] * HP[0, i] + K[j, 1] * HP[1, i] + K[j, 2] * HP[2, i]
            ksk = KS[i, 0] * K[j, 0] + KS[i, 1] * K[j, 1] + KS[i, 2] * K[j, 2]
            P[i, j] = P[i, j] - khp - khp_t + ksk
    for i in range(n):
        for j in range(i + 1, n):
            P[j, i] = P[i, j]
    for i in range(n):
        x[i] += K[i, 0] * y[0] + K[i, 1] * y[1] + K[i, 2] * y[2]


@njit(cache=True)
def update(
    dt: float,
    u: FloatArray,
    v_meas: FloatArray,
    f_meas: FloatArray,
    x: FloatArray,
    P: FloatArray,
    s: FloatArray,
    cache_f: FloatArray,
    cache_H: FloatArray,
    cfg: FloatArray,
    flags: Any,
    prog: Any,
    others: FloatArray,
    aw: Any,
    w: Any,
) -> int:
    """``VadEkf.update``: INS velocity group, then the specific-force group; returns quality."""
    n = x.shape[0]
    consider = flags[F_CONSIDER]
    Hm, R, y, HP, S, Si, xprior, fa = w[13], w[14], w[15], w[8], w[9], w[10], w[16], w[17]
    bits = 0
    s[S_NIS], s[S_NIS + 1] = math.nan, math.nan
    for i in range(6):
        s[S_INNOV + i] = math.nan
    s[S_CACHE] = 0.0  # the cached linearisation belongs to the sample whose force update set it
    if math.isfinite(v_meas[0]) and math.isfinite(v_meas[1]) and math.isfinite(v_meas[2]):
        Hm[:, :] = 0.0
        R[:, :] = 0.0
        for i in range(3):
            Hm[i, i] = 1.0
            Hm[i, st.E_N + i] = 1.0
            R[i, i] = cfg[C_SV] ** 2
            y[i] = v_meas[i] - x[i] - x[st.E_N + i]
            s[S_INNOV + i] = y[i]
        _hp_s(Hm, P, R, HP, S)
        _inv3(S, Si)
        nis = 0.0
        for i in range(3):
            for j in range(3):
                nis += y[i] * Si[i, j] * y[j]
        accept, b = _gate(0, nis, dt, s, P, cfg)
        if accept:
            _joseph(Hm, R, y, x, P, consider, cfg, w)
        bits |= b
    else:
        bits |= Q_MISSING
    if math.isfinite(f_meas[0]) and math.isfinite(f_meas[1]) and math.isfinite(f_meas[2]):
        for i in range(n):
            xprior[i] = x[i]
        force_and_jacobian(x, u, flags, cfg, s, dt, True, prog, others, aw, w, fa, cache_H)
        Hm[:, :] = cache_H
        for i in range(3):
            Hm[i, st.B_X + i] = 1.0
        fp0, fp1, fp2 = fa[0] + x[st.B_X], fa[1] + x[st.B_Y], fa[2] + x[st.B_Z]
        rf = cfg[C_SF] ** 2 + (cfg[C_FREL] * math.sqrt(fp0 * fp0 + fp1 * fp1 + fp2 * fp2)) ** 2
        R[:, :] = 0.0
        for i in range(3):
            R[i, i] = rf
        y[0], y[1], y[2] = f_meas[0] - fp0, f_meas[1] - fp1, f_meas[2] - fp2
        for i in range(3):
            s[S_INNOV + 3 + i] = y[i]
        _hp_s(Hm, P, R, HP, S)
        _inv3(S, Si)
        nis = 0.0
        for i in range(3):
            for j in range(3):
                nis += y[i] * Si[i, j] * y[j]
        accept, b = _gate(1, nis, dt, s, P, cfg)
        bits |= b
        for i in range(3):
            cache_f[i] = fa[i]
        s[S_CACHE] = 1.0
        if accept:
            _joseph(Hm, R, y, x, P, consider, cfg, w)
            # first-order force at the posterior, reused by the next prediction
            for i in range(3):
                acc = 0.0
                for j in range(n):
                    acc += cache_H[i, j] * (x[j] - xprior[j])
                cache_f[i] = fa[i] + acc
    else:
        bits |= Q_MISSING
    tmp3 = w[6]
    _tas_body(x, u, tmp3)
    if _norm3(tmp3) < cfg[C_TASMIN]:
        bits |= Q_LOW_TAS
    s[S_QUAL] = bits
    return bits


@njit(cache=True)
def filter_workspace(n: int) -> Any:
    """Preallocated scratch of the filter for ``n`` states (callable from compiled code)."""
    return (
        np.zeros(3),
        np.zeros((3, n)),
        np.zeros(3),
        np.zeros((n, n)),
        np.zeros((5, 5)),
        np.zeros((5, 5)),
        np.zeros(3),
        np.zeros(n),
        np.zeros((3, n)),
        np.zeros((3, 3)),
        np.zeros((3, 3)),
        np.zeros((n, 3)),
        np.zeros((n, 3)),
        np.zeros((3, n)),
        np.zeros((3, 3)),
        np.zeros(3),
        np.zeros(n),
        np.zeros(3),
        np.zeros(n),  # 18: the mean-flow state (force_and_jacobian)
        np.zeros(12),  # 19: the Jacobian's force-proportional terms now (_lowpass_terms)
        np.zeros(3),  # 20: the force at the mean flow
    )


def workspace(n: int, program: Any) -> tuple[tuple[Any, ...], tuple[Any, ...]]:
    """Preallocated scratch: (aero workspace, filter workspace)."""
    aw = (*program.workspace(), np.zeros((5, 3)), np.zeros(3), np.zeros((3, 3)))
    return aw, filter_workspace(n)


@njit(cache=True)
def run_kernel(
    time: FloatArray,
    U: FloatArray,
    v_meas: FloatArray,
    f_meas: FloatArray,
    x: FloatArray,
    P: FloatArray,
    dt_nominal: float,
    cfg: FloatArray,
    flags: Any,
    prog: Any,
    others: FloatArray,
    keep: bool,
    x_out: FloatArray,
    P_out: FloatArray,
    x_pred: FloatArray,
    P_pred: FloatArray,
    F_out: FloatArray,
    nis: FloatArray,
    innov: FloatArray,
    quality: Any,
    P_diag_only: bool,
    aw: Any,
    w: Any,
) -> None:
    """``run_ekf`` over a whole log (x, P hold the prior on entry, the last posterior on exit).

    ``P_diag_only``: ``P_out`` is (N, n) and receives the diagonal only (long logs).
    """
    N, n = time.shape[0], x.shape[0]
    F = np.eye(n)
    s = np.zeros(N_SCAL)
    cache_f = np.zeros(3)
    cache_H = np.zeros((3, n))
    for k in range(N):
        if k > 0:
            dt = time[k] - time[k - 1]
            predict(dt, U[k - 1], x, P, F, s, cache_f, cache_H, cfg, flags, prog, others, aw, w)
        else:
            dt = dt_nominal
            F[:, :] = 0.0
            for i in range(n):
                F[i, i] = 1.0
        if keep:
            x_pred[k] = x
            P_pred[k] = P
            F_out[k] = F
        quality[k] = update(
            dt, U[k], v_meas[k], f_meas[k], x, P, s, cache_f, cache_H, cfg, flags, prog, others, aw, w
        )
        x_out[k] = x
        if P_diag_only:
            for i in range(n):
                P_out[k, i] = P[i, i]
        else:
            P_out[k] = P
        nis[k, 0], nis[k, 1] = s[S_NIS], s[S_NIS + 1]
        for i in range(6):
            innov[k, i] = s[S_INNOV + i]


# --------------------------------------------------------------------------------------
# Python-side assembly
# --------------------------------------------------------------------------------------
def config_vectors(config: Any, wind_sigma: FloatArray, wind_scale_m: FloatArray) -> tuple[FloatArray, Any]:
    """(cfg float vector, flags tuple) of a :class:`FilterConfig`."""
    from vairdata.estimation.vad_ekf import chi2_3_quantile

    if int(config.force_iterations) > 1:
        raise NotImplementedError("force_iterations > 1 (iterated force update) is not in the kernel")
    cfg = np.zeros(N_CFG)
    cfg[C_SV], cfg[C_SF], cfg[C_FREL] = config.sigma_v_meas, config.sigma_f_meas, config.f_model_rel
    cfg[C_ACC], cfg[C_INSRW], cfg[C_BRW] = (
        config.accel_noise_psd,
        config.ins_velocity_rw,
        config.accel_bias_rw,
    )
    cfg[C_AERORW], cfg[C_TASMIN] = config.aero_scale_rw, config.tas_min
    cfg[C_GATE], cfg[C_RECOV] = chi2_3_quantile(config.gate_probability), config.gate_recovery_s
    cfg[C_LEN] = config.turbulence_length_m
    cfg[C_WSIG_E], cfg[C_WSIG_N] = config.carried_wind_sigma(wind_sigma)  # as in ``VadEkf``
    cfg[C_WSCALE_E], cfg[C_WSCALE_N] = float(wind_scale_m[0]), float(wind_scale_m[1])
    cfg[C_JLP] = config.jacobian_lowpass_s
    cfg[C_KW : C_KW + 3] = config.aero_update_weights
    n_aero = 3 if config.aero_error else 0
    flags = (
        n_aero,
        int(bool(n_aero) and config.aero_error_form == "bias"),
        # bit i: aero-error state i (k_x, k_y, k_z) is a consider or partial-update state
        sum(1 << i for i, c in enumerate(config.aero_consider_axes) if c) if n_aero else 0,
        int(bool(n_aero) and config.aero_error_form == "scale"),
        int(config.force_jacobian == "mean-flow"),
    )
    return cfg, flags


def prog_tuple(prog: Any) -> tuple[Any, ...]:
    """The numba-side form of an :class:`AeroProgram`."""
    return (
        prog.code,
        prog.pool,
        prog.ipool,
        prog.frame,
        prog.term_scale,
        prog.span_m,
        prog.chord_m,
        prog.uses_clsq,
    )


def input_matrix_from_steps(
    inputs: list[Any], turb_sigma: FloatArray, control_names: tuple[str, ...]
) -> FloatArray:
    """The (N, 26 + n_controls) input matrix from a list of ``StepInput``."""
    N = len(inputs)
    U = np.zeros((N, U_CTRL + len(control_names)))
    for k, u in enumerate(inputs):
        row = U[k]
        row[0:9] = np.asarray(u.C_bn, dtype=float).ravel()
        row[U_WN], row[U_WE], row[U_T], row[U_PS], row[U_G] = (
            u.wind_n,
            u.wind_e,
            u.temperature,
            u.pressure,
            u.g,
        )
        row[U_ALT], row[U_P], row[U_Q], row[U_R], row[U_SM] = u.altitude, u.p, u.q, u.r, u.s_over_m
        row[U_OM : U_OM + 3] = u.omega_c
        row[U_VD], row[U_A], row[U_RHO], row[U_TURB] = u.v_down_meas, u.a_sound, u.rho_half, turb_sigma[k]
        for j, name in enumerate(control_names):
            row[U_CTRL + j] = float(u.controls.get(name, 0.0))
    return U


def input_matrix(inp: Any, control_names: tuple[str, ...]) -> FloatArray:
    """The input matrix from a :class:`~vairdata.estimation.inputs.FlightInputs`, vectorised.

    Same values as ``FlightInputs.step_input`` (``a_sound``, ``rho_half`` as in ``StepInput``).
    """
    N = inp.time.shape[0]
    U = np.zeros((N, U_CTRL + len(control_names)))
    U[:, 0:9] = np.asarray(inp.C_bn, dtype=float).reshape(N, 9)
    U[:, U_WN], U[:, U_WE], U[:, U_T], U[:, U_PS] = inp.wind_n, inp.wind_e, inp.temperature, inp.pressure
    U[:, U_G], U[:, U_ALT] = inp.g, inp.alt
    U[:, U_P : U_P + 3] = inp.rates
    U[:, U_SM] = np.broadcast_to(inp.s_over_m, (N,))
    U[:, U_OM : U_OM + 3] = inp.omega_c
    vd = inp.v_meas[:, 2]
    U[:, U_VD] = np.where(np.isfinite(vd), vd, 0.0)
    U[:, U_A] = np.sqrt(GAMMA_AIR * R_AIR * U[:, U_T])
    U[:, U_RHO] = 0.5 * U[:, U_PS] / (R_AIR * U[:, U_T])
    U[:, U_TURB] = inp.turb_sigma
    for j, name in enumerate(control_names):
        if name in inp.controls:
            U[:, U_CTRL + j] = inp.controls[name]
    return U


class CompiledModel:
    """Everything the kernel needs for one (vehicle, representation, configuration)."""

    def __init__(
        self,
        vehicle: Any,
        config: Any,
        wind_sigma: FloatArray,
        wind_scale_m: FloatArray,
        representation: str | None = None,
    ) -> None:
        from vairdata.estimation.kernel.aero_program import compile_vehicle

        self.config = config
        self.program = compile_vehicle(
            vehicle, representation or config.representation, induced=config.aero_error_induced_drag
        )
        self.prog = prog_tuple(self.program)
        self.cfg, self.flags = config_vectors(config, wind_sigma, wind_scale_m)
        self.n = st.StateLayout(config.aero_error).n
        self.control_names = self.program.control_names

    def workspace(self) -> tuple[tuple[Any, ...], tuple[Any, ...]]:
        return workspace(self.n, self.program)


def _representation_of(ekf: Any) -> str:
    """The representation the Python filter's aero adapter evaluates (else the configuration's)."""
    return str(getattr(ekf.aero, "representation", None) or ekf.config.representation)


def _vehicle_of(aero: Any) -> Any:
    vehicle = getattr(aero, "vehicle", None)
    if vehicle is None or not hasattr(vehicle, "tables"):
        raise NotImplementedError("the kernel needs a vairdata.aero Vehicle (VehicleAero adapter)")
    return vehicle


def run_ekf_fast(
    ekf: Any,
    time: FloatArray,
    inputs: list[Any],
    v_meas: FloatArray,
    f_meas: FloatArray,
    turb_sigma: FloatArray,
    store_for_smoother: bool = True,
    *,
    U: FloatArray | None = None,
    model: CompiledModel | None = None,
) -> Any:
    """Drop-in for :func:`vairdata.estimation.vad_ekf.run_ekf`, on the compiled kernel.

    Same arguments and the same :class:`~vairdata.estimation.vad_ekf.EkfRun`; the prior
    comes from ``ekf.prior`` (the Python filter's own), the aerodynamic model from
    ``ekf.aero.vehicle`` with ``ekf.aero.representation`` (what the Python filter
    evaluates). ``U`` (the input matrix, e.g. from :func:`input_matrix`) and ``model`` may
    be passed to skip their construction. After the run ``ekf.x``, ``ekf.P`` hold the last posterior.

    Raises
    ------
    NotImplementedError
        If the aerodynamic model is not a vairdata Vehicle, or for a configuration or ADB
        construct the kernel does not implement; callers may fall back to ``run_ekf``.
    """
    from vairdata.estimation.vad_ekf import EkfRun

    if model is None:
        model = CompiledModel(
            _vehicle_of(ekf.aero), ekf.config, ekf.wind_sigma, ekf.wind_scale_m, _representation_of(ekf)
        )
    if U is None:
        U = input_matrix_from_steps(inputs, turb_sigma, model.control_names)
    N, n = time.shape[0], model.n
    keep = store_for_smoother
    x_out = np.empty((N, n))
    P_out = np.empty((N, n, n))
    x_pred = np.empty((N, n)) if keep else np.empty((0, n))
    P_pred = np.empty((N, n, n)) if keep else np.empty((0, n, n))
    F_out = np.empty((N, n, n)) if keep else np.empty((0, n, n))
    nis = np.full((N, 2), np.nan)
    innov = np.full((N, 6), np.nan)
    quality = np.zeros(N, dtype=np.int32)
    x0, P0 = ekf.prior(v_meas[0], float(turb_sigma[0]))
    x = np.array(x0, dtype=float)
    P = np.array(P0, dtype=float)
    dt_nominal = float(np.median(np.diff(time))) if N > 1 else 0.01
    aw, w = model.workspace()
    run_kernel(
        np.ascontiguousarray(time, dtype=float),
        np.ascontiguousarray(U),
        np.ascontiguousarray(v_meas, dtype=float),
        np.ascontiguousarray(f_meas, dtype=float),
        x,
        P,
        dt_nominal,
        model.cfg,
        model.flags,
        model.prog,
        model.program.other_values,
        keep,
        x_out,
        P_out,
        x_pred,
        P_pred,
        F_out,
        nis,
        innov,
        quality,
        False,
        aw,
        w,
    )
    ekf.x, ekf.P = x, P
    return EkfRun(x_out, P_out, x_pred, P_pred, F_out, nis, innov, quality)


def ekf_runner(
    ekf: Any,
    time: FloatArray,
    inputs: list[Any],
    v_meas: FloatArray,
    f_meas: FloatArray,
    store_for_smoother: bool = True,
) -> Callable[[FloatArray], Any]:
    """A function ``turb_sigma -> EkfRun``: :func:`run_ekf_auto` for repeated passes of one log.

    The compiled model and the input matrix are built once; each call sets the Dryden
    intensity column and runs the whole log from ``ekf.prior`` (e.g. the passes of
    :mod:`vairdata.estimation.turbulence_fit`). Falls back to the Python ``run_ekf`` as
    :func:`run_ekf_auto` does.
    """
    from vairdata.estimation.vad_ekf import run_ekf

    try:
        model = CompiledModel(
            _vehicle_of(ekf.aero), ekf.config, ekf.wind_sigma, ekf.wind_scale_m, _representation_of(ekf)
        )
    except NotImplementedError:
        return lambda turb_sigma: run_ekf(ekf, time, inputs, v_meas, f_meas, turb_sigma, store_for_smoother)
    U = input_matrix_from_steps(inputs, np.zeros(len(inputs)), model.control_names)

    def run(turb_sigma: FloatArray) -> Any:
        U[:, U_TURB] = turb_sigma
        return run_ekf_fast(
            ekf, time, inputs, v_meas, f_meas, turb_sigma, store_for_smoother, U=U, model=model
        )

    return run


def run_ekf_auto(
    ekf: Any,
    time: FloatArray,
    inputs: list[Any],
    v_meas: FloatArray,
    f_meas: FloatArray,
    turb_sigma: FloatArray,
    store_for_smoother: bool = True,
) -> Any:
    """:func:`run_ekf_fast` where the kernel applies, the Python ``run_ekf`` otherwise.

    Same signature and result as :func:`vairdata.estimation.vad_ekf.run_ekf`: a one-line
    switch for callers (``from vairdata.estimation.kernel.ekf import run_ekf_auto as run_ekf``).
    Falls back for an aero model that is not a vairdata Vehicle (e.g. a test's toy model), the
    ``spline`` representation, ``force_iterations > 1`` or an ADB construct the kernel lacks.
    """
    return ekf_runner(ekf, time, inputs, v_meas, f_meas, store_for_smoother)(turb_sigma)
