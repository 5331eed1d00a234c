"""Sounding tables (radiosonde or any vertical profile) as a forecast.

A text table, comma, semicolon, tab or whitespace separated, one row per level, with
a header row naming the columns (case-insensitive; SI unless the name says otherwise):

=====================  =============================================================
vertical coordinate    ``height`` / ``alt`` (m, geometric above MSL), or
                       ``geopotential_height`` / ``gh`` (gpm), and/or
                       ``pressure`` / ``p`` (Pa) or ``pressure_hpa`` / ``pres`` (hPa)
temperature            ``temperature`` / ``t`` (K) or ``temperature_c`` / ``temp`` (degC)
wind                   ``u`` / ``wind_e`` and ``v`` / ``wind_n`` (m/s, towards), or
                       ``wind_speed`` / ``speed`` (m/s; ``wind_speed_kt`` / ``sknt`` in
                       knots) and ``wind_direction`` / ``direction`` / ``drct`` (deg,
                       the direction the wind blows *from*, clockwise from north)
=====================  =============================================================

The University of Wyoming text listing (``PRES HGHT TEMP DWPT ... DRCT SKNT`` between
dashed lines; ``HGHT`` is geopotential height) is read as well. Lines starting with
``#`` are comments; ``# latitude: 41.8`` and ``# longitude: 12.3``
give the launch site (used to convert heights to geopotential; default 45 deg N).

With both height and pressure the table is used as is. With height only, pressure is
integrated hydrostatically from the standard atmosphere's pressure at the lowest
height; with pressure only, heights are integrated from the standard atmosphere's
height of the highest pressure (a warning says so). The sounding is uniform in
latitude, longitude and time.
"""

from __future__ import annotations

import io
import logging
import re
import warnings
from os import PathLike
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

from vairdata.atmosphere.forecast_field import _log_mean, height_to_geopotential
from vairdata.constants import G0, KT_TO_MS, R_AIR
from vairdata.errors import InputError

log = logging.getLogger(__name__)

#: canonical column -> (accepted names, factor, offset) converting to SI.
SOUNDING_COLUMNS: dict[str, tuple[tuple[str, float, float], ...]] = {
    "height": (
        ("height", 1.0, 0.0),
        ("alt", 1.0, 0.0),
        ("altitude", 1.0, 0.0),
        ("height_m", 1.0, 0.0),
    ),
    "gh": (("geopotential_height", 1.0, 0.0), ("gh", 1.0, 0.0), ("gph", 1.0, 0.0), ("hght", 1.0, 0.0)),
    "pressure": (
        ("pressure", 1.0, 0.0),
        ("p", 1.0, 0.0),
        ("pressure_pa", 1.0, 0.0),
        ("pressure_hpa", 100.0, 0.0),
        ("pres", 100.0, 0.0),
        ("p_hpa", 100.0, 0.0),
    ),
    "t": (
        ("temperature", 1.0, 0.0),
        ("t", 1.0, 0.0),
        ("temperature_k", 1.0, 0.0),
        ("temperature_c", 1.0, 273.15),
        ("temp", 1.0, 273.15),
        ("t_c", 1.0, 273.15),
    ),
    "u": (("u", 1.0, 0.0), ("wind_e", 1.0, 0.0), ("wind_east", 1.0, 0.0)),
    "v": (("v", 1.0, 0.0), ("wind_n", 1.0, 0.0), ("wind_north", 1.0, 0.0)),
    "speed": (
        ("wind_speed", 1.0, 0.0),
        ("speed", 1.0, 0.0),
        ("ws", 1.0, 0.0),
        ("wind_speed_kt", KT_TO_MS, 0.0),
        ("sknt", KT_TO_MS, 0.0),
    ),
    "direction": (
        ("wind_direction", 1.0, 0.0),
        ("direction", 1.0, 0.0),
        ("wd", 1.0, 0.0),
        ("drct", 1.0, 0.0),
    ),
}


def _column(table: pd.DataFrame, canonical: str, path: Path) -> np.ndarray | None:
    lower = {str(c).strip().lower(): c for c in table.columns}
    for name, factor, offset in SOUNDING_COLUMNS[canonical]:
        if name in lower:
            values = pd.to_numeric(table[lower[name]], errors="coerce").to_numpy(dtype=float)
            if not np.all(np.isfinite(values)):
                row = int(np.flatnonzero(~np.isfinite(values))[0])
                raise InputError(
                    f"non-numeric or missing value in data row {row + 1}", path, str(lower[name])
                )
            return values * factor + offset
    return None


def _metadata(path: Path) -> dict[str, float]:
    meta: dict[str, float] = {}
    with open(path, encoding="utf-8", errors="replace") as handle:
        for line in handle:
            m = re.match(r"\s*#\s*(latitude|longitude|lat|lon)\s*[:=]\s*([-+0-9.eE]+)", line)
            if m:
                key = {"lat": "latitude", "lon": "longitude"}.get(m.group(1), m.group(1))
                meta[key] = float(m.group(2))
    return meta


def _read_uwyo(path: Path) -> pd.DataFrame | None:
    """The University of Wyoming text listing (``PRES HGHT TEMP ... DRCT SKNT``), or None.

    Fixed-width columns of 7 characters between dashed lines, a units line under the
    header; levels missing temperature or wind (below ground, above the balloon's
    wind-finding) are dropped.
    """
    lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    for i, line in enumerate(lines[:-2]):
        names = line.split()
        if "PRES" in names and "HGHT" in names and "hPa" in lines[i + 1]:
            start = i + 2
            while start < len(lines) and set(lines[start].strip()) <= {"-"} and lines[start].strip():
                start += 1
            data = []
            for row in lines[start:]:
                if not row.strip() or not re.match(r"^\s*[-+0-9.]", row):
                    break
                data.append(row)
            widths = [7] * len(names)
            table = pd.read_fwf(io.StringIO("\n".join(data)), widths=widths, names=names, header=None)
            needed = [c for c in ("PRES", "HGHT", "TEMP", "DRCT", "SKNT") if c in table.columns]
            kept = table.dropna(subset=needed)
            if kept.shape[0] < table.shape[0]:
                log.info("%s: %d levels without %s dropped", path, table.shape[0] - kept.shape[0], needed)
            return kept.reset_index(drop=True)
    return None


def read_sounding(path: str | PathLike[str]) -> xr.Dataset:
    """Read a sounding table into a canonical grid (1 time, K levels, 1 latitude, 1 longitude).

    Raises
    ------
    InputError
        Not a table, a column missing, non-numeric values, non-monotonic levels.
    """
    p = Path(path)
    try:
        table = _read_uwyo(p)
        if table is None:
            table = pd.read_csv(p, sep=None, engine="python", comment="#", skipinitialspace=True)
    except InputError:
        raise
    except Exception as exc:
        raise InputError(
            f"not a readable sounding table ({type(exc).__name__}: {' '.join(str(exc).split())})", p
        ) from None
    if table.shape[0] < 2 or table.shape[1] < 3:
        raise InputError(
            f"not a sounding table: {table.shape[0]} rows x {table.shape[1]} columns "
            "(expected a header and at least 2 levels)",
            p,
        )
    meta = _metadata(p)
    lat = meta.get("latitude", 45.0)
    lon = meta.get("longitude", 0.0)
    t = _column(table, "t", p)
    if t is None:
        raise InputError("temperature column missing (temperature [K] or temperature_c)", p, "temperature")
    u, v = _column(table, "u", p), _column(table, "v", p)
    if u is None or v is None:
        speed, direction = _column(table, "speed", p), _column(table, "direction", p)
        if speed is None or direction is None:
            raise InputError("wind columns missing (u, v or wind_speed, wind_direction)", p, "wind")
        rad = np.deg2rad(direction)
        u, v = -speed * np.sin(rad), -speed * np.cos(rad)  # direction is where the wind comes from
    height = _column(table, "height", p)
    gh = _column(table, "gh", p)
    pressure = _column(table, "pressure", p)
    if height is not None:
        phi = height_to_geopotential(height, lat)
    elif gh is not None:
        phi = gh * G0
    else:
        phi = None
    if np.any(t <= 0):
        raise InputError("temperature must be positive", p, "temperature")
    if phi is None and pressure is None:
        raise InputError("no vertical coordinate (height, geopotential_height or pressure)", p, "height")
    if phi is not None:
        order = np.argsort(phi)
        if np.any(np.diff(phi[order]) <= 0):
            raise InputError("repeated heights", p, "height")
    else:
        assert pressure is not None
        order = np.argsort(-pressure)
    t, u, v = t[order], u[order], v[order]
    phi = None if phi is None else phi[order]
    pressure = None if pressure is None else pressure[order]
    if pressure is not None and np.any(np.diff(pressure) >= 0):
        raise InputError("pressure does not decrease strictly with height", p, "pressure")
    if pressure is not None and np.any(pressure <= 0):
        raise InputError("pressure must be positive", p, "pressure")
    if pressure is None:
        from vairdata.atmosphere.standard import standard_atmosphere

        assert phi is not None
        msg = f"{p}: sounding without pressure; integrated hydrostatically from the standard atmosphere"
        log.warning(msg)
        warnings.warn(msg, UserWarning, stacklevel=2)
        z0 = height[order][0] if height is not None else phi[0] / G0
        p0 = float(standard_atmosphere(z0).pressure)
        lnp = np.log(p0) + np.concatenate(
            [[0.0], np.cumsum(-np.diff(phi) / (R_AIR * _log_mean(t[:-1], t[1:])))]
        )
        pressure = np.exp(lnp)
    elif phi is None:
        from vairdata.atmosphere.standard import pressure_altitude

        msg = f"{p}: sounding without heights; integrated hydrostatically from the standard atmosphere"
        log.warning(msg)
        warnings.warn(msg, UserWarning, stacklevel=2)
        phi0 = G0 * float(pressure_altitude(pressure[0]))
        phi = phi0 + np.concatenate(
            [[0.0], np.cumsum(R_AIR * _log_mean(t[:-1], t[1:]) * np.log(pressure[:-1] / pressure[1:]))]
        )
    dims = ("valid_time", "pressure_level", "latitude", "longitude")

    def col(a: np.ndarray) -> np.ndarray:
        return a[None, :, None, None]

    grid = xr.Dataset(
        {"u": (dims, col(u)), "v": (dims, col(v)), "t": (dims, col(t)), "z": (dims, col(phi))},
        coords={
            "valid_time": np.array(["1970-01-01T00:00:00"], dtype="datetime64[ns]"),
            "pressure_level": ("pressure_level", pressure / 100.0, {"units": "hPa"}),
            "latitude": [lat],
            "longitude": [lon],
        },
    )
    grid.attrs = {
        "source": str(p),
        "variables": ", ".join(str(c) for c in table.columns),
        "description": "sounding: uniform in latitude, longitude and time",
    }
    return grid
