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
from typing import Any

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
    "gh": (
        ("geopotential_height", 1.0, 0.0),
        ("gh", 1.0, 0.0),
        ("gph", 1.0, 0.0),
        ("hght", 1.0, 0.0),
        ("geopotential height_m", 1.0, 0.0),  # UWyo CSV
    ),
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
        ("wind speed_m/s", 1.0, 0.0),  # UWyo CSV
    ),
    "direction": (
        ("wind_direction", 1.0, 0.0),
        ("direction", 1.0, 0.0),
        ("wd", 1.0, 0.0),
        ("drct", 1.0, 0.0),
        ("wind direction_degree", 1.0, 0.0),  # UWyo CSV
    ),
}


def _column(table: pd.DataFrame, canonical: str, path: Path) -> np.ndarray | None:
    """The column as SI floats (NaN where blank); text that is not a number is an error."""
    lower = {str(c).strip().lower(): c for c in table.columns}
    for name, factor, offset in SOUNDING_COLUMNS[canonical]:
        if name in lower:
            raw = table[lower[name]]
            values = pd.to_numeric(raw, errors="coerce").to_numpy(dtype=float)
            blank = raw.isna().to_numpy() | raw.astype(str).str.strip().isin(["", "nan", "NaN"]).to_numpy()
            bad = ~np.isfinite(values) & ~blank
            if np.any(bad):
                row = int(np.flatnonzero(bad)[0])
                raise InputError(f"non-numeric value in data row {row + 1}", path, str(lower[name]))
            return values * factor + offset
    return None


def _has(table: pd.DataFrame) -> str:
    """The table's columns, for error messages."""
    return "columns " + ", ".join(str(c) for c in table.columns)


def _metadata(path: Path) -> dict[str, Any]:
    """Site and time from ``# latitude: ..`` comments or a UWyo listing's station lines."""
    meta: dict[str, Any] = {}
    with open(path, encoding="utf-8", errors="replace") as handle:
        for line in handle:
            m = re.match(r"\s*#\s*(latitude|longitude|lat|lon)\s*[:=]\s*([-+0-9.eE]+)", line)
            if m:
                key = {"lat": "latitude", "lon": "longitude"}.get(m.group(1), m.group(1))
                meta[key] = float(m.group(2))
                continue
            m = re.match(r"\s*Station (latitude|longitude):\s*([-+0-9.]+)", line)
            if m:
                meta[m.group(1)] = float(m.group(2))
                continue
            m = re.match(r"\s*Observation time:\s*(\d{2})(\d{2})(\d{2})/(\d{2})(\d{2})", line)
            if m:
                yy, mo, dd, hh, mi = (int(x) for x in m.groups())
                year = 1900 + yy if yy >= 70 else 2000 + yy
                meta["time"] = f"{year:04d}-{mo:02d}-{dd:02d}T{hh:02d}:{mi:02d}"
    return meta


def _read_igra2(path: Path) -> tuple[pd.DataFrame, dict[str, Any]] | None:
    """The first sounding of an IGRA2 data file (a ``#`` header record, fixed-width levels), or None.

    Columns (IGRA2 format description): PRESS 10-15 (Pa), GPH 17-21 (gpm), TEMP 23-27
    (0.1 degC), WDIR 41-45 (deg), WSPD 47-51 (0.1 m/s); -9999 (missing) and -8888
    (removed by quality control) are blanks. The header gives the station's latitude
    and longitude (1e-4 deg) and the nominal time.
    """
    with open(path, encoding="utf-8", errors="replace") as handle:
        lines = handle.read().splitlines()
    if not lines or not re.match(r"^#[A-Z0-9]{11} \d{4} \d{2} \d{2} \d{2}", lines[0]):
        return None
    head = lines[0]
    meta: dict[str, Any] = {
        "latitude": int(head[55:62]) / 1e4,
        "longitude": int(head[63:71]) / 1e4,
        "time": f"{head[13:17]}-{head[18:20]}-{head[21:23]}T{head[24:26].replace('99', '00')}:00",
        "station": head[1:12],
    }
    rows = []
    for line in lines[1:]:
        if line.startswith("#"):
            msg = f"{path}: IGRA2 file with several soundings; the first ({meta['time']}) is read"
            log.warning(msg)
            warnings.warn(msg, UserWarning, stacklevel=3)
            break

        def num(a: int, b: int, scale: float, line: str = line) -> float:
            text = line[a:b].strip()
            if not text or text in ("-9999", "-8888"):
                return float("nan")
            return float(text) * scale

        rows.append(
            {
                "pressure": num(9, 15, 1.0),
                "gh": num(16, 21, 1.0),
                "temperature_c": num(22, 27, 0.1),
                "wind_direction": num(40, 45, 1.0),
                "wind_speed": num(46, 51, 0.1),
            }
        )
    return pd.DataFrame(rows), meta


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
            return table  # levels missing a value are dropped (with a warning) by read_sounding
    return None


def read_sounding(path: str | PathLike[str]) -> xr.Dataset:
    """Read a sounding table into a canonical grid (1 time, K levels, 1 latitude, 1 longitude).

    Raises
    ------
    InputError
        Not a table, a column missing, non-numeric values, non-monotonic levels.
    """
    p = Path(path)
    meta: dict[str, Any] = {}
    try:
        table = _read_uwyo(p)
        if table is None:
            igra = _read_igra2(p)
            if igra is not None:
                table, meta = igra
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
    meta = {**_metadata(p), **meta}
    lower = {str(c).strip().lower(): c for c in table.columns}
    for key in ("latitude", "longitude"):  # UWyo CSV: the station in every row
        if key not in meta and key in lower:
            column = pd.to_numeric(table[lower[key]], errors="coerce").dropna()
            if column.size:
                meta[key] = float(column.iloc[0])
    if "time" not in meta and "time" in lower and table[lower["time"]].notna().any():
        meta["time"] = str(table[lower["time"]].dropna().iloc[0])
    lat = meta.get("latitude", 45.0)
    lon = meta.get("longitude", 0.0)
    t = _column(table, "t", p)
    if t is None:
        raise InputError(
            f"temperature column missing (temperature [K] or temperature_c); the table has {_has(table)}",
            p,
            "temperature",
        )
    u, v = _column(table, "u", p), _column(table, "v", p)
    if u is None or v is None:
        speed, direction = _column(table, "speed", p), _column(table, "direction", p)
        if speed is None or direction is None:
            raise InputError(
                f"wind columns missing (u, v or wind_speed, wind_direction); the table has {_has(table)}",
                p,
                "wind",
            )
        rad = np.deg2rad(direction)
        u, v = -speed * np.sin(rad), -speed * np.cos(rad)  # direction is where the wind comes from
    # levels missing a value (below ground, above the balloon's wind-finding, a blank top
    # wind) are dropped, with a warning
    columns = (_column(table, name, p) for name in ("height", "gh", "pressure"))
    vertical = [a for a in columns if a is not None]
    ok = np.isfinite(t) & np.isfinite(u) & np.isfinite(v)
    for a in vertical:
        ok &= np.isfinite(a)
    if not np.all(ok):
        dropped = ", ".join(str(int(i) + 1) for i in np.flatnonzero(~ok)[:8])
        msg = f"{p}: {int((~ok).sum())} level(s) with a missing value dropped (data rows {dropped})"
        log.warning(msg)
        warnings.warn(msg, UserWarning, stacklevel=2)
        if ok.sum() < 2:
            raise InputError("fewer than 2 complete levels (temperature, wind and height or pressure)", p)
    table = table.loc[ok].reset_index(drop=True)
    t, u, v = t[ok], u[ok], v[ok]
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
        raise InputError(
            f"no vertical coordinate (height, geopotential_height or pressure); the table has {_has(table)}",
            p,
            "height",
        )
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
        **({"observation_time": str(meta["time"])} if "time" in meta else {}),
        "site_latitude": float(lat),
        "site_longitude": float(lon),
        "source": str(p),
        "variables": ", ".join(str(c) for c in table.columns),
        "description": "sounding: uniform in latitude, longitude and time",
    }
    return grid
