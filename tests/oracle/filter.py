"""Test oracle: the advanced-VAD EKF (paper Sec. IV.A) in numpy, step by step.

An independent reference for the compiled filter (:mod:`vairdata.estimation.step`),
written from the equations with plain matrices: the tests compare the two to 1e-9 and
check this model's Jacobians by complex-step differentiation (tests/oracle/model.py).
It is not part of the package. Until 22 Dec 2026 it was the package's Python backend.

One step per sample of the log (the log's rate; the paper's is 100 Hz):

1. Predict from the previous sample with the model of :mod:`vairdata.estimation.model`
   (Euler step of the mean; ``Phi = I + A T_c`` and ``Q_k = Q' T_c`` of Eq. 23 for the
   velocity and aerodynamic-error blocks; the exact transition and noise of the
   Gauss-Markov wind-error and Dryden blocks).
2. Update with the INS velocity, then with the body specific force (Eq. 19), as two
   groups: R is block diagonal, so this equals the joint update for a linear model, and
   the force model is relinearised after the velocity update. Each group is gated by
   its normalised innovation squared (NIS, chi-square with 3 degrees of freedom);
   Joseph-form update, covariance symmetrised.

``quality`` bit flags (0 = all measurements used, filter healthy):

====  ==================================================================================
bit   meaning
====  ==================================================================================
1     INS velocity rejected by the NIS gate
2     specific force rejected by the NIS gate
4     TAS below ``tas_min``: flow angles not meaningful
8     a measurement group missing (NaN): prediction only for that group
16    divergence: a group was rejected for ``gate_recovery_s`` in a row; the filter
      re-inflated the covariance of the wind-error and velocity states (by their prior
      variances) and accepted the measurement (documented recovery, ``_reopen``)
32    a data gap (rows missing) precedes this sample: bridged by one prediction over the
      gap (set by :mod:`vairdata.estimation.health`, in ``estimate``)
64    an accelerometer axis is frozen and withheld: the force update uses the other
      axes (set by :mod:`vairdata.estimation.health`, in ``estimate``)
====  ==================================================================================

A specific force with some axes ``NaN`` is used on its finite axes (its NIS then has
as many degrees of freedom, and is gated accordingly) and flagged 8; the state and
covariance never take a non-finite measurement (docs/reliability.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from oracle.model import (
    AeroModel,
    StepInput,
    acceleration_from_force,
    dryden_discrete,
    dryden_stationary,
    force_linearisation,
    gauss_markov_transition,
    stability_coefficients,
    tas_body,
    with_lowpassed_terms,
)
from vairdata.estimation import state as st
from vairdata.estimation.config import FilterConfig

# the contract's quality bits (constants, not algebra): shared with the compiled filter
from vairdata.estimation.layout import Q_DIVERGED, Q_GATE_F, Q_GATE_V, Q_GUARD, Q_LOW_TAS, Q_MISSING

FloatArray = NDArray[np.float64]


def chi2_quantile(p_false: float, dof: int) -> float:
    """Chi-square (``dof`` degrees of freedom) threshold exceeded with probability ``p_false``."""
    if p_false <= 0:
        return math.inf
    from scipy.stats import chi2

    return float(chi2.isf(p_false, dof))


def chi2_3_quantile(p_false: float) -> float:
    """Chi-square (3 dof) threshold exceeded with probability ``p_false``; inf for 0."""
    if p_false <= 0:
        return math.inf
    from scipy.stats import chi2

    return float(chi2.isf(p_false, 3))


class VadEkf:
    """Streaming advanced-VAD EKF: construct once, then :meth:`step` once per sample.

    Parameters
    ----------
    config
        Filter settings.
    aero
        Force-coefficient model of the vehicle.
    wind_sigma, wind_scale_m
        Gauss-Markov forecast-error model ``(east, north)`` (Eq. 1).
    """

    def __init__(
        self, config: FilterConfig, aero: AeroModel, wind_sigma: FloatArray, wind_scale_m: FloatArray,
        mean_flow: bool = True,
    ) -> None:  # fmt: skip
        self.config = config
        self.aero = aero
        self.layout = st.StateLayout(config.aero_error)
        self.n = self.layout.n
        self.n_aero = 3 if config.aero_error else 0
        #: The forecast's wind-error RMS as given (what the compiled paths are built from).
        self.wind_sigma = np.asarray(wind_sigma, dtype=float)
        #: The RMS the filter carries (``FilterConfig.carried_wind_sigma``).
        self._wind_sigma_filter = np.array(config.carried_wind_sigma(self.wind_sigma))
        self.wind_scale_m = np.asarray(wind_scale_m, dtype=float)
        self.gate = chi2_3_quantile(config.gate_probability)
        # Gates of a force group with 1, 2 or 3 usable axes (index: number of axes).
        self._gates = [math.inf] + [chi2_quantile(config.gate_probability, m) for m in (1, 2, 3)]
        self.R_v = np.eye(3) * config.sigma_v_meas**2
        self.x = np.zeros(self.n)
        self.P = np.eye(self.n)
        self.F = np.eye(self.n)
        self._rejected = np.zeros(2)  # seconds of consecutive rejection (velocity, force)
        self._guard_s = 0.0  # seconds of disagreement with the basic VAD
        self.nis = np.full(2, np.nan)
        self.innovation = np.full(6, np.nan)
        self.quality = 0
        self._I = np.eye(self.n)
        self._bias_form = False
        self._mean_flow = mean_flow  # False: the textbook Jacobian at the estimate
        #: Low-pass of the force-proportional Jacobian terms (``jacobian_lowpass_s``).
        self._terms_low: FloatArray | None = None
        #: Rows of the aero-error states not fully estimated: consider (Schmidt) states and
        #: partial-update states, and the share of the gain each takes (0 for consider).
        weights = config.aero_update_weights if self.n_aero else ()
        self.consider_rows = np.array([st.K_X + i for i, w in enumerate(weights) if w < 1.0], dtype=np.intp)
        self._consider_weights = np.array([w for w in weights if w < 1.0], dtype=float)[:, None]
        self._cache_u: StepInput | None = None
        self._cache_f: FloatArray | None = None
        self._cache_H: FloatArray | None = None

    # ------------------------------------------------------------------ set-up
    def prior(self, v_ned: FloatArray, turb_sigma: float) -> tuple[FloatArray, FloatArray]:
        """Initial state and covariance: V from the INS, zero errors, stationary priors."""
        x = np.zeros(self.n)
        x[st.VEL] = np.where(np.isfinite(v_ned), v_ned, 0.0)
        P = np.zeros((self.n, self.n))
        P[st.VEL, st.VEL] = np.eye(3) * self.config.sigma_v_meas**2
        P[st.DELTA_E, st.DELTA_E] = self._wind_sigma_filter[0] ** 2
        P[st.DELTA_N, st.DELTA_N] = self._wind_sigma_filter[1] ** 2
        P[st.TURB, st.TURB] = dryden_stationary(turb_sigma)
        P[st.TURB, st.TURB] += np.eye(5) * 1e-8  # keep PD where the intensity is zero
        P[st.INS_ERR, st.INS_ERR] = np.eye(3) * self.config.sigma_ins_v0**2
        P[st.ACC_BIAS, st.ACC_BIAS] = np.eye(3) * self.config.sigma_accel_bias**2
        if self.n_aero:
            P[st.AERO, st.AERO] = np.diag(np.asarray(self.config.sigma_aero_scale) ** 2)
        return x, P

    def initialize(self, x0: FloatArray, P0: FloatArray) -> None:
        """Set the state and covariance (and forget any cached linearisation)."""
        self._cache_u = None
        self._terms_low = None
        self.x = np.array(x0, dtype=float)
        self.P = np.array(P0, dtype=float)
        self._rejected[:] = 0.0
        self._guard_s = 0.0

    # ------------------------------------------------------------------ predict
    def predict(self, dt: float, u: StepInput, turb_sigma: float) -> None:
        """Propagate ``x`` and ``P`` over ``dt`` with the inputs ``u`` of the start sample."""
        cfg = self.config
        x, n = self.x, self.n
        if self._cache_u is u and self._cache_f is not None and self._cache_H is not None:
            # Reuse the force linearisation of the update at this sample, moved to the
            # posterior to first order: one ADB evaluation per sample.
            a, A_v = acceleration_from_force(x, u, self._cache_f, self._cache_H)
        else:
            a, A_v = acceleration_from_force(x, u, *self._linearise(x, u, dt, update_lowpass=False))
        F = np.eye(n)
        F[st.VEL, :] += dt * A_v
        phi_gm, q_gm = gauss_markov_transition(dt, u.v_down_meas, self._wind_sigma_filter, self.wind_scale_m)
        F[st.DELTA_E, st.DELTA_E] = phi_gm[0]
        F[st.DELTA_N, st.DELTA_N] = phi_gm[1]
        V = float(np.linalg.norm(tas_body(x, u.C_bn, u.wind_n, u.wind_e)))
        Phi_t, Q_t = dryden_discrete(dt, max(V, cfg.tas_min), turb_sigma, cfg.turbulence_length_m)
        F[st.TURB, st.TURB] = Phi_t
        x_new = x.copy()
        x_new[st.VEL] = x[st.VEL] + dt * a
        x_new[st.WIND_ERR] = phi_gm * x[st.WIND_ERR]
        x_new[st.TURB] = Phi_t @ x[st.TURB]
        # INS error driven by the accelerometer bias: de/dt = C_ned_from_body b
        F[st.INS_ERR, st.ACC_BIAS] = dt * u.C_bn.T
        x_new[st.INS_ERR] = x[st.INS_ERR] + dt * (u.C_bn.T @ x[st.ACC_BIAS])
        Q = np.zeros((n, n))
        Q[st.VEL, st.VEL] = np.eye(3) * (cfg.accel_noise_psd * dt)
        Q[st.DELTA_E, st.DELTA_E] = q_gm[0]
        Q[st.DELTA_N, st.DELTA_N] = q_gm[1]
        Q[st.TURB, st.TURB] = Q_t
        Q[st.INS_ERR, st.INS_ERR] = np.eye(3) * (cfg.ins_velocity_rw**2 * dt)
        Q[st.ACC_BIAS, st.ACC_BIAS] = np.eye(3) * (cfg.accel_bias_rw**2 * dt)
        if self.n_aero:
            Q[st.AERO, st.AERO] = np.eye(3) * (cfg.aero_scale_rw**2 * dt)
        P = F @ self.P @ F.T + Q
        self.P = 0.5 * (P + P.T)
        self.x = x_new
        self.F = F

    def _linearise(
        self, x: FloatArray, u: StepInput, dt: float, update_lowpass: bool
    ) -> tuple[FloatArray, FloatArray]:
        """The force at x and its Jacobian (``force_jacobian``, ``jacobian_lowpass_s``).

        With ``jacobian_lowpass_s``, the Jacobian's force-proportional terms come from the
        low-pass of the previous samples' (:func:`~vairdata.estimation.model.
        with_lowpassed_terms`); ``update_lowpass``: then fold this sample's terms in.
        """
        cfg = self.config
        f, H, x_j, f_j = force_linearisation(
            x, u, self.aero, self.n_aero, cfg.tas_min, self._mean_flow,
            auto_ref=self._bias_form, induced_drag=cfg.aero_error_induced_drag,
        )  # fmt: skip
        tau = cfg.jacobian_lowpass_s
        if tau <= 0.0:
            return f, H
        low = self._terms_low
        H, now = with_lowpassed_terms(H, x_j, u, f_j, low, cfg.tas_min)
        if update_lowpass:
            a = math.exp(-dt / tau)
            base = now if low is None else low
            self._terms_low = a * base + (1.0 - a) * now
        return f, H

    # ------------------------------------------------------------------ update
    def _weigh_gain(self, K: NDArray[np.floating[Any]]) -> None:
        """Scale the gain rows of the consider (0: never updated) and partial-update states."""
        if self.consider_rows.size:
            K[self.consider_rows, :] *= self._consider_weights

    def _joseph(self, Hm: FloatArray, R: FloatArray, y: FloatArray, S_inv: FloatArray) -> None:
        P = self.P
        K = P @ Hm.T @ S_inv
        self._weigh_gain(K)
        IKH = self._I - K @ Hm
        P = IKH @ P @ IKH.T + K @ R @ K.T
        self.P = 0.5 * (P + P.T)
        self.x = self._bounded(self.x + K @ y)

    def _bounded(self, x: FloatArray) -> FloatArray:
        """The mean with its aero-error scales kept at ``1 + k >= 0`` (no coefficient turns sign)."""
        if self.n_aero:
            x = x.copy()
            x[st.AERO] = np.maximum(x[st.AERO], -1.0)
        return x

    def _gate(self, g: int, nis: float, dt: float, gate: float | None = None) -> tuple[bool, int]:
        """NIS gate of group g (0 velocity, 1 force): (accept, quality bits)."""
        self.nis[g] = nis
        if nis <= (self.gate if gate is None else gate):
            self._rejected[g] = 0.0
            return True, 0
        self._rejected[g] += dt
        if self._rejected[g] < self.config.gate_recovery_s:
            return False, Q_GATE_V if g == 0 else Q_GATE_F
        # Divergence: reopen the covariance of the error states and accept (documented recovery).
        self._reopen()
        self._rejected[g] = 0.0
        return True, Q_DIVERGED

    def _group(self, g: int, Hm: FloatArray, R: FloatArray, y: FloatArray, dt: float) -> int:
        """Gate and apply one linear measurement group; returns quality bits."""
        S_inv = np.linalg.inv(Hm @ self.P @ Hm.T + R)
        accept, bits = self._gate(g, float(y @ S_inv @ y), dt)
        if accept:
            if bits:
                S_inv = np.linalg.inv(Hm @ self.P @ Hm.T + R)
            self._joseph(Hm, R, y, np.asarray(S_inv, dtype=float))
        return bits

    def _reopen(self) -> None:
        cfg = self.config
        P = self.P
        P[st.DELTA_E, st.DELTA_E] += self._wind_sigma_filter[0] ** 2
        P[st.DELTA_N, st.DELTA_N] += self._wind_sigma_filter[1] ** 2
        P[st.VEL, st.VEL] += np.eye(3) * cfg.sigma_v_meas**2

    def _force_update(
        self, u: StepInput, f_meas: FloatArray, dt: float, rows: NDArray[np.intp] | None = None
    ) -> int:
        """Specific-force group (Eq. 19), optionally iterated (Gauss-Newton on the MAP cost).

        ``rows``: the accelerometer axes to use (default all three); the NIS is then
        chi-square with ``len(rows)`` degrees of freedom and gated accordingly.
        """
        cfg = self.config
        sel = np.arange(3) if rows is None else np.asarray(rows)
        x_prior = self.x.copy()
        f_aero, H_aero = self._linearise(x_prior, u, dt, update_lowpass=True)
        # The accelerometers read the aerodynamic specific force plus their bias.
        f_pred = f_aero + x_prior[st.ACC_BIAS]
        Hf = H_aero.copy()
        Hf[:, st.ACC_BIAS] = np.eye(3)
        R_f = np.eye(3) * (cfg.sigma_f_meas**2 + (cfg.f_model_rel * float(np.linalg.norm(f_pred))) ** 2)
        y0 = f_meas - f_pred
        self.innovation[st.MEAS_FORCE] = y0
        Hf, R_f, y0 = Hf[sel], R_f[np.ix_(sel, sel)], y0[sel]
        accept, bits = self._gate(
            1, float(y0 @ np.linalg.solve(Hf @ self.P @ Hf.T + R_f, y0)), dt, self._gates[sel.size]
        )
        self._cache_u, self._cache_f, self._cache_H = u, f_aero, H_aero
        if not accept:
            return bits
        # Reference |C_stab| of the prior, held through the iterations (bias form).
        c_ref = None
        if False:
            c_ref = np.abs(stability_coefficients(x_prior, u, self.aero, cfg.tas_min))
        P_prior = self.P
        xi = x_prior
        y = y0
        for it in range(1):
            if it > 0:
                f_i, H_i, _, _ = force_linearisation(
                    xi,
                    u,
                    self.aero,
                    self.n_aero,
                    cfg.tas_min,
                    self._mean_flow,
                    c_ref=c_ref,
                    induced_drag=cfg.aero_error_induced_drag,
                )
                Hf = H_i.copy()
                Hf[:, st.ACC_BIAS] = np.eye(3)
                f_i = f_i + xi[st.ACC_BIAS]
                Hf = Hf[sel]
                y = (f_meas - f_i)[sel] - Hf @ (x_prior - xi)  # linearised about xi
            K = np.linalg.solve(Hf @ P_prior @ Hf.T + R_f, Hf @ P_prior).T
            self._weigh_gain(K)  # the Joseph form below holds for any gain
            xi = self._bounded(x_prior + K @ y)
        IKH = self._I - K @ Hf
        P = IKH @ P_prior @ IKH.T + K @ R_f @ K.T
        self.P = 0.5 * (P + P.T)
        # First-order force at the posterior, reused by the next prediction.
        self._cache_f = f_aero + H_aero @ (xi - x_prior)
        self._cache_H = H_aero
        self.x = xi
        return bits

    def guard(self, u: StepInput, v_meas: FloatArray, dt: float, turb_sigma: float) -> int:
        """The guard against the basic VAD (vairdata.estimation.guard), as vector algebra."""
        cfg = self.config
        if cfg.basic_guard_s <= 0 or not self.n_aero or not np.all(np.isfinite(v_meas)):
            self._guard_s = 0.0
            return 0
        C_nb = u.C_bn.T
        wind = np.array([u.wind_n, u.wind_e, 0.0])
        delta = np.array([self.x[st.DELTA_N], self.x[st.DELTA_E], 0.0])
        tas_ekf = self.x[st.VEL] - wind - delta + C_nb @ self.x[st.TURB_BODY]
        tas_basic = v_meas - wind
        V = float(np.linalg.norm(tas_ekf))
        if V < cfg.tas_min:
            self._guard_s = 0.0
            return 0
        e = tas_ekf / V
        d = float(e @ (tas_ekf - tas_basic))
        g = np.zeros(self.n)  # d d / d x with e held
        g[st.VEL] = e
        g[st.DELTA_N], g[st.DELTA_E] = -e[0], -e[1]
        g[st.TURB_BODY] = C_nb.T @ e
        sig_e, sig_n = self._wind_sigma_filter
        var_basic = e[0] ** 2 * sig_n**2 + e[1] ** 2 * sig_e**2 + cfg.sigma_v_meas**2 + turb_sigma**2
        if abs(d) <= cfg.basic_guard_sigma * math.sqrt(float(g @ self.P @ g) + var_basic):
            self._guard_s = 0.0
            return 0
        self._guard_s += dt
        if self._guard_s < cfg.basic_guard_s:
            return 0
        self._guard_s = 0.0
        for a, w in enumerate(cfg.aero_update_weights):
            if w > 0:
                k = st.K_X + a
                self.P[k, :] = 0.0
                self.P[:, k] = 0.0
                self.P[k, k] = cfg.sigma_aero_scale[a] ** 2
        return Q_GUARD

    def _velocity_update(self, v_meas: FloatArray, dt: float) -> int:
        """The INS velocity group (Eq. 19); returns its quality bits."""
        if not np.all(np.isfinite(v_meas)):
            return Q_MISSING
        Hv = np.zeros((3, self.n))
        Hv[:, st.VEL] = np.eye(3)
        Hv[:, st.INS_ERR] = np.eye(3)
        y = v_meas - self.x[st.VEL] - self.x[st.INS_ERR]
        self.innovation[st.MEAS_VEL] = y
        return self._group(0, Hv, self.R_v, y, dt)

    def update(
        self, u: StepInput, v_meas: FloatArray, f_meas: FloatArray, dt: float, turb_sigma: float = 0.0
    ) -> int:
        """Update with the INS velocity and the specific force (Eq. 19), then the guard against
        the basic VAD; returns quality."""
        cfg = self.config
        bits = 0
        self.nis[:] = np.nan
        self.innovation[:] = np.nan
        if not cfg.linearise_at_prior:
            bits |= self._velocity_update(v_meas, dt)
        finite = np.isfinite(f_meas)
        if np.all(finite):
            bits |= self._force_update(u, f_meas, dt)
        else:
            bits |= Q_MISSING
            if finite.any():  # e.g. a frozen axis withheld: update with the others
                bits |= self._force_update(u, f_meas, dt, np.flatnonzero(finite))
        if cfg.linearise_at_prior:
            # The force linearised at the prior, the (linear) velocity fused after it; the
            # first-order force at the posterior then moves with both updates.
            x_force = self.x.copy()
            bits |= self._velocity_update(v_meas, dt)
            if self._cache_f is not None and finite.any():
                self._cache_f = self._cache_f + self._cache_H @ (self.x - x_force)
        bits |= self.guard(u, v_meas, dt, turb_sigma)
        V = float(np.linalg.norm(tas_body(self.x, u.C_bn, u.wind_n, u.wind_e)))
        if V < cfg.tas_min:
            bits |= Q_LOW_TAS
        self.quality = bits
        return bits


@dataclass
class EkfRun:
    """Stored forward pass (what the smoother and the output need)."""

    x: FloatArray  # (N, n) filtered
    P: FloatArray  # (N, n, n) filtered
    x_pred: FloatArray  # (N, n) predicted (row 0: prior)
    P_pred: FloatArray  # (N, n, n)
    F: FloatArray  # (N, n, n): transition from k-1 to k (row 0: identity)
    nis: FloatArray  # (N, 2) velocity, force
    innovation: FloatArray  # (N, 6)
    quality: NDArray[np.int32]  # (N,)


def run_ekf(
    ekf: VadEkf,
    time: FloatArray,
    inputs: list[StepInput],
    v_meas: FloatArray,
    f_meas: FloatArray,
    turb_sigma: FloatArray,
    store_for_smoother: bool = True,
) -> EkfRun:
    """Run the filter over a whole log.

    Parameters
    ----------
    ekf
        A constructed filter.
    time
        Sample times, s, strictly increasing, shape (N,).
    inputs
        Model inputs per sample.
    v_meas, f_meas
        INS velocity and specific force, (N, 3).
    turb_sigma
        Dryden intensity per sample, (N,).
    store_for_smoother
        Keep the predicted states, covariances and transitions.
    """
    N, n = time.shape[0], ekf.n
    x_out = np.empty((N, n))
    P_out = np.empty((N, n, n))
    keep = store_for_smoother
    x_pred = np.empty((N, n)) if keep else np.empty((0, n))
    P_pred = np.empty((N, n, n)) if keep else np.empty((0, n, n))
    F_out = np.empty((N, n, n)) if keep else np.empty((0, n, n))
    nis = np.full((N, 2), np.nan)
    innov = np.full((N, 6), np.nan)
    quality = np.zeros(N, dtype=np.int32)
    x0, P0 = ekf.prior(v_meas[0], float(turb_sigma[0]))
    ekf.initialize(x0, P0)
    dt_nominal = float(np.median(np.diff(time))) if N > 1 else 0.01
    for k in range(N):
        if k > 0:
            dt = float(time[k] - time[k - 1])
            ekf.predict(dt, inputs[k - 1], float(turb_sigma[k - 1]))
        else:
            dt = dt_nominal
            ekf.F = np.eye(n)
        if keep:
            x_pred[k] = ekf.x
            P_pred[k] = ekf.P
            F_out[k] = ekf.F
        quality[k] = ekf.update(inputs[k], v_meas[k], f_meas[k], dt, float(turb_sigma[k]))
        x_out[k] = ekf.x
        P_out[k] = ekf.P
        nis[k] = ekf.nis
        innov[k] = ekf.innovation
    return EkfRun(x_out, P_out, x_pred, P_pred, F_out, nis, innov, quality)
