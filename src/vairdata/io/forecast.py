"""Forecast files: readers (GRIB1/2, ERA5 NetCDF, soundings, none), writers, grid builders.

Every reader produces the *canonical grid*, an ``xarray.Dataset`` with

* ``u``, ``v``: eastward and northward wind, m/s (the direction the air moves towards),
* ``t``: temperature, K,
* ``z``: geopotential, m^2/s^2 (``gh``, geopotential height in gpm, is converted: ``z = g0 gh``),

on dims ``(valid_time, pressure_level [hPa], latitude [deg], longitude [deg])``, and
:func:`open_forecast` turns it into a :class:`~vairdata.atmosphere.forecast_field.ForecastField`
to sample along a trajectory. Provider names are mapped to the canonical ones in one
place, :data:`VARIABLE_ALIASES` / :data:`COORDINATE_ALIASES` (ECMWF GRIB shortNames and
paramIds, ERA5 NetCDF names, CF standard names).

Formats (detected from the file's first bytes, not its name):

* GRIB2 / GRIB1 as ECMWF publishes them (``u``, ``v``, ``t``, ``z`` or ``gh`` on
  ``isobaricInhPa``; one or more steps and runs; regular lat-lon, regular and reduced
  Gaussian grids; ensembles, see ``member``), read with ecCodes one message at a time and
  cropped as decoded (``region``, ``time_window``). Spectral fields and model levels are
  refused with what to ask MARS / the CDS for instead.
* NetCDF as ERA5 comes from the CDS: current layout (``valid_time``, ``pressure_level``)
  or the older one (``time``, ``level``), packed or not.
* A sounding table (:mod:`vairdata.io.sounding`).
* ``None`` (or ``"none"``): the US 1976 standard atmosphere with zero wind and a warning.
"""

from __future__ import annotations

import logging
import os
import tempfile
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr
from numpy.typing import ArrayLike

from vairdata.atmosphere.forecast_field import (
    DEFAULT_VERTICAL_MARGIN_M,
    ForecastField,
    ForecastSample,
    GridForecastField,
    StandardAtmosphereField,
    height_to_geopotential,
    hydrostatic_geopotential,
)
from vairdata.constants import G0, R_AIR
from vairdata.errors import InputError
from vairdata.io.grib_check import GRIB_PARAM_IDS, grib_check_messages, grib_header, sniff_format

__all__ = [
    "COORDINATE_ALIASES",
    "ERA5_LEVELS_HPA",
    "IFS_OPEN_DATA_LEVELS_HPA",
    "VARIABLE_ALIASES",
    "ForecastField",
    "ForecastSample",
    "GridForecastField",
    "StandardAtmosphereField",
    "canonical_grid",
    "detect_format",
    "grid_from_profiles",
    "hydrostatic_geopotential",
    "open_forecast",
    "read_forecast_grid",
    "write_era5_netcdf",
    "write_grib",
]

log = logging.getLogger(__name__)
PathType = str | PathLike[str]

#: The 37 ERA5 pressure levels, hPa.
ERA5_LEVELS_HPA: tuple[float, ...] = (
    1000, 975, 950, 925, 900, 875, 850, 825, 800, 775, 750, 700, 650, 600, 550, 500, 450, 400,
    350, 300, 250, 225, 200, 175, 150, 125, 100, 70, 50, 30, 20, 10, 7, 5, 3, 2, 1,
)  # fmt: skip
#: The 13 pressure levels of ECMWF open data (IFS), hPa.
IFS_OPEN_DATA_LEVELS_HPA: tuple[float, ...] = (
    1000, 925, 850, 700, 600, 500, 400, 300, 250, 200, 150, 100, 50,
)  # fmt: skip

# ---------------------------------------------------------------------------------------
# The provider -> canonical name mapping (the only place names are known)
# ---------------------------------------------------------------------------------------
#: canonical variable -> names used by providers (matched case-insensitively).
#: ``gh`` (geopotential height, gpm) is converted to ``z``.
VARIABLE_ALIASES: dict[str, tuple[str, ...]] = {
    "u": ("u", "u_component_of_wind", "eastward_wind", "ugrd", "ua", "uwnd", "wind_e"),
    "v": ("v", "v_component_of_wind", "northward_wind", "vgrd", "va", "vwnd", "wind_n"),
    "t": ("t", "temperature", "air_temperature", "tmp", "ta", "air"),
    "z": ("z", "geopotential", "phi"),
    "gh": ("gh", "geopotential_height", "hgt", "zg", "gph"),
}
#: ECMWF paramId -> canonical variable: ``GRIB_PARAM_IDS`` (from :mod:`vairdata.io.grib_check`).
#: CF standard_name -> canonical variable.
STANDARD_NAMES: dict[str, str] = {
    "eastward_wind": "u",
    "northward_wind": "v",
    "air_temperature": "t",
    "geopotential": "z",
    "geopotential_height": "gh",
}
#: canonical coordinate -> names used by providers.
COORDINATE_ALIASES: dict[str, tuple[str, ...]] = {
    "valid_time": ("valid_time", "time"),
    "pressure_level": ("pressure_level", "isobaricInhPa", "level", "plev", "lev", "pressure", "isobaric"),
    "latitude": ("latitude", "lat"),
    "longitude": ("longitude", "lon"),
}
_GRIB_SHORT_NAMES = {"u": (131, "u"), "v": (132, "v"), "t": (130, "t"), "z": (129, "z"), "gh": (156, "gh")}
_VAR_ATTRS = {
    "u": {"units": "m s**-1", "long_name": "U component of wind", "standard_name": "eastward_wind"},
    "v": {"units": "m s**-1", "long_name": "V component of wind", "standard_name": "northward_wind"},
    "t": {"units": "K", "long_name": "Temperature", "standard_name": "air_temperature"},
    "z": {"units": "m**2 s**-2", "long_name": "Geopotential", "standard_name": "geopotential"},
}


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


# ---------------------------------------------------------------------------------------
# Format detection and reading
# ---------------------------------------------------------------------------------------
def detect_format(path: PathType) -> str:
    """``"grib"``, ``"netcdf"`` or ``"text"`` from the file's first bytes.

    Raises
    ------
    InputError
        Missing, unreadable, empty or unrecognised file.
    """
    p = Path(path)
    if not p.exists():
        raise InputError("no such forecast file", p)
    if p.is_dir():
        raise InputError("is a directory, not a forecast file", p)
    try:
        with open(p, "rb") as handle:
            head = handle.read(4096)
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror}", p) from None
    if not head:
        raise InputError("is empty", p)
    kind = sniff_format(head)
    if kind is not None:
        return kind
    try:
        head.decode("utf-8")
    except UnicodeDecodeError:
        # a multi-byte character may be cut at the end of the block
        try:
            head[:-4].decode("utf-8")
        except UnicodeDecodeError:
            raise InputError("not a GRIB, NetCDF or sounding file (unrecognised content)", p) from None
    return "text"


def _find_name(ds: xr.Dataset, canonical: str) -> str | None:
    """The dataset variable that is ``canonical`` (by paramId, name, then standard_name)."""
    names = list(ds.data_vars)
    for name in names:
        pid = ds[name].attrs.get("GRIB_paramId")
        if pid is not None and GRIB_PARAM_IDS.get(int(pid)) == canonical:
            return str(name)
    aliases = VARIABLE_ALIASES[canonical]
    for alias in aliases:
        for name in names:
            if str(name).lower() == alias.lower():
                return str(name)
    for name in names:
        if STANDARD_NAMES.get(str(ds[name].attrs.get("standard_name", "")).lower()) == canonical:
            return str(name)
    return None


def _find_coord(ds: xr.Dataset, canonical: str) -> str | None:
    for alias in COORDINATE_ALIASES[canonical]:
        for name in list(ds.coords) + list(ds.dims):
            if str(name).lower() == alias.lower():
                return str(name)
    return None


def _units(da: xr.DataArray) -> str:
    return str(da.attrs.get("units", da.attrs.get("GRIB_units", ""))).strip()


def _to_si(name: str, da: xr.DataArray, path: PathType | None) -> xr.DataArray:
    """Convert a variable to the canonical unit (K, m/s, m^2/s^2 for z; gh -> z)."""
    units = _units(da).lower().replace(" ", "")
    values = da.astype(float)
    if name == "t":
        if units in ("degc", "c", "celsius", "°c", "degreesc", "deg_c"):
            values = values + 273.15
        elif units not in ("", "k", "kelvin", "degk"):
            raise InputError(f"temperature units {units!r} not understood (K or degC)", path, str(da.name))
    elif name in ("u", "v"):
        if units in ("kt", "kts", "knot", "knots"):
            values = values * (1852.0 / 3600.0)
        elif units not in ("", "ms**-1", "m/s", "ms-1", "m.s-1", "meters/second", "m.s**-1", "metre/second"):
            raise InputError(f"wind units {units!r} not understood (m/s)", path, str(da.name))
    elif name == "z":
        if units not in ("", "m**2s**-2", "m2s-2", "m^2/s^2", "m2/s2", "m**2/s**2", "m^2s^-2"):
            raise InputError(f"geopotential units {units!r} not understood (m^2/s^2)", path, str(da.name))
    elif name == "gh":
        if units in ("dam", "decametre", "decameter", "dagpm"):
            values = values * 10.0
        elif units not in ("", "gpm", "m", "metre", "meter", "meters", "geopotentialmetre"):
            raise InputError(f"geopotential height units {units!r} not understood (gpm)", path, str(da.name))
        values = values * G0
    return values


def _normalise_time(ds: xr.Dataset, path: PathType | None) -> xr.Dataset:
    """Give ``ds`` a 1-D ``valid_time`` dimension (from cfgrib's time/step, ERA5's time...)."""
    dims = set(ds.dims)
    if "valid_time" in dims:
        return ds
    if "time" in dims and "step" in dims:
        ds = ds.stack(_vt=("time", "step"))
        vt = ds["valid_time"].values
        ds = ds.drop_vars(["_vt", "time", "step", "valid_time"], errors="ignore")
        ds = ds.assign_coords(valid_time=("_vt", vt)).swap_dims({"_vt": "valid_time"})
        # the same valid time from several runs: keep the latest run (shortest lead)
        _, last = np.unique(vt[::-1], return_index=True)
        keep = np.sort(vt.size - 1 - last)
        if keep.size != vt.size:
            log.info("%s: %d duplicate valid times, keeping the latest run", path, vt.size - keep.size)
        return ds.isel(valid_time=keep)
    for dim in ("step", "time"):
        if dim in dims:
            if "valid_time" in ds.coords and ds["valid_time"].dims == (dim,):
                return ds.swap_dims({dim: "valid_time"}).drop_vars(
                    [c for c in ("time", "step") if c in ds.coords and c != "valid_time"], errors="ignore"
                )
            if dim == "time":
                drop = [c for c in ("valid_time", "step") if c in ds.coords]
                return ds.drop_vars(drop).rename({"time": "valid_time"})
            raise InputError("forecast steps without valid times", path, "valid_time")
    # no time dimension: a single time as a scalar coordinate
    for name in ("valid_time", "time"):
        if name in ds.coords and ds[name].ndim == 0:
            value = ds[name].values
            drop = [c for c in ("valid_time", "time", "step") if c in ds.coords]
            return ds.drop_vars(drop).expand_dims(valid_time=[value])
    raise InputError("no valid time in the forecast", path, "valid_time")


def _holds(ds: xr.Dataset) -> str:
    """What a dataset holds, for error messages: its variables with their dimensions."""
    parts = [f"{name}({', '.join(map(str, ds[name].dims))})" for name in ds.data_vars]
    return ", ".join(parts) if parts else "no variables"


def canonical_grid(ds: xr.Dataset, path: PathType | None = None) -> xr.Dataset:
    """Map any provider's dataset to the canonical grid (names, units, dims; see module doc).

    Parameters
    ----------
    ds
        Dataset as read (cfgrib, ERA5 NetCDF, or already canonical).
    path
        File name, for error messages.

    Raises
    ------
    InputError
        A variable, coordinate or level missing, or units not understood.
    """
    found: dict[str, str] = {}
    for canonical in ("u", "v", "t", "z", "gh"):
        name = _find_name(ds, canonical)
        if name is not None:
            found[canonical] = name
    for canonical in ("u", "v", "t"):
        if canonical not in found:
            raise InputError(
                f"variable missing (looked for {', '.join(VARIABLE_ALIASES[canonical][:4])}); "
                f"the file holds {_holds(ds)}",
                path,
                canonical,
            )
    geo = "z" if "z" in found else ("gh" if "gh" in found else None)
    used = ("u", "v", "t") + ((geo,) if geo else ())
    out = xr.Dataset({c: _to_si(c, ds[found[c]], path) for c in used})
    out = out.rename({"gh": "z"}) if geo == "gh" else out
    # coordinates
    renames = {}
    for canonical in ("latitude", "longitude", "pressure_level"):
        name = _find_coord(out, canonical)
        if name is None:
            raise InputError("coordinate missing", path, canonical)
        if name != canonical:
            renames[name] = canonical
    out = out.rename(renames)
    if "valid_time" not in out.dims:
        tname = _find_coord(out, "valid_time")
        if tname is None and "step" not in out.dims:
            raise InputError("coordinate missing", path, "valid_time")
        out = _normalise_time(out, path)
    # pressure levels in hPa
    lev = out["pressure_level"]
    if lev.ndim == 0:
        raise InputError(
            f"only one pressure level ({float(lev):g}); at least 2 are needed", path, "pressure_level"
        )
    lev_units = _units(lev).lower()
    values = np.asarray(lev.values, dtype=float)
    if lev_units in ("pa", "pascal", "pascals") or (lev_units == "" and values.max() > 1100.0):
        values = values / 100.0
    elif lev_units not in ("", "hpa", "millibars", "millibar", "mbar", "mb"):
        raise InputError(
            f"pressure level units {lev_units!r} not understood (hPa or Pa)", path, "pressure_level"
        )
    out = out.assign_coords(pressure_level=("pressure_level", values, {"units": "hPa"}))
    # ensemble members
    if "number" in out.dims:
        if out.sizes["number"] > 1:
            msg = f"{path}: {out.sizes['number']} ensemble members; using their mean"
            log.warning(msg)
            warnings.warn(msg, UserWarning, stacklevel=3)
        out = out.mean("number")
    dims = ("valid_time", "pressure_level", "latitude", "longitude")
    for extra in [d for d in out.dims if d not in dims]:
        if out.sizes[extra] == 1:
            out = out.squeeze(extra, drop=True)
        else:
            raise InputError(f"unexpected dimension of size {out.sizes[extra]}", path, str(extra))
    for d in dims:
        if d not in out.dims:
            raise InputError("dimension missing", path, d)
    out = out.drop_vars([c for c in out.coords if c not in dims])
    out = out.transpose(*dims)
    if geo is None:
        # no geopotential: level heights integrated hypsometrically from the temperature,
        # from the standard atmosphere's height of the lowest level (as for soundings)
        msg = (
            f"{path}: no geopotential (z, gh); level heights integrated hypsometrically from the "
            "temperature, from the US 1976 height of the lowest level"
        )
        log.warning(msg)
        warnings.warn(msg, UserWarning, stacklevel=3)
        levels_hpa = np.asarray(out["pressure_level"].values, dtype=float)
        if np.unique(levels_hpa).size != levels_hpa.size:
            raise InputError("repeated pressure levels", path, "pressure_level")
        t_values = np.asarray(out["t"].values, dtype=float)
        if not np.all(np.isfinite(t_values)) or np.any(t_values <= 0):
            raise InputError("temperature must be finite and positive to integrate heights", path, "t")
        out["z"] = (dims, hydrostatic_geopotential(t_values, levels_hpa, axis=1))
        found["z"] = "hypsometric"
        geo = "z"
    out["valid_time"] = out["valid_time"].astype("datetime64[ns]")
    for name in ("u", "v", "t", "z"):
        out[name].attrs = dict(_VAR_ATTRS[name])
    out.attrs = {"source": None if path is None else str(path), "geopotential_variable": found[geo]}
    out.attrs["variables"] = ", ".join(f"{c}={found[c]}" for c in ("u", "v", "t", geo))
    return out


Region = tuple[float, float, float, float]


def _crop(ds: xr.Dataset, region: Region | None, path: PathType) -> xr.Dataset:
    """Keep the grid cells covering ``region = (lat_min, lat_max, lon_min, lon_max)`` (lazy).

    One grid step of margin is kept on each side so that every point of the region has
    its interpolation cell; longitudes are compared on the circle (any convention).
    """
    if region is None:
        return ds
    lat_min, lat_max, lon_min, lon_max = (float(x) for x in region)
    if not (lat_min <= lat_max):
        raise InputError(f"region latitudes {lat_min}..{lat_max} are not in order", path, "region")
    lat_name, lon_name = _find_coord(ds, "latitude"), _find_coord(ds, "longitude")
    if lat_name is None or lon_name is None or ds[lat_name].ndim != 1 or ds[lon_name].ndim != 1:
        return ds
    lat = np.asarray(ds[lat_name].values, dtype=float)
    lon = np.asarray(ds[lon_name].values, dtype=float)
    sel: dict[str, np.ndarray] = {}
    if lat.size > 1:
        step = float(np.median(np.abs(np.diff(lat)))) * 1.0001
        keep = np.flatnonzero((lat >= lat_min - step) & (lat <= lat_max + step))
        if keep.size == 0:
            raise InputError(
                f"region latitudes {lat_min:g}..{lat_max:g} outside the file's {lat.min():g}..{lat.max():g}",
                path,
                "latitude",
            )
        sel[lat_name] = keep
    if lon.size > 1:
        step = float(np.median(np.abs(np.diff(np.sort(np.mod(lon, 360.0)))))) * 1.0001
        width = (lon_max - lon_min) % 360.0 if lon_max - lon_min < 360.0 else 360.0
        inside = np.mod(lon - (lon_min - step), 360.0) <= width + 2 * step
        keep = np.flatnonzero(inside)
        if keep.size == 0:
            raise InputError(
                f"region longitudes {lon_min:g}..{lon_max:g} outside the file", path, "longitude"
            )
        if keep.size < lon.size:
            sel[lon_name] = keep
    return ds.isel(sel) if sel else ds


# ---------------------------------------------------------------------------------------
# GRIB through ecCodes, message by message (crop on read, ensembles, Gaussian grids)
# ---------------------------------------------------------------------------------------
#: Level types read as pressure levels, with the factor to hPa.
_PRESSURE_LEVEL_TYPES = {"isobaricInhPa": 1.0, "isobaricInPa": 0.01}
#: Grid types read (regular_ll / regular_gg: rows x columns; reduced_gg: rows of their own length).
_GRID_TYPES = ("regular_ll", "regular_gg", "reduced_gg")
#: What to ask for instead of a grid type or level type that is not read.
_ASK_GRID = "ask MARS for grid=0.25/0.25 (CDS: 'grid': [0.25, 0.25]) to get a regular lat-lon grid"
_ASK_LEVELS = (
    "ask MARS for levtype=pl with levelist=1000/925/.../1 (CDS: the 'reanalysis-era5-pressure-levels' "
    "dataset) to get pressure levels"
)
Member = int | str | None


def _grib_headers(path: PathType) -> list[dict[str, Any]]:
    """One dict of header keys per message (no values decoded), with its file offset
    (:func:`~vairdata.io.grib_check.grib_header`)."""
    import eccodes

    headers: list[dict[str, Any]] = []
    with open(path, "rb") as handle:
        while True:
            h = eccodes.codes_grib_new_from_file(handle, headers_only=True)
            if h is None:
                break
            try:
                headers.append(grib_header(eccodes, h))
            finally:
                eccodes.codes_release(h)
    return headers


def grib_inventory(headers: Sequence[dict[str, Any]], path: PathType | None = None) -> str:
    """What a GRIB file holds, in one line: variables per level type (and level count).

    Headers without ``shortName`` (the pre-check's) are read again from ``path`` with it
    (else the variables are named by their ``paramId``)."""
    if path is not None and any("shortName" not in d for d in headers):
        try:
            headers = _grib_headers(path)
        except Exception:  # an error message is being raised: never a second one instead
            pass
    by_type: dict[str, dict[str, set[Any]]] = {}
    for d in headers:
        name = d["shortName"] if "shortName" in d else f"paramId {d['paramId']}"
        by_type.setdefault(str(d["typeOfLevel"]), {}).setdefault(str(name), set()).add(d["level"])
    parts = []
    for level_type, names in sorted(by_type.items()):
        levels = set().union(*names.values())
        count = f"{len(levels)} level" + ("s" if len(levels) != 1 else "")
        parts.append(f"{', '.join(sorted(names))} on {level_type} ({count})")
    grids = sorted({str(d["gridType"]) for d in headers})
    return "; ".join(parts) + f"; grid {', '.join(grids)}"


def _grib_valid_time(d: dict[str, Any]) -> np.datetime64:
    date, time = int(d["validityDate"]), int(d["validityTime"])
    day = f"{date // 10000:04d}-{date // 100 % 100:02d}-{date % 100:02d}"
    return np.datetime64(f"{day}T{time // 100:02d}:{time % 100:02d}", "ns")


def _grib_select(
    headers: list[dict[str, Any]], path: PathType, member: Member
) -> tuple[list[dict[str, Any]], list[int], str]:
    """The u, v, t, z/gh pressure-level messages to read, the members used and how they combine.

    Returns ``(messages, members, how)``, ``how`` one of ``"one"``, ``"mean"``, ``"spread"``.
    """
    def holds() -> str:  # for the error messages only
        return grib_inventory(headers, path)

    wanted = [d for d in headers if GRIB_PARAM_IDS.get(int(d["paramId"] or 0)) is not None]
    on_pl = [d for d in wanted if d["typeOfLevel"] in _PRESSURE_LEVEL_TYPES]
    if not on_pl:
        ml_types = ("hybrid", "generalVertical", "hybridPressure")
        model_levels = [d for d in wanted if d["typeOfLevel"] in ml_types]
        if model_levels:
            raise InputError(
                f"u, v, t are on model levels (typeOfLevel={model_levels[0]['typeOfLevel']}, levtype=ml), "
                f"not pressure levels; {_ASK_LEVELS}; the file holds {holds()}",
                path,
                "typeOfLevel",
            )
        raise InputError(
            f"none of u, v, t, z, gh on pressure levels (isobaricInhPa); the file holds {holds()}", path, "u"
        )
    grids = sorted({str(d["gridType"]) for d in on_pl})
    for grid_type in grids:
        if grid_type == "sh":
            raise InputError(
                f"spectral fields (gridType=sh, spherical harmonics) are not read; {_ASK_GRID}; "
                f"the file holds {holds()}",
                path,
                "gridType",
            )
        if grid_type not in _GRID_TYPES:
            raise InputError(
                f"grid type {grid_type!r} is not read (regular_ll, regular_gg, reduced_gg); {_ASK_GRID}; "
                f"the file holds {holds()}",
                path,
                "gridType",
            )
    if len(grids) > 1:
        raise InputError(f"u, v, t, z on several grid types ({', '.join(grids)})", path, "gridType")
    # ensembles: control (cf) and perturbed (pf) members; ensemble-mean (em) / spread (es)
    # products are used only when the file has no members
    kinds = {str(d["dataType"]) for d in on_pl}
    if kinds & {"cf", "pf"}:
        on_pl = [d for d in on_pl if d["dataType"] in ("cf", "pf")]
    elif "em" in kinds:
        on_pl = [d for d in on_pl if d["dataType"] == "em"]
    else:
        on_pl = [d for d in on_pl if d["dataType"] not in ("es", "ep")]
    if not on_pl:
        raise InputError(
            f"only ensemble statistics (dataType es/ep), no field; the file holds {holds()}", path
        )
    members = sorted({int(d["number"]) for d in on_pl})
    how = "one"
    if member is None or member == "mean":
        how = "mean" if len(members) > 1 else "one"
        if member is None and len(members) > 1:
            msg = (
                f"{path}: {len(members)} ensemble members ({members[0]}..{members[-1]}); using their mean "
                "(choose with --member N|mean|spread)"
            )
            log.warning(msg)
            warnings.warn(msg, UserWarning, stacklevel=4)
    elif member == "spread":
        if len(members) < 2:
            raise InputError(
                f"--member spread needs an ensemble, the file holds {len(members)} member ({members[0]})",
                path,
                "number",
            )
        how = "spread"
    else:
        try:
            n = int(member)
        except (TypeError, ValueError):
            raise InputError(
                f"member must be a number, 'mean' or 'spread', got {member!r}", path, "number"
            ) from None
        if n not in members:
            raise InputError(
                f"no ensemble member {n}; the file holds members {', '.join(map(str, members))}",
                path,
                "number",
            )
        on_pl = [d for d in on_pl if int(d["number"]) == n]
        members = [n]
    return on_pl, members, how


def _row_window(lons: np.ndarray, lon_min: float, width: float, step: float) -> np.ndarray:
    """Indices of a row's longitudes within ``[lon_min - step, lon_min + width + step]`` on the circle."""
    return np.flatnonzero(np.mod(lons - (lon_min - step), 360.0) <= width + 2.0 * step)


class _GribGeometry:
    """Where each decoded message's values go: a crop of a regular or reduced grid.

    ``take(values)`` returns the cropped ``(latitude, longitude)`` array; for a reduced
    Gaussian grid each row is interpolated (linear, periodic) at the union of the rows'
    longitudes inside the crop, which keeps every grid value and makes the bilinear
    interpolation of :class:`GridForecastField` the row-wise linear one of the reduced grid.
    """

    def __init__(self, h: Any, path: PathType, region: Region | None) -> None:
        import eccodes

        self.grid_type = str(eccodes.codes_get(h, "gridType"))
        self.npoints = int(eccodes.codes_get(h, "numberOfDataPoints"))
        lats = np.asarray(eccodes.codes_get_double_array(h, "latitudes"))
        lons = np.asarray(eccodes.codes_get_double_array(h, "longitudes"))
        if self.grid_type == "reduced_gg":
            self._init_reduced(h, lats, lons, region, path)
            return
        ni, nj = int(eccodes.codes_get(h, "Ni")), int(eccodes.codes_get(h, "Nj"))
        if ni * nj != self.npoints:
            raise InputError(f"{self.npoints} points for a {nj} x {ni} grid", path, "numberOfDataPoints")
        if eccodes.codes_get(h, "jPointsAreConsecutive"):
            raise InputError(
                "column-major scanning (jPointsAreConsecutive=1) not supported", path, "jPointsAreConsecutive"
            )
        # GRIB stores micro-degrees (GRIB1: milli-degrees): round off ecCodes' float noise
        row_lat = np.round(lats[::ni], 6)
        col_lon = np.round(lons[:ni], 6)
        self.ni, self.nj = ni, nj
        self.rows = np.arange(nj)
        self.cols = np.arange(ni)
        if region is not None:
            lat_min, lat_max, lon_min, lon_max = (float(x) for x in region)
            if nj > 1:
                step = float(np.max(np.abs(np.diff(row_lat)))) * 1.0001
                self.rows = np.flatnonzero((row_lat >= lat_min - step) & (row_lat <= lat_max + step))
            if ni > 1:
                step = float(np.median(np.abs(np.diff(np.sort(np.mod(col_lon, 360.0)))))) * 1.0001
                width = (lon_max - lon_min) % 360.0 if lon_max - lon_min < 360.0 else 360.0
                self.cols = _row_window(col_lon, lon_min, width, step)
            if self.rows.size == 0 or self.cols.size == 0:
                raise InputError(
                    f"the region lat {lat_min:g}..{lat_max:g}, lon {lon_min:g}..{lon_max:g} is outside the "
                    f"file's grid (lat {row_lat.min():g}..{row_lat.max():g}, lon {col_lon.min():g}.."
                    f"{col_lon.max():g})",
                    path,
                    "latitude" if self.rows.size == 0 else "longitude",
                )
        self.latitude = row_lat[self.rows]
        self.longitude = col_lon[self.cols]
        self._rows_slice = slice(int(self.rows[0]), int(self.rows[-1]) + 1)
        self._rows_contiguous = bool(np.all(np.diff(self.rows) == 1))

    def _init_reduced(
        self, h: Any, lats: np.ndarray, lons: np.ndarray, region: Region | None, path: PathType
    ) -> None:
        import eccodes

        pl = np.asarray(eccodes.codes_get_array(h, "pl"), dtype=np.int64)
        pl = pl[pl > 0]
        if int(pl.sum()) != self.npoints:
            raise InputError(f"{self.npoints} points for rows of {int(pl.sum())}", path, "pl")
        starts = np.concatenate([[0], np.cumsum(pl)[:-1]])
        row_lat = np.round(lats[starts], 6)
        rows = np.arange(pl.size)
        lon_min, width = 0.0, 360.0
        if region is not None:
            lat_min, lat_max, lon_min, lon_max = (float(x) for x in region)
            step = float(np.max(np.abs(np.diff(row_lat)))) * 1.0001 if pl.size > 1 else 0.0
            rows = np.flatnonzero((row_lat >= lat_min - step) & (row_lat <= lat_max + step))
            width = (lon_max - lon_min) % 360.0 if lon_max - lon_min < 360.0 else 360.0
            if rows.size == 0:
                raise InputError(
                    f"the region lat {lat_min:g}..{lat_max:g} is outside the file's rows "
                    f"{row_lat.min():g}..{row_lat.max():g}",
                    path,
                    "latitude",
                )
        self._row_index = []
        union: list[np.ndarray] = []
        global_lon = width >= 360.0
        for j in rows:
            row_lons = np.mod(lons[starts[j] : starts[j] + pl[j]], 360.0)
            self._row_index.append((int(starts[j]), int(pl[j]), row_lons))
            step = 360.0 / pl[j] * 1.0001
            keep = np.arange(row_lons.size) if global_lon else _row_window(row_lons, lon_min, width, step)
            union.append(row_lons[keep])
        nodes = np.unique(np.round(np.concatenate(union), 9))
        if global_lon and nodes.size > 4 * int(pl.max()):
            # a whole reduced grid: the union of every row's longitudes is too large; use the
            # finest row's spacing (rows are then interpolated, not kept exactly)
            nodes = np.arange(int(pl.max())) * (360.0 / int(pl.max()))
            log.info("%s: reduced Gaussian grid put on %d longitudes per row", path, nodes.size)
        if not global_lon:  # a contiguous axis from the crop's western edge
            west = lon_min - 360.0 / float(pl.min()) * 1.0001
            nodes = np.unique(np.round(west + np.mod(nodes - west, 360.0), 9))
        self.latitude = row_lat[rows]
        self.longitude = nodes
        self.ni, self.nj = int(pl.max()), int(pl.size)

    def take(self, values: np.ndarray) -> np.ndarray:
        if self.grid_type == "reduced_gg":
            out = np.empty((len(self._row_index), self.longitude.size))
            for r, (start, count, row_lons) in enumerate(self._row_index):
                out[r] = np.interp(np.mod(self.longitude, 360.0), row_lons, values[start : start + count],
                                   period=360.0)
            return out
        grid = values.reshape(self.nj, self.ni)
        rows = grid[self._rows_slice] if self._rows_contiguous else grid[self.rows]
        return np.ascontiguousarray(rows[:, self.cols] if self.cols.size < self.ni else rows)


def _time_window_index(times: np.ndarray, window: tuple[np.datetime64, np.datetime64] | None) -> slice:
    """The valid times bracketing ``window`` (the last at or before its start to the first at or
    after its end; at least two when the file has two)."""
    if window is None or times.size <= 1:
        return slice(0, times.size)
    t0, t1 = (np.asarray(x).astype("datetime64[ns]") for x in window)
    i0 = int(np.searchsorted(times, t0, side="right")) - 1
    i1 = int(np.searchsorted(times, t1, side="left"))
    i0 = min(max(i0, 0), times.size - 1)
    i1 = min(max(i1, i0), times.size - 1)
    if i1 == i0:
        i1, i0 = (i0 + 1, i0) if i0 + 1 < times.size else (i0, i0 - 1)
    return slice(i0, i1 + 1)


_GRIB_UNITS = {"u": "m s**-1", "v": "m s**-1", "t": "K", "z": "m**2 s**-2", "gh": "gpm"}


def _read_grib(
    path: PathType,
    region: Region | None = None,
    time_window: tuple[np.datetime64, np.datetime64] | None = None,
    member: Member = None,
) -> tuple[xr.Dataset, str, xr.Dataset | None]:
    """Read the isobaric u, v, t, z/gh messages of a GRIB file, cropped as they are decoded.

    One message is decoded at a time and only its cropped part is kept, so the peak
    memory is the cropped grid plus one message, whatever the file's size. Returns the
    grid (provider names, for :func:`canonical_grid`), the format and, with
    ``member="spread"``, the ensemble standard deviation of ``u`` and ``v``.
    """
    import eccodes

    checked = grib_check_messages(path)  # the child read the headers as it checked them
    try:
        headers = checked if checked is not None else _grib_headers(path)
    except InputError:
        raise
    except Exception as exc:
        raise InputError(f"corrupted or unreadable GRIB ({_one_line(exc)})", path) from None
    if not headers:
        raise InputError("no GRIB messages", path)
    def holds() -> str:  # for the error messages only
        return grib_inventory(headers, path)

    selected, members, how = _grib_select(headers, path, member)
    for d in selected:
        d["var"] = GRIB_PARAM_IDS[int(d["paramId"])]
        d["hpa"] = float(d["level"]) * _PRESSURE_LEVEL_TYPES[str(d["typeOfLevel"])]
        d["valid_time"] = _grib_valid_time(d)
        d["run"] = int(d["dataDate"]) * 10000 + int(d["dataTime"])
    present = {d["var"] for d in selected}
    for name in ("u", "v", "t"):
        if name not in present:
            raise InputError(f"{name} missing on pressure levels; the file holds {holds()}", path, name)
    geo = "z" if "z" in present else ("gh" if "gh" in present else None)
    used = ["u", "v", "t"] + ([geo] if geo else [])
    # the latest run of each valid time
    latest: dict[Any, int] = {}
    for d in selected:
        latest[d["valid_time"]] = max(latest.get(d["valid_time"], d["run"]), d["run"])
    n_all = len(selected)
    selected = [d for d in selected if d["run"] == latest[d["valid_time"]] and d["var"] in used]
    if len(selected) < n_all:
        log.info("%s: older runs of the same valid times (or unused variables) skipped", path)
    times = np.array(sorted(latest), dtype="datetime64[ns]")
    times = times[_time_window_index(times, time_window)]
    level_sets = [{d["hpa"] for d in selected if d["var"] == name} for name in used]
    levels = np.array(sorted(set.intersection(*level_sets), reverse=True), dtype=float)
    if levels.size < max(len(s) for s in level_sets):
        log.info("%s: variables on different levels; the %d common levels are used", path, levels.size)
    if levels.size < 2:
        raise InputError(
            f"fewer than 2 pressure levels common to {', '.join(used)}; the file holds {holds()}",
            path,
            "pressure_level",
        )
    t_index = {t: i for i, t in enumerate(times)}
    k_index = {p: k for k, p in enumerate(levels)}
    selected = [d for d in selected if d["valid_time"] in t_index and d["hpa"] in k_index]
    selected.sort(key=lambda d: d["offset"])
    n_members = len(members)
    geometry: _GribGeometry | None = None
    sums: dict[str, np.ndarray] = {}
    squares: dict[str, np.ndarray] = {}
    counts = {name: np.zeros((times.size, levels.size), dtype=np.int64) for name in used}
    seen: set[tuple[Any, ...]] = set()
    try:
        with open(path, "rb") as handle:
            for d in selected:
                key = (d["var"], d["valid_time"], d["hpa"], d["number"])
                if key in seen:  # the same field twice (e.g. gh and z both absent: none)
                    continue
                seen.add(key)
                handle.seek(d["offset"])
                h = eccodes.codes_grib_new_from_file(handle)
                try:
                    if geometry is None:
                        geometry = _GribGeometry(h, path, region)
                        shape = (times.size, levels.size, geometry.latitude.size, geometry.longitude.size)
                        sums = {name: np.zeros(shape) for name in used}
                        if how == "spread":
                            squares = {name: np.zeros(shape) for name in ("u", "v")}
                    elif (
                        str(eccodes.codes_get(h, "gridType")) != geometry.grid_type
                        or int(eccodes.codes_get(h, "numberOfDataPoints")) != geometry.npoints
                    ):
                        raise InputError(
                            f"{d['var']} at {d['hpa']:g} hPa is on another grid than the first field",
                            path,
                            "gridType",
                        )
                    values = np.asarray(eccodes.codes_get_values(h), dtype=float)
                    if eccodes.codes_get(h, "bitmapPresent"):
                        values[values == eccodes.codes_get_double(h, "missingValue")] = np.nan
                finally:
                    eccodes.codes_release(h)
                part = geometry.take(values)
                it, ik = t_index[d["valid_time"]], k_index[d["hpa"]]
                sums[d["var"]][it, ik] += part
                if d["var"] in squares:
                    squares[d["var"]][it, ik] += part * part
                counts[d["var"]][it, ik] += 1
    except InputError:
        raise
    except Exception as exc:
        raise InputError(f"corrupted or unreadable GRIB ({_one_line(exc)})", path) from None
    assert geometry is not None
    for name in used:
        bad = np.argwhere(counts[name] != n_members)
        if bad.size:
            it, ik = bad[0]
            raise InputError(
                f"{name} at {levels[ik]:g} hPa, {str(times[it])[:16]}Z: {counts[name][it, ik]} of "
                f"{n_members} member(s) in the file",
                path,
                name,
            )
    dims = ("valid_time", "pressure_level", "latitude", "longitude")
    coords = {
        "valid_time": times,
        "pressure_level": ("pressure_level", levels, {"units": "hPa"}),
        "latitude": ("latitude", geometry.latitude, {"units": "degrees_north"}),
        "longitude": ("longitude", geometry.longitude, {"units": "degrees_east"}),
    }
    data = {}
    for name in used:
        pid = _GRIB_SHORT_NAMES[name][0]
        data[name] = (dims, sums[name] / n_members, {"units": _GRIB_UNITS[name], "GRIB_paramId": pid})
    ds = xr.Dataset(data, coords=coords)
    ds.attrs["grib_members"] = n_members
    ds.attrs["grib_grid_type"] = geometry.grid_type
    spread = None
    if how == "spread":
        var = {n: (squares[n] - sums[n] ** 2 / n_members) / (n_members - 1) for n in ("u", "v")}
        spread = xr.Dataset(
            {f"{n}_spread": (dims, np.sqrt(np.maximum(var[n], 0.0)), {"units": "m s**-1"}) for n in var},
            coords=coords,
        )
    edition = int(selected[0]["edition"]) if selected else int(headers[0]["edition"])
    return ds, f"grib{edition}", spread


def _read_netcdf(
    path: PathType,
    region: Region | None = None,
    time_window: tuple[np.datetime64, np.datetime64] | None = None,
) -> tuple[xr.Dataset, str]:
    try:
        from vairdata.io.netcdf import open_netcdf

        with open_netcdf(path, decode_timedelta=False) as d:
            d = _crop(d, region, path)
            tname = _find_coord(d, "valid_time")
            if time_window is not None and tname is not None and tname in d.dims and d[tname].ndim == 1:
                times = np.asarray(d[tname].values).astype("datetime64[ns]")
                if times.size > 1 and np.all(np.diff(times) > np.timedelta64(0, "ns")):
                    d = d.isel({tname: _time_window_index(times, time_window)})
            ds = d.load()
    except InputError:
        raise
    except Exception as exc:
        raise InputError(f"corrupted or unreadable NetCDF ({_one_line(exc)})", path) from None
    layout = "era5-cds" if "valid_time" in ds.dims or "pressure_level" in ds.dims else "era5-legacy"
    return ds, layout


#: Margin around a flight's extent when the forecast is cropped to it, deg.
CROP_MARGIN_DEG = 0.5


@dataclass(frozen=True)
class FlightExtent:
    """Where and when a flight is: what a forecast must cover for it.

    ``lat_min..lat_max``, ``lon_min..lon_max`` (deg; ``lon_min`` may exceed ``lon_max``
    across the antimeridian: the extent runs east from ``lon_min``), ``alt_min..alt_max``
    (m, geometric) and ``time_start..time_end`` (UTC ``datetime64[ns]``).
    """

    lat_min: float
    lat_max: float
    lon_min: float
    lon_max: float
    alt_min: float
    alt_max: float
    time_start: np.datetime64
    time_end: np.datetime64

    def region(self, margin_deg: float = CROP_MARGIN_DEG) -> Region:
        """``(lat_min, lat_max, lon_min, lon_max)`` widened by ``margin_deg`` (latitudes clipped at +/-90)."""
        width = (self.lon_max - self.lon_min) % 360.0
        polar = self.lat_max + margin_deg >= 90.0 or self.lat_min - margin_deg <= -90.0
        if width + 2 * margin_deg >= 360.0 or polar:
            lon_min, lon_max = 0.0, 360.0  # near a pole or all round: every longitude
        else:
            lon_min = self.lon_min - margin_deg
            lon_max = lon_min + width + 2 * margin_deg
        return (
            max(self.lat_min - margin_deg, -90.0),
            min(self.lat_max + margin_deg, 90.0),
            lon_min,
            lon_max,
        )

    @property
    def time_window(self) -> tuple[np.datetime64, np.datetime64]:
        return (self.time_start, self.time_end)


def flight_extent(flight: Any) -> FlightExtent:
    """The extent of a flight log (``lat``, ``lon``, ``alt`` and ``time`` with ``time_origin``),
    or of a ``(time_utc, lat, lon, alt)`` tuple of arrays."""
    if isinstance(flight, tuple):
        t, lat, lon, alt = (np.asarray(x) for x in flight)
        times = np.asarray(t).astype("datetime64[ns]")
    else:
        lat = np.asarray(flight["lat"].values, dtype=float)
        lon = np.asarray(flight["lon"].values, dtype=float)
        alt = np.asarray(flight["alt"].values, dtype=float)
        tv = np.asarray(flight["time"].values)
        if tv.dtype.kind == "M":
            times = tv.astype("datetime64[ns]")
        else:
            origin_text = flight.attrs.get("time_origin", "1970-01-01T00:00:00Z")
            origin = _utc_seconds(origin_text).astype("datetime64[ns]")
            times = origin + np.round(tv.astype(float) * 1e9).astype("timedelta64[ns]")
    ok = np.isfinite(lat) & np.isfinite(lon)
    if not np.any(ok):
        raise InputError("no finite position in the flight", field="lat")
    lat, lon = lat[ok], np.mod(lon[ok], 360.0)
    s = np.sort(lon)
    gaps = np.diff(np.append(s, s[0] + 360.0))
    i = int(np.argmax(gaps))  # the extent starts after the largest gap on the circle
    lon_min = float(s[(i + 1) % s.size])
    lon_max = float(s[i])
    if lon_min > 180.0:
        lon_min -= 360.0
    lon_max = lon_min + (lon_max - lon_min) % 360.0
    alt_ok = alt[np.isfinite(alt)]
    return FlightExtent(
        float(lat.min()),
        float(lat.max()),
        lon_min,
        lon_max,
        float(alt_ok.min()) if alt_ok.size else 0.0,
        float(alt_ok.max()) if alt_ok.size else 0.0,
        times.min(),
        times.max(),
    )


def read_forecast_grid(
    path: PathType,
    *,
    region: Region | None = None,
    time_window: tuple[Any, Any] | None = None,
    member: Member = None,
) -> xr.Dataset:
    """Read a GRIB, NetCDF or sounding file into the canonical grid.

    ``region = (lat_min, lat_max, lon_min, lon_max)`` (deg) reads only the grid cells
    covering it (plus one cell of margin), and ``time_window = (start, end)`` only the
    valid times bracketing it, before the data are loaded: GRIB is decoded one message
    at a time and cropped at once, NetCDF is cropped lazily; use them with large (e.g.
    global) files. ``member`` (GRIB ensembles): ``None`` (the members' mean, with a
    warning when there are several), a member number, ``"mean"``, or ``"spread"`` (the
    mean, plus ``u_spread`` / ``v_spread``, the members' standard deviation).
    ``attrs`` of the result: ``source``, ``format`` (``grib2``, ``grib1``, ``era5-cds``,
    ``era5-legacy``, ``sounding``), ``variables`` (which file variables were used).
    """
    window: tuple[np.datetime64, np.datetime64] | None = None
    if time_window is not None:
        start, end = (_utc_seconds(x).astype("datetime64[ns]") for x in time_window)
        window = (start, end)
    fmt = detect_format(path)
    spread = None
    if fmt == "grib":
        try:
            raw, kind, spread = _read_grib(path, region, window, member)
        except InputError as exc:
            if exc.field != "typeOfLevel":
                raise
            from vairdata.io.model_levels import has_model_levels, read_model_level_grib

            if not has_model_levels(path):  # model levels without lnsp: refused as before
                raise
            if member not in (None, "mean"):
                raise InputError("--member is not read on model levels", path, "member") from None
            return _crop_model_levels(read_model_level_grib(path), region, window)
    elif fmt == "netcdf":
        raw, kind = _read_netcdf(path, region, window)
    else:
        from vairdata.io.sounding import read_sounding

        grid = read_sounding(path)
        grid.attrs["format"] = "sounding"
        return grid
    if fmt != "grib" and member not in (None, "mean"):
        raise InputError("--member is for ensemble GRIB files", path, "member")
    if not raw.data_vars:
        raise InputError("contains no variables", path)
    members = raw.attrs.get("grib_members")
    grid = canonical_grid(raw, path)
    grid.attrs["format"] = kind
    if members is not None:
        grid.attrs["members"] = int(members)
        grid.attrs["grid_type"] = str(raw.attrs.get("grib_grid_type"))
    if spread is not None:
        sp = spread.assign_coords(
            pressure_level=grid["pressure_level"].values, valid_time=grid["valid_time"].values
        )
        for name in ("u_spread", "v_spread"):
            grid[name] = sp[name].transpose(*grid["u"].dims)
    return grid


def _crop_model_levels(
    grid: xr.Dataset, region: Region | None, window: tuple[np.datetime64, np.datetime64] | None
) -> xr.Dataset:
    """A model-level grid cropped (after reading) to ``region`` and ``window``, one cell of margin."""
    if region is not None:
        lat_min, lat_max, lon_min, lon_max = region
        lat = grid["latitude"].values
        keep = np.flatnonzero((lat >= lat_min) & (lat <= lat_max))
        if keep.size:
            lo, hi = max(keep[0] - 1, 0), min(keep[-1] + 1, lat.size - 1)
            grid = grid.isel(latitude=slice(lo, hi + 1))
        lon = grid["longitude"].values
        if lon_max - lon_min < 360.0 and lon.size > 2:
            rel = (lon - lon_min) % 360.0
            inside = np.flatnonzero(rel <= (lon_max - lon_min) + 1e-9)
            if inside.size:
                lo, hi = max(int(inside.min()) - 1, 0), min(int(inside.max()) + 1, lon.size - 1)
                if hi - lo + 1 < lon.size:
                    grid = grid.isel(longitude=slice(lo, hi + 1))
    if window is not None and grid.sizes["valid_time"] > 1:
        times = grid["valid_time"].values
        i0 = max(int(np.searchsorted(times, window[0], side="right")) - 1, 0)
        i1 = min(int(np.searchsorted(times, window[1], side="left")), times.size - 1)
        grid = grid.isel(valid_time=slice(i0, i1 + 1))
    return grid


def open_forecast(
    path: PathType | xr.Dataset | None,
    *,
    time_tolerance_s: float | None = None,
    vertical_margin_m: float = DEFAULT_VERTICAL_MARGIN_M,
    wind_error_model: Any = None,
    region: Region | None = None,
    time_window: tuple[Any, Any] | None = None,
    member: Member = None,
    crop_to: Any = None,
) -> ForecastField:
    """Open a forecast to sample along a trajectory (the virtual sensor of Eq. 18).

    Parameters
    ----------
    path
        GRIB1/GRIB2, ERA5 NetCDF, or sounding file; a canonical grid ``xr.Dataset``;
        or ``None`` / ``"none"`` for the US 1976 standard atmosphere with zero wind (a
        warning is logged and issued, and the field carries an inflated wind-error model).
    time_tolerance_s
        How far before the first / after the last valid time a sample may be (held at
        the end values). Default: 0 for a file with several valid times, 3 h for a
        single valid time; a sounding is valid at any time.
    vertical_margin_m
        Extrapolation allowed below the lowest / above the highest level, m.
    wind_error_model
        A :class:`~vairdata.atmosphere.forecast_error.GaussMarkovWindError` for this
        forecast, if known; ``None`` leaves the filter's default (or, with
        ``member="spread"``, the ensemble's spread along the flight).
    region
        ``(lat_min, lat_max, lon_min, lon_max)``, deg: read only the grid cells covering
        it (one cell of margin). Use it with large files (a global 0.25 deg GRIB takes
        ~430 MB per valid time in memory); e.g. the trajectory's extent.
    time_window
        ``(start, end)`` UTC: read only the valid times bracketing it.
    member
        GRIB ensembles: a member number, ``"mean"`` or ``"spread"`` (see
        :func:`read_forecast_grid`). With ``"spread"`` and ``crop_to`` the wind-error
        model's RMS (east, north) is the members' standard deviation, RMS along the
        flight, with the filter's default altitude scale.
    crop_to
        A flight log (``lat``, ``lon``, ``alt``, ``time``) or ``(time_utc, lat, lon, alt)``:
        sets ``region`` (its extent plus ``CROP_MARGIN_DEG``) and ``time_window``. The
        interpolated values are those of the whole file.

    Raises
    ------
    InputError
        Missing, empty, corrupted or unrecognised file, or a variable missing.
    """
    if path is None or (isinstance(path, str) and path.lower() == "none" and not os.path.exists(path)):
        return StandardAtmosphereField()
    extent = flight_extent(crop_to) if crop_to is not None else None
    if extent is not None:
        region = extent.region() if region is None else region
        time_window = extent.time_window if time_window is None else time_window
    if isinstance(path, xr.Dataset):
        grid = canonical_grid(path, path.attrs.get("source"))
        source = path.attrs.get("source")
        kind = "grid"
    else:
        grid = read_forecast_grid(path, region=region, time_window=time_window, member=member)
        source = str(path)
        kind = grid.attrs["format"]
    metadata = {k: v for k, v in grid.attrs.items() if k not in ("source", "format")}
    if kind == "sounding":
        time_tolerance_s = np.inf if time_tolerance_s is None else time_tolerance_s
        metadata.update(valid_times=["any"], time_step_s=None, time_tolerance_s=None)
    field = GridForecastField.from_grid(
        grid,
        source=source,
        kind=kind,
        time_tolerance_s=time_tolerance_s,
        vertical_margin_m=vertical_margin_m,
        metadata=metadata,
        wind_error_model=wind_error_model,
    )
    if "u_spread" in grid:
        spread_field = GridForecastField.from_grid(
            grid.assign(u=grid["u_spread"], v=grid["v_spread"]),
            source=source,
            kind=kind,
            time_tolerance_s=time_tolerance_s,
            vertical_margin_m=vertical_margin_m,
        )
        field.metadata["spread_field"] = "u_spread, v_spread"
        field.spread = spread_field  # type: ignore[attr-defined]
        if wind_error_model is None and crop_to is not None:
            field._wind_error_model = spread_wind_error_model(spread_field, crop_to)
            field.metadata["wind_error_model"] = {
                "sigma_east_m_s": field._wind_error_model.sigma_east,
                "sigma_north_m_s": field._wind_error_model.sigma_north,
                "from": "ensemble spread along the flight",
            }
    return field


def spread_wind_error_model(spread_field: ForecastField, flight: Any) -> Any:
    """Wind-error model whose RMS is the ensemble spread along ``flight`` (RMS of the
    members' standard deviation of u and v), with the filter's default altitude scale."""
    from vairdata.atmosphere.forecast_error import GaussMarkovWindError
    from vairdata.estimation.config import FilterConfig

    if isinstance(flight, tuple):
        t, lat, lon, alt = flight
        times = np.asarray(t).astype("datetime64[ns]")
    else:
        ext = flight_extent(flight)
        tv = np.asarray(flight["time"].values)
        times = (
            tv.astype("datetime64[ns]")
            if tv.dtype.kind == "M"
            else ext.time_start + np.round((tv - tv.min()) * 1e9).astype("timedelta64[ns]")
        )
        lat, lon, alt = (np.asarray(flight[k].values, dtype=float) for k in ("lat", "lon", "alt"))
    s = spread_field.sample(times, lat, lon, alt)
    scale = FilterConfig().default_wind_scale_m
    return GaussMarkovWindError(
        float(np.sqrt(np.mean(s.wind_e**2))), float(np.sqrt(np.mean(s.wind_n**2))), scale, scale
    )


# ---------------------------------------------------------------------------------------
# Writers
# ---------------------------------------------------------------------------------------
def _check_grid(grid: xr.Dataset, what: str) -> xr.Dataset:
    dims = ("valid_time", "pressure_level", "latitude", "longitude")
    for name in ("u", "v", "t", "z"):
        if name not in grid:
            raise InputError(f"{what}: canonical grid lacks the variable", field=name)
    for d in dims:
        if d not in grid.dims:
            raise InputError(f"{what}: canonical grid lacks the dimension", field=d)
    g = grid[["u", "v", "t", "z"]].transpose(*dims)
    for name in ("u", "v", "t", "z"):
        if not np.all(np.isfinite(g[name].values)):
            raise InputError(f"{what}: non-finite values", field=name)
    return g


def _uniform_step(values: np.ndarray, name: str, what: str) -> float:
    if values.size < 2:
        return 0.0
    steps = np.diff(values)
    if np.any(np.abs(steps - steps[0]) > 1e-6 * max(1.0, abs(steps[0]))):
        raise InputError(f"{what}: GRIB regular lat-lon grids need a uniform spacing", field=name)
    return float(steps[0])


def _step_units(offsets_s: np.ndarray, edition: int) -> tuple[str, np.ndarray]:
    for unit, seconds in (("h", 3600), ("m", 60), ("s", 1)):
        if np.all(offsets_s % seconds == 0):
            if unit == "s" and edition == 1:
                break
            return unit, offsets_s // seconds
    raise InputError("write_grib: forecast steps must be whole minutes for GRIB1", field="valid_time")


def write_grib(
    grid: xr.Dataset,
    path: PathType,
    edition: int = 2,
    *,
    reference_time: ArrayLike | str | None = None,
    geopotential: str = "z",
    packing: str = "grid_simple",
    bits_per_value: int = 24,
    force: bool = False,
) -> Path:
    """Write a canonical grid as GRIB (edition 2 or 1), as ECMWF publishes it, through ecCodes.

    One message per (valid time, level, variable), ``typeOfLevel=isobaricInhPa``,
    ECMWF parameters ``u`` (131), ``v`` (132), ``t`` (130) and ``z`` (129) or ``gh``
    (156), regular lat-lon scanned north to south and west to east, reference time and
    forecast steps set from the valid times. Built from ecCodes' own samples
    (``regular_ll_pl_grib2`` / ``_grib1``): no network needed. Written atomically.

    Parameters
    ----------
    grid
        Canonical grid: ``u``, ``v`` (m/s), ``t`` (K), ``z`` (m^2/s^2) on
        ``(valid_time, pressure_level [hPa, whole numbers], latitude, longitude)``,
        uniformly spaced in latitude and longitude (any longitude convention).
    path
        Output file (``.grib2`` / ``.grib1`` by convention; the content decides).
    edition
        2 or 1.
    reference_time
        Analysis (run) time; default ``grid.attrs["reference_time"]`` or the first valid
        time. Steps are whole hours (or minutes / seconds when needed). ``"valid"``
        writes each valid time as its own analysis, step 0 (as ERA5 GRIB comes).
    geopotential
        ``"z"`` (geopotential, m^2/s^2) or ``"gh"`` (geopotential height, gpm = z / g0).
    packing
        ecCodes ``packingType``: ``"grid_simple"`` (default), ``"grid_ieee"``, ``"grid_ccsds"``...
    bits_per_value
        Bits per packed value for simple/CCSDS packing (16 is ECMWF's usual; 24 default
        here keeps wind to ~1e-5 m/s; up to 60). For ``grid_ieee``: 32 or 64 (default).
    force
        Replace an existing file.

    Returns
    -------
    Path
        The file written.
    """
    import eccodes

    from vairdata.io.netcdf import write_bytes_atomic

    what = "write_grib"
    if edition not in (1, 2):
        raise InputError(f"{what}: edition must be 1 or 2, got {edition}", field="edition")
    if geopotential not in ("z", "gh"):
        raise InputError(f"{what}: geopotential must be 'z' or 'gh'", field="geopotential")
    g = _check_grid(grid, what)
    g = g.sortby("latitude", ascending=False)
    perm, lons = _lon_axis(np.asarray(g["longitude"].values, dtype=float))
    g = g.isel(longitude=perm)
    lats = np.asarray(g["latitude"].values, dtype=float)
    dlat = abs(_uniform_step(lats, "latitude", what))
    dlon = _uniform_step(lons, "longitude", what)
    scale = 1000.0 if edition == 1 else 1e6
    for name, vals in (("latitude", lats), ("longitude", lons)):
        if np.any(np.abs(vals * scale - np.round(vals * scale)) > 1e-6 * scale):
            raise InputError(f"{what}: coordinates not representable in GRIB{edition}", field=name)
    levels = np.asarray(g["pressure_level"].values, dtype=float)
    if np.any(levels < 1) or np.any(levels != np.round(levels)):
        raise InputError(f"{what}: isobaric levels must be whole hPa >= 1", field="pressure_level")
    times = np.asarray(g["valid_time"].values).astype("datetime64[s]")
    if reference_time is None:
        reference_time = grid.attrs.get("reference_time", times.min())
    if isinstance(reference_time, str) and reference_time == "valid":
        refs = times.copy()  # analyses (ERA5-like): each time its own run, step 0
    else:
        ref = _utc_seconds(reference_time)
        refs = np.full(times.shape, ref)
    offsets = (times - refs).astype(np.int64)
    if np.any(offsets < 0):
        raise InputError(f"{what}: valid time before the reference time", field="valid_time")
    if np.any(refs.astype(np.int64) % 60):
        raise InputError(f"{what}: reference time must be a whole minute", field="reference_time")
    step_unit, steps = _step_units(offsets, edition)
    data_date = np.empty(times.size, dtype=np.int64)
    data_time = np.empty(times.size, dtype=np.int64)
    for i, r in enumerate(refs):
        text = str(r)
        data_date[i] = int(text[0:4] + text[5:7] + text[8:10])
        data_time[i] = int(text[11:13] + text[14:16])
    nj, ni = lats.size, lons.size
    if ni < 2 or nj < 2:
        raise InputError(f"{what}: at least 2 latitudes and 2 longitudes are needed", field="latitude")
    values = {name: np.asarray(g[name].values, dtype=float) for name in ("u", "v", "t", "z")}
    if geopotential == "gh":
        values["gh"] = values.pop("z") / G0
    # one template with the geometry and the run; each message is a clone of it
    template = eccodes.codes_grib_new_from_samples(f"regular_ll_pl_grib{edition}")
    messages = []
    try:
        if edition == 1:
            eccodes.codes_set(template, "centre", "ecmf")
            eccodes.codes_set(template, "table2Version", 128)
        keys: dict[str, Any] = {
            "Ni": ni,
            "Nj": nj,
            "latitudeOfFirstGridPointInDegrees": float(lats[0]),
            "latitudeOfLastGridPointInDegrees": float(lats[-1]),
            "longitudeOfFirstGridPointInDegrees": float(lons[0] % 360.0),
            "longitudeOfLastGridPointInDegrees": float(lons[-1] % 360.0),
            "iDirectionIncrementInDegrees": dlon,
            "jDirectionIncrementInDegrees": dlat,
            "iScansNegatively": 0,
            "jScansPositively": 0,
            "jPointsAreConsecutive": 0,
            "typeOfLevel": "isobaricInhPa",
            "stepUnits": step_unit,
            "packingType": packing,
        }
        for key, value in keys.items():
            eccodes.codes_set(template, key, value)
        if packing == "grid_ieee":
            eccodes.codes_set(template, "precision", 1 if bits_per_value == 32 else 2)  # 32 / 64 bit
        else:
            eccodes.codes_set(template, "bitsPerValue", int(bits_per_value))
        for it in range(times.size):
            for ik, level in enumerate(levels):
                for name, arr in values.items():
                    param_id, short = _GRIB_SHORT_NAMES[name]
                    h = eccodes.codes_clone(template)
                    try:
                        eccodes.codes_set(h, "paramId", param_id)
                        eccodes.codes_set(h, "level", int(level))
                        eccodes.codes_set(h, "dataDate", int(data_date[it]))
                        eccodes.codes_set(h, "dataTime", int(data_time[it]))
                        eccodes.codes_set(h, "stepUnits", step_unit)
                        eccodes.codes_set(h, "step", int(steps[it]))
                        eccodes.codes_set_values(h, np.ascontiguousarray(arr[it, ik]).ravel())
                        if it == 0 and ik == 0 and eccodes.codes_get(h, "shortName") != short:
                            raise InputError(
                                f"{what}: ecCodes wrote {eccodes.codes_get(h, 'shortName')!r}", field=name
                            )
                        messages.append(eccodes.codes_get_message(h))
                    finally:
                        eccodes.codes_release(h)
    finally:
        eccodes.codes_release(template)
    return write_bytes_atomic(b"".join(messages), path, force=force)


def _utc_seconds(value: Any) -> np.datetime64:
    """A time (string with or without ``Z``, datetime, datetime64) as naive UTC datetime64[s]."""
    import pandas as pd

    try:
        ts = pd.Timestamp(value)
    except (TypeError, ValueError):
        raise InputError(f"not a time: {value!r}", field="reference_time") from None
    if ts.tzinfo is not None:
        ts = ts.tz_convert("UTC").tz_localize(None)
    return np.datetime64(int(ts.value // 1_000_000_000), "s")


def _lon_axis(lons: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    from vairdata.atmosphere.forecast_field import _longitude_axis

    return _longitude_axis(lons, None)


def write_era5_netcdf(
    grid: xr.Dataset,
    path: PathType,
    layout: str = "cds",
    *,
    dtype: str = "float32",
    packed: bool = False,
    force: bool = False,
) -> Path:
    """Write a canonical grid as ERA5 pressure-level NetCDF, as the Climate Data Store does.

    Parameters
    ----------
    grid
        Canonical grid (see :func:`write_grib`).
    path
        Output file; written atomically.
    layout
        ``"cds"``: the current CDS layout, dims ``valid_time`` (seconds since 1970),
        ``pressure_level`` (hPa), ``latitude`` (descending), ``longitude``, with the
        ``number`` and ``expver`` coordinates. ``"legacy"``: the older layout, dims
        ``time`` (hours since 1900-01-01), ``level`` (millibars, int32), ``latitude``,
        ``longitude``.
    dtype
        Value type when not packed (the CDS uses ``float32``; ``float64`` for exact tests).
    packed
        Pack as int16 with ``scale_factor`` / ``add_offset`` (as older CDS files were).
    force
        Replace an existing file.
    """
    from vairdata.io.netcdf import check_can_write

    if layout not in ("cds", "legacy"):
        raise InputError(
            f"write_era5_netcdf: layout must be 'cds' or 'legacy', got {layout!r}", field="layout"
        )
    g = _check_grid(grid, "write_era5_netcdf").sortby("latitude", ascending=False)
    g = g.sortby("pressure_level", ascending=False)
    times = np.asarray(g["valid_time"].values).astype("datetime64[ns]")
    encoding: dict[str, dict[str, Any]] = {}
    attrs_global = {
        "Conventions": "CF-1.7",
        "institution": "European Centre for Medium-Range Weather Forecasts",
        "GRIB_centre": "ecmf",
        "history": "written by vairdata.io.forecast.write_era5_netcdf",
    }
    if layout == "cds":
        tname = "valid_time"
        out = g.copy()
        out = out.assign_coords(
            number=0,
            expver=("valid_time", np.array(["0001"] * times.size, dtype=object)),
        )
        out["pressure_level"] = out["pressure_level"].assign_attrs(
            units="hPa", long_name="pressure", standard_name="air_pressure", positive="down"
        )
        encoding["valid_time"] = {
            "units": "seconds since 1970-01-01",
            "calendar": "proleptic_gregorian",
            "dtype": "int64",
        }
    else:
        tname = "time"
        out = g.rename({"valid_time": "time", "pressure_level": "level"})
        out = out.assign_coords(level=("level", np.asarray(out["level"].values).astype(np.int32)))
        out["level"] = out["level"].assign_attrs(units="millibars", long_name="pressure_level")
        encoding["time"] = {
            "units": "hours since 1900-01-01 00:00:00.0",
            "calendar": "gregorian",
            "dtype": "int32",
        }
        hours = (times - np.datetime64("1900-01-01")).astype("timedelta64[s]").astype(np.int64)
        if np.any(hours % 3600):
            raise InputError("write_era5_netcdf: legacy layout needs whole-hour times", field="valid_time")
    out["latitude"] = out["latitude"].assign_attrs(
        units="degrees_north", standard_name="latitude", long_name="latitude"
    )
    out["longitude"] = out["longitude"].assign_attrs(
        units="degrees_east", standard_name="longitude", long_name="longitude"
    )
    out[tname] = out[tname].assign_attrs(standard_name="time", long_name="time")
    for name, pid in (("u", 131), ("v", 132), ("t", 130), ("z", 129)):
        out[name].attrs = dict(_VAR_ATTRS[name], GRIB_paramId=pid)
        if packed:
            values = np.asarray(out[name].values)
            vmin, vmax = float(values.min()), float(values.max())
            scale = (vmax - vmin) / (2**16 - 4) if vmax > vmin else 1.0  # keeps -32767 free
            offset = (vmax + vmin) / 2.0
            encoding[name] = {
                "dtype": "int16",
                "scale_factor": scale,
                "add_offset": offset,
                "_FillValue": np.int16(-32767),
            }
        else:
            encoding[name] = {"dtype": dtype, "zlib": True, "complevel": 1}
    out.attrs = attrs_global
    dest = check_can_write(path, force)
    fd, tmp = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=".tmp", dir=dest.parent)
    os.close(fd)
    try:
        out.to_netcdf(tmp, engine="netcdf4", format="NETCDF4", encoding=encoding)
        os.replace(tmp, dest)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return dest


# ---------------------------------------------------------------------------------------
# Building canonical grids (for the mission simulator and tests)
# ---------------------------------------------------------------------------------------
def grid_from_profiles(
    alt_m: ArrayLike,
    temperature: ArrayLike,
    wind_e: ArrayLike,
    wind_n: ArrayLike,
    *,
    valid_time: ArrayLike,
    latitude: ArrayLike,
    longitude: ArrayLike,
    pressure_bottom_pa: ArrayLike = 101325.0,
    pressure: ArrayLike | None = None,
    levels_hpa: ArrayLike | None = None,
) -> xr.Dataset:
    """Canonical grid from vertical profiles, hydrostatically consistent.

    The profile (geometric height against temperature and wind) is put on pressure
    levels: heights become geopotential at the grid's mean latitude (WGS84, see
    :mod:`vairdata.atmosphere.forecast_field`), temperature is taken linear in
    geopotential between profile points and the hypsometric equation is integrated
    exactly from ``pressure_bottom_pa`` at ``alt_m[0]``; each level's geopotential and
    temperature follow, and its wind is the profile's, linear in height. The same column
    is used at every latitude and longitude (horizontally uniform); profiles may vary
    with time.

    Parameters
    ----------
    alt_m
        Geometric heights of the profile, m above MSL, strictly increasing, shape ``(M,)``.
    temperature, wind_e, wind_n
        Temperature (K), eastward and northward wind (m/s), shape ``(M,)`` or ``(T, M)``.
    valid_time
        Valid times, ``datetime64`` UTC, shape ``(T,)``.
    latitude, longitude
        Grid axes, deg (use at least 2 of each, uniformly spaced, for GRIB).
    pressure_bottom_pa
        Pressure at ``alt_m[0]``, Pa, scalar or ``(T,)`` (ignored if ``pressure`` is given).
    pressure
        The profile's pressure, Pa, shape ``(M,)`` or ``(T, M)``, strictly decreasing.
    levels_hpa
        Pressure levels, hPa; default: the ERA5 levels inside the profile's pressure
        range. Every level must lie inside it (start the profile lower to cover
        1000 hPa, e.g. at -500 m).

    Returns
    -------
    xr.Dataset
        ``u``, ``v``, ``t``, ``z`` on ``(valid_time, pressure_level, latitude, longitude)``.
    """
    z = np.asarray(alt_m, dtype=float)
    times = np.atleast_1d(np.asarray(valid_time).astype("datetime64[ns]"))
    nt = times.size
    lats = np.atleast_1d(np.asarray(latitude, dtype=float))
    lons = np.atleast_1d(np.asarray(longitude, dtype=float))
    if z.ndim != 1 or z.size < 2 or np.any(np.diff(z) <= 0):
        raise InputError("profile heights must be 1-D and strictly increasing", field="alt")

    def per_time(a: ArrayLike, name: str) -> np.ndarray:
        arr = np.asarray(a, dtype=float)
        if arr.ndim == 1:
            arr = np.broadcast_to(arr, (nt, z.size))
        if arr.shape != (nt, z.size):
            raise InputError(
                f"profile shape {arr.shape}, expected ({z.size},) or ({nt}, {z.size})", field=name
            )
        if not np.all(np.isfinite(arr)):
            raise InputError("profile has non-finite values", field=name)
        return arr

    t_prof = per_time(temperature, "temperature")
    u_prof = per_time(wind_e, "wind_e")
    v_prof = per_time(wind_n, "wind_n")
    if np.any(t_prof <= 0):
        raise InputError("temperature must be positive (K)", field="temperature")
    p_bottom = np.broadcast_to(np.asarray(pressure_bottom_pa, dtype=float), (nt,))
    phi_prof = height_to_geopotential(z, float(np.mean(lats)))
    dphi = np.diff(phi_prof)
    # ln p at the profile points: exact for T linear in geopotential (log-mean temperature)
    if pressure is None:
        t_lm = _log_mean_t(t_prof[:, :-1], t_prof[:, 1:])
        lnp_prof = np.log(p_bottom)[:, None] + np.concatenate(
            [np.zeros((nt, 1)), np.cumsum(-dphi / (R_AIR * t_lm), axis=1)], axis=1
        )
    else:
        p_prof = per_time(pressure, "pressure")
        if np.any(p_prof <= 0) or np.any(np.diff(p_prof, axis=1) >= 0):
            raise InputError("profile pressure must be positive and strictly decreasing", field="pressure")
        lnp_prof = np.log(p_prof)
    if levels_hpa is None:
        lo, hi = np.exp(lnp_prof[:, -1].max()) / 100.0, np.exp(lnp_prof[:, 0].min()) / 100.0
        levels = np.array([x for x in ERA5_LEVELS_HPA if lo <= x <= hi], dtype=float)
    else:
        levels = np.sort(np.asarray(levels_hpa, dtype=float).ravel())[::-1]
    if levels.size < 2:
        raise InputError("fewer than 2 pressure levels inside the profile", field="pressure_level")
    lnp_lev = np.log(levels * 100.0)
    phi_out = np.empty((nt, levels.size))
    t_out = np.empty_like(phi_out)
    u_out = np.empty_like(phi_out)
    v_out = np.empty_like(phi_out)
    for it in range(nt):
        col = lnp_prof[it]
        if lnp_lev.max() > col[0] + 1e-12 or lnp_lev.min() < col[-1] - 1e-12:
            raise InputError(
                f"levels {levels.max():g}..{levels.min():g} hPa are not all inside the profile's "
                f"{np.exp(col[0]) / 100:.2f}..{np.exp(col[-1]) / 100:.2f} hPa",
                field="pressure_level",
            )
        # segment m with col[m] >= lnp >= col[m+1] (col decreasing)
        m = np.clip(np.searchsorted(-col, -lnp_lev, side="right") - 1, 0, z.size - 2)
        t0 = t_prof[it, m]
        a = (t_prof[it, m + 1] - t0) / dphi[m]
        big_l = lnp_lev - col[m]
        if pressure is None:  # exact inverse of the hypsometric equation, T linear in Phi
            ral = -R_AIR * a * big_l
            small = np.abs(ral) < 1e-12
            safe_a = np.where(small, 1.0, a)
            x = np.where(small, -R_AIR * t0 * big_l * (1.0 + ral / 2.0), t0 * np.expm1(ral) / safe_a)
        else:  # ln p linear in Phi between the profile's points
            x = big_l / (col[m + 1] - col[m]) * dphi[m]
        phi_out[it] = phi_prof[m] + x
        t_out[it] = t0 + a * x
        u_out[it] = np.interp(phi_out[it], phi_prof, u_prof[it])
        v_out[it] = np.interp(phi_out[it], phi_prof, v_prof[it])
    shape = (nt, levels.size, lats.size, lons.size)

    def spread(col: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(np.broadcast_to(col[:, :, None, None], shape))

    dims = ("valid_time", "pressure_level", "latitude", "longitude")
    return xr.Dataset(
        {
            name: (dims, spread(col), dict(_VAR_ATTRS[name]))
            for name, col in (("u", u_out), ("v", v_out), ("t", t_out), ("z", phi_out))
        },
        coords={
            "valid_time": times,
            "pressure_level": ("pressure_level", levels, {"units": "hPa"}),
            "latitude": ("latitude", lats, {"units": "degrees_north"}),
            "longitude": ("longitude", lons, {"units": "degrees_east"}),
        },
    )


def _log_mean_t(t0: np.ndarray, t1: np.ndarray) -> np.ndarray:
    from vairdata.atmosphere.forecast_field import _log_mean

    return _log_mean(t0, t1)
