"""FilterPy baseline: ``filterpy.kalman.ExtendedKalmanFilter`` driven with exactly our model.

The transition ``f``, its Jacobian ``F``, the process noise ``Q``, the measurement
functions ``h`` and their Jacobians ``H`` and the noises ``R`` are those of the numpy test
oracle ``tests/oracle/model.py`` (the functions its ``VadEkf`` calls; the compiled filter
equals that oracle to 1e-9), evaluated at each step in Python; FilterPy does the covariance
algebra. ``vairdata bench`` loads this file from the source tree (filterpy is a test
extra, not a dependency of the package):

- ``predict()``: ``P = F P F^T + Q``; ``predict_x`` is overridden to apply our nonlinear
  ``f`` (Euler step of Eq. 8 with the force linearisation of the last update moved to
  the posterior, exact Gauss-Markov and Dryden blocks: ``VadEkf.predict``);
- ``update(z, HJacobian, Hx, R)`` twice per sample, specific force then INS velocity (our
  two sequential groups, ``linearise_at_prior``; the other order with it off). FilterPy
  1.4's ``ExtendedKalmanFilter.update`` uses the Joseph form ``(I - K H) P (I - K H)^T +
  K R K^T`` with ``K = P H^T S^-1``, as ``VadEkf`` does; ``VadEkf`` also symmetrises P
  after every step, which the driver does too.

What FilterPy cannot express, and so is switched off in the baseline configuration
(:func:`baseline_config`): Schmidt consider states (their zeroed gain rows: the baseline
runs without the aero-error states, ``aero_error=False``: the paper's 10 states plus the 6
INS-error states), the NIS gate (``gate_probability=0``) and the low-pass of the Jacobian's
force-proportional terms (``jacobian_lowpass_s=0``).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vairdata.estimation import state as st
from vairdata.estimation.config import FilterConfig

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from oracle.model import (
    VehicleAero,
    acceleration_from_force,
    dryden_discrete,
    force_linearisation,
    gauss_markov_transition,
    ned_acceleration,
    step_inputs,
    tas_body,
)

__all__ = ["FilterPyBaseline", "VehicleAero", "baseline_config", "run_filterpy", "step_inputs"]

FloatArray = NDArray[np.float64]


def baseline_config(config: FilterConfig | None = None) -> FilterConfig:
    """The configuration FilterPy can run exactly: no consider states, no gate, one force pass."""
    config = config or FilterConfig(representation="surrogate")
    return config.replace(aero_error=False, gate_probability=0.0, jacobian_lowpass_s=0.0)


class FilterPyBaseline:
    """Our model on ``filterpy.kalman.ExtendedKalmanFilter`` (see the module notes).

    Parameters
    ----------
    config
        Filter settings (must satisfy :func:`baseline_config`).
    aero
        Per-sample aerodynamic model (``VehicleAero``).
    wind_sigma, wind_scale_m
        Gauss-Markov forecast-error model (east, north).
    """

    def __init__(
        self, config: FilterConfig, aero: Any, wind_sigma: FloatArray, wind_scale_m: FloatArray
    ) -> None:
        from filterpy.kalman import ExtendedKalmanFilter

        unsupported = config.aero_error or config.gate_probability > 0
        if unsupported or config.jacobian_lowpass_s > 0:
            raise ValueError(
                "the FilterPy baseline needs baseline_config(): "
                "no aero-error states, no gate, no Jacobian low-pass"
            )
        self.config = config
        self.aero = aero
        self._mean_flow = True  # the filter's Jacobian at the mean flow
        self.wind_sigma = np.asarray(wind_sigma, dtype=float)
        # The RMS the filter carries, as in ``VadEkf``.
        self._wind_sigma_filter = np.array(config.carried_wind_sigma(self.wind_sigma))
        self.wind_scale_m = np.asarray(wind_scale_m, dtype=float)
        self.n = st.StateLayout(False).n
        driver = self

        class _Ekf(ExtendedKalmanFilter):
            def predict_x(self, u: Any = 0) -> None:
                self.x = driver._x_next.copy()

        self.kf = _Ekf(dim_x=self.n, dim_z=3)
        self._x_next = np.zeros(self.n)
        self._cache: tuple[FloatArray, FloatArray] | None = None
        self.Hv = np.zeros((3, self.n))
        self.Hv[:, st.VEL] = np.eye(3)
        self.Hv[:, st.INS_ERR] = np.eye(3)
        self.R_v = np.eye(3) * config.sigma_v_meas**2

    def initialize(self, x0: FloatArray, P0: FloatArray) -> None:
        self.kf.x = np.array(x0, dtype=float)
        self.kf.P = np.array(P0, dtype=float)
        self._cache = None

    def transition(self, dt: float, u: Any, turb_sigma: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Our ``f(x)``, ``F`` and ``Q`` at the current state (``VadEkf.predict``)."""
        cfg, n, x = self.config, self.n, self.kf.x
        if self._cache is not None:
            f_post, H_aero = self._cache
            a, A_v = acceleration_from_force(x, u, f_post, H_aero)
        else:
            a, A_v, _ = ned_acceleration(x, u, self.aero, 0, cfg.tas_min, mean_flow_jacobian=self._mean_flow)
        F = np.eye(n)
        F[st.VEL, :] += dt * A_v
        phi_gm, q_gm = gauss_markov_transition(dt, u.v_down_meas, self._wind_sigma_filter, self.wind_scale_m)
        F[st.DELTA_E, st.DELTA_E] = phi_gm[0]
        F[st.DELTA_N, st.DELTA_N] = phi_gm[1]
        V = float(np.linalg.norm(tas_body(x, u.C_bn, u.wind_n, u.wind_e)))
        Phi_t, Q_t = dryden_discrete(dt, max(V, cfg.tas_min), turb_sigma, cfg.turbulence_length_m)
        F[st.TURB, st.TURB] = Phi_t
        F[st.INS_ERR, st.ACC_BIAS] = dt * u.C_bn.T
        x_new = x.copy()
        x_new[st.VEL] = x[st.VEL] + dt * a
        x_new[st.WIND_ERR] = phi_gm * x[st.WIND_ERR]
        x_new[st.TURB] = Phi_t @ x[st.TURB]
        x_new[st.INS_ERR] = x[st.INS_ERR] + dt * (u.C_bn.T @ x[st.ACC_BIAS])
        Q = np.zeros((n, n))
        Q[st.VEL, st.VEL] = np.eye(3) * (cfg.accel_noise_psd * dt)
        Q[st.DELTA_E, st.DELTA_E] = q_gm[0]
        Q[st.DELTA_N, st.DELTA_N] = q_gm[1]
        Q[st.TURB, st.TURB] = Q_t
        Q[st.INS_ERR, st.INS_ERR] = np.eye(3) * (cfg.ins_velocity_rw**2 * dt)
        Q[st.ACC_BIAS, st.ACC_BIAS] = np.eye(3) * (cfg.accel_bias_rw**2 * dt)
        return x_new, F, Q

    def step(
        self, dt: float | None, u_prev: Any, turb_prev: float, u: Any, v_meas: FloatArray, f_meas: FloatArray
    ) -> None:
        """One sample: FilterPy predict (unless ``dt`` is None), then the two updates."""
        kf, cfg = self.kf, self.config
        if dt is not None:
            self._x_next, kf.F, kf.Q = self.transition(dt, u_prev, turb_prev)
            kf.predict()
            kf.P = 0.5 * (kf.P + kf.P.T)
        self._cache = None
        if not cfg.linearise_at_prior:
            self._velocity_update(v_meas)
        if np.all(np.isfinite(f_meas)):
            x_prior = kf.x.copy()
            f_aero, H_aero, _, _ = force_linearisation(x_prior, u, self.aero, 0, cfg.tas_min, self._mean_flow)
            Hf = H_aero.copy()
            Hf[:, st.ACC_BIAS] = np.eye(3)
            f_pred = f_aero + x_prior[st.ACC_BIAS]
            R_f = np.eye(3) * (cfg.sigma_f_meas**2 + (cfg.f_model_rel * float(np.linalg.norm(f_pred))) ** 2)
            kf.update(f_meas, lambda x: Hf, lambda x: f_pred, R=R_f)
            kf.P = 0.5 * (kf.P + kf.P.T)
            if cfg.linearise_at_prior:  # the force at the prior, then the (linear) velocity
                self._velocity_update(v_meas)
            self._cache = (f_aero + H_aero @ (kf.x - x_prior), H_aero)
        elif cfg.linearise_at_prior:
            self._velocity_update(v_meas)

    def _velocity_update(self, v_meas: FloatArray) -> None:
        """The INS velocity group (linear)."""
        if np.all(np.isfinite(v_meas)):
            Hv = self.Hv
            self.kf.update(v_meas, lambda x: Hv, lambda x: Hv @ x, R=self.R_v)
            self.kf.P = 0.5 * (self.kf.P + self.kf.P.T)


def run_filterpy(
    baseline: FilterPyBaseline,
    x0: FloatArray,
    P0: FloatArray,
    time: FloatArray,
    inputs: list[Any],
    v_meas: FloatArray,
    f_meas: FloatArray,
    turb_sigma: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """Run the baseline over a log: filtered states (N, n) and covariances (N, n, n)."""
    N, n = time.shape[0], baseline.n
    xs = np.empty((N, n))
    Ps = np.empty((N, n, n))
    baseline.initialize(x0, P0)
    for k in range(N):
        if k > 0:
            baseline.step(
                float(time[k] - time[k - 1]),
                inputs[k - 1],
                float(turb_sigma[k - 1]),
                inputs[k],
                v_meas[k],
                f_meas[k],
            )
        else:
            baseline.step(None, None, 0.0, inputs[0], v_meas[0], f_meas[0])
        xs[k] = baseline.kf.x
        Ps[k] = baseline.kf.P
    return xs, Ps
