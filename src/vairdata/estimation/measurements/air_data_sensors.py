"""Measurement models of the air-data-system sensors (issue 21): vane, pitot, static port.

The ADS as measurement units of the filter (``--air-data fuse``): each sensor model gives
the predicted reading ``h`` and its gradient with respect to the body true-airspeed vector
``TAS_body = (u, v, w)`` (Eq. 15-16) and to the sensor's own error states
(:data:`vairdata.estimation.state.ADS_NAMES`); :func:`reading` chains it with
``dTAS_body/dx`` into a full Jacobian row, and :func:`fuse` applies the four units one row
at a time through :func:`vairdata.estimation.update.apply_group` and runs their fault tests.
Compiled (``njit``) and allocation-free, like the other measurement units.

- **Vane** (alpha or beta) on a boom ``l`` ahead of the CG: the local flow is
  ``(u, v + r l, w - q l)``; ``alpha_v = atan2(w_l, u)``, ``beta_v = asin(v_l / |TAS_l|)``;
  reading ``(1 + k) angle + b`` (upwash scale ``k``, bias ``b``).
- **Pitot**: ``pt = p F(M)``, ``M = |TAS| / sqrt(gamma R T)``; ``F`` isentropic below Mach 1,
  the Rayleigh pitot formula above (as :func:`vairdata.estimation.airdata.total_pressure`);
  reading ``pt + b`` (bias ``b``, Pa).
- **Static port**: ``ps = p + k qbar`` (position-error coefficient ``k``), ``qbar = gamma/2 p M^2``.

**Vane dynamics** (``ads_vane_frequency_hz > 0``, the default): a real vane is a lightly
damped spring-mass, ``theta'' + 2 zeta w_n theta' + w_n^2 theta = w_n^2 angle_local``, whose
natural frequency follows the aerodynamic spring, ``w_n = 2 pi f sqrt(qbar / qbar_ref)``;
turbulence rings it (a few tenths of a degree, time-correlated over ``1 / (zeta w_n)``, a
quarter of a second). Each vane's angle and rate are states (``A_VANE``): :func:`propagate_vanes`
moves them over a step with the exact transition of the second-order system for the local
angle held over the step (zero-order hold), driven by the filter's local angle, so their
covariance with the turbulence and velocity states is carried; the reading is then
``(1 + k) theta + b``. Without it (0) the reading is the local angle's and the ringing a
white noise of turbulence-dependent variance.

In the filter the static pressure is the forecast's at the logged altitude times ``1 + dp``
(state ``ads_dp``: the forecast's and the altimeter's error; the pitot and the port share
it, so together they measure Mach whatever the forecast's pressure). The pitot and the port
predictions go through the pneumatic lag ``ads_pressure_lag_s``: the lag's offset (lagged
minus unlagged reading) is driven by the reading's change between the posteriors of
consecutive samples, not by the filter's own corrections, and the Jacobian is the unlagged
one's (an early version lagged the whole prediction: the corrections then came back
through the lag and the static port overshot).

Fault detection and isolation (per sensor, on ``z = y / sqrt(S)`` before its update):
nothing below ``ads_qbar_min_pa`` (predicted qbar); ``ads_warmup_s`` of fusing before the
tests start; then, in blocks of ``ads_block_s``, a two-sided CUSUM of the block mean of
``z`` (``g = max(0, g +- zbar - k)``, alarm at ``h``) and a persistence test (``persist_n``
of the last ``persist_window`` blocks with at least half their samples rejected by the
per-sample gate, ten times wider during the warm-up); for the vanes and the pitot the
monitor's stuck test on moving variances (a reading that varies less than
``ads_stuck_ratio`` times its innovation while the prediction moves). A vane's exclusion is
provisional for ``ads_isolation_s``: if the pitot alarms meanwhile, the pitot is blamed (its
fault drags the airspeed and so the predicted angles) and the vane re-admitted. A rejected
reading is not fused; an alarm excludes the sensor for the rest of the flight (``Memory.ads_bits``:
the ``ads_quality`` bits, :data:`vairdata.estimation.ads_monitor.ADS_BITS`). While the alpha
vane and the pitot are both fused (each within the last second) the aero-error gain shares are
``ads_aero_error_mode``'s (the lift and drag errors learnt); after either is excluded or
stops, ``aero_error_mode``'s (the pure VAD with what the
ADS taught it).
"""

from __future__ import annotations

import math
from typing import Any

from numba import njit

from vairdata.constants import GAMMA_AIR, R_AIR
from vairdata.estimation import state as st
from vairdata.estimation.jitcall import call
from vairdata.estimation.layout import (
    ADS_F_SINCE,
    ADS_F_USED,
    ADS_MEM,
    U_A,
    U_PS,
    U_Q,
    U_R,
    U_RHO,
    U_T,
    U_TURB,
)
from vairdata.estimation.layout import int64 as _int64
from vairdata.estimation.measurements.specific_force import tas_body
from vairdata.estimation.update import apply_group

_G = GAMMA_AIR

#: Columns of ``Memory.ads`` (one row per sensor).
F_TIME, F_GP, F_GN, F_ZSUM, F_N, F_HIT, F_TB, F_HIST, F_LAG, F_LAGSET, F_USED, F_MACH = range(12)
F_MM, F_MV, F_PM, F_PV, F_YM, F_YV, F_STUCK, F_SINCE, F_PEND, F_HPOST, F_VINIT = range(12, 23)
#: The pitot's flatness test: this block's sums of the reading and of ``ln p``, the blocks kept,
#: then the last ``FLAT_BLOCKS`` block means of each (newest first).
F_RSUM, F_LSUM, F_NFLAT = range(23, 26)
FLAT_BLOCKS = 5
F_RB, F_LB = 26, 26 + FLAT_BLOCKS
assert F_LB + FLAT_BLOCKS == ADS_MEM
assert (F_USED, F_SINCE) == (ADS_F_USED, ADS_F_SINCE)
#: The four units in the order of the ADS row (io.variables.ADS_COLUMNS).
SENSOR_BITS = (1, 2, 4, 8)


@njit(cache=True)
def vane_alpha(tas: Any, q: float, arm: float, scale: float, bias: float, grad: Any) -> float:
    """Predicted alpha-vane reading, rad; ``grad[0:3]`` d/d(u, v, w), ``grad[3]`` d/dk, ``grad[4]`` d/db."""
    u, w = tas[0], tas[2] - q * arm
    a = math.atan2(w, u)
    s = u * u + w * w
    f = 1.0 + scale
    grad[0] = -f * w / s
    grad[1] = 0.0
    grad[2] = f * u / s
    grad[3] = a
    grad[4] = 1.0
    return f * a + bias


@njit(cache=True)
def vane_beta(tas: Any, r: float, arm: float, scale: float, bias: float, grad: Any) -> float:
    """Predicted beta-vane reading, rad; ``grad`` as :func:`vane_alpha`."""
    u, v, w = tas[0], tas[1] + r * arm, tas[2]
    V2 = u * u + v * v + w * w
    V = math.sqrt(V2)
    b = math.asin(v / V)
    c = math.sqrt(u * u + w * w)  # = V cos(beta)
    f = 1.0 + scale
    grad[0] = -f * u * v / (V2 * c)
    grad[1] = f * c / V2
    grad[2] = -f * w * v / (V2 * c)
    grad[3] = b
    grad[4] = 1.0
    return f * b + bias


@njit(cache=True)
def total_pressure_ratio(mach: float) -> tuple[float, float]:
    """``F(M) = pt / p`` and ``dF/dM``: isentropic below Mach 1, Rayleigh pitot above."""
    g = _G
    m2 = mach * mach
    if mach < 1.0:
        base = 1.0 + 0.5 * (g - 1.0) * m2
        F = base ** (g / (g - 1.0))
        return F, F * g * mach / base
    num = 0.5 * (g + 1.0) * m2
    den = 2.0 * g / (g + 1.0) * m2 - (g - 1.0) / (g + 1.0)
    F = num ** (g / (g - 1.0)) / den ** (1.0 / (g - 1.0))
    dlnF = 2.0 * g / (g - 1.0) / mach - (4.0 * g / (g + 1.0) * mach) / ((g - 1.0) * den)
    return F, F * dlnF


@njit(cache=True)
def pitot(tas: Any, temperature: float, pressure: float, bias: float, grad: Any) -> float:
    """Predicted pitot reading, Pa; ``grad[0:3]`` d/d(u, v, w), ``grad[3]`` d/db."""
    V = math.sqrt(tas[0] * tas[0] + tas[1] * tas[1] + tas[2] * tas[2])
    a = math.sqrt(_G * R_AIR * temperature)
    F, dF = total_pressure_ratio(V / a)
    k = pressure * dF / (a * V)
    for i in range(3):
        grad[i] = k * tas[i]
    grad[3] = 1.0
    return pressure * F + bias


@njit(cache=True)
def static_port(tas: Any, temperature: float, pressure: float, coefficient: float, grad: Any) -> float:
    """Predicted static-port reading, Pa; ``grad[0:3]`` d/d(u, v, w), ``grad[3]`` d/dk."""
    V2 = tas[0] * tas[0] + tas[1] * tas[1] + tas[2] * tas[2]
    qbar = 0.5 * _G * pressure * V2 / (_G * R_AIR * temperature)
    for i in range(3):
        grad[i] = coefficient * _G * pressure * tas[i] / (_G * R_AIR * temperature)
    grad[3] = qbar
    return pressure + coefficient * qbar


@njit(cache=True)
def reading(s: int, x: Any, u: Any, cfg: Any, tas: Any, grad: Any, H: Any) -> float:
    """Predicted (unlagged) reading of ADS sensor ``s`` (0 alpha vane, 1 beta vane, 2 pitot,
    3 static port) at state ``x`` and its Jacobian row ``d h / d x`` into ``H`` (n,)."""
    n = x.shape[0]
    for j in range(n):
        H[j] = 0.0
    tas_body(x, u, tas)
    a0 = cfg.ads0
    dp = x[a0 + st.A_DP]
    if s < 2 and cfg.ads_vane_wn > 0.0:  # the vane's own angle (a state): (1 + k) theta + b
        iv = a0 + st.A_VANE + 2 * s
        ik, ib = (a0 + st.A_KA, a0 + st.A_BA) if s == 0 else (a0 + st.A_KB, a0 + st.A_BB)
        theta = x[iv]
        H[iv], H[ik], H[ib] = 1.0 + x[ik], theta, 1.0
        grad[0] = grad[1] = grad[2] = 0.0
        grad[3], grad[4] = theta, 1.0
        return (1.0 + x[ik]) * theta + x[ib]
    if s == 0:
        h = vane_alpha(tas, u[U_Q], cfg.ads_arm, x[a0 + st.A_KA], x[a0 + st.A_BA], grad)
        H[a0 + st.A_KA], H[a0 + st.A_BA] = grad[3], grad[4]
    elif s == 1:
        h = vane_beta(tas, u[U_R], cfg.ads_arm, x[a0 + st.A_KB], x[a0 + st.A_BB], grad)
        H[a0 + st.A_KB], H[a0 + st.A_BB] = grad[3], grad[4]
    elif s == 2:
        b = x[a0 + st.A_BPT]
        h = pitot(tas, u[U_T], u[U_PS] * (1.0 + dp), b, grad)
        H[a0 + st.A_BPT] = 1.0
        H[a0 + st.A_DP] = (h - b) / (1.0 + dp)
    else:
        k = x[a0 + st.A_KPS]
        h = static_port(tas, u[U_T], u[U_PS] * (1.0 + dp), k, grad)
        H[a0 + st.A_KPS] = grad[3]
        H[a0 + st.A_DP] = (h - u[U_PS] * (1.0 + dp)) / (1.0 + dp) + u[U_PS]
    _chain(grad, u, H)
    return h


@njit(cache=True, inline="always")
def _chain(grad: Any, u: Any, H: Any) -> None:
    """``H`` += ``grad[0:3] dTAS_body/dx`` (the velocity, wind-error and turbulence states)."""
    g0, g1, g2 = grad[0], grad[1], grad[2]
    for j in range(3):
        H[st.V_N + j] = g0 * u[j] + g1 * u[3 + j] + g2 * u[6 + j]
    H[st.DELTA_N] = -H[st.V_N]
    H[st.DELTA_E] = -H[st.V_E]
    H[st.DU], H[st.DV], H[st.DW] = g0, g1, g2


@njit(cache=True)
def local_angle(s: int, x: Any, u: Any, cfg: Any, tas: Any, grad: Any, J: Any) -> float:
    """The local flow angle at vane ``s`` (0 alpha, 1 beta), rad, and its Jacobian row into ``J`` (n,)."""
    for j in range(x.shape[0]):
        J[j] = 0.0
    tas_body(x, u, tas)
    if s == 0:
        a = vane_alpha(tas, u[U_Q], cfg.ads_arm, 0.0, 0.0, grad)
    else:
        a = vane_beta(tas, u[U_R], cfg.ads_arm, 0.0, 0.0, grad)
    _chain(grad, u, J)
    return a


@njit(cache=True, inline="always")
def vane_transition(wn: float, zeta: float, dt: float) -> tuple[float, float, float, float]:
    """``expm(A dt)`` of ``d = (theta - a, theta')``, ``A = [[0, 1], [-wn^2, -2 zeta wn]]`` (zeta < 1)."""
    sig = zeta * wn
    wd = wn * math.sqrt(1.0 - zeta * zeta)
    e = math.exp(-sig * dt)
    c, sn = math.cos(wd * dt), math.sin(wd * dt)
    return e * (c + sig / wd * sn), e * sn / wd, -wn * wn * e * sn / wd, e * (c - sig / wd * sn)


@njit(cache=True)
def propagate_vanes(dt: float, xo: Any, x: Any, u: Any, cfg: Any, F: Any, wk: Any) -> None:
    """The vane states over ``dt`` from the previous posterior ``xo`` into ``x``, and their rows of ``F``.

    The local angle ``a`` of ``xo`` held over the step (as a vane sees the flow of the start
    sample): ``theta_1 = a + p11 (theta - a) + p12 theta'``, ``theta'_1 = p21 (theta - a) +
    p22 theta'``; ``w_n`` from the filter's dynamic pressure (its dependence on the state not
    differentiated, like the Dryden time constants)."""
    a0 = cfg.ads0
    tas_body(xo, u, wk.uvw)
    qbar = u[U_RHO] * (wk.uvw[0] ** 2 + wk.uvw[1] ** 2 + wk.uvw[2] ** 2)
    wn = cfg.ads_vane_wn * math.sqrt(max(qbar, 0.0) / cfg.ads_vane_wn_qbar)
    if wn * dt < 1e-6:  # no aerodynamic spring: the vane keeps its angle and rate
        wn = 1e-6 / dt
    p11, p12, p21, p22 = vane_transition(wn, cfg.ads_vane_zeta, dt)
    J = wk.Hm[0]
    n = xo.shape[0]
    for s in range(2):
        iv = a0 + st.A_VANE + 2 * s
        a = local_angle(s, xo, u, cfg, wk.uvw, wk.ads_grad, J)
        d, r = xo[iv] - a, xo[iv + 1]
        x[iv] = a + p11 * d + p12 * r
        x[iv + 1] = p21 * d + p22 * r
        for j in range(n):
            if J[j] != 0.0:
                F[iv, j] = (1.0 - p11) * J[j]
                F[iv + 1, j] = -p21 * J[j]
        F[iv, iv], F[iv, iv + 1] = p11, p12
        F[iv + 1, iv], F[iv + 1, iv + 1] = p21, p22


@njit(cache=True)
def _init_vanes(x: Any, P: Any, u: Any, cfg: Any, mem: Any, wk: Any) -> None:
    """At the first sample: each vane's angle the local angle plus an independent offset of
    1-sigma ``ads_vane_initial_sigma`` (``P`` of ``theta = a(x) + e``), at rest."""
    a0 = cfg.ads0
    n = x.shape[0]
    J = wk.Hm[0]
    for s in range(2):
        if mem.ads[s, F_VINIT] != 0.0:
            continue
        mem.ads[s, F_VINIT] = 1.0
        iv = a0 + st.A_VANE + 2 * s
        x[iv] = local_angle(s, x, u, cfg, wk.uvw, wk.ads_grad, J)
        x[iv + 1] = 0.0
        for j in range(n):
            acc = 0.0
            for k in range(n):
                if J[k] != 0.0:
                    acc += J[k] * P[k, j]
            P[iv, j] = acc
        var = cfg.ads_vane_sigma0**2
        for k in range(n):
            var += J[k] * P[iv, k]
        for j in range(n):
            P[j, iv] = P[iv, j]
            P[iv + 1, j] = P[j, iv + 1] = 0.0
        P[iv, iv] = var


@njit(cache=True, inline="always")
def _popcount(v: int) -> int:
    c = 0
    while v:
        c += v & 1
        v >>= 1
    return c


@njit(cache=True)
def _pitot_flat(ms: Any, cfg: Any) -> bool:
    """The pitot's flatness test at the end of a block (``ms``: its row of ``Memory.ads``).

    A pitot blocked with its drain closed reads its trapped pressure: constant, plus the
    transducer's noise. A healthy one cannot stay that still while the static pressure around
    it changes (a descent), unless the Mach number falls at just the rate that cancels it
    (``d ln F(M) = -d ln p``), and not for a second. Flat: the last ``FLAT_BLOCKS`` block means of
    the reading vary less than ``ads_flat_noise_ratio`` times a block mean's noise variance
    (``ads_pitot_sigma_pa^2 / n``), while ``ln p`` (the forecast's static pressure at the logged
    altitude, which no ADS sensor moves) changed over them by more than
    ``ads_stuck_min_motion_pa`` of the reading. The filter follows such a pitot through its
    turbulence states (a drag insensitive to speed near the best glide gives no witness), so
    its innovations stay small: this test watches the reading itself."""
    n = ms[F_N]
    mean_r, mean_l = ms[F_RSUM] / n, ms[F_LSUM] / n
    ms[F_RSUM] = 0.0
    ms[F_LSUM] = 0.0
    for j in range(FLAT_BLOCKS - 1, 0, -1):
        ms[F_RB + j] = ms[F_RB + j - 1]
        ms[F_LB + j] = ms[F_LB + j - 1]
    ms[F_RB], ms[F_LB] = mean_r, mean_l
    ms[F_NFLAT] = min(ms[F_NFLAT] + 1.0, float(FLAT_BLOCKS))
    if ms[F_NFLAT] < FLAT_BLOCKS:
        return False
    m = 0.0
    for j in range(FLAT_BLOCKS):
        m += ms[F_RB + j]
    m /= FLAT_BLOCKS
    v = 0.0
    for j in range(FLAT_BLOCKS):
        v += (ms[F_RB + j] - m) ** 2
    v /= FLAT_BLOCKS - 1
    motion = abs(ms[F_LB] - ms[F_LB + FLAT_BLOCKS - 1]) * abs(m)
    return motion > cfg.ads_fdi[10] and v < cfg.ads_fdi[11] * cfg.ads_sigma[2] ** 2 / n


@njit(cache=True)
def fuse(dt: float, u: Any, x: Any, P: Any, cfg: Any, mem: Any, wk: Any) -> None:
    """The four ADS units of one sample (readings in ``wk.ads_row``, NaN: none) and their fault tests."""
    if cfg.n_ads == 0:
        return
    a0 = cfg.ads0
    if cfg.ads_vane_wn > 0.0 and mem.ads[0, F_VINIT] == 0.0:
        _init_vanes(x, P, u, cfg, mem, wk)
    tas_body(x, u, wk.uvw)
    mach = math.sqrt(wk.uvw[0] ** 2 + wk.uvw[1] ** 2 + wk.uvw[2] ** 2) / u[U_A]
    d_mach = abs(mach - mem.ads[3, F_MACH]) if mem.ads[3, F_MACH] > 0.0 else 0.0
    mem.ads[3, F_MACH] = mach
    for i in range(cfg.n_ads):  # the ADS error states' random walk (process noise of this step)
        if i == st.A_KPS:  # the position error's, in Mach
            P[a0 + i, a0 + i] += cfg.ads_rw[i] ** 2 * d_mach
        else:
            P[a0 + i, a0 + i] += cfg.ads_rw[i] ** 2 * dt
    warmup, block, k_cusum, h_cusum = cfg.ads_fdi[0], cfg.ads_fdi[1], cfg.ads_fdi[2], cfg.ads_fdi[3]
    persist_n, window = int(cfg.ads_fdi[4]), int(cfg.ads_fdi[5])
    for s in range(4):
        ms = mem.ads[s]
        ms[F_SINCE] += dt
        if ms[F_PEND] > 0.0:
            ms[F_PEND] = max(0.0, ms[F_PEND] - dt)
        meas = wk.ads_row[s]
        if (mem.ads_bits[0] & SENSOR_BITS[s]) != 0 or not math.isfinite(meas):
            continue
        tas_body(x, u, wk.uvw)
        V2 = wk.uvw[0] ** 2 + wk.uvw[1] ** 2 + wk.uvw[2] ** 2
        qbar = u[U_RHO] * V2
        if not (qbar >= cfg.ads_qbar_min) or V2 < cfg.tas_min**2:  # (NaN too)
            ms[F_LAGSET] = 0.0
            continue
        pred = 0.0  # a vane's stuck-test prediction: the flow's local angle (of wk.uvw, just set)
        if s == 0:
            pred = vane_alpha(wk.uvw, u[U_Q], cfg.ads_arm, 0.0, 0.0, wk.ads_grad)
        elif s == 1:
            pred = vane_beta(wk.uvw, u[U_R], cfg.ads_arm, 0.0, 0.0, wk.ads_grad)
        h = reading(s, x, u, cfg, wk.uvw, wk.ads_grad, wk.Hm[0])
        lagged = s >= 2 and cfg.ads_lag > 0.0
        if lagged:
            # The lag's offset c = lagged - unlagged reading: c' = -c / tau - dh/dt, driven by the
            # change of h since the last posterior (the flight's), not by the filter's corrections
            # (an update moves the unlagged and the lagged reading alike).
            if ms[F_LAGSET] == 0.0:  # (re)start: settle over 3 time constants before fusing
                ms[F_LAG] = 0.0
                ms[F_LAGSET] = 1e-9
            else:
                a = math.exp(-dt / cfg.ads_lag)
                ms[F_LAG] = a * (ms[F_LAG] - (h - ms[F_HPOST]))
                ms[F_LAGSET] += dt
            ms[F_HPOST] = h
            if ms[F_LAGSET] < 3.0 * cfg.ads_lag:
                continue
            h += ms[F_LAG]
        y = meas - h
        wk.y[0] = y
        wk.rows[0] = 0
        wk.R[0, 0] = cfg.ads_sigma[s] ** 2
        if s < 2 and cfg.ads_vane_wn == 0.0:  # no vane dynamics: the ringing in turbulence as noise,
            # more at low qbar (the natural frequency falls); with them it is the vane states'
            ring = cfg.ads_vane_turb * u[U_TURB] / math.sqrt(max(qbar / u[U_RHO], 1.0))
            wk.R[0, 0] = (wk.R[0, 0] + ring * ring) * (1.0 + cfg.ads_vane_qref / qbar)
        mem.innovation[6 + s] = y
        if s < 3:  # the stuck test's moving means and variances: reading, prediction, innovation
            # (the prediction without the sensor's own error states: the vane's local angle, the
            # pitot's total pressure less its bias; their convergence is not motion). A vane's
            # test innovation is its reading less the local angle's (without the vane states its
            # innovation; with them the vane state follows a stuck reading, so the vane's own
            # innovation no longer carries the flow's motion).
            if s < 2:
                ik, ib = (a0 + st.A_KA, a0 + st.A_BA) if s == 0 else (a0 + st.A_KB, a0 + st.A_BB)
                y_flow = meas - (1.0 + x[ik]) * pred - x[ib]
            else:
                pred = h - x[a0 + st.A_BPT]
                y_flow = y
            a = min(1.0, dt / cfg.ads_fdi[6])
            for c, val in ((F_MM, meas), (F_PM, pred), (F_YM, y_flow)):
                if ms[F_USED] == 0.0:
                    ms[c] = val
                d = val - ms[c]
                ms[c] += a * d
                ms[c + 1] = (1.0 - a) * (ms[c + 1] + a * d * d)
        # plain int64 arguments (never literal): the specialisation step.update's groups compiled
        if call(apply_group, (_int64(2 + s), _int64(1), dt, x, P, cfg, mem, wk))[0]:
            ms[F_SINCE] = 0.0
            if lagged:
                ms[F_HPOST] = reading(s, x, u, cfg, wk.uvw, wk.ads_grad, wk.Hm[0])
        ms[F_USED] = 1.0
        ms[F_TIME] += dt
        if ms[F_TIME] < warmup:
            continue
        z = y / math.sqrt(wk.S[0, 0])
        ms[F_ZSUM] += z
        ms[F_N] += 1.0
        if s == 2:
            ms[F_RSUM] += meas
            ms[F_LSUM] += math.log(u[U_PS])
        if z * z > cfg.ads_gate:
            ms[F_HIT] += 1.0
        ms[F_TB] += dt
        if ms[F_TB] < block - 1e-9:
            continue
        zb = ms[F_ZSUM] / ms[F_N]
        flag = 1 if ms[F_HIT] >= 0.5 * ms[F_N] else 0
        hist = ((int(ms[F_HIST]) << 1) | flag) & ((1 << window) - 1)
        ms[F_HIST] = float(hist)
        ms[F_GP] = max(0.0, ms[F_GP] + zb - k_cusum)
        ms[F_GN] = max(0.0, ms[F_GN] - zb - k_cusum)
        stuck = False
        if s < 3:  # the vanes and the pitot
            moving = ms[F_PV] > cfg.ads_fdi[8 if s < 2 else 10] ** 2
            if moving and ms[F_MV] < cfg.ads_fdi[7] * ms[F_YV]:
                ms[F_STUCK] += 1.0
            else:
                ms[F_STUCK] = 0.0
            stuck = ms[F_STUCK] >= cfg.ads_fdi[9]
        if s == 2:
            stuck = stuck or _pitot_flat(ms, cfg)
        ms[F_ZSUM] = 0.0
        ms[F_N] = 0.0
        ms[F_HIT] = 0.0
        ms[F_TB] = 0.0
        if stuck or _popcount(hist) >= persist_n or max(ms[F_GP], ms[F_GN]) > h_cusum:
            mem.ads_bits[0] |= SENSOR_BITS[s]
            if s < 2:  # a vane's exclusion is provisional for ads_isolation_s
                ms[F_PEND] = cfg.ads_isolation
            elif s == 2:  # a pitot fault drags the airspeed and so the predicted angles: a vane
                for v in range(2):  # excluded just before is re-admitted, its tests restarted
                    mv = mem.ads[v]
                    if mv[F_PEND] > 0.0:
                        mem.ads_bits[0] &= ~SENSOR_BITS[v]
                        mv[F_PEND] = 0.0
                        for c in (F_GP, F_GN, F_HIST, F_STUCK):
                            mv[c] = 0.0
