"""An analytic forecast whose value at any point is known in closed form (shared by the
forecast tests; imported as ``test_forecast_analytic``), and checks of the helper itself.

Columns are isothermal with a temperature linear in time, latitude and longitude, and
the 1000 hPa geopotential is linear too, so every level's geopotential
``Phi_k = Phi_b + R T ln(p_b / p_k)`` is linear in (time, lat, lon) and the pressure at
geopotential ``Phi`` is exactly ``p_b exp(-(Phi - Phi_b) / (R T))``. The winds are
multilinear in (time, lat, lon, ln p): linear interpolation recovers them exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import xarray as xr

from vairdata.atmosphere.forecast_field import height_to_geopotential
from vairdata.constants import R_AIR

LEVELS_HPA = np.array([1000, 925, 850, 700, 600, 500, 400, 300, 250, 200, 150, 100, 70, 50, 30, 20, 10.0])
TIMES = np.array(["2007-02-24T06:00", "2007-02-24T09:00", "2007-02-24T12:00"], dtype="datetime64[ns]")
LATS = np.arange(44.0, 36.0, -0.5)  # descending, as ECMWF writes them
LONS = np.arange(-10.0, 10.0, 0.5)  # across the Greenwich meridian
T0 = 235.0
P_B = 100000.0


@dataclass(frozen=True)
class AnalyticForecast:
    """Coefficients of the analytic fields (tau in hours since the first valid time)."""

    t_coef: tuple[float, float, float] = (0.4, 0.3, -0.2)  # dT/dtau, dT/dlat, dT/dlon
    phi_b: tuple[float, float, float, float] = (900.0, 15.0, -8.0, 5.0)  # Phi_b0, d/dtau, d/dlat, d/dlon
    u_coef: tuple[float, ...] = (250.0, 0.8, 0.7, 0.3, -18.0, 0.05, 0.02)
    v_coef: tuple[float, ...] = (-120.0, -0.5, 0.2, -0.4, 9.0, -0.03, 0.01)

    def _temperature(self, tau: np.ndarray, lat: np.ndarray, lon: np.ndarray) -> np.ndarray:
        a, b, c = self.t_coef
        return T0 + a * tau + b * (lat - 40.0) + c * lon

    def _phi_b(self, tau: np.ndarray, lat: np.ndarray, lon: np.ndarray) -> np.ndarray:
        p0, a, b, c = self.phi_b
        return p0 + a * tau + b * (lat - 40.0) + c * lon

    @staticmethod
    def _wind(
        coef: tuple[float, ...], tau: np.ndarray, lat: np.ndarray, lon: np.ndarray, lnp: np.ndarray
    ) -> np.ndarray:
        c0, ct, cy, cx, cp, cyp, ctx = coef
        return c0 + ct * tau + cy * lat + cx * lon + cp * lnp + cyp * lat * lnp + ctx * tau * lon

    def grid(self) -> xr.Dataset:
        """The canonical grid sampled from the analytic fields."""
        tau = ((TIMES - TIMES[0]) / np.timedelta64(1, "h")).astype(float)[:, None, None, None]
        lat = LATS[None, None, :, None]
        lon = LONS[None, None, None, :]
        lnp = np.log(LEVELS_HPA * 100.0)[None, :, None, None]
        shape = (TIMES.size, LEVELS_HPA.size, LATS.size, LONS.size)
        t = np.broadcast_to(self._temperature(tau, lat, lon), shape)
        z = self._phi_b(tau, lat, lon) + R_AIR * t * (np.log(P_B) - lnp)
        u = np.broadcast_to(self._wind(self.u_coef, tau, lat, lon, lnp), shape)
        v = np.broadcast_to(self._wind(self.v_coef, tau, lat, lon, lnp), shape)
        dims = ("valid_time", "pressure_level", "latitude", "longitude")
        return xr.Dataset(
            {name: (dims, np.ascontiguousarray(a)) for name, a in (("u", u), ("v", v), ("t", t), ("z", z))},
            coords={"valid_time": TIMES, "pressure_level": LEVELS_HPA, "latitude": LATS, "longitude": LONS},
        )

    def at(self, t: np.ndarray, lat: np.ndarray, lon: np.ndarray, alt: np.ndarray) -> dict[str, np.ndarray]:
        """Exact fields at geometric height ``alt`` (m)."""
        tau = (t - TIMES[0]) / np.timedelta64(1, "h")
        temp = self._temperature(tau, lat, lon)
        phi = height_to_geopotential(alt, lat)
        lnp = np.log(P_B) - (phi - self._phi_b(tau, lat, lon)) / (R_AIR * temp)
        return {
            "t": temp,
            "p": np.exp(lnp),
            "u": self._wind(self.u_coef, tau, lat, lon, lnp),
            "v": self._wind(self.v_coef, tau, lat, lon, lnp),
        }


def random_trajectory(
    rng: np.random.Generator, n: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Random samples inside the analytic grid (time, lat, lon, geometric alt)."""
    seconds = rng.uniform(0.0, 6 * 3600.0, n)
    t = TIMES[0] + (seconds * 1e9).astype("timedelta64[ns]")
    lat = rng.uniform(LATS.min(), LATS.max(), n)
    lon = rng.uniform(LONS.min(), LONS.max(), n)
    alt = rng.uniform(600.0, 29000.0, n)
    return t, lat, lon, alt


def test_analytic_grid_is_hydrostatic() -> None:
    """Level thickness equals R T ln(p_k / p_k+1) (isothermal hypsometric equation)."""
    g = AnalyticForecast().grid()
    dz = np.diff(g["z"].values, axis=1)
    expected = R_AIR * g["t"].values[:, :-1] * np.log(LEVELS_HPA[:-1] / LEVELS_HPA[1:])[None, :, None, None]
    np.testing.assert_allclose(dz, expected, rtol=1e-12)


def test_analytic_values_on_grid_nodes() -> None:
    """``at`` reproduces the grid at its nodes (so it is a valid reference between them)."""
    a = AnalyticForecast()
    g = a.grid()
    from vairdata.atmosphere.forecast_field import geopotential_to_height

    it, k, j, i = 1, 5, 3, 7
    lat, lon = LATS[j], LONS[i]
    alt = geopotential_to_height(g["z"].values[it, k, j, i], lat)
    ref = a.at(np.array([TIMES[it]]), np.array([lat]), np.array([lon]), np.array([alt]))
    np.testing.assert_allclose(ref["p"], LEVELS_HPA[k] * 100.0, rtol=1e-12)
    np.testing.assert_allclose(ref["u"], g["u"].values[it, k, j, i], rtol=1e-12)
