"""The measurement-agnostic update of the filter (Eq. 20-22), compiled.

Any measurement unit (:mod:`vairdata.estimation.measurements`) leaves ``m <= 3`` rows of
``y``, ``H`` and ``R`` in the scratch; :func:`apply_group` then

1. gates the group by its normalised innovation squared, ``NIS = y^T S^-1 y`` with
   ``S = H P H^T + R``, against the chi-square quantile with ``m`` degrees of freedom
   (``FilterConfig.gate_probability``);
2. after ``gate_recovery_s`` of consecutive rejections declares divergence: re-inflates
   the covariance of the velocity and wind-error states by their prior variances and
   accepts (quality bit 16);
3. applies the gain ``K = P H^T S^-1`` with the rows of the consider (0) and partial-update
   (0 < w < 1) aero-error states scaled by their share (a partial-update Schmidt-Kalman
   filter, Brink 2017), and the Joseph-form covariance of that gain, evaluated as
   ``P - K (H P) - (K (H P))^T + K S K^T`` (the same matrix for any gain, in O(n^2 m));
4. keeps the aero-error scales in the force model's domain, ``k >= K_MIN = -1`` (the mean
   projected onto the bound, the covariance kept): with ``1 + k < 0`` a coefficient turns
   sign, the drag becomes a thrust growing with the dynamic pressure, and a prediction
   with both groups gated runs away to inf and NaN within a second (the sgs126 glide's
   mid-flight slices, docs/notes/2026-12-22-mid-flight-slices.md).
"""

from __future__ import annotations

import math
from typing import Any

from numba import njit

from vairdata.estimation import state as st
from vairdata.estimation.layout import ADS_F_SINCE, ADS_F_TIME, ADS_F_USED, Q_DIVERGED, Q_GATE_F, Q_GATE_V

#: The alpha vane and the pitot count as fused for this long after their last fused reading, s.
ADS_FUSED_S = 1.0
#: The ADS gate is this many times wider during a sensor's warm-up.
ADS_WARMUP_GATE = 10.0
#: Lowest relative error of a stability-axis force coefficient: ``1 + k = 0``, no force along it.
K_MIN = -1.0


@njit(cache=True, inline="always")
def _inverse(S: Any, m: int, out: Any) -> None:
    """Inverse of the leading ``m x m`` block of S (m <= 3) by the adjugate."""
    if m == 1:
        out[0, 0] = 1.0 / S[0, 0]
        return
    if m == 2:
        det = S[0, 0] * S[1, 1] - S[0, 1] * S[1, 0]
        out[0, 0], out[0, 1] = S[1, 1] / det, -S[0, 1] / det
        out[1, 0], out[1, 1] = -S[1, 0] / det, S[0, 0] / det
        return
    a, b, c = S[0, 0], S[0, 1], S[0, 2]
    d, e, f = S[1, 0], S[1, 1], S[1, 2]
    g, h, i = S[2, 0], S[2, 1], S[2, 2]
    A, B, C = e * i - f * h, -(d * i - f * g), d * h - e * g
    inv = 1.0 / (a * A + b * B + c * C)
    out[0, 0], out[0, 1], out[0, 2] = A * inv, -(b * i - c * h) * inv, (b * f - c * e) * inv
    out[1, 0], out[1, 1], out[1, 2] = B * inv, (a * i - c * g) * inv, -(a * f - c * d) * inv
    out[2, 0], out[2, 1], out[2, 2] = C * inv, -(a * h - b * g) * inv, (a * e - b * d) * inv


@njit(cache=True, inline="always")
def _innovation_covariance(m: int, P: Any, wk: Any) -> None:
    """``HP = H P`` (m, n), ``S = HP H^T + R`` and its inverse (m, m)."""
    n = P.shape[0]
    H, HP, S = wk.Hm, wk.HP, wk.S
    for r in range(m):
        for j in range(n):
            HP[r, j] = 0.0
        for k in range(n):
            h = H[r, k]
            if h != 0.0:
                for j in range(n):
                    HP[r, j] += h * P[k, j]
    for r in range(m):
        for c in range(m):
            acc = 0.0
            for k in range(n):
                acc += HP[r, k] * H[c, k]
            S[r, c] = acc + wk.R[r, c]
    _inverse(S, m, wk.S_inv)


@njit(cache=True, inline="always")
def _reopen(P: Any, cfg: Any) -> None:
    """Divergence recovery: the prior variances of the wind-error and velocity states added."""
    P[st.DELTA_E, st.DELTA_E] += cfg.wind_sigma_e**2
    P[st.DELTA_N, st.DELTA_N] += cfg.wind_sigma_n**2
    for i in range(3):
        P[st.V_N + i, st.V_N + i] += cfg.sigma_v**2


@njit(cache=True, inline="always")
def _joseph(m: int, x: Any, P: Any, cfg: Any, wk: Any, weighted: int, gain_weight: Any) -> None:
    """Gain (weighted rows), Joseph-form covariance and mean from the group's HP, S and S_inv."""
    n = x.shape[0]
    HP, S, Si, K, KS, y = wk.HP, wk.S, wk.S_inv, wk.K, wk.KS, wk.y
    for i in range(n):
        for c in range(m):
            acc = 0.0
            for r in range(m):
                acc += HP[r, i] * Si[r, c]
            K[i, c] = acc
    if weighted:
        for a in range(3):
            if (weighted >> a) & 1:
                for c in range(m):
                    K[st.K_X + a, c] *= gain_weight[a]
    for i in range(n):
        for c in range(m):
            acc = 0.0
            for r in range(m):
                acc += K[i, r] * S[r, c]
            KS[i, c] = acc
    for i in range(n):
        for j in range(i, n):  # upper triangle of the symmetric result, mirrored
            khp = 0.0
            khp_t = 0.0
            ksk = 0.0
            for r in range(m):
                khp += K[i, r] * HP[r, j]
                khp_t += K[j, r] * HP[r, i]
                ksk += KS[i, r] * K[j, r]
            P[i, j] = P[i, j] - khp - khp_t + ksk
    for i in range(n):
        for j in range(i + 1, n):
            P[j, i] = P[i, j]
    for i in range(n):
        acc = 0.0
        for r in range(m):
            acc += K[i, r] * y[r]
        x[i] += acc
    if cfg.n_aero:  # the aero-error scales stay in the model's domain (K_MIN)
        for a in range(3):
            if x[st.K_X + a] < K_MIN:
                x[st.K_X + a] = K_MIN


@njit(cache=True)
def apply_group(g: int, m: int, dt: float, x: Any, P: Any, cfg: Any, mem: Any, wk: Any) -> tuple[bool, int]:
    """Gate and apply group ``g`` (0 velocity, 1 force; 2-5 the ADS units of one row each: alpha vane,
    beta vane, pitot, static port) of ``m`` rows: ``(applied, quality bits)``.

    An ADS unit is gated at ``cfg.ads_gate`` and never triggers the divergence recovery (its
    fault tests exclude it instead, :mod:`vairdata.estimation.measurements.air_data_sensors`).
    While the alpha vane and the pitot are fused (neither excluded, each fused within the last
    :data:`ADS_FUSED_S`), the aero-error gain shares are ``cfg.ads_gain_weight``.
    """
    bits = 0
    while True:  # a second pass only after the divergence recovery re-opened P (one inlined copy)
        _innovation_covariance(m, P, wk)
        if bits:
            break
        nis = 0.0
        for r in range(m):
            for c in range(m):
                nis += wk.y[r] * wk.S_inv[r, c] * wk.y[c]
        mem.nis[g] = nis
        for r in range(m):
            mem.innovation_std[(3 * g + wk.rows[r]) if g < 2 else 4 + g] = math.sqrt(wk.S[r, r])
        if g >= 2:  # a wide gate during the sensor's warm-up: its error states converge first
            warm = mem.ads[g - 2, ADS_F_TIME] < cfg.ads_fdi[0]
            gate = ADS_WARMUP_GATE * cfg.ads_gate if warm else cfg.ads_gate
            if not (nis <= gate):
                mem.rejected[g] += dt
                return False, 0
            mem.rejected[g] = 0.0
            break
        if nis <= cfg.gates[m]:
            mem.rejected[g] = 0.0
            break
        mem.rejected[g] += dt
        if mem.rejected[g] < cfg.recovery_s:
            return False, Q_GATE_V if g == 0 else Q_GATE_F
        _reopen(P, cfg)
        mem.rejected[g] = 0.0
        bits = Q_DIVERGED
    fused = cfg.n_ads > 0 and (mem.ads_bits[0] & 5) == 0
    if fused:
        for s in (0, 2):
            if mem.ads[s, ADS_F_USED] == 0.0 or mem.ads[s, ADS_F_SINCE] > ADS_FUSED_S:
                fused = False
    weighted = cfg.ads_weighted if fused else cfg.weighted
    gain_weight = cfg.ads_gain_weight if fused else cfg.gain_weight
    # (one call site: each inlined copy of the Joseph update would be typed and lowered again)
    _joseph(m, x, P, cfg, wk, weighted, gain_weight)
    return True, bits
