"""Low-frequency forecast wind error: first-order Gauss-Markov in altitude (Eq. 1-3, 29).

The error ``delta = (delta_e, delta_n)`` of the forecast's horizontal wind is modelled
as independent of latitude and longitude, with altitude autocorrelation (Eq. 1)

    R(xi) = sigma^2 exp(-|xi| / H).

A vehicle crossing altitudes at vertical speed V_z sees a first-order Gauss-Markov
process in time with ``tau = H / |V_z|`` (Eq. 2), driven by white noise of intensity
``2 sigma^2 / tau`` (Eq. 3, 29).

Departures from the printed text: Eq. 29's printed delta_n row divides by
``tau_delta_e``; it is ``tau_delta_n`` (the two channels have their own scales). The
printed ``tau = H / V_z`` is taken with ``|V_z|``. Nothing here divides by V_z: the
exact discrete transition is written with the altitude step ``|V_z| dt``, so a vehicle
in level flight (V_z -> 0) gets ``phi -> 1`` and ``q -> 0`` (the error is frozen in
altitude), never an overflow.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vairdata.errors import InputError

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class GaussMarkovWindError:
    """Gauss-Markov model of the forecast's east and north wind error (Eq. 1).

    Parameters
    ----------
    sigma_east, sigma_north
        RMS intensities sigma_delta_e, sigma_delta_n, m/s.
    scale_east_m, scale_north_m
        Altitude autocorrelation lengths H_delta_e, H_delta_n, m.
    """

    sigma_east: float
    sigma_north: float
    scale_east_m: float
    scale_north_m: float

    def __post_init__(self) -> None:
        for name in ("sigma_east", "sigma_north"):
            value = getattr(self, name)
            if not np.isfinite(value) or value < 0:
                raise InputError(f"must be finite and >= 0, got {value}", field=name)
        for name in ("scale_east_m", "scale_north_m"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0:
                raise InputError(f"must be finite and > 0, got {value}", field=name)

    @property
    def sigma(self) -> FloatArray:
        """``(sigma_e, sigma_n)``, m/s."""
        return np.array([self.sigma_east, self.sigma_north])

    @property
    def scale_m(self) -> FloatArray:
        """``(H_e, H_n)``, m."""
        return np.array([self.scale_east_m, self.scale_north_m])

    def autocorrelation(self, separation_m: ArrayLike) -> FloatArray:
        """``R(xi)`` of Eq. 1 for east and north, shape ``(..., 2)``."""
        xi = np.abs(np.asarray(separation_m, dtype=float))[..., None]
        return self.sigma**2 * np.exp(-xi / self.scale_m)

    def time_constants(self, v_down: ArrayLike) -> FloatArray:
        """``tau = H / |V_z|`` of Eq. 2, s, shape ``(..., 2)``; ``inf`` in level flight."""
        vz = np.abs(np.asarray(v_down, dtype=float))[..., None]
        with np.errstate(divide="ignore"):
            return self.scale_m / vz

    def continuous(self, v_down: float) -> tuple[FloatArray, FloatArray]:
        """Continuous model of Eq. 29: ``d delta / dt = a delta + w``.

        Returns
        -------
        a, qc
            Diagonal drift ``-|V_z| / H`` (1/s) and white-noise intensity
            ``2 sigma^2 |V_z| / H`` (m^2/s^3), each shape ``(2,)``, for
            ``(delta_e, delta_n)``.
        """
        rate = abs(float(v_down)) / self.scale_m
        return -rate, 2.0 * self.sigma**2 * rate

    def transition(self, dt: float, v_down: float) -> tuple[FloatArray, FloatArray]:
        """Exact discrete transition over ``dt`` at vertical speed ``v_down``.

        Returns
        -------
        phi, q
            ``delta_{k+1} = phi * delta_k + w_k``, ``var(w_k) = q``; each ``(2,)``:
            ``phi = exp(-|V_z| dt / H)``, ``q = sigma^2 (1 - phi^2)``.
        """
        x = abs(float(v_down)) * float(dt) / self.scale_m
        return np.exp(-x), self.sigma**2 * -np.expm1(-2.0 * x)

    def sample_profile(self, alt_m: ArrayLike, rng: np.random.Generator) -> tuple[FloatArray, FloatArray]:
        """Draw one realisation of ``(delta_e, delta_n)`` at the given altitudes.

        Exact for any (unsorted, unevenly spaced) set of altitudes: the process is
        Markov in altitude, so it is drawn in altitude order with the exact AR(1)
        transition between neighbours and returned in the order given.

        Parameters
        ----------
        alt_m
            Altitudes, m, shape ``(n,)``.
        rng
            Source of the random draws.
        """
        alt = np.asarray(alt_m, dtype=float).ravel()
        order = np.argsort(alt, kind="stable")
        steps = np.diff(alt[order])
        out = np.empty((alt.size, 2))
        if alt.size == 0:
            return out[:, 0], out[:, 1]
        noise = rng.standard_normal((alt.size, 2))
        value = self.sigma * noise[0]
        sorted_values = np.empty((alt.size, 2))
        sorted_values[0] = value
        phis = np.exp(-steps[:, None] / self.scale_m)
        gains = self.sigma * np.sqrt(-np.expm1(-2.0 * steps[:, None] / self.scale_m))
        for i in range(1, alt.size):
            value = phis[i - 1] * value + gains[i - 1] * noise[i]
            sorted_values[i] = value
        out[order] = sorted_values
        return out[:, 0], out[:, 1]
