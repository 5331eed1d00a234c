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

One compiled routine (:func:`air_data_row`) computes the air data and their 1-sigma for
every path (offline, smoother, streaming, Monte Carlo runs); :func:`state_air_data` gives
the compact row of the streaming filter and the long runs from the state.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import xarray as xr
from numba import njit
from numpy.typing import NDArray

from vairdata.constants import GAMMA_AIR, R_AIR
from vairdata.estimation import state as st
from vairdata.estimation.layout import U_PS, U_T, U_TSIG, U_WE, U_WN

FloatArray = NDArray[np.float64]

AIR_COLUMNS: tuple[str, ...] = (
    "alpha", "beta", "mach", "tas", "alpha_std", "beta_std", "mach_std", "tas_std", "qbar",
)  # fmt: skip
"""Columns of :func:`air_data_row`."""
OUTPUTS: tuple[str, ...] = (
    "alpha", "beta", "mach", "tas", "wind_n", "wind_e", "alpha_std", "beta_std", "mach_std", "tas_std",
    "wind_n_std", "wind_e_std", "temperature", "pressure", "qbar", "quality",
)  # fmt: skip
"""The compact per-sample row of the streaming filter and the long runs (:func:`state_air_data`;
contract Estimate names, quality bit flags as in :mod:`vairdata.estimation.layout`)."""
N_OUT = len(OUTPUTS)
_ROW_TO_OUT = np.array([OUTPUTS.index(c) for c in AIR_COLUMNS], dtype=np.int64)


@njit(cache=True)
def air_data_row(
    tas_b: FloatArray, P_tas: FloatArray, T: float, p: float, sigma_t: float, out: FloatArray
) -> None:
    """Eq. 17 from the body TAS vector and its covariance, into ``out`` (:data:`AIR_COLUMNS`).

    The 1-sigma of (TAS, alpha, beta) through the Jacobian of Eq. 17; the Mach 1-sigma adds
    the forecast temperature error ``sigma_t``: ``(sigma_M/M)^2 = (sigma_TAS/TAS)^2 + (sigma_T/2T)^2``.
    """
    uu, vv, ww = tas_b[0], tas_b[1], tas_b[2]
    V2 = uu * uu + vv * vv + ww * ww
    V = math.sqrt(V2)
    alpha = math.atan2(ww, uu)
    beta = math.asin(min(1.0, max(-1.0, vv / V))) if V > 0 else 0.0
    a_s = math.sqrt(GAMMA_AIR * R_AIR * T)
    mach = V / a_s
    uw2 = uu * uu + ww * ww
    uw = math.sqrt(uw2)
    jac = (
        (uu / V, vv / V, ww / V),
        (-ww / uw2, 0.0, uu / uw2),
        (-vv * uu / (V2 * uw), uw / V2, -vv * ww / (V2 * uw)),
    )
    sd = [0.0, 0.0, 0.0]  # 1-sigma of TAS, alpha, beta
    for r in range(3):
        j = jac[r]
        acc = 0.0
        for a in range(3):
            acc += j[a] * (P_tas[a, 0] * j[0] + P_tas[a, 1] * j[1] + P_tas[a, 2] * j[2])
        sd[r] = math.sqrt(max(acc, 0.0))
    rel_t = sigma_t / (2.0 * T) if T > 0 else 0.0
    out[0], out[1], out[2], out[3] = alpha, beta, mach, V
    out[4], out[5], out[7] = sd[1], sd[2], sd[0]
    out[6] = math.sqrt((sd[0] / a_s) ** 2 + (mach * rel_t) ** 2)
    out[8] = 0.5 * GAMMA_AIR * p * mach * mach


@njit(cache=True)
def air_data_rows(
    tas_b: FloatArray, P_tas: FloatArray, T: FloatArray, p: FloatArray, sigma_t: FloatArray
) -> FloatArray:
    """:func:`air_data_row` along a flight: (N, 9)."""
    out = np.empty((tas_b.shape[0], len(AIR_COLUMNS)))
    for k in range(tas_b.shape[0]):
        air_data_row(tas_b[k], P_tas[k], T[k], p[k], sigma_t[k], out[k])
    return out


@njit(cache=True)
def tas_from_state(
    x: FloatArray, P: FloatArray, u: FloatArray, tas_b: FloatArray, P_tas: FloatArray, J: FloatArray
) -> None:
    """Body TAS vector (Eq. 15-16) and its covariance from a state and its covariance.

    ``J`` (3, 8): scratch for ``d TAS_body / d x``, zero outside the leading states
    (V, delta_e, delta_n, du, dv, dw).
    """
    tn = x[st.V_N] - u[U_WN] - x[st.DELTA_N]
    te = x[st.V_E] - u[U_WE] - x[st.DELTA_E]
    td = x[st.V_D]
    m = st.DW + 1
    J[:, :] = 0.0
    for i in range(3):
        tas_b[i] = u[3 * i] * tn + u[3 * i + 1] * te + u[3 * i + 2] * td + x[st.DU + i]
        for j in range(3):
            J[i, st.V_N + j] = u[3 * i + j]
        J[i, st.DELTA_N] = -u[3 * i]
        J[i, st.DELTA_E] = -u[3 * i + 1]
        J[i, st.DU + i] = 1.0
    for i in range(3):
        for j in range(i, 3):
            acc = 0.0
            for a in range(m):
                row = 0.0
                for b in range(m):
                    row += P[a, b] * J[j, b]
                acc += J[i, a] * row
            P_tas[i, j] = acc
            P_tas[j, i] = acc


@njit(cache=True)
def tas_from_states(X: FloatArray, P: FloatArray, U: FloatArray) -> tuple[FloatArray, FloatArray]:
    """:func:`tas_from_state` along a flight: (N, 3) and (N, 3, 3)."""
    N = X.shape[0]
    tas_b, P_tas, J = np.empty((N, 3)), np.empty((N, 3, 3)), np.zeros((3, st.DW + 1))
    for k in range(N):
        tas_from_state(X[k], P[k], U[k], tas_b[k], P_tas[k], J)
    return tas_b, P_tas


@njit(cache=True)
def state_air_data(
    x: FloatArray, P: FloatArray, u: FloatArray, quality: int, out: FloatArray, wk: Any
) -> None:
    """The compact row :data:`OUTPUTS` of a state and its covariance (scratch ``wk``:
    :class:`~vairdata.estimation.layout.Work`; allocation-free; the temperature's 1-sigma
    from the inputs' ``temperature_sigma``)."""
    tas_from_state(x, P, u, wk.tas_vec, wk.tas_cov, wk.tas_jac)
    row = wk.air_row
    air_data_row(wk.tas_vec, wk.tas_cov, u[U_T], u[U_PS], u[U_TSIG], row)
    for c in range(row.shape[0]):
        out[_ROW_TO_OUT[c]] = row[c]
    out[4] = u[U_WN] + x[st.DELTA_N]
    out[5] = u[U_WE] + x[st.DELTA_E]
    out[10] = math.sqrt(max(P[st.DELTA_N, st.DELTA_N], 0.0))
    out[11] = math.sqrt(max(P[st.DELTA_E, st.DELTA_E], 0.0))
    out[12], out[13] = u[U_T], u[U_PS]
    out[15] = quality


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
    from vairdata.atmosphere.standard import PRESSURE_RANGE_PA, pressure_altitude

    out = np.full(p.shape, np.nan)
    # NaN outside the standard atmosphere (above ~80 km on a reentry)
    ok = np.isfinite(p) & (p >= PRESSURE_RANGE_PA[0]) & (p <= PRESSURE_RANGE_PA[1])
    if np.any(ok):
        out[ok] = pressure_altitude(p[ok])
    return out


def air_data_dataset(
    time: FloatArray,
    tas_body: FloatArray,
    P_tas: FloatArray | None,
    wind_n: FloatArray,
    wind_e: FloatArray,
    wind_n_std: FloatArray,
    wind_e_std: FloatArray,
    temperature: FloatArray,
    pressure: FloatArray,
    sigma_temperature: FloatArray | float,
    method: str,
    attrs: dict[str, Any] | None = None,
    extra: dict[str, Any] | None = None,
    rows: FloatArray | None = None,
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
        1-sigma of the static temperature, K (Mach 1-sigma): per sample (N,) or one value.
    method
        ``attrs['method']``.
    attrs
        Further global attributes (``time_origin`` ...).
    extra
        Further variables: name -> (dims, data, attrs).
    rows
        The (N, 9) :data:`AIR_COLUMNS` of :func:`air_data_row`, if already computed (the
        filter's compact pass); ``P_tas`` is then not read (may be ``None``).
    """
    from vairdata.estimation.run import compiling

    sigma_t = np.ascontiguousarray(
        np.broadcast_to(np.asarray(sigma_temperature, dtype=float), np.shape(time))
    )
    if rows is None:
        assert P_tas is not None, "P_tas is needed without rows"
        with compiling():
            rows = air_data_rows(
                np.ascontiguousarray(tas_body, dtype=float), np.ascontiguousarray(P_tas, dtype=float),
                np.ascontiguousarray(temperature, dtype=float), np.ascontiguousarray(pressure, dtype=float),
                sigma_t,
            )  # fmt: skip
    alpha, beta, mach, tas, alpha_std, beta_std, mach_std, tas_std, qbar = rows.T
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
        "temperature_std": var_(sigma_t, "K", "1-sigma of the static temperature (sigma_temperature; "
                                "growing above the forecast's top)"),
        "qbar_std": var_(qbar * 2.0 * mach_std / np.where(mach > 0, mach, np.inf), "Pa",
                         "1-sigma of qbar from Mach's (the forecast pressure's error not included)"),
        "pressure": var_(pressure, "Pa", "static pressure (forecast)"),
        "total_pressure": var_(p0, "Pa", "pitot total pressure: isentropic M<1, Rayleigh pitot M>=1"),
        "qbar": var_(qbar, "Pa", "dynamic pressure gamma/2 p M^2 (Eq. 13)"),
        "pressure_altitude": var_(
            _pressure_altitude(np.asarray(pressure, dtype=float)),
            "m",
            "standard-atmosphere geopotential altitude of the static pressure",
        ),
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
