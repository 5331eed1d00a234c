"""Streaming advanced-VAD estimation for onboard-style use: construct once, one call per sample.

>>> column = AtmosphereColumn.from_forecast(fc, t0, lat, lon)  # doctest: +SKIP
>>> vad = StreamingVad(load_vehicle("X15"), column)  # doctest: +SKIP
>>> sample = vad.new_sample()            # one preallocated input row (fields: vad.fields)
>>> for row in log:                      # doctest: +SKIP
...     sample[:] = row
...     out = vad.step(sample)           # the same preallocated output row every call
...     alpha, tas = out[vad.index["alpha"]], out[vad.index["tas"]]

Each :meth:`StreamingVad.step` is one compiled call: the model inputs of Eq. 18 (attitude
matrix, forecast wind, temperature and pressure, normal gravity, Coriolis rate, Dryden
intensity) are computed from the raw sample, then the filter step of
:mod:`vairdata.estimation.step` (the one every path runs) on preallocated arrays, and the
air data (Eq. 17) with their 1-sigma (:func:`vairdata.estimation.airdata.state_air_data`)
are written into the output row. In the steady state a step creates no array and no
Python object (the first sample sets up the prior, :func:`vairdata.estimation.run.prior`).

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
from typing import Any, NamedTuple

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
from vairdata.estimation import layout as K  # noqa: N812
from vairdata.estimation.airdata import N_OUT, OUTPUTS, state_air_data
from vairdata.estimation.config import FilterConfig
from vairdata.estimation.layout import Q_FROZEN, Q_GAP, as_struct, as_structs
from vairdata.estimation.run import compiling
from vairdata.estimation.step import step as filter_step
from vairdata.io.flight_log import GAP_FACTOR

FloatArray = NDArray[np.float64]

FIELDS: tuple[str, ...] = (
    "time", "lat", "lon", "alt", "v_n", "v_e", "v_d", "roll", "pitch", "yaw",
    "p", "q", "r", "f_x", "f_y", "f_z", "mass",
)  # fmt: skip
"""Input row of :meth:`StreamingVad.step` (contract names and units), then the vehicle's controls."""
I_TIME, I_LAT, I_LON, I_ALT, I_VN, I_VE, I_VD, I_ROLL, I_PITCH, I_YAW, I_P, I_Q, I_R, I_FX = range(14)
I_MASS = 16
N_FIELDS = len(FIELDS)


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
    sigma_t: float,
    rho_sigma: float,
) -> None:
    """One row of the filter's input matrix from a raw sample (as ``prepare_inputs``; within
    the forecast: the wind-error RMS the forecast's, the temperature's and the density's
    1-sigma ``sigma_t`` and ``rho_sigma``)."""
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
    u[K.U_WSCALE], u[K.U_WGROW], u[K.U_TSIG] = 1.0, 0.0, sigma_t
    u[K.U_RSIG], u[K.U_RGROW] = rho_sigma, 0.0
    for j in range(n_ctrl):
        c_j = sample[N_FIELDS + j]
        u[K.U_CTRL + j] = c_j if math.isfinite(c_j) else 0.0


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


class Stream(NamedTuple):
    """What :func:`stream_step` reads besides the sample, as one structref
    (:func:`stream_struct`): a compiled call unboxes one pointer (0.7 us) where the three
    tuples of these fields cost 3 us a step."""

    # the stream's constants, once per flight (the inputs of fill_inputs)
    use_column: Any
    col_alt: Any
    col_vals: Any
    turb_alt: Any
    turb_vals: Any
    turb_fixed: Any
    turb_min: Any
    area: Any
    s_over_m: Any
    coriolis: Any
    n_ctrl: Any
    sigma_t: Any
    rho_sigma: Any
    window_s: Any
    # per-sample arrays
    t_prev: Any
    u_prev: Any
    u: Any
    atm: Any
    hold_value: Any
    hold_start: Any
    work: Any
    # the filter: x, P, settings, memory, ADB program and scratches (structrefs, as_structs)
    x: Any
    P: Any
    cfg: Any
    mem: Any
    prog: Any
    aw: Any
    wk: Any


@njit(cache=True)
def stream_struct(fields: Any) -> Any:
    """A :class:`Stream` behind one pointer (:func:`~vairdata.estimation.layout.as_struct`,
    sharing its arrays)."""
    return as_struct(fields)


@njit(cache=True)
def stream_step(sample: FloatArray, first: bool, dt0: float, s: Any, out: FloatArray) -> int:
    """One streaming step in one compiled call: screening (:func:`screen_sample`), inputs
    (:func:`fill_inputs`), the filter step (:func:`vairdata.estimation.step.step`), air data.

    ``s``: the stream (:class:`Stream` as a structref, :func:`stream_struct`).
    """
    u, work, t_prev, x, P, wk = s.u, s.work, s.t_prev, s.x, s.P, s.wk
    bits = screen_sample(sample, first, t_prev[0], dt0, s.window_s, s.hold_value, s.hold_start, work)
    if not first:
        u_prev = s.u_prev
        for i in range(u.shape[0]):
            u_prev[i] = u[i]
    fill_inputs(work, u, s.atm, s.use_column, s.col_alt, s.col_vals, s.turb_alt, s.turb_vals, s.turb_fixed,
                s.turb_min, s.area, s.s_over_m, s.coriolis, s.n_ctrl, s.sigma_t, s.rho_sigma)  # fmt: skip
    dt = dt0 if first else work[I_TIME] - t_prev[0]
    t_prev[0] = work[I_TIME]
    q = filter_step(first, dt, s.u_prev, u, work[I_VN : I_VN + 3], work[I_FX : I_FX + 3], x, P, s.cfg, s.mem,
                    s.prog, s.aw, wk, None)  # fmt: skip
    q |= bits
    state_air_data(x, P, u, q, out, wk)
    return q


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
        from vairdata.estimation.inputs import wind_error_parameters
        from vairdata.estimation.run import CompiledModel

        self.config = config = config or FilterConfig()
        model = (
            wind_error_model
            if wind_error_model is not None
            else getattr(atmosphere, "wind_error_model", None)
        )
        self.wind_sigma, self.wind_scale_m = wind_error_parameters(config, model)
        self.model = CompiledModel(vehicle, config, self.wind_sigma, self.wind_scale_m)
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
        self._mem, self._aw, self._w = self.model.scratch()
        self._u = np.zeros(nu)
        self._u_prev = np.zeros(nu)
        self._atm = np.zeros(4)
        self._t_prev = np.zeros(1)
        self.out = np.full(N_OUT, np.nan)
        self._sample = np.full(len(self.fields), np.nan)
        self._k = 0
        self._sigma_t = float(config.sigma_temperature)
        # Measurement screening state (frozen accelerometer axis, data gap): as ``estimate``.
        self._hold_value = np.full(3, np.nan)
        self._hold_start = np.zeros(3)
        self._work = np.full(len(self.fields), np.nan)
        self._frozen_window_s = float(config.frozen_window_s)
        self._bufs = (
            self._t_prev, self._u_prev, self._u, self._atm, self._hold_value, self._hold_start, self._work,
        )  # fmt: skip
        with compiling():
            structs = as_structs(self.model.settings, self._mem, self.model.prog, self._aw, self._w)
        self._filt = (self.x, self.P, *structs)
        self._stream: Any = None  # a Stream structref, built at each flight's first sample

    def new_sample(self) -> FloatArray:
        """A preallocated input row (fields :attr:`fields`, NaN for unknown)."""
        return np.full(len(self.fields), np.nan)

    def reset(self) -> None:
        """Forget the flight: the next sample starts again from the prior (and, with a forecast
        field, samples a new column there)."""
        self._k = 0
        K.reset_memory(self._mem)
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
        self._sample[:] = sample  # float64, contiguous, writable: the entry point's type
        args = (self._sample, first, self.dt, self._stream, self.out)
        if first:  # later samples call the compiled entry point: the dispatcher's type matching of
            with compiling():  # the structrefs (in Python) costs more than the step
                stream_step(*args)
            found = stream_step.overloads.get(tuple(map(stream_step.typeof_pyval, args)))
            self._entry = getattr(found, "entry_point", stream_step)  # (the dispatcher if not found)
        else:
            self._entry(*args)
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
        # the stream's constants, once per flight (the inputs of fill_inputs, then of stream_step)
        self._const = (
            self._column is not None, self._col_alt, self._col_vals, self._turb_alt, self._turb_vals,
            self._turb_fixed, self.config.turbulence_sigma_min, self.area, self.s_over_m,
            self.config.coriolis, len(self.control_names), self._sigma_t, float(self.config.density_sigma),
            self._frozen_window_s,
        )  # fmt: skip
        fill_inputs(s, self._u, self._atm, *self._const[:13])
        with compiling():
            self._stream = stream_struct(Stream(*self._const, *self._bufs, *self._filt))
        x0, P0 = self.model.prior(s[I_VN : I_VN + 3], self._u)
        self.x[:] = x0
        self.P[:, :] = P0
        K.reset_memory(self._mem)
