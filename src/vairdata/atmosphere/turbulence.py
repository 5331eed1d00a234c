"""Dryden turbulence (Eq. 4-7, 30-32) with MIL-F-8785C high-altitude intensities.

Above 2000 ft the scale lengths are equal, ``L = 1750 ft`` (Eq. 5), and the three rms
intensities are equal, ``sigma(h)`` from the high-altitude curves of MIL-F-8785C
(Fig. 7; also MIL-HDBK-1797), indexed by the probability of exceedance. With
``tau = L / V`` the temporal spectra (Eq. 7) are produced by shaping filters driven by
white noise (Eq. 30-31): u first order, v and w second order with the auxiliary states
``dv1``, ``dw1``. The state order here is ``[du, dv, dw, dv1, dw1]``.

Departures from the printed text
--------------------------------
- Eq. 8's printed Delta-v row reads ``-Delta u / tau + ...``; from
  ``H_v(s) = (1 + sqrt(3) tau s) / (1 + tau s)^2`` (Eq. 7) and Eq. 31 it is
  ``-Delta v / tau + (1 - sqrt 3) / tau Delta v1 + sqrt 3 n / tau``.
- Spectral convention. The printed spectra of Eq. 4 and 7 integrate to sigma^2 over
  *positive* frequencies only (they are one-sided, in rad/s), although Eq. 6 writes the
  integral from -inf to inf; the white-noise "variances" of Eq. 32 are levels of such
  one-sided spectra. A continuous white noise of two-sided intensity ``q`` has one-sided
  level ``q / pi``, so the intensities used here are ``pi`` times those of Eq. 32:
  ``q_u = 2 tau sigma^2`` and ``q_v = q_w = tau sigma^2`` for the noises ``n`` of
  Eq. 30-31. With these the stationary variance of each channel is exactly sigma^2.
- Eq. 32 lists the noises of ``dv`` and ``dv1`` (``sqrt 3 n / tau`` and ``n / tau``) as
  independent, but both come from the same ``n``: their process-noise covariance has
  the off-diagonal term ``sqrt(3) q_v / tau^2``. Without it the stationary variance of
  ``dv`` is not sigma^2. The matrices below keep it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vairdata.constants import FT_TO_M
from vairdata.errors import InputError

FloatArray = NDArray[np.float64]
Severity = Literal["none", "light", "moderate", "severe"]

SQRT3 = float(np.sqrt(3.0))

#: Scale length above 2000 ft, m (Eq. 5; MIL-F-8785C 3.7.2.1).
DRYDEN_LENGTH_M = 1750.0 * FT_TO_M

#: Altitudes of the MIL-F-8785C Fig. 7 curves, ft.
_POE_ALTITUDE_FT = np.array(
    [500.0, 1750.0, 3750.0, 7500.0, 15000.0, 25000.0, 35000.0, 45000.0, 55000.0, 65000.0, 75000.0, 80000.0]
)
#: RMS intensity sigma (ft/s) of the MIL-F-8785C Fig. 7 curves, by probability of exceedance.
_POE_SIGMA_FT_S: dict[float, FloatArray] = {
    2e-1: np.array([3.2, 2.2, 1.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
    1e-1: np.array([4.2, 3.6, 3.3, 1.6, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
    1e-2: np.array([6.6, 6.9, 7.4, 6.7, 4.6, 2.7, 0.4, 0.0, 0.0, 0.0, 0.0, 0.0]),
    1e-3: np.array([8.6, 9.6, 10.6, 10.1, 8.0, 6.6, 5.0, 4.2, 2.7, 0.0, 0.0, 0.0]),
    1e-4: np.array([11.8, 13.0, 16.0, 15.1, 11.6, 9.7, 8.1, 8.2, 7.9, 4.9, 3.2, 2.1]),
    1e-5: np.array([15.6, 17.6, 23.0, 23.6, 22.1, 20.0, 16.0, 15.1, 12.1, 7.9, 6.2, 5.1]),
    1e-6: np.array([18.7, 21.5, 28.4, 30.2, 30.7, 31.0, 25.2, 23.1, 17.5, 10.7, 8.4, 7.2]),
}
#: Probability of exceedance of each named severity (MIL-F-8785C 3.7.2.1).
SEVERITY_EXCEEDANCE: dict[str, float] = {"light": 1e-2, "moderate": 1e-3, "severe": 1e-5}


def dryden_sigma(alt_m: ArrayLike, severity: Severity | float = "moderate") -> FloatArray:
    """RMS turbulence intensity ``sigma(h)`` of Eq. 5, m/s.

    Linear interpolation in altitude of the MIL-F-8785C Fig. 7 high-altitude curves
    (light: exceedance 1e-2, moderate: 1e-3, severe: 1e-5; a float selects a curve by
    its probability of exceedance: 2e-1 ... 1e-6). The curves start at 500 ft and end
    at 80 000 ft; outside, the end values hold. Below 2000 ft MIL-F-8785C's
    low-altitude model (driven by the wind at 20 ft) would apply; it is not
    implemented, the high-altitude curve continues.

    At moderate severity sigma is zero above 65 000 ft (about 19.8 km), as JSBSim's
    Milspec model (``atmosphere/turb-type`` 3) also has it.
    """
    if isinstance(severity, str):
        if severity == "none":
            return np.zeros_like(np.asarray(alt_m, dtype=float))
        if severity not in SEVERITY_EXCEEDANCE:
            raise InputError(
                f"unknown turbulence severity {severity!r}; expected none, light, moderate or severe",
                field="severity",
            )
        exceedance = SEVERITY_EXCEEDANCE[severity]
    else:
        exceedance = float(severity)
    matches = [p for p in _POE_SIGMA_FT_S if np.isclose(p, exceedance, rtol=1e-6)]
    if not matches:
        raise InputError(
            f"no MIL-F-8785C curve for exceedance {exceedance}; have {sorted(_POE_SIGMA_FT_S)}",
            field="severity",
        )
    alt_ft = np.asarray(alt_m, dtype=float) / FT_TO_M
    return np.interp(alt_ft, _POE_ALTITUDE_FT, _POE_SIGMA_FT_S[matches[0]]) * FT_TO_M


def dryden_psd(omega: ArrayLike, sigma: float, tau: float) -> tuple[FloatArray, FloatArray]:
    """One-sided temporal Dryden spectra of Eq. 7, ``(Phi_u, Phi_v)``, m^2/s per rad/s.

    ``Phi_w = Phi_v``. Normalised so that ``integral_0^inf Phi d omega = sigma^2``.
    """
    x2 = (np.asarray(omega, dtype=float) * tau) ** 2
    phi_u = sigma**2 * 2.0 * tau / np.pi / (1.0 + x2)
    phi_v = sigma**2 * tau / np.pi * (1.0 + 3.0 * x2) / (1.0 + x2) ** 2
    return phi_u, phi_v


def _integral_y_pow_exp_scalar(n: int, x: float) -> float:
    """``integral_0^x y^n exp(-2 y) dy`` for n = 0, 1, 2 and a float ``x``."""
    if x < 0.05:
        # Taylor series where the closed form cancels: sum_k (-2)^k x^(n+k+1) / (k! (n+k+1)).
        total, term = 0.0, 1.0
        for k in range(25):
            total += term * x ** (n + 1) / (n + k + 1)
            term *= -2.0 * x / (k + 1)
        return total
    em = -math.expm1(-2.0 * x)
    if n == 0:
        return em / 2.0
    e = math.exp(-2.0 * x)
    if n == 1:
        return (em - 2.0 * x * e) / 4.0
    return (em - e * (2.0 * x + 2.0 * x * x)) / 4.0


def _integral_y_pow_exp(n: int, x: FloatArray) -> FloatArray:
    """``integral_0^x y^n exp(-2 y) dy`` for n = 0, 1, 2, elementwise."""
    x = np.asarray(x, dtype=float)
    e = np.exp(-2.0 * x)
    if n == 0:
        closed = -np.expm1(-2.0 * x) / 2.0
    elif n == 1:
        closed = (-np.expm1(-2.0 * x) - 2.0 * x * e) / 4.0
    else:
        closed = (-np.expm1(-2.0 * x) - e * (2.0 * x + 2.0 * x * x)) / 4.0
    series = np.zeros_like(x)
    term = np.ones_like(x)
    for k in range(25):
        series = series + term * x ** (n + 1) / (n + k + 1)
        term = term * (-2.0 * x) / (k + 1)
    return np.where(x < 0.05, series, closed)


@dataclass(frozen=True)
class DrydenTurbulence:
    """Dryden shaping filters of Eq. 30-31 with equal intensities and scale lengths.

    Parameters
    ----------
    sigma
        RMS intensity ``sigma(h)``, m/s (Eq. 5), the same for u, v and w.
    length_m
        Scale length L, m (1750 ft above 2000 ft).
    """

    sigma: float
    length_m: float = DRYDEN_LENGTH_M

    def __post_init__(self) -> None:
        if not np.isfinite(self.sigma) or self.sigma < 0:
            raise InputError(f"must be finite and >= 0, got {self.sigma}", field="sigma")
        if not np.isfinite(self.length_m) or self.length_m <= 0:
            raise InputError(f"must be finite and > 0, got {self.length_m}", field="length_m")

    def time_constant(self, tas: ArrayLike) -> FloatArray:
        """``tau = L / V`` of Eq. 7, s."""
        return self.length_m / np.asarray(tas, dtype=float)

    def continuous(self, tas: float) -> tuple[FloatArray, FloatArray]:
        """Continuous model ``dx/dt = A x + w``, ``E[w w^T] = Qc delta(t)``.

        Returns
        -------
        A, Qc
            5x5 matrices for the state ``[du, dv, dw, dv1, dw1]`` (Eq. 30-31 with the
            corrected Delta-v row and correlated noise; see the module notes).
        """
        tau = float(self.length_m / tas)
        A = np.zeros((5, 5))
        A[0, 0] = A[1, 1] = A[2, 2] = A[3, 3] = A[4, 4] = -1.0 / tau
        A[1, 3] = A[2, 4] = (1.0 - SQRT3) / tau
        B = np.zeros((5, 3))
        B[0, 0] = 1.0 / tau
        B[1, 1] = B[2, 2] = SQRT3 / tau
        B[3, 1] = B[4, 2] = 1.0 / tau
        q = np.diag([2.0 * tau * self.sigma**2, tau * self.sigma**2, tau * self.sigma**2])
        return A, B @ q @ B.T

    def discrete(self, dt: float, tas: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Exact discrete model over ``dt``: ``x_{k+1} = Phi x_k + w_k``, ``cov(w_k) = Qd``.

        Closed form of the matrix exponential and of the Van Loan integral (the
        v, w blocks are ``-I / tau`` plus a nilpotent part). ``tas`` may be an array:
        the result then has shape ``(..., 5, 5)``.
        """
        V = np.asarray(tas, dtype=float)
        x: float | FloatArray
        e1: float | FloatArray
        i0: float | FloatArray
        i1: float | FloatArray
        i2: float | FloatArray
        if V.ndim == 0:
            x = float(dt) * float(V) / self.length_m
            e1 = math.exp(-x)
            i0, i1, i2 = (_integral_y_pow_exp_scalar(n, x) for n in (0, 1, 2))
        else:
            x = float(dt) * V / self.length_m
            e1 = np.exp(-x)
            i0, i1, i2 = (_integral_y_pow_exp(n, x) for n in (0, 1, 2))
        c = 1.0 - SQRT3
        shape = (*V.shape, 5, 5)
        Phi = np.zeros(shape)
        for i in range(5):
            Phi[..., i, i] = e1
        Phi[..., 1, 3] = Phi[..., 2, 4] = c * x * e1
        s2 = self.sigma**2
        Qd = np.zeros(shape)
        Qd[..., 0, 0] = s2 * 2.0 * i0  # = sigma^2 (1 - exp(-2x))
        q_main = s2 * (3.0 * i0 + 2.0 * SQRT3 * c * i1 + c * c * i2)
        q_cross = s2 * (SQRT3 * i0 + c * i1)
        q_aux = s2 * i0
        for main, aux in ((1, 3), (2, 4)):
            Qd[..., main, main] = q_main
            Qd[..., main, aux] = Qd[..., aux, main] = q_cross
            Qd[..., aux, aux] = q_aux
        return Phi, Qd

    def stationary_covariance(self) -> FloatArray:
        """Stationary covariance of ``[du, dv, dw, dv1, dw1]``."""
        s2 = self.sigma**2
        c = 1.0 - SQRT3
        P = np.zeros((5, 5))
        P[0, 0] = s2
        for main, aux in ((1, 3), (2, 4)):
            P[main, main] = s2
            P[main, aux] = P[aux, main] = s2 * (SQRT3 / 2.0 + c / 4.0)
            P[aux, aux] = s2 / 2.0
        return P

    def simulate(
        self,
        n: int,
        dt: float,
        tas: ArrayLike,
        rng: np.random.Generator,
        sigma_scale: ArrayLike | None = None,
    ) -> FloatArray:
        """Generate a turbulence time series ``(du, dv, dw)`` in body axes, m/s.

        Starts from the stationary distribution and steps the exact discrete model.

        Parameters
        ----------
        n
            Number of samples.
        dt
            Sample interval, s.
        tas
            True airspeed, m/s: a scalar or ``(n,)`` (tau = L / V varies along the flight).
        rng
            Source of the random draws.
        sigma_scale
            Optional ``(n,)`` factor on the intensity at each sample (e.g.
            ``dryden_sigma(h) / sigma`` along a descent); the shaping state is scaled,
            so the spectrum shape is kept while the intensity follows the altitude.

        Returns
        -------
        ndarray, shape (n, 3)
        """
        from scipy.signal import lfilter

        constant = np.ndim(tas) == 0
        V = np.asarray(tas, dtype=float).reshape(1) if constant else np.broadcast_to(tas, (n,))
        unit = DrydenTurbulence(1.0, self.length_m)
        Phi, Qd = unit.discrete(dt, V)
        # Square root of each Qd block. The v and w blocks are driven by one scalar noise
        # each, so they are nearly singular for short steps: a clamped 2x2 Cholesky.
        m = V.size
        root = np.zeros_like(Qd)
        root[:, 0, 0] = np.sqrt(Qd[:, 0, 0])
        for main, aux in ((1, 3), (2, 4)):
            l_aa = np.sqrt(Qd[:, aux, aux])
            l_ma = np.divide(Qd[:, main, aux], l_aa, out=np.zeros(m), where=l_aa > 0)
            root[:, aux, aux] = l_aa
            root[:, main, aux] = l_ma
            root[:, main, main] = np.sqrt(np.maximum(Qd[:, main, main] - l_ma**2, 0.0))
        noise = rng.standard_normal((n, 5))
        kicks = noise @ root[0].T if constant else np.einsum("kij,kj->ki", root, noise)
        x0 = np.linalg.cholesky(unit.stationary_covariance()) @ rng.standard_normal(5)
        out = np.empty((n, 5))
        if constant:
            # Constant tau: out[k+1] = e out[k] + drive[k] per channel, run as IIR filters;
            # the auxiliary channels (3, 4) first, they drive v and w.
            e1, cxe = Phi[0, 0, 0], Phi[0, 1, 3]
            out[0] = x0
            channels: tuple[tuple[int, int | None], ...] = ((0, None), (3, None), (4, None), (1, 3), (2, 4))
            for i, driver in channels:
                drive = kicks[:-1, i] if driver is None else kicks[:-1, i] + cxe * out[:-1, driver]
                out[1:, i] = lfilter([1.0], [1.0, -e1], drive, zi=[e1 * x0[i]])[0]
        else:
            x = x0
            for k in range(n):
                out[k] = x
                x = Phi[k] @ x + kicks[k]
        scale = self.sigma * (np.ones(n) if sigma_scale is None else np.asarray(sigma_scale, dtype=float))
        return out[:, :3] * np.broadcast_to(scale, (n,))[:, None]
