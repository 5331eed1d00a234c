"""The atmosphere above the forecast: NRLMSIS 2.1, a wind climatology, and the blend.

A forecast ends at its top level (ERA5 pressure levels at 1 hPa, about 48 km; the IFS
model levels at 0.01 hPa, about 80 km). A reentry flies from 100 km. Above the forecast's
top, :class:`UpperAtmosphereField` continues the forecast into an empirical model of the
upper atmosphere and says how uncertain it is.

Empirical model
---------------
Temperature and density come from NRLMSIS 2.1 (Emmert et al. 2022, "NRLMSIS 2.1: an
empirical model of nitric oxide incorporated into MSIS", JGR Space Physics 127,
e2022JA030896; NRLMSIS 2.0: Emmert et al. 2021, Earth and Space Science 8,
e2020EA001321) through the PyPI package ``pymsis``. The space-weather indices (daily
F10.7 of the previous day, its 81-day mean, daily Ap) are always passed explicitly
(:class:`SpaceWeather`): ``pymsis`` would otherwise read, and if missing download, a
space-weather file. Nothing is downloaded, ever.

Molecular weight above ~90 km
-----------------------------
Below the turbopause (~90-100 km) the air is well mixed, its mean molar mass
``M = 28.96 g/mol``; above, diffusive separation makes it lighter (about 24-25 g/mol
at 150 km, atomic oxygen). The filter takes a static pressure and a temperature and
computes the density ``p / (R_air T)`` and the speed of sound ``sqrt(gamma R_air T)``
with the constant ``R_air`` of dry air. To keep both right, the temperature this module
gives the filter is the **molecular-scale temperature** of the US 1976 standard
atmosphere (its Eq. 21): ``T_M = T (M_0 / M)``, with ``M_0 = R* / R_air`` and ``M`` the
MSIS mean molar mass (total mass density over total number density). Then

    p   = n k T  = rho R_air T_M            (the true kinetic pressure),
    rho = p / (R_air T_M)                    (the MSIS mass density, exactly),
    a   = sqrt(gamma R_air T_M) = sqrt(gamma R* T / M)

hold at every height. Below ~90 km ``M = M_0`` to 0.1 % and ``T_M`` is the kinetic
temperature. :func:`msis_state` gives the kinetic temperature and ``M`` too.

The blend
---------
Per sample, the forecast column's top height ``z_t`` (:meth:`GridForecastField.top_height_m`)
splits the trajectory. At and below it, the forecast's own sample is returned, unchanged
(bit for bit: the same call). Above it, with ``s = z - z_t`` and ``X`` each of ``T_M``
and ``rho``, the log-ratio of forecast to model at the top is carried up and decays::

    ln X(z) = ln X_msis(z) + c(s),   c(s) = (c_0 + (c_1 + c_0 / H) s) exp(-s / H),
    c_0 = ln(X_f(z_t) / X_msis(z_t)),   c_1 = d ln X_f/dz (z_t) - d ln X_msis/dz (z_t).

``c(0) = c_0`` and ``c'(0) = c_1``: value *and* vertical derivative match the forecast
at its top (C1), and far above the result is NRLMSIS. The pressure is
``p = rho R_air T_M`` (so at the top ``p = p_f``). The wind goes from the forecast's top
wind to the climatological mean (zero, below) the same way,
``u(s) = (u_t + (u_t' + u_t / H_w) s) exp(-s / H_w)``. Derivatives are analytic in ``c``
and central differences (100 m) of NRLMSIS.

Wind climatology
----------------
HWM14 (Drob et al. 2015, Earth and Space Science 2, 301-319) is the reference empirical
wind model, but its PyPI package (``pyhwm2014``) needs a Fortran compiler and does not
build here. The climatology is therefore a zero mean wind with a height-dependent RMS
per horizontal component, :func:`climatological_wind_sigma`, set from published
magnitudes: the CIRA-86 monthly zonal-mean winds (Fleming et al. 1990, Adv. Space Res.
10(12), 11-59) reach 50-80 m/s in the solstice mesospheric jets near 60-70 km and change
sign with season, so a zero-mean climatology has an RMS of ~40-50 m/s there; above
80 km the diurnal and semidiurnal tides (20-60 m/s amplitude at 90-110 km, Drob et al.
2008/2015; Portnyagin et al. 2004 for the prevailing wind) dominate; in the stratosphere
(30-50 km) RMS ~20-35 m/s. The table is an engineering bound built from those
magnitudes, not a fitted statistic; the point is an honest, large sigma where the
forecast is absent.

Uncertainty above the top
-------------------------
:meth:`UpperAtmosphereField.uncertainty` gives, per sample, the 1-sigma of the wind
(per component), of the density and of the temperature (relative). With
``w = exp(-s / H)`` the weight of the forecast's information,
``sigma^2 = w^2 sigma_f^2 + (1 - w^2) sigma_model(z)^2``: the forecast's sigma at the top,
the empirical model's far above. The model's density sigma is
:func:`msis_density_rel_sigma` (5 % at the stratopause rising to 15 % from 90 km: the
10-20 % of published NRLMSIS comparisons in the mesosphere and thermosphere, Picone et
al. 2002, JGR 107(A12), 1468; Emmert et al. 2021), its temperature sigma
:func:`msis_temperature_rel_sigma` (2 % to 5 %: 5-10 K against lidar and SABER near the
mesopause, Emmert et al. 2021).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vairdata.atmosphere.forecast_field import ForecastField, ForecastSample, _as_inputs, _reshape
from vairdata.constants import R_AIR
from vairdata.errors import InputError

FloatArray = NDArray[np.float64]

#: Molar gas constant, J/(mol K) (CODATA 2018, exact).
R_UNIVERSAL = 8.314462618
#: Avogadro constant, 1/mol (exact).
AVOGADRO = 6.02214076e23
#: Molar mass of the air ``R* / R_air`` the filter's ``R_air`` implies, kg/mol.
M_AIR0 = R_UNIVERSAL / R_AIR
#: Highest altitude the empirical model is sampled at, m (the contract's ceiling).
CEILING_M = 150_000.0
#: Central-difference step of the NRLMSIS vertical derivatives, m.
DERIVATIVE_STEP_M = 100.0

#: Climatological wind RMS per horizontal component (zero mean): altitudes m, sigma m/s.
CLIMATOLOGY_WIND_ALT_M = (0.0, 30_000.0, 50_000.0, 65_000.0, 80_000.0, 100_000.0, 150_000.0)
CLIMATOLOGY_WIND_SIGMA_M_S = (15.0, 20.0, 35.0, 45.0, 45.0, 50.0, 60.0)
#: NRLMSIS relative density error (1 sigma) against altitude: m, fraction.
MSIS_DENSITY_ALT_M = (0.0, 50_000.0, 70_000.0, 90_000.0, 150_000.0)
MSIS_DENSITY_REL_SIGMA = (0.03, 0.05, 0.10, 0.15, 0.15)
#: NRLMSIS relative temperature error (1 sigma) against altitude: m, fraction.
MSIS_TEMPERATURE_ALT_M = (0.0, 50_000.0, 80_000.0, 100_000.0, 150_000.0)
MSIS_TEMPERATURE_REL_SIGMA = (0.015, 0.02, 0.04, 0.05, 0.05)


def climatological_wind_sigma(alt_m: ArrayLike) -> FloatArray:
    """RMS of the climatological (zero-mean) wind per horizontal component, m/s (module docstring)."""
    return np.asarray(np.interp(np.asarray(alt_m, dtype=float), CLIMATOLOGY_WIND_ALT_M,
                                CLIMATOLOGY_WIND_SIGMA_M_S), dtype=float)


def msis_density_rel_sigma(alt_m: ArrayLike) -> FloatArray:
    """1-sigma relative error of the NRLMSIS density at ``alt_m`` (module docstring)."""
    return np.asarray(np.interp(np.asarray(alt_m, dtype=float), MSIS_DENSITY_ALT_M,
                                MSIS_DENSITY_REL_SIGMA), dtype=float)


def msis_temperature_rel_sigma(alt_m: ArrayLike) -> FloatArray:
    """1-sigma relative error of the NRLMSIS temperature at ``alt_m`` (module docstring)."""
    return np.asarray(np.interp(np.asarray(alt_m, dtype=float), MSIS_TEMPERATURE_ALT_M,
                                MSIS_TEMPERATURE_REL_SIGMA), dtype=float)


@dataclass(frozen=True)
class SpaceWeather:
    """Space-weather indices of NRLMSIS, given explicitly (never looked up or downloaded).

    Defaults are moderate activity: F10.7 = F10.7a = 150 sfu, Ap = 4.
    """

    f107: float = 150.0
    """Daily F10.7 of the previous day, sfu."""
    f107a: float = 150.0
    """81-day centred mean of F10.7, sfu."""
    ap: float = 4.0
    """Daily Ap."""

    def __post_init__(self) -> None:
        for name in ("f107", "f107a"):
            v = getattr(self, name)
            if not (np.isfinite(v) and 0.0 < v < 1000.0):
                raise InputError(f"{v!r} is not a solar flux in sfu (0-1000)", field=name)
        if not (np.isfinite(self.ap) and 0.0 <= self.ap <= 400.0):
            raise InputError(f"{self.ap!r} is not an Ap index (0-400)", field="ap")


@dataclass(frozen=True)
class MsisState:
    """NRLMSIS 2.1 at a set of points (SI)."""

    density: FloatArray
    """Total mass density, kg/m^3."""
    temperature: FloatArray
    """Kinetic temperature, K."""
    molar_mass: FloatArray
    """Mean molar mass, kg/mol."""
    number_density: FloatArray
    """Total number density, 1/m^3."""

    @property
    def molecular_temperature(self) -> FloatArray:
        """Molecular-scale temperature ``T M_0 / M``, K (module docstring)."""
        return np.asarray(self.temperature * (M_AIR0 / self.molar_mass), dtype=float)

    @property
    def pressure(self) -> FloatArray:
        """Kinetic pressure ``n k T = rho R_air T_M``, Pa."""
        return np.asarray(self.density * R_AIR * self.molecular_temperature, dtype=float)


def msis_state(
    time_utc: ArrayLike, lat_deg: ArrayLike, lon_deg: ArrayLike, alt_m: ArrayLike,
    space_weather: SpaceWeather | None = None,
) -> MsisState:
    """NRLMSIS 2.1 density, temperature and mean molar mass at each point.

    Parameters
    ----------
    time_utc
        ``numpy.datetime64`` UTC.
    lat_deg, lon_deg
        Geodetic latitude and longitude, deg.
    alt_m
        Height, m (NRLMSIS takes geodetic height; the flight log's height above mean sea
        level differs from it by the geoid undulation, tens of metres).
    space_weather
        Indices (default :class:`SpaceWeather`).
    """
    import pymsis

    sw = space_weather or SpaceWeather()
    t, lat, lon, alt, shape = _as_inputs(time_utc, lat_deg, lon_deg, alt_m)
    if np.any(np.isnat(t)) or not (np.all(np.isfinite(lat)) and np.all(np.isfinite(lon))
                                   and np.all(np.isfinite(alt))):
        raise InputError("non-finite time, position or altitude in the trajectory", field="alt")
    n = t.size
    if n == 0:
        empty = np.zeros(shape)
        return MsisState(empty, empty.copy(), empty.copy(), empty.copy())
    out = np.asarray(
        pymsis.calculate(
            t.astype("datetime64[ns]"), lon, lat, alt / 1000.0,
            np.full(n, sw.f107), np.full(n, sw.f107a), np.full((n, 7), sw.ap), version=2.1,
        ),
        dtype=float,
    ).reshape(n, 11)
    rho = out[:, 0]
    number = np.nansum(out[:, 1:10], axis=1)
    molar = rho / number * AVOGADRO
    return MsisState(
        density=rho.reshape(shape), temperature=out[:, 10].reshape(shape),
        molar_mass=molar.reshape(shape), number_density=number.reshape(shape),
    )


@dataclass(frozen=True)
class AtmosphereUncertainty:
    """1-sigma uncertainty of a blended atmosphere at each sample."""

    wind_sigma: FloatArray
    """RMS wind error per horizontal component, m/s."""
    density_rel_sigma: FloatArray
    """Relative density error."""
    temperature_rel_sigma: FloatArray
    """Relative temperature error."""
    above_top: NDArray[np.bool_]
    """True where the sample is above the forecast's top (the empirical model blends in)."""


def _decay(c0: FloatArray, c1: FloatArray, s: FloatArray, h: float) -> tuple[FloatArray, FloatArray]:
    """``c(s) = (c0 + (c1 + c0/h) s) e^{-s/h}`` and ``c'(s)`` (module docstring)."""
    e = np.exp(-s / h)
    k = c1 + c0 / h
    return (c0 + k * s) * e, (c1 - k * s / h) * e


class UpperAtmosphereField(ForecastField):
    """A forecast continued above its top by NRLMSIS 2.1 and a wind climatology.

    Parameters
    ----------
    base
        The forecast (a :class:`~vairdata.atmosphere.forecast_field.GridForecastField`, the
        standard atmosphere, or anything with ``sample`` and ``top_height_m``); ``None``:
        the empirical model alone, everywhere.
    space_weather
        NRLMSIS indices (default moderate activity, :class:`SpaceWeather`).
    blend_scale_m
        ``H``, height scale over which the forecast's temperature and density offset
        from NRLMSIS decays above its top, m.
    wind_blend_scale_m
        ``H_w``, the same for the wind, m.
    forecast_density_rel_sigma, forecast_temperature_rel_sigma
        The forecast's own relative errors near its top (used by :meth:`uncertainty`).
    """

    def __init__(
        self,
        base: ForecastField | None,
        space_weather: SpaceWeather | None = None,
        *,
        blend_scale_m: float = 10_000.0,
        wind_blend_scale_m: float = 10_000.0,
        forecast_density_rel_sigma: float = 0.02,
        forecast_temperature_rel_sigma: float = 0.01,
    ) -> None:
        for name, v in (("blend_scale_m", blend_scale_m), ("wind_blend_scale_m", wind_blend_scale_m)):
            if not (np.isfinite(v) and v > 0):
                raise InputError(f"{v!r} must be a positive height, m", field=name)
        self.base = base
        self.space_weather = space_weather or SpaceWeather()
        self.blend_scale_m = float(blend_scale_m)
        self.wind_blend_scale_m = float(wind_blend_scale_m)
        self.forecast_density_rel_sigma = float(forecast_density_rel_sigma)
        self.forecast_temperature_rel_sigma = float(forecast_temperature_rel_sigma)
        self.source = None if base is None else base.source
        self.kind = "msis" if base is None else f"{base.kind}+msis"

    # -- interface ---------------------------------------------------------------------
    @property
    def wind_error_model(self) -> Any:
        return None if self.base is None else self.base.wind_error_model

    def info(self) -> dict[str, Any]:
        sw = self.space_weather
        upper = {
            "model": "NRLMSIS 2.1 (pymsis), zero-mean wind climatology",
            "f107": sw.f107, "f107a": sw.f107a, "ap": sw.ap,
            "blend_scale_m": self.blend_scale_m, "wind_blend_scale_m": self.wind_blend_scale_m,
        }
        out: dict[str, Any] = {"source": None, "format": "msis"}
        if self.base is not None:
            out = dict(self.base.info())
        out["upper_atmosphere"] = upper
        return out

    def top_height_m(self, time_utc: ArrayLike, lat_deg: ArrayLike, lon_deg: ArrayLike) -> FloatArray:
        """Height of the forecast's top at each sample, m (``-inf`` without a forecast)."""
        t, lat, lon, _alt, shape = _as_inputs(time_utc, lat_deg, lon_deg, 0.0)
        if self.base is None:
            return np.full(shape, -np.inf)
        top = getattr(self.base, "top_height_m", None)
        if top is None:
            raise InputError(f"a {self.base.kind!r} forecast does not tell its top height", self.source)
        return np.asarray(top(t, lat, lon), dtype=float).reshape(shape)

    def sample(
        self, time_utc: ArrayLike, lat_deg: ArrayLike, lon_deg: ArrayLike, alt_m: ArrayLike
    ) -> ForecastSample:
        t, lat, lon, alt, shape = _as_inputs(time_utc, lat_deg, lon_deg, alt_m)
        if not np.all(np.isfinite(alt)):
            raise InputError("non-finite altitude in the trajectory", field="alt")
        if alt.size and alt.max() > CEILING_M:
            raise InputError(
                f"altitude {alt.max():.0f} m is above the upper atmosphere's {CEILING_M:.0f} m", field="alt"
            )
        z_top = self.top_height_m(t, lat, lon).ravel()
        above = alt > z_top
        if self.base is not None and not np.any(above):
            return _reshape(self.base.sample(t, lat, lon, alt), shape)
        fields = ("wind_n", "wind_e", "temperature", "pressure",
                  "dwind_n_dalt", "dwind_e_dalt", "dtemperature_dalt", "dpressure_dalt")
        out = {k: np.empty(alt.size) for k in fields}
        below = ~above
        if np.any(below):
            assert self.base is not None
            b = self.base.sample(t[below], lat[below], lon[below], alt[below]).as_dict()
            for k in fields:
                out[k][below] = np.asarray(b[k], dtype=float).ravel()
        idx = np.flatnonzero(above)
        if idx.size:
            blended = self._above(t[idx], lat[idx], lon[idx], alt[idx], z_top[idx])
            for k in fields:
                out[k][idx] = blended[k]
        return _reshape(ForecastSample(**out), shape)

    def _msis_log(self, t: Any, lat: FloatArray, lon: FloatArray, z: FloatArray) -> dict[str, FloatArray]:
        """ln T_M, ln rho and their height derivatives from NRLMSIS at heights ``z``."""
        h = DERIVATIVE_STEP_M
        n = z.size
        st = msis_state(np.tile(t, 3), np.tile(lat, 3), np.tile(lon, 3), np.concatenate([z, z - h, z + h]),
                        self.space_weather)
        ln_t = np.log(st.molecular_temperature)
        ln_r = np.log(st.density)
        return {
            "ln_t": ln_t[:n], "ln_rho": ln_r[:n],
            "dln_t": (ln_t[2 * n:] - ln_t[n:2 * n]) / (2 * h),
            "dln_rho": (ln_r[2 * n:] - ln_r[n:2 * n]) / (2 * h),
        }

    def _above(self, t: Any, lat: FloatArray, lon: FloatArray, alt: FloatArray,
               z_top: FloatArray) -> dict[str, FloatArray]:
        m = self._msis_log(t, lat, lon, alt)
        if self.base is None:
            zero = np.zeros(alt.size)
            c_t = dc_t = c_r = dc_r = zero
            u_n = u_e = du_n = du_e = zero
        else:
            f = self.base.sample(t, lat, lon, z_top)
            mt = self._msis_log(t, lat, lon, z_top)
            t_f = np.asarray(f.temperature, dtype=float).ravel()
            p_f = np.asarray(f.pressure, dtype=float).ravel()
            dlnt_f = np.asarray(f.dtemperature_dalt, dtype=float).ravel() / t_f
            dlnp_f = np.asarray(f.dpressure_dalt, dtype=float).ravel() / p_f
            ln_rho_f = np.log(p_f / (R_AIR * t_f))
            s = alt - z_top
            h = self.blend_scale_m
            c_t, dc_t = _decay(np.log(t_f) - mt["ln_t"], dlnt_f - mt["dln_t"], s, h)
            c_r, dc_r = _decay(ln_rho_f - mt["ln_rho"], (dlnp_f - dlnt_f) - mt["dln_rho"], s, h)
            hw = self.wind_blend_scale_m
            u_n, du_n = _decay(np.asarray(f.wind_n, dtype=float).ravel(),
                               np.asarray(f.dwind_n_dalt, dtype=float).ravel(), s, hw)
            u_e, du_e = _decay(np.asarray(f.wind_e, dtype=float).ravel(),
                               np.asarray(f.dwind_e_dalt, dtype=float).ravel(), s, hw)
        temp = np.exp(m["ln_t"] + c_t)
        rho = np.exp(m["ln_rho"] + c_r)
        dlnt = m["dln_t"] + dc_t
        dlnr = m["dln_rho"] + dc_r
        p = rho * R_AIR * temp
        return {
            "wind_n": u_n, "wind_e": u_e, "temperature": temp, "pressure": p,
            "dwind_n_dalt": du_n, "dwind_e_dalt": du_e, "dtemperature_dalt": temp * dlnt,
            "dpressure_dalt": p * (dlnr + dlnt),
        }

    @property
    def forecast_wind_sigma(self) -> float:
        """The wind-error RMS per component within the forecast, m/s: its wind-error model's
        (the no-forecast 10 m/s without one); :meth:`uncertainty` grows from it above the top."""
        from vairdata.atmosphere.forecast_field import NO_FORECAST_WIND_SIGMA_M_S

        model = self.wind_error_model
        if model is None:
            return float(NO_FORECAST_WIND_SIGMA_M_S)
        return float(np.hypot(model.sigma_east, model.sigma_north) / np.sqrt(2.0))

    def uncertainty(
        self, time_utc: ArrayLike, lat_deg: ArrayLike, lon_deg: ArrayLike, alt_m: ArrayLike
    ) -> AtmosphereUncertainty:
        """1-sigma wind, density and temperature errors at each sample (module docstring).

        At and below the forecast's top: the forecast's wind-error model RMS (or the
        no-forecast 10 m/s when it has none) and ``forecast_*_rel_sigma``; above, growing
        with ``1 - exp(-2 s / H)`` to the empirical model's sigma.
        """
        t, lat, lon, alt, shape = _as_inputs(time_utc, lat_deg, lon_deg, alt_m)
        z_top = self.top_height_m(t, lat, lon).ravel()
        above = alt > z_top
        s = np.where(above, alt - z_top, 0.0)
        sig_w_f = self.forecast_wind_sigma
        w_t = np.exp(-s / self.blend_scale_m) if self.base is not None else np.zeros(alt.size)
        w_w = np.exp(-s / self.wind_blend_scale_m) if self.base is not None else np.zeros(alt.size)

        def grow(w: FloatArray, sig_f: float, sig_m: FloatArray) -> FloatArray:
            return np.asarray(np.sqrt(w**2 * sig_f**2 + (1.0 - w**2) * sig_m**2), dtype=float)

        return AtmosphereUncertainty(
            wind_sigma=grow(w_w, sig_w_f, climatological_wind_sigma(alt)).reshape(shape),
            density_rel_sigma=grow(
                w_t, self.forecast_density_rel_sigma, msis_density_rel_sigma(alt)
            ).reshape(shape),
            temperature_rel_sigma=grow(
                w_t, self.forecast_temperature_rel_sigma, msis_temperature_rel_sigma(alt)
            ).reshape(shape),
            above_top=above.reshape(shape),
        )
