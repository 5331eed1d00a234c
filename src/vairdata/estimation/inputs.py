"""Model inputs (Eq. 18) along a flight: forecast, gravity, attitude, controls, noise levels.

Everything the filter needs per sample is computed here once, vectorised, from the
flight log (contract names), the forecast field and the vehicle.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr
from numpy.typing import NDArray

from vairdata.constants import WGS84_A, WGS84_E2, WGS84_OMEGA
from vairdata.errors import InputError
from vairdata.estimation.config import FilterConfig
from vairdata.frames import C_body_from_ned

FloatArray = NDArray[np.float64]
log = logging.getLogger(__name__)

REQUIRED = ("lat", "lon", "alt", "v_n", "v_e", "v_d", "roll", "pitch", "yaw", "f_x", "f_y", "f_z")
OPTIONAL_ZERO = ("p", "q", "r")


@dataclass
class FlightInputs:
    """Per-sample inputs and measurements of a flight, ready for the estimators."""

    time: FloatArray  # (N,) s since time_origin
    attrs: dict[str, Any]
    C_bn: FloatArray  # (N, 3, 3)
    v_meas: FloatArray  # (N, 3)
    f_meas: FloatArray  # (N, 3)
    wind_n: FloatArray
    wind_e: FloatArray
    temperature: FloatArray
    pressure: FloatArray
    g: FloatArray
    alt: FloatArray
    rates: FloatArray  # (N, 3) p, q, r
    controls: dict[str, FloatArray]
    s_over_m: FloatArray
    omega_c: FloatArray  # (N, 3)
    turb_sigma: FloatArray
    wind_sigma: FloatArray  # (2,) east, north
    wind_scale_m: FloatArray  # (2,)
    wind_sigma_scale: FloatArray  # (N,) the wind-error RMS as a multiple of wind_sigma (1 in a forecast)
    dln_wind_sigma_dalt: FloatArray  # (N,) d ln(wind_sigma_scale) / d alt, 1/m
    temperature_sigma: FloatArray  # (N,) 1-sigma of the static temperature, K
    density_sigma: FloatArray  # (N,) relative 1-sigma of the density (the e_rho state's)
    dln_density_sigma_dalt: FloatArray  # (N,) its d ln / d alt, 1/m
    wander: FloatArray | None = None  # (N,) azimuth of the filter's frame from north, rad (near a pole)


def utc_times(time: FloatArray, attrs: Mapping[str, Any]) -> NDArray[np.datetime64]:
    """Absolute UTC ``datetime64[ns]`` from seconds since ``attrs['time_origin']``."""
    origin = str(attrs.get("time_origin", "1970-01-01T00:00:00Z")).rstrip("Z")
    t0 = np.datetime64(origin, "ns")
    return t0 + np.round(np.asarray(time, dtype=float) * 1e9).astype("timedelta64[ns]")


def coriolis_rate(lat_rad: FloatArray, alt: FloatArray, v_ned: FloatArray) -> FloatArray:
    """``2 w_ie + w_en`` in NED, rad/s, (N, 3) (Earth rate and transport rate)."""
    s, c = np.sin(lat_rad), np.cos(lat_rad)
    den = np.sqrt(1.0 - WGS84_E2 * s * s)
    R_N = WGS84_A * (1.0 - WGS84_E2) / den**3
    R_E = WGS84_A / den
    vn = np.nan_to_num(v_ned[:, 0])
    ve = np.nan_to_num(v_ned[:, 1])
    w = np.empty((lat_rad.shape[0], 3))
    w[:, 0] = 2.0 * WGS84_OMEGA * c + ve / (R_E + alt)
    w[:, 1] = -vn / (R_N + alt)
    w[:, 2] = -2.0 * WGS84_OMEGA * s - ve * np.tan(lat_rad) / (R_E + alt)
    return w


#: Fastest turn (rad/s) of the filter's horizontal frame about the vertical: the local
#: north-east frame turns faster only near a pole (at 200 m/s within 2 km of it).
MAX_FRAME_RATE = 0.1


def wander_angle(
    time: FloatArray, lat_deg: FloatArray, lon_deg: FloatArray
) -> tuple[FloatArray, FloatArray] | None:
    """The filter's horizontal frame for a log that passes near a pole, or ``None`` elsewhere.

    The local north-east-down frame turns about the vertical at ``-dlon/dt sin(lat)``
    (the down component of the transport rate, ``-v_e tan(lat) / (R_E + h)``), which has no
    bound at a pole: a straight track 11 m from the North Pole turns it by 0.18 rad per
    100 Hz step, 1 mm from it by 1.6 rad, and a first-order prediction (Eq. 23) of the
    velocity over such a step is wrong by tens of m/s (exactly through the pole the transport
    rate is infinite and the filter returned NaN). Where some step turns the local frame
    faster than :data:`MAX_FRAME_RATE`, the filter works instead in a wander-azimuth frame:
    the local frame turned by ``alpha`` (its x axis at azimuth ``alpha``), a frame that follows
    the local one's turn only up to :data:`MAX_FRAME_RATE` and unwinds ``alpha`` back to 0
    at that rate afterwards (a pole crossing: about 31 s). Alpha, beta, TAS and Mach do not
    depend on the frame; the winds and the other horizontal outputs are turned back to north
    and east.

    Returns
    -------
    alpha, rate
        Per sample: the frame's azimuth from north (rad; 0 at the first sample) and its turn
        rate about down from this sample to the next (rad/s; the last sample repeats the one
        before), or ``None`` when no step turns the local frame faster than the bound.
    """
    t = np.asarray(time, dtype=float)
    if t.size < 2:
        return None
    dt = np.diff(t)
    dlon = np.radians(np.diff(np.asarray(lon_deg, dtype=float)))
    dlon = (dlon + np.pi) % (2.0 * np.pi) - np.pi  # wrapped to [-pi, pi)
    lat = np.radians(np.asarray(lat_deg, dtype=float))
    turn = -dlon * np.sin(0.5 * (lat[1:] + lat[:-1]))  # the local frame's turn about down, per step
    limit = MAX_FRAME_RATE * dt
    if not np.any(np.abs(turn) > limit):
        return None
    alpha = np.zeros(t.size)
    rate = np.zeros(t.size)
    a = 0.0
    for k in range(dt.size):  # a few million steps at most: plain floats
        u = min(max(turn[k] - a, -limit[k]), limit[k])  # this frame's turn: towards alpha = 0
        a = a - turn[k] + u
        # wrap alpha to (-pi, pi]: the frames differ by alpha only modulo 2 pi
        a = (a + np.pi) % (2.0 * np.pi) - np.pi
        alpha[k + 1] = a
        rate[k] = u / dt[k]
    rate[-1] = rate[-2]
    return alpha, rate


def _turn_horizontal(v: FloatArray, alpha: FloatArray) -> FloatArray:
    """(N, 2+) vectors with north, east components turned into the frame at azimuth ``alpha``."""
    c, s = np.cos(alpha), np.sin(alpha)
    out = np.array(v, dtype=float, copy=True)
    out[:, 0] = c * v[:, 0] + s * v[:, 1]
    out[:, 1] = -s * v[:, 0] + c * v[:, 1]
    return out


def _source(flight: xr.Dataset) -> str | None:
    src = flight.encoding.get("source") or flight.attrs.get("source_path")
    return None if src is None else str(src)


def prepare_inputs(
    flight: xr.Dataset, forecast: Any, vehicle: Any, config: FilterConfig, warn: bool = True,
    wander: tuple[FloatArray, FloatArray] | bool | None = True,
) -> FlightInputs:
    """Evaluate the model inputs along the flight.

    Parameters
    ----------
    flight
        Flight log (contract names).
    forecast
        Forecast field with ``sample(time_utc, lat, lon, alt)`` and ``wind_error_model``;
        ``None`` opens the standard atmosphere with zero wind.
    vehicle
        Vehicle with ``reference_area_m2``, ``mass_kg``, ``control_names``.
    config
        Filter settings.
    warn
        Log the warnings about the columns (``False`` for the second and later chunks of a log).
    wander
        The filter's frame near a pole (:func:`wander_angle`): ``True`` works it out from
        this flight, a chunk of a log gets the whole log's (its rows), ``None`` none.
    """
    path = _source(flight)
    for name in REQUIRED:
        if name not in flight:
            raise InputError("missing variable", path, name)
    time = np.asarray(flight["time"].values, dtype=float)
    if time.ndim != 1 or time.size < 2 or np.any(np.diff(time) <= 0):
        raise InputError("time must have at least two strictly increasing samples", path, "time")

    def arr(name: str) -> FloatArray:
        return np.asarray(flight[name].values, dtype=float)

    lat = arr("lat")
    lon = arr("lon")
    alt = arr("alt")
    for name, a in (("lat", lat), ("lon", lon), ("alt", alt), ("roll", arr("roll")), ("pitch", arr("pitch")),
                    ("yaw", arr("yaw"))):
        if not np.all(np.isfinite(a)):
            raise InputError("has non-finite samples (the filter needs it at every sample)", path, name)
    v_meas = np.stack([arr("v_n"), arr("v_e"), arr("v_d")], axis=1)
    f_meas = np.stack([arr("f_x"), arr("f_y"), arr("f_z")], axis=1)
    rates = np.stack(
        [arr(n) if n in flight else np.zeros_like(time) for n in OPTIONAL_ZERO], axis=1
    )
    rates = np.nan_to_num(rates)
    C_bn = C_body_from_ned(arr("roll"), arr("pitch"), arr("yaw"))

    if forecast is None:
        from vairdata.io.forecast import open_forecast

        forecast = open_forecast(None)
    smp = forecast.sample(utc_times(time, flight.attrs), lat, lon, alt)
    wind_n = np.asarray(smp.wind_n, dtype=float)
    wind_e = np.asarray(smp.wind_e, dtype=float)
    temperature = np.asarray(smp.temperature, dtype=float)
    pressure = np.asarray(smp.pressure, dtype=float)

    from vairdata.atmosphere.gravity import normal_gravity

    g = np.asarray(normal_gravity(np.radians(lat), alt), dtype=float)

    controls: dict[str, FloatArray] = {}
    used = set(getattr(vehicle, "control_names", ()))
    for name in sorted(str(n) for n in flight.data_vars if str(n).startswith("delta_")):
        if name not in used and warn:
            log.warning("%s: '%s' is not a control of the vehicle's aerodynamics; ignored", path, name)
    for name in getattr(vehicle, "control_names", ()):
        if name in flight:
            controls[name] = np.nan_to_num(arr(name))
        else:
            if warn:
                log.warning("flight log has no %s; taking 0 rad", name)
            controls[name] = np.zeros_like(time)
    mass = arr("mass") if "mass" in flight else np.full_like(time, float(vehicle.mass_kg))
    if not np.all(np.isfinite(mass)) or np.any(mass <= 0):
        raise InputError("mass must be finite and > 0", path, "mass")
    s_over_m = float(vehicle.reference_area_m2) / mass

    omega_c = coriolis_rate(np.radians(lat), alt, v_meas) if config.coriolis else np.zeros((time.size, 3))

    if config.turbulence_sigma is not None:
        turb = np.full_like(time, config.turbulence_sigma)
    else:
        from vairdata.atmosphere.turbulence import dryden_sigma

        turb = np.asarray(dryden_sigma(alt, config.turbulence_severity), dtype=float)  # type: ignore[arg-type]
    turb = np.maximum(turb, config.turbulence_sigma_min)

    wind_sigma, wind_scale = wind_error_parameters(config, getattr(forecast, "wind_error_model", None))
    sigmas = atmosphere_sigmas(forecast, utc_times(time, flight.attrs), lat, lon, alt, temperature, config,
                               wind_sigma)  # fmt: skip
    attrs = {k: v for k, v in flight.attrs.items() if k in ("time_origin", "scenario", "seed")}
    frame = wander_angle(time, lat, lon) if wander is True else (wander or None)
    alpha = None
    if frame is not None:  # near a pole: every horizontal vector in the wander-azimuth frame
        alpha, rate = frame
        c, s = np.cos(alpha), np.sin(alpha)
        R = np.zeros((time.size, 3, 3))
        R[:, 0, 0], R[:, 0, 1], R[:, 1, 0], R[:, 1, 1], R[:, 2, 2] = c, s, -s, c, 1.0
        C_bn = np.einsum("kij,klj->kil", C_bn, R)  # body from wander: C_bn R^T
        v_meas = _turn_horizontal(v_meas, alpha)
        wind_n, wind_e = c * wind_n + s * wind_e, -s * wind_n + c * wind_e
        omega_c = _turn_horizontal(omega_c, alpha)
        # the frame's own turn replaces the local frame's (the transport rate's down component)
        earth_d = -2.0 * WGS84_OMEGA * np.sin(np.radians(lat)) if config.coriolis else 0.0
        omega_c[:, 2] = earth_d + rate
    return FlightInputs(
        time=time, attrs=attrs, C_bn=C_bn, v_meas=v_meas, f_meas=f_meas, wind_n=wind_n, wind_e=wind_e,
        temperature=temperature, pressure=pressure, g=g, alt=alt, rates=rates, controls=controls,
        s_over_m=s_over_m, omega_c=omega_c, turb_sigma=turb, wind_sigma=wind_sigma, wind_scale_m=wind_scale,
        wind_sigma_scale=sigmas[0], dln_wind_sigma_dalt=sigmas[1], temperature_sigma=sigmas[2],
        density_sigma=sigmas[3], dln_density_sigma_dalt=sigmas[4], wander=alpha,
    )


#: Altitude step of the numerical ``d ln s / d alt`` of :func:`atmosphere_sigmas`, m.
SIGMA_STEP_M = 10.0


def atmosphere_sigmas(
    forecast: Any, time_utc: NDArray[np.datetime64], lat: FloatArray, lon: FloatArray, alt: FloatArray,
    temperature: FloatArray, config: FilterConfig, wind_sigma: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """The atmosphere's uncertainty along the flight, for the filter's inputs.

    Within a forecast (and for any field without ``uncertainty``, such as a plain forecast):
    the wind-error RMS is the forecast's (scale ``s = 1``, ``d ln s / d alt = 0``), the
    temperature's 1-sigma ``config.sigma_temperature`` and the density's relative 1-sigma
    ``config.density_sigma``. Above the top of an
    :class:`~vairdata.atmosphere.upper.UpperAtmosphereField` they grow to the empirical
    model's (:meth:`~vairdata.atmosphere.upper.UpperAtmosphereField.uncertainty`): each
    variance gains what the model's gains above the top, so that all are continuous there:
    the wind error's ``w^2 - w_top^2`` over the filter's ``sigma_w^2`` (the mean of
    ``wind_sigma``'s two components; ``s^2 = 1 + (w^2 - w_top^2) / sigma_w^2``), the
    temperature's ``T^2 (r^2 - r_top^2)`` with ``r`` its relative sigma, the relative
    density's ``r^2 - r_top^2``.

    Returns
    -------
    wind_sigma_scale, dln_wind_sigma_dalt, temperature_sigma, density_sigma, dln_density_sigma_dalt
        (N,) each: 1, 1/m, K, 1, 1/m.
    """
    n = alt.shape[0]
    scale, growth = np.ones(n), np.zeros(n)
    t_sigma = np.full(n, float(config.sigma_temperature))
    rho_sigma, rho_growth = np.full(n, float(config.density_sigma)), np.zeros(n)
    unc = getattr(forecast, "uncertainty", None)
    if unc is None:
        return scale, growth, t_sigma, rho_sigma, rho_growth
    u0 = unc(time_utc, lat, lon, alt)
    above = np.asarray(u0.above_top, dtype=bool)
    if not np.any(above):
        return scale, growth, t_sigma, rho_sigma, rho_growth
    h = SIGMA_STEP_M
    hi, lo = unc(time_utc, lat, lon, alt + h), unc(time_utc, lat, lon, alt - h)

    def grown(base: float, rel: Any, rel_top: float) -> FloatArray:
        """``sqrt(base^2 + rel^2 - rel_top^2)`` above the top, ``base`` below."""
        r = np.asarray(rel, dtype=float)
        return np.where(above, np.sqrt(base**2 + np.maximum(r**2 - rel_top**2, 0.0)), base)

    def dln(a: FloatArray, b: FloatArray) -> FloatArray:
        return np.where(above, (np.log(a) - np.log(b)) / (2.0 * h), 0.0)

    sig_w = float(np.hypot(*np.asarray(wind_sigma, dtype=float)) / np.sqrt(2.0))
    w_top = float(forecast.forecast_wind_sigma) / sig_w
    scale = grown(1.0, np.asarray(u0.wind_sigma, dtype=float) / sig_w, w_top)
    growth = dln(grown(1.0, np.asarray(hi.wind_sigma, dtype=float) / sig_w, w_top),
                 grown(1.0, np.asarray(lo.wind_sigma, dtype=float) / sig_w, w_top))  # fmt: skip
    t_top = float(forecast.forecast_temperature_rel_sigma)
    t_rel = np.asarray(u0.temperature_rel_sigma, dtype=float)
    t_extra = temperature**2 * np.maximum(t_rel**2 - t_top**2, 0.0)
    t_sigma = np.where(above, np.sqrt(t_sigma**2 + t_extra), t_sigma)
    d_top = float(forecast.forecast_density_rel_sigma)
    base = float(config.density_sigma)  # the filter's own within the forecast
    rho_sigma = grown(base, u0.density_rel_sigma, d_top)
    rho_growth = dln(grown(base, hi.density_rel_sigma, d_top), grown(base, lo.density_rel_sigma, d_top))
    return scale, growth, t_sigma, rho_sigma, rho_growth


def wind_error_parameters(config: FilterConfig, model: Any) -> tuple[FloatArray, FloatArray]:
    """The Gauss-Markov wind-error RMS and altitude scale ``(east, north)`` the filter starts from.

    The settings' ``wind_sigma_*`` / ``wind_scale_*`` where given, else the forecast's
    ``wind_error_model`` (``model``), else ``default_wind_sigma`` / ``default_wind_scale_m``.
    """
    sig_e, sig_n = config.wind_sigma_east, config.wind_sigma_north
    h_e, h_n = config.wind_scale_east_m, config.wind_scale_north_m
    if model is not None:
        sig_e = model.sigma_east if sig_e is None else sig_e
        sig_n = model.sigma_north if sig_n is None else sig_n
        h_e = model.scale_east_m if h_e is None else h_e
        h_n = model.scale_north_m if h_n is None else h_n
    sigma = np.array([
        config.default_wind_sigma if sig_e is None else sig_e,
        config.default_wind_sigma if sig_n is None else sig_n,
    ])
    scale = np.array([
        config.default_wind_scale_m if h_e is None else h_e,
        config.default_wind_scale_m if h_n is None else h_n,
    ])
    return sigma, scale
