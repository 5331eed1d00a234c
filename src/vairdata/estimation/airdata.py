"""The air-data output set (contract "Estimate") from a body TAS vector and its covariance.

alpha, beta, TAS and Mach come from Eq. 17; their 1-sigma from the TAS-vector
covariance through the Jacobian of Eq. 17 (``frames.air_data_jacobian``). The Mach
1-sigma adds the forecast temperature error in quadrature:
``(sigma_M / M)^2 = (sigma_TAS / TAS)^2 + (sigma_T / 2 T)^2``.

Static temperature and pressure are the forecast's (Eq. 13, 17). Dynamic pressure
``qbar = gamma/2 p_s M^2`` (Eq. 13). Total pressure is what a pitot tube reads:
isentropic below Mach 1, ``p0 = p (1 + (gamma-1)/2 M^2)^(gamma/(gamma-1))``; above
Mach 1 the Rayleigh pitot formula (total pressure behind a normal shock)::

    p02 = p [(gamma+1)/2 M^2]^(gamma/(gamma-1)) / [2 gamma/(gamma+1) M^2 - (gamma-1)/(gamma+1)]^(1/(gamma-1))

(both equal at Mach 1). Pressure altitude is the standard-atmosphere geopotential
altitude of p_s.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import xarray as xr
from numpy.typing import NDArray

from vairdata.constants import GAMMA_AIR
from vairdata.frames import air_data_from_tas_body, air_data_jacobian, speed_of_sound

FloatArray = NDArray[np.float64]


def total_pressure(pressure: FloatArray, mach: FloatArray) -> FloatArray:
    """Pitot total pressure, Pa: isentropic (M < 1) or Rayleigh pitot (M >= 1)."""
    g = GAMMA_AIR
    p = np.asarray(pressure, dtype=float)
    M = np.asarray(mach, dtype=float)
    M2 = M * M
    sub = p * (1.0 + 0.5 * (g - 1.0) * M2) ** (g / (g - 1.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        sup = (
            p
            * (0.5 * (g + 1.0) * M2) ** (g / (g - 1.0))
            / (2.0 * g / (g + 1.0) * M2 - (g - 1.0) / (g + 1.0)) ** (1.0 / (g - 1.0))
        )
    return np.where(M < 1.0, sub, sup)


def _pressure_altitude(p: FloatArray) -> FloatArray:
    from vairdata.atmosphere.standard import pressure_altitude

    out = np.full(p.shape, np.nan)
    ok = np.isfinite(p) & (p > 0)
    if np.any(ok):
        out[ok] = pressure_altitude(p[ok])
    return out


def air_data_dataset(
    time: FloatArray,
    tas_body: FloatArray,
    P_tas: FloatArray,
    wind_n: FloatArray,
    wind_e: FloatArray,
    wind_n_std: FloatArray,
    wind_e_std: FloatArray,
    temperature: FloatArray,
    pressure: FloatArray,
    sigma_temperature: float,
    method: str,
    attrs: dict[str, Any] | None = None,
    extra: dict[str, Any] | None = None,
) -> xr.Dataset:
    """Assemble the contract's Estimate dataset.

    Parameters
    ----------
    time
        Seconds since ``attrs['time_origin']``, (N,).
    tas_body
        Body TAS vector, (N, 3), m/s.
    P_tas
        Its covariance, (N, 3, 3).
    wind_n, wind_e, wind_n_std, wind_e_std
        Estimated horizontal wind and 1-sigma, m/s.
    temperature, pressure
        Forecast static temperature (K) and pressure (Pa).
    sigma_temperature
        1-sigma of the forecast temperature, K (Mach 1-sigma).
    method
        ``attrs['method']``.
    attrs
        Further global attributes (``time_origin`` ...).
    extra
        Further variables: name -> (dims, data, attrs).
    """
    tas, alpha, beta, mach = air_data_from_tas_body(tas_body, temperature)
    J = air_data_jacobian(tas_body)  # rows TAS, alpha, beta
    cov = np.einsum("kij,kjl,kml->kim", J, P_tas, J)
    var = np.clip(np.diagonal(cov, axis1=1, axis2=2), 0.0, None)
    tas_std, alpha_std, beta_std = np.sqrt(var[:, 0]), np.sqrt(var[:, 1]), np.sqrt(var[:, 2])
    a = speed_of_sound(temperature)
    with np.errstate(invalid="ignore", divide="ignore"):
        rel_t = np.where(temperature > 0, sigma_temperature / (2.0 * temperature), 0.0)
    mach_std = np.sqrt((tas_std / a) ** 2 + (mach * rel_t) ** 2)
    qbar = 0.5 * GAMMA_AIR * pressure * mach**2
    p0 = total_pressure(pressure, mach)

    def var_(data: FloatArray, units: str, long_name: str) -> tuple[tuple[str], FloatArray, dict[str, str]]:
        return (("time",), np.asarray(data, dtype=float), {"units": units, "long_name": long_name})

    data_vars: dict[str, Any] = {
        "alpha": var_(alpha, "rad", "angle of attack (Eq. 17)"),
        "alpha_std": var_(alpha_std, "rad", "1-sigma of alpha"),
        "beta": var_(beta, "rad", "sideslip angle (Eq. 17)"),
        "beta_std": var_(beta_std, "rad", "1-sigma of beta"),
        "mach": var_(mach, "1", "Mach number (Eq. 17, forecast temperature)"),
        "mach_std": var_(mach_std, "1", "1-sigma of Mach (TAS and forecast temperature)"),
        "tas": var_(tas, "m/s", "true airspeed"),
        "tas_std": var_(tas_std, "m/s", "1-sigma of TAS"),
        "wind_n": var_(wind_n, "m/s", "north wind (towards), forecast + estimated error"),
        "wind_n_std": var_(wind_n_std, "m/s", "1-sigma of wind_n"),
        "wind_e": var_(wind_e, "m/s", "east wind (towards), forecast + estimated error"),
        "wind_e_std": var_(wind_e_std, "m/s", "1-sigma of wind_e"),
        "temperature": var_(temperature, "K", "static temperature (forecast)"),
        "pressure": var_(pressure, "Pa", "static pressure (forecast)"),
        "total_pressure": var_(p0, "Pa", "pitot total pressure: isentropic M<1, Rayleigh pitot M>=1"),
        "qbar": var_(qbar, "Pa", "dynamic pressure gamma/2 p M^2 (Eq. 13)"),
        "pressure_altitude": var_(_pressure_altitude(np.asarray(pressure, dtype=float)), "m",
                                  "standard-atmosphere geopotential altitude of the static pressure"),
        "u_body": var_(tas_body[:, 0], "m/s", "body TAS x component (Eq. 16)"),
        "v_body": var_(tas_body[:, 1], "m/s", "body TAS y component (Eq. 16)"),
        "w_body": var_(tas_body[:, 2], "m/s", "body TAS z component (Eq. 16)"),
    }
    if extra:
        data_vars.update(extra)
    ds = xr.Dataset(data_vars, coords={"time": ("time", np.asarray(time, dtype=float), {"units": "s"})})
    ds.attrs.update(attrs or {})
    ds.attrs["method"] = method
    return ds
