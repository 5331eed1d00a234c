"""Forecast fields along a trajectory: the VAD's virtual sensor (paper Sec. II, Eq. 18).

A :class:`ForecastField` gives, at any (time, latitude, longitude, geometric height),
the forecast horizontal wind ``W_NE^forecast``, static pressure ``P_s^forecast`` and
static temperature ``T_s^forecast`` of Eq. 18, plus their vertical derivatives for the
filter's Jacobians. Two kinds exist:

* :class:`GridForecastField`, a forecast on isobaric levels (GRIB, ERA5 NetCDF or a
  sounding, read by :mod:`vairdata.io.forecast`), and
* :class:`StandardAtmosphereField`, the "no forecast" case: US 1976 with zero wind and
  an inflated wind-error model.

Interpolation (:class:`GridForecastField`)
------------------------------------------
1. Linear in time between valid times; bilinear in latitude and longitude (any
   longitude convention, descending latitudes, global grids wrap around). The
   level geopotentials ``Phi_k``, winds and temperatures of the 8 surrounding columns
   are blended with the same weights into one column at the vehicle.
2. The vehicle's geometric height ``z`` is turned into geopotential ``Phi(z)`` (below)
   and bracketed between two levels ``k, k+1`` of that column.
3. Temperature is linear in geopotential inside the layer (the US 1976 convention),
   ``T = T_k + a (Phi - Phi_k)``, ``a = (T_{k+1} - T_k) / (Phi_{k+1} - Phi_k)``.
4. Static pressure comes from the level heights by the hypsometric equation
   ``d ln p / d Phi = -1 / (R T)`` integrated with that temperature::

       F(x) = -(1 / (R a)) ln(1 + a x / T_k)       (-> -x / (R T_k) as a -> 0)
       ln p = ln p_k + F(x) + eps x / dPhi,        x = Phi - Phi_k,
       eps  = (ln p_{k+1} - ln p_k) - F(dPhi).

   ``eps`` is the layer's departure from hydrostatic consistency with a linear
   temperature (zero for a grid built by :func:`hydrostatic_geopotential`); spreading it
   linearly makes ``p`` hit both level pressures exactly. With ``eps = 0`` this is
   exact for an atmosphere whose temperature is linear in geopotential in each layer.
5. Wind is linear in ``ln p`` between the two levels (at the vehicle's ``ln p``).
6. Derivatives with respect to geometric height use ``dPhi/dz = g(z)``:
   ``dp/dz = p g (-1/(R T) + eps/dPhi)``, ``dT/dz = a g``, ``du/dz = du/dln p * dln p/dz``.

Below the lowest level or above the highest, up to ``vertical_margin_m``, pressure and
temperature follow the end layer's formulas (constant lapse rate) and the wind is held
at the end level's value (zero derivative); beyond, :class:`~vairdata.errors.InputError`.

Geopotential and geometric height
---------------------------------
Gravity is taken as ``g(z) = g_0(lat) (R(lat) / (R(lat) + z))^2`` with ``g_0`` the WGS84
normal gravity on the ellipsoid (Somigliana) and ``R(lat)`` the WGS84 geocentric radius
at the geodetic latitude, ``R^2 = ((a^2 cos)^2 + (b^2 sin)^2) / ((a cos)^2 + (b sin)^2)``.
Integrating, ``Phi = g_0 R z / (R + z)`` and ``z = R Phi / (g_0 R - Phi)``. Against a
numerical integral of the full WGS84 normal gravity with its height correction the
height differs by less than 2 m at 30 km (tested).
"""

from __future__ import annotations

import logging
import math
import warnings
from abc import ABC, abstractmethod
from dataclasses import dataclass
from os import PathLike
from typing import TYPE_CHECKING, Any

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from vairdata.atmosphere.gravity import normal_gravity_ellipsoid
from vairdata.constants import G0, R_AIR, WGS84_A, WGS84_B
from vairdata.errors import InputError

if TYPE_CHECKING:
    import xarray as xr

    from vairdata.atmosphere.forecast_error import GaussMarkovWindError

FloatArray = NDArray[np.float64]
log = logging.getLogger(__name__)

#: Wind-error model used when there is no forecast (zero wind assumed): RMS, m/s.
NO_FORECAST_WIND_SIGMA_M_S = 10.0
#: ... and its altitude autocorrelation length, m.
NO_FORECAST_WIND_SCALE_M = 10_000.0
#: Earth radius of the US 1976 standard atmosphere's gravity model, m.
US1976_EARTH_RADIUS_M = 6356766.0
#: Top of :class:`StandardAtmosphereField` for an upper-atmosphere blend, m (``ambiance`` ends at 81 km).
STANDARD_ATMOSPHERE_TOP_M = 80_000.0
#: Default vertical extrapolation allowed beyond the lowest/highest level, m.
DEFAULT_VERTICAL_MARGIN_M = 1000.0
#: Default time tolerance of a forecast with a single valid time, s.
SINGLE_TIME_TOLERANCE_S = 3 * 3600.0

# Status codes returned by the kernel, one per sample.
_OK, _TIME, _LAT, _LON, _BELOW, _ABOVE, _NONFINITE, _BAD_COLUMN = range(8)


# --------------------------------------------------------------------------------------
# Geopotential <-> geometric height
# --------------------------------------------------------------------------------------
def wgs84_radius(lat_deg: ArrayLike) -> FloatArray:
    """WGS84 geocentric radius at geodetic latitude ``lat_deg``, m."""
    lat = np.deg2rad(np.asarray(lat_deg, dtype=float))
    c, s = np.cos(lat), np.sin(lat)
    num = (WGS84_A**2 * c) ** 2 + (WGS84_B**2 * s) ** 2
    den = (WGS84_A * c) ** 2 + (WGS84_B * s) ** 2
    return np.asarray(np.sqrt(num / den), dtype=float)


def height_to_geopotential(alt_m: ArrayLike, lat_deg: ArrayLike) -> FloatArray:
    """Geopotential ``Phi = g_0 R z / (R + z)``, m^2/s^2, of geometric height ``alt_m``.

    Parameters
    ----------
    alt_m
        Geometric height above mean sea level, m.
    lat_deg
        Geodetic latitude, deg (broadcast against ``alt_m``).
    """
    z = np.asarray(alt_m, dtype=float)
    r = wgs84_radius(lat_deg)
    g0 = normal_gravity_ellipsoid(np.deg2rad(np.asarray(lat_deg, dtype=float)))
    return np.asarray(g0 * r * z / (r + z), dtype=float)


def geopotential_to_height(phi: ArrayLike, lat_deg: ArrayLike) -> FloatArray:
    """Geometric height ``z = R Phi / (g_0 R - Phi)``, m, of geopotential ``phi`` (m^2/s^2).

    The inverse of :func:`height_to_geopotential` (see the module docstring).
    """
    p = np.asarray(phi, dtype=float)
    r = wgs84_radius(lat_deg)
    g0 = normal_gravity_ellipsoid(np.deg2rad(np.asarray(lat_deg, dtype=float)))
    return np.asarray(r * p / (g0 * r - p), dtype=float)


def _log_mean(t0: FloatArray, t1: FloatArray) -> FloatArray:
    """Logarithmic mean ``(t1 - t0) / ln(t1 / t0)`` (-> t0 as t1 -> t0)."""
    x = t1 / t0 - 1.0
    small = np.abs(x) < 1e-8
    safe = np.where(small, 1.0, x)
    ratio = np.where(small, 1.0 - x / 2.0 + x * x / 3.0, np.log1p(safe) / safe)
    return np.asarray(t0 / ratio, dtype=float)


def hydrostatic_geopotential(
    temperature: ArrayLike,
    levels_hpa: ArrayLike,
    *,
    axis: int = 1,
    phi_bottom: ArrayLike | None = None,
) -> FloatArray:
    """Geopotential of isobaric levels, hydrostatically consistent with their temperature.

    Between two levels the temperature is taken linear in geopotential (as
    :class:`GridForecastField` interpolates it), which makes the hypsometric thickness

        Phi_{k+1} - Phi_k = R T_lm ln(p_k / p_{k+1}),   T_lm = (T_{k+1} - T_k) / ln(T_{k+1} / T_k)

    with ``T_lm`` the logarithmic mean temperature; a grid built this way is sampled
    back with zero hydrostatic inconsistency.

    Parameters
    ----------
    temperature
        Temperature on the levels, K; the level axis is ``axis`` (1 for the canonical
        ``(valid_time, pressure_level, latitude, longitude)``).
    levels_hpa
        Pressure of the levels, hPa, in the order of ``axis`` (any order).
    axis
        Level axis of ``temperature``.
    phi_bottom
        Geopotential of the highest-pressure level, m^2/s^2, broadcastable to the
        other axes; default: its US 1976 geopotential (``g0`` times the pressure altitude).

    Returns
    -------
    ndarray
        Geopotential, m^2/s^2, same shape as ``temperature``.
    """
    t = np.moveaxis(np.asarray(temperature, dtype=float), axis, 0)
    p = np.asarray(levels_hpa, dtype=float) * 100.0
    if p.ndim != 1 or p.size != t.shape[0]:
        raise InputError(f"{p.size} levels for a level axis of length {t.shape[0]}", field="pressure_level")
    if np.any(t <= 0) or not np.all(np.isfinite(t)):
        raise InputError("temperature must be finite and positive", field="t")
    order = np.argsort(-p)  # bottom (highest pressure) first
    ts, ps = t[order], p[order]
    if np.any(np.diff(ps) >= 0):
        raise InputError("pressure levels must be distinct", field="pressure_level")
    if phi_bottom is None:
        from vairdata.atmosphere.standard import pressure_altitude

        phi0 = np.broadcast_to(G0 * pressure_altitude(ps[0]), ts.shape[1:])
    else:
        phi0 = np.broadcast_to(np.asarray(phi_bottom, dtype=float), ts.shape[1:])
    thickness = R_AIR * _log_mean(ts[:-1], ts[1:]) * np.log(ps[:-1] / ps[1:])[(...,) + (None,) * (t.ndim - 1)]
    phi_sorted = np.concatenate([phi0[None], phi0[None] + np.cumsum(thickness, axis=0)], axis=0)
    phi = np.empty_like(phi_sorted)
    phi[order] = phi_sorted
    return np.asarray(np.moveaxis(phi, 0, axis), dtype=float)


# --------------------------------------------------------------------------------------
# Samples and fields
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ForecastSample:
    """The forecast at each sample of a trajectory (Eq. 18 inputs), SI, shape ``(N,)``."""

    wind_n: FloatArray
    """North wind (the direction the air moves towards), m/s."""
    wind_e: FloatArray
    """East wind, m/s."""
    temperature: FloatArray
    """Static temperature T_s, K."""
    pressure: FloatArray
    """Static pressure p_s, Pa."""
    dwind_n_dalt: FloatArray
    """d wind_n / d geometric height, 1/s."""
    dwind_e_dalt: FloatArray
    """d wind_e / d geometric height, 1/s."""
    dtemperature_dalt: FloatArray
    """d T_s / d geometric height, K/m."""
    dpressure_dalt: FloatArray
    """d p_s / d geometric height, Pa/m."""

    def as_dict(self) -> dict[str, FloatArray]:
        """The eight arrays by name."""
        return {name: getattr(self, name) for name in SAMPLE_FIELDS}


SAMPLE_FIELDS = (
    "wind_n",
    "wind_e",
    "temperature",
    "pressure",
    "dwind_n_dalt",
    "dwind_e_dalt",
    "dtemperature_dalt",
    "dpressure_dalt",
)
SAMPLE_UNITS = {
    "wind_n": "m/s",
    "wind_e": "m/s",
    "temperature": "K",
    "pressure": "Pa",
    "dwind_n_dalt": "1/s",
    "dwind_e_dalt": "1/s",
    "dtemperature_dalt": "K/m",
    "dpressure_dalt": "Pa/m",
}


def _as_inputs(
    time_utc: ArrayLike, lat_deg: ArrayLike, lon_deg: ArrayLike, alt_m: ArrayLike
) -> tuple[NDArray[np.datetime64], FloatArray, FloatArray, FloatArray, tuple[int, ...]]:
    t = np.asarray(time_utc)
    if t.dtype.kind in "biufc":
        raise InputError("time must be numpy datetime64 (UTC), not numbers", field="time")
    if t.dtype.kind != "M":  # strings (with or without 'Z'), tz-aware Timestamps...
        import pandas as pd

        try:
            parsed = pd.to_datetime(t.ravel(), utc=True).tz_convert(None)
            t = np.asarray(parsed.to_numpy(dtype="datetime64[ns]")).reshape(t.shape)
        except (TypeError, ValueError) as exc:
            raise InputError(f"time must be numpy datetime64 (UTC): {exc}", field="time") from None
    t = t.astype("datetime64[ns]")
    lat = np.asarray(lat_deg, dtype=float)
    lon = np.asarray(lon_deg, dtype=float)
    alt = np.asarray(alt_m, dtype=float)
    try:
        shape = np.broadcast_shapes(t.shape, lat.shape, lon.shape, alt.shape)
    except ValueError:
        raise InputError(
            f"time, lat, lon, alt have incompatible shapes {t.shape}, {lat.shape}, {lon.shape}, {alt.shape}"
        ) from None

    def flat1d(a: Any) -> Any:
        # contiguous 1-D, copied only when broadcast (numba wants writeable contiguous arrays)
        return np.ascontiguousarray((a if a.shape == shape else np.broadcast_to(a, shape).copy()).ravel())

    return flat1d(t), flat1d(lat), flat1d(lon), flat1d(alt), shape


class ForecastField(ABC):
    """A forecast that can be sampled along a trajectory (the virtual sensor, Eq. 18)."""

    #: File the field was read from (``None`` for the standard atmosphere).
    source: str | None
    #: ``"grib2"``, ``"grib1"``, ``"era5-cds"``, ``"era5-legacy"``, ``"sounding"``, ``"grid"``, ``"none"``.
    kind: str

    @abstractmethod
    def sample(
        self, time_utc: ArrayLike, lat_deg: ArrayLike, lon_deg: ArrayLike, alt_m: ArrayLike
    ) -> ForecastSample:
        """Forecast at each sample.

        Parameters
        ----------
        time_utc
            ``numpy.datetime64`` (UTC), shape ``(N,)`` (or anything broadcasting with the rest).
        lat_deg, lon_deg
            Geodetic latitude and longitude, deg (any longitude convention).
        alt_m
            Geometric height above mean sea level, m (the flight log's ``alt``).

        Raises
        ------
        InputError
            A sample outside the forecast in time, space or height (naming the file and
            the first offending sample).
        """

    @property
    @abstractmethod
    def wind_error_model(self) -> GaussMarkovWindError | None:
        """Wind-error model to use with this forecast; ``None``: the filter's default."""

    @abstractmethod
    def info(self) -> dict[str, Any]:
        """What is in the forecast (JSON-serialisable): region, times, levels, variables."""


class StandardAtmosphereField(ForecastField):
    """No forecast: US 1976 standard atmosphere and zero wind, valid everywhere and always.

    Its :attr:`wind_error_model` is inflated (RMS ``NO_FORECAST_WIND_SIGMA_M_S``), since
    the wind error is then the whole wind.
    """

    source = None
    kind = "none"

    def __init__(self, *, warn: bool = True) -> None:
        if warn:
            message = (
                "no forecast: using the US 1976 standard atmosphere with zero wind "
                f"(wind error model inflated to {NO_FORECAST_WIND_SIGMA_M_S:g} m/s RMS)"
            )
            log.warning(message)
            warnings.warn(message, UserWarning, stacklevel=3)

    @property
    def wind_error_model(self) -> GaussMarkovWindError:
        from vairdata.atmosphere.forecast_error import GaussMarkovWindError

        return GaussMarkovWindError(
            NO_FORECAST_WIND_SIGMA_M_S,
            NO_FORECAST_WIND_SIGMA_M_S,
            NO_FORECAST_WIND_SCALE_M,
            NO_FORECAST_WIND_SCALE_M,
        )

    def sample(
        self, time_utc: ArrayLike, lat_deg: ArrayLike, lon_deg: ArrayLike, alt_m: ArrayLike
    ) -> ForecastSample:
        from vairdata.atmosphere.standard import standard_atmosphere

        _t, lat, _lon, alt, shape = _as_inputs(time_utc, lat_deg, lon_deg, alt_m)
        if not (np.all(np.isfinite(lat)) and np.all(np.isfinite(alt))):
            raise InputError("non-finite latitude or altitude in the trajectory", field="alt")
        h = 0.5  # US 1976 is piecewise linear in T: central differences are exact inside layers
        mid = standard_atmosphere(alt)
        up = standard_atmosphere(alt + h)
        down = standard_atmosphere(alt - h)
        # hydrostatic dp/dz = -rho g with US 1976's gravity g0 (r0 / (r0 + z))^2
        g = G0 * (US1976_EARTH_RADIUS_M / (US1976_EARTH_RADIUS_M + alt)) ** 2
        zero = np.zeros_like(alt)
        out = ForecastSample(
            wind_n=zero,
            wind_e=zero.copy(),
            temperature=mid.temperature,
            pressure=mid.pressure,
            dwind_n_dalt=zero.copy(),
            dwind_e_dalt=zero.copy(),
            dtemperature_dalt=(up.temperature - down.temperature) / (2 * h),
            dpressure_dalt=-mid.density * g,
        )
        return _reshape(out, shape)

    def top_height_m(self, time_utc: ArrayLike, lat_deg: ArrayLike, lon_deg: ArrayLike) -> FloatArray:
        """Top of the standard atmosphere's range (80 km) at each sample, m."""
        _t, _lat, _lon, _alt, shape = _as_inputs(time_utc, lat_deg, lon_deg, 0.0)
        return np.full(shape, STANDARD_ATMOSPHERE_TOP_M)

    def info(self) -> dict[str, Any]:
        return {
            "source": None,
            "format": "none",
            "description": "US 1976 standard atmosphere, zero wind (no forecast)",
            "wind_error_model": {
                "sigma_m_s": NO_FORECAST_WIND_SIGMA_M_S,
                "scale_m": NO_FORECAST_WIND_SCALE_M,
            },
        }


def _reshape(sample: ForecastSample, shape: tuple[int, ...]) -> ForecastSample:
    return ForecastSample(
        **{k: np.asarray(v, dtype=float).reshape(shape) for k, v in sample.as_dict().items()}
    )


# --------------------------------------------------------------------------------------
# The interpolation kernel
# --------------------------------------------------------------------------------------
@numba.njit(cache=True, nogil=True, inline="always")
def _bracket(grid: FloatArray, x: float) -> tuple[int, float]:  # pragma: no cover - compiled
    """Largest ``i <= n-2`` with ``grid[i] <= x`` (grid ascending, x within it) and the weight."""
    lo = 0
    hi = grid.shape[0] - 1
    while hi - lo > 1:
        mid = (lo + hi) >> 1
        if grid[mid] <= x:
            lo = mid
        else:
            hi = mid
    w = (x - grid[lo]) / (grid[lo + 1] - grid[lo])
    return lo, w


@numba.njit(cache=True, nogil=True, inline="always")
def _blend(flat: FloatArray, base: NDArray[np.int64], wts: FloatArray, off: int) -> float:  # pragma: no cover
    """Value at flat offset ``off`` of the 8 corner columns, blended with their weights."""
    acc = 0.0
    for cc in range(8):
        acc += wts[cc] * flat[base[cc] + off]
    return acc


@numba.njit(cache=True, nogil=True)
def _sample_kernel(  # pragma: no cover - compiled; tested through GridForecastField.sample
    t_s: FloatArray,
    lat: FloatArray,
    lon: FloatArray,
    alt: FloatArray,
    times_s: FloatArray,
    lats: FloatArray,
    lons: FloatArray,
    lon_period: float,
    lnp: FloatArray,
    data: FloatArray,
    time_tol: float,
    margin_m: float,
    a_ax: float,
    b_ax: float,
    g_e: float,
    k_som: float,
    e2: float,
    r_air: float,
    out: FloatArray,
    status: NDArray[np.int8],
) -> None:
    nt, nlat, nlon, nlev = data.shape[0], data.shape[1], data.shape[2], data.shape[3]
    flat = data.ravel()
    s_t = nlat * nlon * nlev * 4
    s_j = nlon * nlev * 4
    s_i = nlev * 4
    base = np.empty(8, dtype=np.int64)
    wts = np.empty(8)
    for n in range(t_s.shape[0]):
        tq, la, lo_q, z = t_s[n], lat[n], lon[n], alt[n]
        if not (math.isfinite(tq) and math.isfinite(la) and math.isfinite(lo_q) and math.isfinite(z)):
            status[n] = 6
            continue
        # time
        if nt == 1:
            it0, it1, wt = 0, 0, 0.0
            if abs(tq - times_s[0]) > time_tol:
                status[n] = 1
                continue
        else:
            if tq < times_s[0] - time_tol or tq > times_s[nt - 1] + time_tol:
                status[n] = 1
                continue
            tc = min(max(tq, times_s[0]), times_s[nt - 1])
            it0, wt = _bracket(times_s, tc)
            it1 = it0 + 1
        # latitude (ascending grid)
        if nlat == 1:
            j0, j1, wy = 0, 0, 0.0
        else:
            if la < lats[0] - 1e-9 or la > lats[nlat - 1] + 1e-9:
                status[n] = 2
                continue
            lc = min(max(la, lats[0]), lats[nlat - 1])
            j0, wy = _bracket(lats, lc)
            j1 = j0 + 1
        # longitude (ascending, unwrapped grid; query brought into [lons[0], lons[0] + 360))
        if nlon == 1:
            i0, i1, wx = 0, 0, 0.0
        else:
            x = lons[0] + ((lo_q - lons[0]) % 360.0)
            if x >= lons[0] + 360.0:
                x -= 360.0
            if x <= lons[nlon - 1]:
                i0, wx = _bracket(lons, x)
                i1 = i0 + 1
            elif lon_period > 0.0:  # global grid: the cell across the seam
                i0, i1 = nlon - 1, 0
                wx = (x - lons[nlon - 1]) / (lons[0] + lon_period - lons[nlon - 1])
            elif x - 360.0 >= lons[0] - 1e-9:
                i0, i1, wx = 0, 1, 0.0
            elif x <= lons[nlon - 1] + 1e-9:
                i0, i1, wx = nlon - 2, nlon - 1, 1.0
            else:
                status[n] = 3
                continue
        c = 0
        for a_t in range(2):
            it = it1 if a_t else it0
            ww_t = wt if a_t else 1.0 - wt
            for a_y in range(2):
                j = j1 if a_y else j0
                ww_y = wy if a_y else 1.0 - wy
                for a_x in range(2):
                    i = i1 if a_x else i0
                    ww_x = wx if a_x else 1.0 - wx
                    base[c] = it * s_t + j * s_j + i * s_i
                    wts[c] = ww_t * ww_y * ww_x
                    c += 1
        # gravity at the latitude: Somigliana and WGS84 geocentric radius (a field uniform
        # in latitude, e.g. a sounding, converts at its own latitude: uniform in height)
        rl = math.radians(lats[0] if nlat == 1 else la)
        sl2 = math.sin(rl) ** 2
        cl, sl = math.cos(rl), math.sin(rl)
        g0 = g_e * (1.0 + k_som * sl2) / math.sqrt(1.0 - e2 * sl2)
        rad = math.sqrt(
            ((a_ax * a_ax * cl) ** 2 + (b_ax * b_ax * sl) ** 2) / ((a_ax * cl) ** 2 + (b_ax * sl) ** 2)
        )
        phi_v = g0 * rad * z / (rad + z)
        g_z = g0 * (rad / (rad + z)) ** 2
        # vertical bracket on the blended column
        phi_lo = 0.0
        phi_hi = 0.0
        for cc in range(8):
            phi_lo += wts[cc] * flat[base[cc]]
            phi_hi += wts[cc] * flat[base[cc] + (nlev - 1) * 4]
        margin_phi = margin_m * g0
        if phi_v < phi_lo - margin_phi:
            status[n] = 4
            out[0, n] = phi_lo
            continue
        if phi_v > phi_hi + margin_phi:
            status[n] = 5
            out[0, n] = phi_hi
            continue
        extrap = 0
        if phi_v < phi_lo:
            k = 0
            extrap = -1
        elif phi_v >= phi_hi:
            k = nlev - 2
            extrap = 1
        else:
            # bracket on the first corner's column, then fix it on the blended column
            # (the blend is monotonic in k; the two rarely differ by more than a level)
            b0c = base[0]
            klo, khi = 0, nlev - 1
            while khi - klo > 1:
                kmid = (klo + khi) >> 1
                if flat[b0c + kmid * 4] <= phi_v:
                    klo = kmid
                else:
                    khi = kmid
            k = klo
            while k > 0 and _blend(flat, base, wts, k * 4) > phi_v:
                k -= 1
            while k < nlev - 2 and _blend(flat, base, wts, (k + 1) * 4) <= phi_v:
                k += 1
        o0 = k * 4
        o1 = o0 + 4
        phi0 = phi1 = u0 = u1 = v0 = v1 = tt0 = tt1 = 0.0
        for cc in range(8):
            w = wts[cc]
            b0 = base[cc] + o0
            b1 = base[cc] + o1
            phi0 += w * flat[b0]
            u0 += w * flat[b0 + 1]
            v0 += w * flat[b0 + 2]
            tt0 += w * flat[b0 + 3]
            phi1 += w * flat[b1]
            u1 += w * flat[b1 + 1]
            v1 += w * flat[b1 + 2]
            tt1 += w * flat[b1 + 3]
        dphi = phi1 - phi0
        if not (dphi > 0.0 and tt0 > 0.0 and tt1 > 0.0):
            status[n] = 7
            continue
        a = (tt1 - tt0) / dphi
        xk = phi_v - phi0
        # F(x) = -(x / (R T0)) log1p(y) / y, y = a x / T0
        y = a * xk / tt0
        t_v = tt0 + a * xk
        if t_v <= 0.0:
            status[n] = 7
            continue
        fx = -(xk / (r_air * tt0)) * (math.log1p(y) / y if abs(y) > 1e-10 else 1.0 - 0.5 * y)
        y1 = a * dphi / tt0
        f1 = -(dphi / (r_air * tt0)) * (math.log1p(y1) / y1 if abs(y1) > 1e-10 else 1.0 - 0.5 * y1)
        dlnp = lnp[k + 1] - lnp[k]
        eps = dlnp - f1
        lnp_v = lnp[k] + fx + eps * xk / dphi
        p_v = math.exp(lnp_v)
        dlnp_dphi = -1.0 / (r_air * t_v) + eps / dphi
        out[2, n] = t_v
        out[3, n] = p_v
        out[6, n] = a * g_z
        out[7, n] = p_v * dlnp_dphi * g_z
        if extrap == 0:
            wz = (lnp_v - lnp[k]) / dlnp
            out[0, n] = v0 + wz * (v1 - v0)
            out[1, n] = u0 + wz * (u1 - u0)
            f = dlnp_dphi * g_z / dlnp
            out[4, n] = (v1 - v0) * f
            out[5, n] = (u1 - u0) * f
        else:
            out[0, n] = v0 if extrap < 0 else v1
            out[1, n] = u0 if extrap < 0 else u1
            out[4, n] = 0.0
            out[5, n] = 0.0
        status[n] = 0


def _longitude_axis(
    lons: FloatArray, source: str | PathLike[str] | None
) -> tuple[NDArray[np.intp], FloatArray]:
    """Order and unwrap a longitude axis given in any convention or order.

    Returns the permutation of the given columns and their strictly increasing,
    unwrapped longitudes: the axis starts after the largest gap on the circle (so a
    regional grid across the 0 or 180 meridian is contiguous), in the file's own
    convention where possible (-180..180 if it has negative longitudes).
    """
    n = lons.size
    if n == 0:
        raise InputError("is empty", source, "longitude")
    if not np.all(np.isfinite(lons)):
        raise InputError("has non-finite values", source, "longitude")
    if n == 1:
        return np.zeros(1, dtype=np.intp), lons.copy()
    m = np.mod(lons, 360.0)
    perm = np.argsort(m, kind="stable")
    s = m[perm]
    gaps = np.diff(np.append(s, s[0] + 360.0))
    if np.any(gaps[:-1] < 1e-9) or gaps[-1] < 1e-9:
        raise InputError("has duplicate longitudes (modulo 360)", source, "longitude")
    if gaps.max() - gaps.min() > 1e-6 * gaps.max():
        start = (int(np.argmax(gaps)) + 1) % n  # regional grid: start after the largest gap
    else:
        start = int(np.argmin(np.abs(s - np.mod(lons.min(), 360.0))))  # global: keep the file's origin
    perm = np.roll(perm, -start)
    s = np.roll(s, -start)
    axis = np.where(s < s[0], s + 360.0, s)
    if lons.min() < 0 and axis[0] >= 180.0:
        axis = axis - 360.0
    return perm, axis


def _iso(t: Any) -> str:
    return str(np.asarray(t).astype("datetime64[s]")) + "Z"


class GridForecastField(ForecastField):
    """A forecast on isobaric levels, sampled by 4-D interpolation (see the module docstring).

    Build it with :meth:`from_grid` from a canonical grid (``u``, ``v``, ``t``, ``z`` on
    ``(valid_time, pressure_level [hPa], latitude, longitude)``); :func:`vairdata.io.forecast.open_forecast`
    does so for files.

    Parameters
    ----------
    valid_time
        Valid times, ``datetime64[ns]`` UTC, strictly increasing, shape ``(T,)``.
    levels_hpa
        Pressure levels, hPa, strictly decreasing (bottom first), shape ``(K,)``, K >= 2.
    latitude, longitude
        Strictly increasing grid axes, deg (longitudes unwrapped: may exceed 180 or 360).
    phi, u, v, t
        Geopotential (m^2/s^2), eastward and northward wind (m/s), temperature (K), each
        of shape ``(T, K, J, I)``.
    source, kind
        File and format, for messages and :meth:`info`.
    time_tolerance_s
        How far outside the valid times a sample may be (held at the end values); default
        0, or ``SINGLE_TIME_TOLERANCE_S`` when there is a single valid time.
    vertical_margin_m
        How far below the lowest / above the highest level a sample may be (extrapolated).
    metadata
        Extra entries for :meth:`info` (variables found, reference time, ...).
    wind_error_model
        Model of this forecast's wind error, if known (``None``: the filter's default).

    Axes of length 1 (latitude, longitude or time) make the field uniform along them
    (a sounding is uniform in all three). With a single latitude, heights are converted
    to geopotential at that latitude, so the field is uniform in geometric height.
    """

    def __init__(
        self,
        valid_time: ArrayLike,
        levels_hpa: ArrayLike,
        latitude: ArrayLike,
        longitude: ArrayLike,
        phi: ArrayLike,
        u: ArrayLike,
        v: ArrayLike,
        t: ArrayLike,
        *,
        source: str | PathLike[str] | None = None,
        kind: str = "grid",
        time_tolerance_s: float | None = None,
        vertical_margin_m: float = DEFAULT_VERTICAL_MARGIN_M,
        metadata: dict[str, Any] | None = None,
        wind_error_model: GaussMarkovWindError | None = None,
    ) -> None:
        self.source = None if source is None else str(source)
        self.kind = kind
        self.metadata = dict(metadata or {})
        self._wind_error_model = wind_error_model
        times = np.asarray(valid_time).astype("datetime64[ns]").ravel()
        levels = np.asarray(levels_hpa, dtype=float).ravel()
        lats = np.asarray(latitude, dtype=float).ravel()
        lons = np.asarray(longitude, dtype=float).ravel()
        shape = (times.size, levels.size, lats.size, lons.size)
        arrays = {}
        for name, arr in (("z", phi), ("u", u), ("v", v), ("t", t)):
            a = np.asarray(arr, dtype=float)
            if a.shape != shape:
                raise InputError(f"shape {a.shape}, expected {shape}", self.source, name)
            if not np.all(np.isfinite(a)):
                raise InputError("has missing or non-finite values", self.source, name)
            arrays[name] = a
        if levels.size < 2:
            raise InputError("needs at least 2 pressure levels", self.source, "pressure_level")
        for name, axis in (("valid_time", times.astype(np.int64)), ("latitude", lats), ("longitude", lons)):
            if axis.size == 0:
                raise InputError("is empty", self.source, name)
            if axis.size > 1 and np.any(np.diff(axis) <= 0):
                raise InputError("must be strictly increasing", self.source, name)
        if np.any(np.diff(levels) >= 0) or np.any(levels <= 0):
            raise InputError("must be positive and strictly decreasing", self.source, "pressure_level")
        if lons.size > 1 and lons[-1] - lons[0] >= 360.0 - 1e-9:
            raise InputError(
                "longitudes span 360 deg or more (duplicate seam column?)", self.source, "longitude"
            )
        if np.any(np.diff(arrays["z"], axis=1) <= 0):
            raise InputError("geopotential does not increase with decreasing pressure", self.source, "z")
        if np.any(arrays["t"] <= 0):
            raise InputError("temperature must be positive (K)", self.source, "t")
        self.valid_time = times
        self.levels_hpa = levels
        self.latitude = lats
        self.longitude = lons
        self._t_ref = times[0]
        self._times_s = (times - times[0]).astype(np.int64).astype(float) * 1e-9
        self._lnp = np.log(levels * 100.0)
        # periodic in longitude when the next column after the last would be the first
        self._lon_period = 0.0
        if lons.size > 2:
            step = float(np.median(np.diff(lons)))
            if abs(lons[-1] + step - (lons[0] + 360.0)) < 1e-6 * max(1.0, step) + 1e-9:
                self._lon_period = 360.0
        # (T, J, I, K, 4): each column's [phi, u, v, t] contiguous
        self._data = np.ascontiguousarray(
            np.stack([arrays[n] for n in ("z", "u", "v", "t")], axis=-1).transpose(0, 2, 3, 1, 4)
        )
        if time_tolerance_s is None:
            time_tolerance_s = SINGLE_TIME_TOLERANCE_S if times.size == 1 else 0.0
        self.time_tolerance_s = float(time_tolerance_s)
        self.vertical_margin_m = float(vertical_margin_m)

    # -- construction ------------------------------------------------------------------
    @classmethod
    def from_grid(
        cls,
        grid: xr.Dataset,
        *,
        source: str | PathLike[str] | None = None,
        kind: str = "grid",
        time_tolerance_s: float | None = None,
        vertical_margin_m: float = DEFAULT_VERTICAL_MARGIN_M,
        metadata: dict[str, Any] | None = None,
        wind_error_model: GaussMarkovWindError | None = None,
    ) -> GridForecastField:
        """Field from a canonical grid ``xr.Dataset`` (any axis order or direction).

        The grid has ``u``, ``v`` (m/s), ``t`` (K), ``z`` (geopotential, m^2/s^2) on
        dims ``(valid_time, pressure_level [hPa], latitude, longitude)``.
        """
        dims = ("valid_time", "pressure_level", "latitude", "longitude")
        for name in ("u", "v", "t", "z"):
            if name not in grid:
                raise InputError("variable missing from the forecast", source, name)
        for d in dims:
            if d not in grid.dims:
                raise InputError("dimension missing from the forecast grid", source, d)
        g = grid[["u", "v", "t", "z"]].transpose(*dims)
        perm, lons = _longitude_axis(np.asarray(g["longitude"].values, dtype=float), source)
        g = g.isel(longitude=perm).assign_coords(longitude=lons)
        g = g.sortby(["valid_time", "latitude"]).sortby("pressure_level", ascending=False)
        return cls(
            g["valid_time"].values,
            g["pressure_level"].values,
            g["latitude"].values,
            lons,
            g["z"].values,
            g["u"].values,
            g["v"].values,
            g["t"].values,
            source=source,
            kind=kind,
            time_tolerance_s=time_tolerance_s,
            vertical_margin_m=vertical_margin_m,
            metadata=metadata,
            wind_error_model=wind_error_model,
        )

    def to_grid(self) -> xr.Dataset:
        """The canonical grid ``xr.Dataset`` of this field (levels bottom first, latitudes ascending)."""
        import xarray as xr

        data = self._data.transpose(0, 3, 1, 2, 4)
        coords = {
            "valid_time": self.valid_time,
            "pressure_level": ("pressure_level", self.levels_hpa, {"units": "hPa"}),
            "latitude": ("latitude", self.latitude, {"units": "degrees_north"}),
            "longitude": ("longitude", self.longitude, {"units": "degrees_east"}),
        }
        dims = ("valid_time", "pressure_level", "latitude", "longitude")
        units = {"z": "m**2 s**-2", "u": "m s**-1", "v": "m s**-1", "t": "K"}
        return xr.Dataset(
            {
                name: (dims, np.array(data[..., i]), {"units": units[name]})
                for i, name in enumerate(("z", "u", "v", "t"))
            },
            coords=coords,
        )

    # -- interface ---------------------------------------------------------------------
    @property
    def wind_error_model(self) -> GaussMarkovWindError | None:
        return self._wind_error_model

    def sample(
        self, time_utc: ArrayLike, lat_deg: ArrayLike, lon_deg: ArrayLike, alt_m: ArrayLike
    ) -> ForecastSample:
        from vairdata.constants import WGS84_E2, WGS84_GAMMA_E, WGS84_K

        t, lat, lon, alt, shape = _as_inputs(time_utc, lat_deg, lon_deg, alt_m)
        nat = np.isnat(t)
        t_s = np.where(nat, np.nan, (t - self._t_ref).astype(np.int64).astype(float) * 1e-9)
        n = t_s.size
        out = np.empty((8, n))
        status = np.zeros(n, dtype=np.int8)
        _sample_kernel(
            t_s,
            lat,
            lon,
            alt,
            self._times_s,
            self.latitude,
            self.longitude,
            self._lon_period,
            self._lnp,
            self._data,
            self.time_tolerance_s,
            self.vertical_margin_m,
            WGS84_A,
            WGS84_B,
            WGS84_GAMMA_E,
            WGS84_K,
            WGS84_E2,
            R_AIR,
            out,
            status,
        )
        if np.any(status):
            self._raise_outside(status, t, lat, lon, alt, out)
        return _reshape(ForecastSample(*out), shape)

    def top_height_m(self, time_utc: ArrayLike, lat_deg: ArrayLike, lon_deg: ArrayLike) -> FloatArray:
        """Geometric height of the highest level of the interpolated column at each sample, m.

        The column is the one :meth:`sample` brackets in (same time and horizontal
        weights); raises like :meth:`sample` for a sample outside in time or space.
        """
        from vairdata.constants import WGS84_E2, WGS84_GAMMA_E, WGS84_K

        t, lat, lon, _alt, shape = _as_inputs(time_utc, lat_deg, lon_deg, 0.0)
        t_s = np.where(np.isnat(t), np.nan, (t - self._t_ref).astype(np.int64).astype(float) * 1e-9)
        n = t_s.size
        out = np.zeros((8, n))
        status = np.zeros(n, dtype=np.int8)
        probe = np.full(n, 1.0e9)  # far above any level: the kernel reports the column's top
        _sample_kernel(
            t_s, lat, lon, probe, self._times_s, self.latitude, self.longitude, self._lon_period,
            self._lnp, self._data, self.time_tolerance_s, 0.0, WGS84_A, WGS84_B, WGS84_GAMMA_E,
            WGS84_K, WGS84_E2, R_AIR, out, status,
        )
        if np.any(status != _ABOVE):
            status = np.where(status == _ABOVE, 0, status).astype(np.int8)
            self._raise_outside(status, t, lat, lon, _alt, out)
        lat_g = np.full(n, self.latitude[0]) if self.latitude.size == 1 else lat
        return np.asarray(geopotential_to_height(out[0], lat_g), dtype=float).reshape(shape)

    def _raise_outside(
        self,
        status: NDArray[np.int8],
        t: NDArray[np.datetime64],
        lat: FloatArray,
        lon: FloatArray,
        alt: FloatArray,
        out: FloatArray,
    ) -> None:
        bad = np.flatnonzero(status)
        i = int(bad[0])
        code = int(status[i])
        count = f"{bad.size} of {status.size} samples" if status.size > 1 else "the sample"
        where = (
            f"sample {i} (time {_iso(t[i]) if not np.isnat(t[i]) else 'NaT'}, lat {lat[i]:.4f}, "
            f"lon {lon[i]:.4f}, alt {alt[i]:.1f} m)"
        )
        if code == _TIME:
            tol = f" +/- {self.time_tolerance_s:g} s" if self.time_tolerance_s else ""
            span = (
                f"{_iso(self.valid_time[0])}"
                if self.valid_time.size == 1
                else f"{_iso(self.valid_time[0])}..{_iso(self.valid_time[-1])}"
            )
            msg, field = f"{where} is outside the forecast's valid times {span}{tol}", "time"
        elif code == _LAT:
            msg = f"{where} is outside the forecast's latitudes {self.latitude[0]:g}..{self.latitude[-1]:g}"
            field = "latitude"
        elif code == _LON:
            msg = (
                f"{where} is outside the forecast's longitudes {self.longitude[0]:g}..{self.longitude[-1]:g}"
            )
            field = "longitude"
        elif code in (_BELOW, _ABOVE):
            z_lim = float(geopotential_to_height(out[0, i], lat[i]))
            which = (
                f"below the lowest level ({self.levels_hpa[0]:g} hPa"
                if code == _BELOW
                else f"above the highest level ({self.levels_hpa[-1]:g} hPa"
            )
            msg = f"{where} is {which} at {z_lim:.0f} m there, margin {self.vertical_margin_m:g} m)"
            field = "pressure_level"
        elif code == _NONFINITE:
            msg, field = f"{where} has a non-finite time, position or altitude", "alt"
        else:
            msg, field = (
                f"{where}: the forecast column there is not usable (geopotential or temperature)",
                "z",
            )
        raise InputError(f"{msg}; {count} affected", self.source, field)

    def info(self) -> dict[str, Any]:
        def axis(values: FloatArray) -> dict[str, Any]:
            d: dict[str, Any] = {
                "first": float(values[0]),
                "last": float(values[-1]),
                "count": int(values.size),
            }
            if values.size > 1:
                steps = np.diff(values)
                d["step"] = float(np.median(steps))
            return d

        lon = self.longitude
        times = [_iso(x) for x in self.valid_time]
        z_bottom = float(self._data[..., 0, 0].min() / G0)
        z_top = float(self._data[..., -1, 0].max() / G0)
        result: dict[str, Any] = {
            "source": self.source,
            "format": self.kind,
            "valid_times": times,
            "time_step_s": (float(np.median(np.diff(self._times_s))) if self._times_s.size > 1 else None),
            "levels_hpa": [float(x) for x in self.levels_hpa],
            "geopotential_height_range_m": [z_bottom, z_top],
            "latitude": axis(self.latitude),
            "longitude": axis(lon),
            "global_in_longitude": bool(self._lon_period > 0),
            "shape": {
                "valid_time": int(self.valid_time.size),
                "pressure_level": int(self.levels_hpa.size),
                "latitude": int(self.latitude.size),
                "longitude": int(lon.size),
            },
            "time_tolerance_s": self.time_tolerance_s,
            "vertical_margin_m": self.vertical_margin_m,
        }
        result.update(self.metadata)
        return result
