"""Fit the forecast wind-error model (Eq. 1) to forecast/analysis pairs (paper Sec. III.A).

The low-frequency error of the forecast's horizontal wind, ``delta = W_true - W_forecast``
(east and north), is modelled as independent of latitude and longitude with the
altitude autocorrelation of a first-order Gauss-Markov process (Eq. 1)

    R(xi) = sigma^2 exp(-|xi| / H).

The paper characterised it "comparing the ECMWF forecast data with historical analysis
data" [15]. Here each pair (a forecast file and the analysis - or a sounding - valid at
the same time) gives error profiles ``delta(z)`` on a regular altitude grid, one per
common valid time and sampled column; the experimental autocorrelation at separation
``xi_k = k dz`` is

    R_hat(xi_k) = mean over profiles and altitudes z of delta(z) delta(z + xi_k)

(about zero, as the model is zero-mean; pairs with a missing sample are left out), and
``sigma^2`` and ``H`` are fitted to it by nonlinear least squares over
``0 <= xi <= max_separation`` for east and north separately.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vairdata.errors import InputError

FloatArray = NDArray[np.float64]
COMPONENTS = ("east", "north")


def experimental_autocorrelation(errors: ArrayLike, max_lag: int) -> tuple[FloatArray, NDArray[np.int64]]:
    """``R_hat`` at lags ``0..max_lag`` (in grid steps) of profiles on a regular grid.

    Parameters
    ----------
    errors
        ``(n_profiles, n_alt)`` error profiles; NaN marks a missing sample.
    max_lag
        Largest lag, in altitude steps.

    Returns
    -------
    r, count
        The autocorrelation (about zero) and the number of products averaged, per lag.
    """
    e = np.asarray(errors, dtype=float)
    if e.ndim == 1:
        e = e[None, :]
    n_alt = e.shape[1]
    max_lag = int(min(max_lag, n_alt - 1))
    r = np.full(max_lag + 1, np.nan)
    count = np.zeros(max_lag + 1, dtype=np.int64)
    for k in range(max_lag + 1):
        prod = e[:, : n_alt - k] * e[:, k:]
        ok = np.isfinite(prod)
        count[k] = int(np.sum(ok))
        if count[k]:
            r[k] = float(np.sum(prod[ok]) / count[k])
    return r, count


def fit_exponential(
    separation_m: ArrayLike, r: ArrayLike, weights: ArrayLike | None = None
) -> tuple[float, float]:
    """Least-squares ``sigma, H`` of ``R(xi) = sigma^2 exp(-xi / H)`` (Eq. 1).

    The start is the log-linear fit of the positive values before ``R`` first falls
    below ``R(0) / e``.
    """
    from scipy.optimize import curve_fit

    xi = np.asarray(separation_m, dtype=float)
    y = np.asarray(r, dtype=float)
    ok = np.isfinite(y)
    xi, y = xi[ok], y[ok]
    w = None if weights is None else np.asarray(weights, dtype=float)[ok]
    if xi.size < 3 or not y[0] > 0:
        raise InputError(
            "too few usable separations to fit (need >= 3 with R(0) > 0)", field="autocorrelation"
        )
    below = np.nonzero(y < y[0] / math.e)[0]
    end = int(below[0]) if below.size else y.size
    head = slice(0, max(end, 2))
    pos = y[head] > 0
    slope = np.polyfit(xi[head][pos], np.log(y[head][pos]), 1)[0] if np.sum(pos) >= 2 else -1.0 / xi[-1]
    h0 = -1.0 / slope if slope < 0 else float(xi[-1])

    def model(x: FloatArray, var: float, scale: float) -> FloatArray:
        return np.asarray(var * np.exp(-x / scale), dtype=float)

    sigma_y = None if w is None else 1.0 / np.sqrt(np.maximum(w, 1e-300))
    try:
        popt, _ = curve_fit(
            model,
            xi,
            y,
            p0=(float(y[0]), h0),
            sigma=sigma_y,
            bounds=([0.0, 1e-3], [np.inf, np.inf]),
            maxfev=10000,
        )
    except RuntimeError as exc:  # pragma: no cover - no convergence
        raise InputError(f"the exponential fit did not converge ({exc})", field="autocorrelation") from None
    return float(math.sqrt(popt[0])), float(popt[1])


@dataclass(frozen=True)
class WindErrorFit:
    """Result of a forecast-error fit.

    Attributes
    ----------
    sigma_east, sigma_north
        RMS intensities ``sigma_delta_e``, ``sigma_delta_n``, m/s (Eq. 1).
    scale_east_m, scale_north_m
        Autocorrelation lengths ``H_delta_e``, ``H_delta_n``, m.
    separation_m
        Separations of the experimental autocorrelation, m.
    r_east, r_north
        Experimental autocorrelations, m^2/s^2.
    profiles
        Number of error profiles used.
    bias_east, bias_north
        Mean error, m/s (the model assumes zero).
    sources
        Description of the data (pairs of files).
    """

    sigma_east: float
    sigma_north: float
    scale_east_m: float
    scale_north_m: float
    separation_m: FloatArray
    r_east: FloatArray
    r_north: FloatArray
    profiles: int
    bias_east: float = 0.0
    bias_north: float = 0.0
    sources: list[list[str]] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able result, with ready-to-paste scenario and filter-config keys."""

        def clean(a: FloatArray) -> list[float | None]:
            return [float(x) if np.isfinite(x) else None for x in np.asarray(a, dtype=float)]

        return {
            "model": "R(xi) = sigma^2 exp(-|xi| / H) (paper Eq. 1)",
            "sigma_east_m_s": self.sigma_east,
            "sigma_north_m_s": self.sigma_north,
            "scale_east_m": self.scale_east_m,
            "scale_north_m": self.scale_north_m,
            "bias_east_m_s": self.bias_east,
            "bias_north_m_s": self.bias_north,
            "profiles": self.profiles,
            "pairs": self.sources,
            "separation_m": clean(self.separation_m),
            "autocorrelation_east_m2_s2": clean(self.r_east),
            "autocorrelation_north_m2_s2": clean(self.r_north),
            "filter_config": {
                "wind_sigma_east": self.sigma_east,
                "wind_sigma_north": self.sigma_north,
                "wind_scale_east_m": self.scale_east_m,
                "wind_scale_north_m": self.scale_north_m,
            },
            "scenario": {
                "weather.wind_error.sigma_east_m_s": self.sigma_east,
                "weather.wind_error.sigma_north_m_s": self.sigma_north,
                "weather.wind_error.scale_east_m": self.scale_east_m,
                "weather.wind_error.scale_north_m": self.scale_north_m,
            },
        }

    def model(self) -> Any:
        """The fitted :class:`~vairdata.atmosphere.forecast_error.GaussMarkovWindError`."""
        from vairdata.atmosphere.forecast_error import GaussMarkovWindError

        return GaussMarkovWindError(self.sigma_east, self.sigma_north, self.scale_east_m, self.scale_north_m)


def fit_profiles(
    delta_east: ArrayLike,
    delta_north: ArrayLike,
    alt_step_m: float,
    max_separation_m: float = 15000.0,
    sources: list[list[str]] | None = None,
) -> WindErrorFit:
    """Fit Eq. 1 to error profiles on a regular altitude grid of step ``alt_step_m``.

    Parameters
    ----------
    delta_east, delta_north
        ``(n_profiles, n_alt)`` east and north wind errors, m/s (NaN: missing).
    alt_step_m
        Altitude step of the grid, m.
    max_separation_m
        Largest separation fitted, m.
    """
    if not (alt_step_m > 0 and math.isfinite(alt_step_m)):
        raise InputError(f"must be > 0, got {alt_step_m}", field="alt_step")
    de = np.atleast_2d(np.asarray(delta_east, dtype=float))
    dn = np.atleast_2d(np.asarray(delta_north, dtype=float))
    if de.shape != dn.shape:
        raise InputError("east and north profiles differ in shape", field="profiles")
    max_lag = max(2, int(max_separation_m // alt_step_m))
    fits = []
    rs = []
    for e in (de, dn):
        r, count = experimental_autocorrelation(e, max_lag)
        xi = np.arange(r.size) * alt_step_m
        fits.append(fit_exponential(xi, r, weights=count))
        rs.append(r)
    profiles = int(np.sum(np.any(np.isfinite(de), axis=1)))
    return WindErrorFit(
        sigma_east=fits[0][0],
        scale_east_m=fits[0][1],
        sigma_north=fits[1][0],
        scale_north_m=fits[1][1],
        separation_m=np.arange(rs[0].size, dtype=np.float64) * float(alt_step_m),
        r_east=rs[0],
        r_north=rs[1],
        profiles=profiles,
        bias_east=float(np.nanmean(de)),
        bias_north=float(np.nanmean(dn)),
        sources=sources or [],
    )


def _grid_columns(fld: Any, max_columns: int) -> tuple[FloatArray, FloatArray]:
    lat = np.asarray(getattr(fld, "latitude", []), dtype=float)
    lon = np.asarray(getattr(fld, "longitude", []), dtype=float)
    if lat.size == 0 or lon.size == 0:
        return np.array([]), np.array([])
    la, lo = np.meshgrid(lat, lon, indexing="ij")
    la, lo = la.ravel(), lo.ravel()
    stride = max(1, math.ceil(la.size / max_columns))
    return la[::stride], lo[::stride]


def _valid_times(fld: Any) -> NDArray[np.datetime64] | None:
    if getattr(fld, "kind", "") == "sounding":
        return None
    vt = getattr(fld, "valid_time", None)
    return None if vt is None else np.asarray(vt).astype("datetime64[ns]")


def profiles_from_pairs(
    pairs: Sequence[tuple[str | os.PathLike[str], str | os.PathLike[str]]],
    alt_m: ArrayLike,
    lat_deg: Sequence[float] | None = None,
    lon_deg: Sequence[float] | None = None,
    max_columns: int = 100,
) -> tuple[FloatArray, FloatArray, list[list[str]]]:
    """Error profiles ``analysis - forecast`` from pairs of files.

    Parameters
    ----------
    pairs
        ``(forecast, analysis)`` paths (GRIB, ERA5 NetCDF, or sounding; see
        :func:`vairdata.io.forecast.open_forecast`).
    alt_m
        Regular altitude grid, m above MSL.
    lat_deg, lon_deg
        Columns to sample; default: the first gridded file's grid points (at most
        ``max_columns`` of them, evenly strided).

    Returns
    -------
    delta_east, delta_north, sources
        ``(n_profiles, n_alt)`` each; one profile per common valid time and column.
    """
    from vairdata.io.forecast import open_forecast

    alt = np.asarray(alt_m, dtype=float)
    east, north = [], []
    sources = []
    for fc_path, an_path in pairs:
        fc, an = open_forecast(fc_path), open_forecast(an_path)
        tf, ta = _valid_times(fc), _valid_times(an)
        if tf is not None and ta is not None:
            times = np.intersect1d(tf, ta)
            if times.size == 0:
                raise InputError(f"no valid time in common with {an_path}", fc_path, "valid_time")
        elif tf is not None:
            times = tf
        elif ta is not None:
            times = ta
        else:
            times = np.array(["2000-01-01T00:00"], dtype="datetime64[ns]")  # two soundings: any time
        if lat_deg is not None and lon_deg is not None:
            la, lo = np.asarray(lat_deg, dtype=float), np.asarray(lon_deg, dtype=float)
        else:
            la, lo = _grid_columns(fc if tf is not None else an, max_columns)
            if la.size == 0:
                la, lo = np.array([45.0]), np.array([0.0])
        for t in np.asarray(times):
            for y, x in zip(la, lo, strict=True):
                n = alt.size
                args = (np.full(n, t), np.full(n, y), np.full(n, x), alt)
                sf, sa = fc.sample(*args), an.sample(*args)
                east.append(np.asarray(sa.wind_e, dtype=float) - np.asarray(sf.wind_e, dtype=float))
                north.append(np.asarray(sa.wind_n, dtype=float) - np.asarray(sf.wind_n, dtype=float))
        sources.append([str(fc_path), str(an_path)])
    if not east:
        raise InputError("no forecast/analysis pair given", field="--pair")
    return np.asarray(east), np.asarray(north), sources


def plot_fit(result: WindErrorFit, path: str | os.PathLike[str]) -> Path:
    """Figure of the experimental autocorrelations and the fitted Eq. 1 (PNG/PDF/SVG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    xi = np.asarray(result.separation_m)
    fine = np.linspace(0.0, float(xi[-1]), 400)
    fig, ax = plt.subplots(figsize=(7.0, 4.5), constrained_layout=True)
    for comp, r, sigma, scale, color in (
        ("east", result.r_east, result.sigma_east, result.scale_east_m, "tab:blue"),
        ("north", result.r_north, result.sigma_north, result.scale_north_m, "tab:orange"),
    ):
        ax.plot(xi / 1000.0, r, "o", ms=3, color=color, label=f"{comp}: experimental")
        ax.plot(
            fine / 1000.0,
            sigma**2 * np.exp(-fine / scale),
            "-",
            color=color,
            label=f"{comp}: fit sigma = {sigma:.2f} m/s, H = {scale:.0f} m",
        )
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.set_xlabel("altitude separation xi (km)")
    ax.set_ylabel("autocorrelation R(xi) (m$^2$/s$^2$)")
    ax.set_title(f"Forecast wind error, Eq. 1: R = sigma^2 exp(-|xi|/H) ({result.profiles} profiles)")
    ax.legend(fontsize=8)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def write_fit(result: WindErrorFit, path: str | os.PathLike[str], force: bool = False) -> Path:
    """Write the fit as JSON, atomically."""
    from vairdata.io.netcdf import write_bytes_atomic

    text = json.dumps(result.to_dict(), indent=1)
    return write_bytes_atomic(text.encode("utf-8"), path, force=force)
