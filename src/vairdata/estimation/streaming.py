"""Streaming advanced-VAD estimation for onboard-style use: construct once, one call per sample.

>>> column = AtmosphereColumn.from_forecast(fc, t0, lat, lon)  # doctest: +SKIP
>>> vad = StreamingVad(load_vehicle("X15"), column)  # doctest: +SKIP
>>> sample = vad.new_sample()            # one preallocated input row (fields: vad.fields)
>>> for row in log:                      # doctest: +SKIP
...     sample[:] = row
...     out = vad.step(sample)           # the same preallocated output row every call
...     alpha, tas = out[vad.index["alpha"]], out[vad.index["tas"]]

Each :meth:`StreamingVad.step` is one compiled call (:mod:`vairdata.estimation.kernel.ekf`):
the model inputs of Eq. 18 (attitude matrix, forecast wind, temperature and pressure,
normal gravity, Coriolis rate, Dryden intensity) are computed from the raw sample, then
the prediction and update of ``VadEkf`` run on preallocated arrays, and the air data
(Eq. 17) with their 1-sigma are written into the output row. In the steady state a step
creates no array and no Python object (the first sample sets up the prior with
``VadEkf.prior``).

The virtual sensor onboard is an :class:`AtmosphereColumn`: the forecast sampled once,
before the flight, along altitude at one place and time (the DTFT drops stay within a few
kilometres of the release point for a couple of minutes), linearly interpolated in
altitude at each step. A Python callable ``atmosphere(time, lat, lon, alt) -> (wind_n,
wind_e, temperature, pressure)`` is also accepted (any model, at the cost of a Python call
per step). The Dryden intensity of MIL-F-8785C (``turbulence_severity``) is tabulated on a
5 m altitude grid (``turbulence_sigma`` fixed: exact).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from vairdata.constants import (
    GAMMA_AIR,
    R_AIR,
    WGS84_A,
    WGS84_E2,
    WGS84_F,
    WGS84_GAMMA_E,
    WGS84_K,
    WGS84_M,
    WGS84_OMEGA,
)
from vairdata.errors import InputError
from vairdata.estimation import state as st
from vairdata.estimation.config import FilterConfig
from vairdata.estimation.health import Q_FROZEN, Q_GAP
from vairdata.estimation.kernel import ekf as K  # noqa: N812
from vairdata.io.flight_log import GAP_FACTOR

FloatArray = NDArray[np.float64]

FIELDS: tuple[str, ...] = (
    "time", "lat", "lon", "alt", "v_n", "v_e", "v_d", "roll", "pitch", "yaw",
    "p", "q", "r", "f_x", "f_y", "f_z", "mass",
)  # fmt: skip
"""Input row of :meth:`StreamingVad.step` (contract names and units), then the vehicle's controls."""
OUTPUTS: tuple[str, ...] = (
    "alpha", "beta", "mach", "tas", "wind_n", "wind_e", "alpha_std", "beta_std", "mach_std", "tas_std",
    "wind_n_std", "wind_e_std", "temperature", "pressure", "qbar", "quality",
)  # fmt: skip
"""Output row (contract Estimate names; quality bit flags as in ``vad_ekf``)."""
N_OUT = len(OUTPUTS)
I_TIME, I_LAT, I_LON, I_ALT, I_VN, I_VE, I_VD, I_ROLL, I_PITCH, I_YAW, I_P, I_Q, I_R, I_FX = range(14)
I_MASS = 16
N_FIELDS = len(FIELDS)
N_TAS_COLS = 8  # states 0-7 enter the body TAS (Eq. 15-16); _jrow is 0 beyond


@dataclass
class ColumnSample:
    """What ``prepare_inputs`` reads from a forecast sample."""

    wind_n: FloatArray
    wind_e: FloatArray
    temperature: FloatArray
    pressure: FloatArray


class AtmosphereColumn:
    """The forecast along altitude at one place and time: the onboard virtual sensor.

    Parameters
    ----------
    alt_m
        Strictly increasing altitudes, m.
    wind_n, wind_e, temperature, pressure
        Forecast values there (m/s, K, Pa).
    wind_error_model
        The forecast's Gauss-Markov error model (``GaussMarkovWindError``) or None.

    Also usable as a forecast field for :func:`vairdata.estimation.estimate` (its
    :meth:`sample` ignores time and position), which is how the tests compare the
    streaming filter with the batch filter on the same atmosphere.
    """

    def __init__(
        self,
        alt_m: FloatArray,
        wind_n: FloatArray,
        wind_e: FloatArray,
        temperature: FloatArray,
        pressure: FloatArray,
        wind_error_model: Any = None,
    ) -> None:
        alt = np.ascontiguousarray(alt_m, dtype=float)
        if alt.ndim != 1 or alt.size < 2 or np.any(np.diff(alt) <= 0):
            raise InputError("altitudes must be strictly increasing (at least two)", field="alt_m")
        self.alt = alt
        self.values = np.ascontiguousarray(np.stack([wind_n, wind_e, temperature, pressure]), dtype=float)
        if self.values.shape != (4, alt.size) or not np.all(np.isfinite(self.values)):
            raise InputError("column values must be finite and match the altitudes", field="values")
        self.wind_error_model = wind_error_model

    @classmethod
    def from_forecast(
        cls,
        forecast: Any,
        time_utc: Any,
        lat_deg: float,
        lon_deg: float,
        alt_min: float = 0.0,
        alt_max: float = 30000.0,
        step_m: float = 25.0,
    ) -> AtmosphereColumn:
        """Sample a forecast field (``open_forecast``) along altitude at one time and place."""
        alt = np.arange(alt_min, alt_max + 0.5 * step_m, step_m)
        n = alt.size
        t = np.full(n, np.datetime64(time_utc, "ns"))
        s = forecast.sample(t, np.full(n, float(lat_deg)), np.full(n, float(lon_deg)), alt)
        return cls(
            alt,
            np.asarray(s.wind_n),
            np.asarray(s.wind_e),
            np.asarray(s.temperature),
            np.asarray(s.pressure),
            getattr(forecast, "wind_error_model", None),
        )

    def sample(self, time_utc: Any, lat_deg: Any, lon_deg: Any, alt_m: Any) -> ColumnSample:
        """Linear interpolation in altitude (clamped at the ends), like the streaming step."""
        a = np.asarray(alt_m, dtype=float)
        v = [np.interp(a, self.alt, self.values[i]) for i in range(4)]
        return ColumnSample(v[0], v[1], v[2], v[3])


@njit(cache=True)
def _interp(x: float, xp: FloatArray, fp: FloatArray) -> float:
    """``numpy.interp`` for one point (clamped)."""
    n = xp.shape[0]
    if x <= xp[0]:
        return fp[0]
    if x >= xp[n - 1]:
        return fp[n - 1]
    lo, hi = 0, n - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if xp[mid] <= x:
            lo = mid
        else:
            hi = mid
    slope = (fp[lo + 1] - fp[lo]) / (xp[lo + 1] - xp[lo])
    return slope * (x - xp[lo]) + fp[lo]


@njit(cache=True)
def fill_inputs(
    sample: FloatArray,
    u: FloatArray,
    atm: FloatArray,
    use_column: bool,
    col_alt: FloatArray,
    col_vals: FloatArray,
    turb_alt: FloatArray,
    turb_vals: FloatArray,
    turb_fixed: float,
    turb_min: float,
    area: float,
    s_over_m: float,
    coriolis: bool,
    n_ctrl: int,
) -> None:
    """One row of the kernel's input matrix from a raw sample (as ``prepare_inputs``)."""
    phi, th, psi = sample[I_ROLL], sample[I_PITCH], sample[I_YAW]
    cf, sf, ct, s_t, cp, sp = (
        math.cos(phi),
        math.sin(phi),
        math.cos(th),
        math.sin(th),
        math.cos(psi),
        math.sin(psi),
    )
    # C_body_from_ned = C_ned_from_body^T (frames.C_ned_from_body, Eq. 10)
    u[0], u[3], u[6] = ct * cp, -sp * cf + cp * s_t * sf, sp * sf + cp * s_t * cf
    u[1], u[4], u[7] = sp * ct, cp * cf + sp * s_t * sf, -cp * sf + sp * s_t * cf
    u[2], u[5], u[8] = -s_t, ct * sf, ct * cf
    alt = sample[I_ALT]
    if use_column:
        for i in range(4):
            atm[i] = _interp(alt, col_alt, col_vals[i])
    u[K.U_WN], u[K.U_WE], u[K.U_T], u[K.U_PS] = atm[0], atm[1], atm[2], atm[3]
    lat = math.radians(sample[I_LAT])
    sl = math.sin(lat)
    s2 = sl**2
    g0 = WGS84_GAMMA_E * (1.0 + WGS84_K * s2) / math.sqrt(1.0 - WGS84_E2 * s2)
    u[K.U_G] = g0 * (
        1.0 - 2.0 / WGS84_A * (1.0 + WGS84_F + WGS84_M - 2.0 * WGS84_F * s2) * alt + 3.0 * alt**2 / WGS84_A**2
    )
    u[K.U_ALT] = alt
    for i in range(3):
        r = sample[I_P + i]
        u[K.U_P + i] = r if math.isfinite(r) else 0.0
    mass = sample[I_MASS]  # optional: NaN takes the vehicle's (s_over_m = S / m of the constructor)
    u[K.U_SM] = s_over_m if not (math.isfinite(mass) and mass > 0) else area / mass
    if coriolis:
        c = math.cos(lat)
        den = math.sqrt(1.0 - WGS84_E2 * sl * sl)
        R_N = WGS84_A * (1.0 - WGS84_E2) / den**3
        R_E = WGS84_A / den
        vn = sample[I_VN] if math.isfinite(sample[I_VN]) else 0.0
        ve = sample[I_VE] if math.isfinite(sample[I_VE]) else 0.0
        u[K.U_OM] = 2.0 * WGS84_OMEGA * c + ve / (R_E + alt)
        u[K.U_OM + 1] = -vn / (R_N + alt)
        u[K.U_OM + 2] = -2.0 * WGS84_OMEGA * sl - ve * math.tan(lat) / (R_E + alt)
    else:
        u[K.U_OM], u[K.U_OM + 1], u[K.U_OM + 2] = 0.0, 0.0, 0.0
    vd = sample[I_VD]
    u[K.U_VD] = vd if math.isfinite(vd) else 0.0
    u[K.U_A] = math.sqrt(GAMMA_AIR * R_AIR * u[K.U_T])
    u[K.U_RHO] = 0.5 * u[K.U_PS] / (R_AIR * u[K.U_T])
    ts = turb_fixed if turb_fixed >= 0.0 else _interp(alt, turb_alt, turb_vals)
    u[K.U_TURB] = max(ts, turb_min)
    for j in range(n_ctrl):
        c_j = sample[N_FIELDS + j]
        u[K.U_CTRL + j] = c_j if math.isfinite(c_j) else 0.0


@njit(cache=True)
def air_data_out(
    x: FloatArray, P: FloatArray, u: FloatArray, sigma_t: float, quality: int, out: FloatArray
) -> None:
    """The air data of Eq. 17 with their 1-sigma (as ``airdata.air_data_dataset``) into ``out``."""
    n = x.shape[0]
    tn = x[0] - u[K.U_WN] - x[st.DELTA_N]
    te = x[1] - u[K.U_WE] - x[st.DELTA_E]
    td = x[2]
    uvw = out[0:3]  # scratch: out is overwritten below
    for i in range(3):
        uvw[i] = u[3 * i] * tn + u[3 * i + 1] * te + u[3 * i + 2] * td + x[5 + i]
    uu, vv, ww = uvw[0], uvw[1], uvw[2]
    V2 = uu * uu + vv * vv + ww * ww
    V = math.sqrt(V2)
    alpha = math.atan2(ww, uu)
    beta = math.asin(min(1.0, max(-1.0, vv / V))) if V > 0 else 0.0
    a_s = math.sqrt(GAMMA_AIR * R_AIR * u[K.U_T])
    mach = V / a_s
    uw2 = uu * uu + ww * ww
    uw = math.sqrt(uw2)
    # rows of air_data_jacobian, composed with d TAS_body / d x (Eq. 15-16)
    jad = (
        (uu / V, vv / V, ww / V),
        (-ww / uw2, 0.0, uu / uw2),
        (-vv * uu / (V2 * uw), uw / V2, -vv * ww / (V2 * uw)),
    )
    # g = J_ad[r] @ d TAS_body / d x: only the first N_TAS_COLS states enter (VEL, DELTA, TURB_BODY)
    g = out[8:16]  # scratch (the output row is written after)
    var0 = var1 = var2 = 0.0
    for r in range(3):
        j0, j1, j2 = jad[r]
        for a in range(N_TAS_COLS):
            g[a] = _jrow(j0, j1, j2, u, a)
        acc = 0.0
        for a in range(N_TAS_COLS):
            row = 0.0
            for b in range(N_TAS_COLS):
                row += P[a, b] * g[b]
            acc += g[a] * row
        if r == 0:
            var0 = acc
        elif r == 1:
            var1 = acc
        else:
            var2 = acc
    _ = n
    tas_std = math.sqrt(max(var0, 0.0))
    alpha_std = math.sqrt(max(var1, 0.0))
    beta_std = math.sqrt(max(var2, 0.0))
    T = u[K.U_T]
    rel_t = sigma_t / (2.0 * T) if T > 0 else 0.0
    out[0], out[1], out[2], out[3] = alpha, beta, mach, V
    out[4] = u[K.U_WN] + x[st.DELTA_N]
    out[5] = u[K.U_WE] + x[st.DELTA_E]
    out[6], out[7] = alpha_std, beta_std
    out[8] = math.sqrt((tas_std / a_s) ** 2 + (mach * rel_t) ** 2)
    out[9] = tas_std
    out[10] = math.sqrt(max(P[st.DELTA_N, st.DELTA_N], 0.0))
    out[11] = math.sqrt(max(P[st.DELTA_E, st.DELTA_E], 0.0))
    out[12], out[13] = T, u[K.U_PS]
    out[14] = 0.5 * GAMMA_AIR * u[K.U_PS] * mach**2
    out[15] = quality


@njit(cache=True)
def _jrow(j0: float, j1: float, j2: float, u: FloatArray, a: int) -> float:
    """Column a of ``(j0, j1, j2) @ d TAS_body / d x``."""
    if a < 3:
        return j0 * u[a] + j1 * u[3 + a] + j2 * u[6 + a]
    if a == st.DELTA_N:
        return -(j0 * u[0] + j1 * u[3] + j2 * u[6])
    if a == st.DELTA_E:
        return -(j0 * u[1] + j1 * u[4] + j2 * u[7])
    if a == st.DU:
        return j0
    if a == st.DV:
        return j1
    if a == st.DW:
        return j2
    return 0.0


@njit(cache=True)
def screen_sample(
    sample: FloatArray,
    first: bool,
    t_prev: float,
    dt_nominal: float,
    window_s: float,
    hold_value: FloatArray,
    hold_start: FloatArray,
    work: FloatArray,
) -> int:
    """Causal measurement screening of one sample, as :func:`vairdata.estimation.health.screen`.

    Copies ``sample`` into ``work`` and withholds (NaN) an accelerometer axis that has
    repeated exactly one value for ``window_s`` while another axis has not (a frozen
    axis, quality bit 64); flags a step longer than ``GAP_FACTOR`` nominal steps (bit 32).
    ``hold_value`` / ``hold_start``: per axis, the value being repeated and the time it
    was first seen (state kept between samples; NaN never repeats).
    """
    for i in range(sample.shape[0]):
        work[i] = sample[i]
    t = sample[I_TIME]
    bits = 0
    if not first and t - t_prev > GAP_FACTOR * dt_nominal:
        bits |= Q_GAP
    n_stuck = 0
    for i in range(3):
        v = sample[I_FX + i]
        if v != hold_value[i]:
            hold_value[i] = v
            hold_start[i] = t
        if window_s > 0.0 and t - hold_start[i] >= window_s * (1.0 - 1e-9):
            n_stuck += 1
    if 0 < n_stuck < 3:
        for i in range(3):
            if t - hold_start[i] >= window_s * (1.0 - 1e-9):
                work[I_FX + i] = np.nan
        bits |= Q_FROZEN
    return bits


@njit(cache=True)
def stream_step(
    sample: FloatArray,
    first: bool,
    dt0: float,
    t_prev: FloatArray,
    u_prev: FloatArray,
    u: FloatArray,
    atm: FloatArray,
    use_column: bool,
    col_alt: FloatArray,
    col_vals: FloatArray,
    turb_alt: FloatArray,
    turb_vals: FloatArray,
    turb_fixed: float,
    turb_min: float,
    area: float,
    s_over_m: float,
    coriolis: bool,
    n_ctrl: int,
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
    sigma_t: float,
    out: FloatArray,
    screen_bits: int = 0,
) -> int:
    """One streaming step: inputs, predict (after the first sample), update, air data.

    ``screen_bits``: quality bits of the measurement screening (:func:`screen_sample`),
    added to the filter's.
    """
    if not first:
        for i in range(u.shape[0]):
            u_prev[i] = u[i]
    fill_inputs(
        sample,
        u,
        atm,
        use_column,
        col_alt,
        col_vals,
        turb_alt,
        turb_vals,
        turb_fixed,
        turb_min,
        area,
        s_over_m,
        coriolis,
        n_ctrl,
    )
    if first:
        dt = dt0
    else:
        dt = sample[I_TIME] - t_prev[0]
        K.predict(dt, u_prev, x, P, F, s, cache_f, cache_H, cfg, flags, prog, others, aw, w)
    t_prev[0] = sample[I_TIME]
    q = K.update(
        dt,
        u,
        sample[I_VN : I_VN + 3],
        sample[I_FX : I_FX + 3],
        x,
        P,
        s,
        cache_f,
        cache_H,
        cfg,
        flags,
        prog,
        others,
        aw,
        w,
    )
    q |= screen_bits
    air_data_out(x, P, u, sigma_t, q, out)
    return q


def _wind_error(config: FilterConfig, model: Any) -> tuple[FloatArray, FloatArray]:
    """The Gauss-Markov parameters as ``prepare_inputs`` chooses them."""
    sig_e, sig_n = config.wind_sigma_east, config.wind_sigma_north
    h_e, h_n = config.wind_scale_east_m, config.wind_scale_north_m
    if model is not None:
        sig_e = model.sigma_east if sig_e is None else sig_e
        sig_n = model.sigma_north if sig_n is None else sig_n
        h_e = model.scale_east_m if h_e is None else h_e
        h_n = model.scale_north_m if h_n is None else h_n
    d_s, d_h = config.default_wind_sigma, config.default_wind_scale_m
    return (
        np.array([d_s if sig_e is None else sig_e, d_s if sig_n is None else sig_n]),
        np.array([d_h if h_e is None else h_e, d_h if h_n is None else h_n]),
    )


class StreamingVad:
    """The advanced-VAD EKF one sample at a time, allocation-free in the steady state.

    Parameters
    ----------
    vehicle
        A :class:`vairdata.aero.Vehicle` (``load_vehicle``).
    atmosphere
        An :class:`AtmosphereColumn` (compiled interpolation); a forecast field
        (``open_forecast``), sampled into a column at the first sample's time and position
        (needs ``time_origin``); or a callable
        ``(time, lat, lon, alt) -> (wind_n, wind_e, temperature, pressure)``.
    config
        Filter settings (default :class:`FilterConfig`).
    dt
        Nominal sample interval, s (used for the first sample's gate timing, as ``run_ekf``
        uses the log's median interval).
    mass_kg
        Vehicle mass, kg (default: the vehicle's).
    wind_error_model
        Overrides the atmosphere's ``wind_error_model``.
    time_origin
        UTC origin of the samples' ``time`` (ISO 8601), for a forecast field.
    column_altitudes
        ``(bottom, top, step)`` in m of the column sampled from a forecast field.
    """

    def __init__(
        self,
        vehicle: Any,
        atmosphere: AtmosphereColumn | Callable[..., Any],
        config: FilterConfig | None = None,
        dt: float = 0.01,
        mass_kg: float | None = None,
        wind_error_model: Any = None,
        time_origin: Any = None,
        column_altitudes: tuple[float, float, float] = (0.0, 30000.0, 25.0),
    ) -> None:
        from vairdata.estimation.inputs import VehicleAero
        from vairdata.estimation.vad_ekf import VadEkf

        self.config = config = config or FilterConfig()
        model = (
            wind_error_model
            if wind_error_model is not None
            else getattr(atmosphere, "wind_error_model", None)
        )
        self.wind_sigma, self.wind_scale_m = _wind_error(config, model)
        self.model = K.CompiledModel(vehicle, config, self.wind_sigma, self.wind_scale_m)
        self._ekf = VadEkf(
            config, VehicleAero(vehicle, config.representation), self.wind_sigma, self.wind_scale_m
        )
        self.control_names = self.model.control_names
        self.fields: tuple[str, ...] = FIELDS + self.control_names
        self.outputs = OUTPUTS
        self.index = {name: i for i, name in enumerate(OUTPUTS)}
        self.dt = float(dt)
        mass = float(vehicle.mass_kg if mass_kg is None else mass_kg)
        if not (mass > 0 and math.isfinite(mass)):
            raise InputError("mass must be finite and > 0", field="mass_kg")
        self.area = float(vehicle.reference_area_m2)
        self.s_over_m = self.area / mass
        self._forecast: Any = None
        self._time_origin = time_origin
        self._column_altitudes = column_altitudes
        if isinstance(atmosphere, AtmosphereColumn):
            self._column: AtmosphereColumn | None = atmosphere
            self._callback = None
            self._col_alt, self._col_vals = atmosphere.alt, atmosphere.values
        elif hasattr(atmosphere, "sample"):
            if time_origin is None:
                raise InputError("a forecast field needs the samples' time_origin", field="time_origin")
            self._column, self._callback, self._forecast = None, None, atmosphere
            self._col_alt, self._col_vals = np.zeros(2), np.zeros((4, 2))
        elif callable(atmosphere):
            self._column, self._callback = None, atmosphere
            self._col_alt, self._col_vals = np.zeros(2), np.zeros((4, 2))
        else:
            raise InputError("atmosphere must be an AtmosphereColumn or a callable", field="atmosphere")
        if config.turbulence_sigma is not None:
            self._turb_fixed = float(config.turbulence_sigma)
            self._turb_alt, self._turb_vals = np.zeros(2), np.zeros(2)
        else:
            from vairdata.atmosphere.turbulence import dryden_sigma

            self._turb_fixed = -1.0
            self._turb_alt = np.arange(-1000.0, 40000.0 + 1.0, 5.0)
            severity: Any = config.turbulence_severity
            self._turb_vals = np.asarray(dryden_sigma(self._turb_alt, severity), dtype=np.float64)
        n = self.model.n
        nu = K.U_CTRL + len(self.control_names)
        self.x = np.zeros(n)
        self.P = np.eye(n)
        self._F = np.eye(n)
        self._s = np.zeros(K.N_SCAL)
        self._cache_f = np.zeros(3)
        self._cache_H = np.zeros((3, n))
        self._u = np.zeros(nu)
        self._u_prev = np.zeros(nu)
        self._atm = np.zeros(4)
        self._t_prev = np.zeros(1)
        self._aw, self._w = self.model.workspace()
        self.out = np.full(N_OUT, np.nan)
        self._k = 0
        self._sigma_t = float(config.sigma_temperature)
        # Measurement screening state (frozen accelerometer axis, data gap): as ``estimate``.
        self._hold_value = np.full(3, np.nan)
        self._hold_start = np.zeros(3)
        self._work = np.full(len(self.fields), np.nan)
        self._frozen_window_s = float(config.frozen_window_s)

    def new_sample(self) -> FloatArray:
        """A preallocated input row (fields :attr:`fields`, NaN for unknown)."""
        return np.full(len(self.fields), np.nan)

    def reset(self) -> None:
        """Forget the flight: the next sample starts again from the prior (and, with a forecast
        field, samples a new column there)."""
        self._k = 0
        self._s[:] = 0.0
        self._hold_value[:] = np.nan
        if self._forecast is not None:
            self._column = None

    def step(self, sample: FloatArray) -> FloatArray:
        """Process one sample (row in :attr:`fields` order); returns :attr:`out` (same array each call).

        A NaN velocity or specific-force group skips that update (quality bit 8); the
        attitude, position and time must be finite. The sample is screened as
        :func:`~vairdata.estimation.api.estimate` screens a log (frozen accelerometer axis
        withheld, bit 64; a step longer than twice ``dt``, bit 32): the same numbers
        as ``estimate`` for the same log when ``dt`` is the log's median step.
        """
        first = self._k == 0
        if self._callback is not None:
            vals = self._callback(sample[I_TIME], sample[I_LAT], sample[I_LON], sample[I_ALT])
            for i in range(4):
                self._atm[i] = vals[i]
        if first:
            self._start(sample)
        m = self.model
        bits = screen_sample(
            sample, first, self._t_prev[0], self.dt, self._frozen_window_s,
            self._hold_value, self._hold_start, self._work,
        )
        stream_step(
            self._work,
            first,
            self.dt,
            self._t_prev,
            self._u_prev,
            self._u,
            self._atm,
            self._column is not None,
            self._col_alt,
            self._col_vals,
            self._turb_alt,
            self._turb_vals,
            self._turb_fixed,
            self.config.turbulence_sigma_min,
            self.area,
            self.s_over_m,
            self.config.coriolis,
            len(self.control_names),
            self.x,
            self.P,
            self._F,
            self._s,
            self._cache_f,
            self._cache_H,
            m.cfg,
            m.flags,
            m.prog,
            m.program.other_values,
            self._aw,
            self._w,
            self._sigma_t,
            self.out,
            bits,
        )
        self._k += 1
        return self.out

    def _start(self, sample: FloatArray) -> None:
        s = np.asarray(sample, dtype=float)
        if s.shape != (len(self.fields),):
            raise InputError(
                f"a sample has {len(self.fields)} fields ({', '.join(self.fields)})", field="sample"
            )
        if self._forecast is not None and self._column is None:
            from vairdata.estimation.inputs import utc_times

            t_utc = utc_times(s[I_TIME : I_TIME + 1], {"time_origin": str(self._time_origin)})[0]
            lo, hi, step = self._column_altitudes
            self._column = AtmosphereColumn.from_forecast(
                self._forecast, t_utc, float(s[I_LAT]), float(s[I_LON]), lo, hi, step
            )
            self._col_alt, self._col_vals = self._column.alt, self._column.values
        fill_inputs(
            s,
            self._u,
            self._atm,
            self._column is not None,
            self._col_alt,
            self._col_vals,
            self._turb_alt,
            self._turb_vals,
            self._turb_fixed,
            self.config.turbulence_sigma_min,
            self.area,
            self.s_over_m,
            self.config.coriolis,
            len(self.control_names),
        )
        x0, P0 = self._ekf.prior(s[I_VN : I_VN + 3], float(self._u[K.U_TURB]))
        self.x[:] = x0
        self.P[:, :] = P0
        self._s[:] = 0.0
