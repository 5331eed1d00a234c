"""NetCDF files of time series: the time convention and atomic writes.

In memory a time series is an :class:`xarray.Dataset` whose coordinate ``time`` is
float64 seconds since ``ds.attrs["time_origin"]`` (ISO 8601 UTC, ``...Z``). In a file,
``time`` carries CF units ``seconds since <origin>``, so CF tools decode it to dates.

Outputs are written to a temporary file in the target directory and renamed into
place: a failure never leaves a half-written file, and an existing file is only
replaced when ``force`` is given.
"""

from __future__ import annotations

import json
import os
import re
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

from vairdata.errors import InputError, OutputExistsError

_SINCE = re.compile(r"^\s*(seconds?|s|secs?)\s+since\s+(.+?)\s*$", re.IGNORECASE)


def iso_utc(timestamp: pd.Timestamp | np.datetime64 | str) -> str:
    """``YYYY-MM-DDTHH:MM:SS[.ffffff]Z`` of a UTC instant."""
    ts = pd.Timestamp(timestamp)
    if ts.tzinfo is not None:
        ts = ts.tz_convert("UTC").tz_localize(None)
    text = ts.strftime("%Y-%m-%dT%H:%M:%S")
    if ts.microsecond:
        text += f".{ts.microsecond:06d}"
    return text + "Z"


def parse_time_origin(units: str, path: str | os.PathLike[str] | None = None) -> pd.Timestamp:
    """UTC origin of CF time units ``seconds since <ISO 8601>`` (naive, UTC)."""
    match = _SINCE.match(units)
    if not match:
        raise InputError(f"time units {units!r} are not 'seconds since <ISO 8601 UTC>'", path, "time")
    try:
        ts = pd.Timestamp(match.group(2).replace(" UTC", "").replace("UTC", ""))
    except (ValueError, TypeError) as exc:
        raise InputError(f"cannot read the time origin in {units!r}", path, "time") from exc
    if ts.tzinfo is not None:
        ts = ts.tz_convert("UTC").tz_localize(None)
    return ts


def time_origin(ds: xr.Dataset) -> pd.Timestamp:
    """The UTC origin of an in-memory time series."""
    return parse_time_origin(f"seconds since {ds.attrs['time_origin']}")


def absolute_time(ds: xr.Dataset) -> np.ndarray:
    """``datetime64[ns]`` UTC of each sample of an in-memory time series."""
    origin = time_origin(ds).to_datetime64().astype("datetime64[ns]")
    return origin + np.round(np.asarray(ds["time"].values, dtype=float) * 1e9).astype("timedelta64[ns]")


def open_time_series(path: str | os.PathLike[str]) -> xr.Dataset:
    """Open a NetCDF time series into memory with ``time`` in seconds since its origin.

    Raises
    ------
    InputError
        The file does not exist, is not NetCDF, or has no usable ``time``.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError("no such file", path)
    try:
        with xr.open_dataset(path, decode_times=False) as ds:
            ds = ds.load()
    except Exception as exc:  # netCDF4/HDF5 raise many kinds; all mean "not a readable NetCDF"
        raise InputError(f"not a readable NetCDF file ({type(exc).__name__})", path) from exc
    if "time" not in ds.variables:
        raise InputError("missing variable", path, "time")
    units = ds["time"].attrs.get("units")
    if units is None:
        raise InputError("no 'units' attribute (expected 'seconds since <ISO 8601 UTC>')", path, "time")
    origin = parse_time_origin(str(units), path)
    ds["time"] = ("time", np.asarray(ds["time"].values, dtype=float), {"units": "s"})
    ds.attrs["time_origin"] = iso_utc(origin)
    return ds


def encode_for_file(ds: xr.Dataset) -> xr.Dataset:
    """Copy of ``ds`` with CF time units from ``attrs['time_origin']``."""
    out = ds.copy()
    if "time" in out.coords and "time_origin" in out.attrs:
        out["time"] = out["time"].assign_attrs(
            units=f"seconds since {out.attrs['time_origin']}", standard_name="time", calendar="standard"
        )
    return out


def _umask_mode() -> int:
    """File mode a normal ``open`` would give (mkstemp makes 0600 files)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def check_can_write(path: str | os.PathLike[str], force: bool = False) -> Path:
    """Raise :class:`OutputExistsError` if ``path`` exists and ``force`` is not set."""
    path = Path(path)
    if path.exists() and not force:
        raise OutputExistsError("exists; not overwritten (use --force to replace it)", path)
    if path.parent and not path.parent.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
    return path


def write_netcdf_atomic(ds: xr.Dataset, path: str | os.PathLike[str], force: bool = False) -> Path:
    """Write ``ds`` to NetCDF-4 at ``path`` atomically (temporary file, then rename).

    Parameters
    ----------
    ds
        In-memory time series (or any dataset).
    path
        Destination; its directory is created if needed.
    force
        Replace an existing file.
    """
    encoded = encode_for_file(ds)
    return write_atomic(path, lambda tmp: encoded.to_netcdf(tmp, engine="netcdf4", format="NETCDF4"), force)


def write_atomic(path: str | os.PathLike[str], write: Callable[[Path], object], force: bool = False) -> Path:
    """Run ``write(tmp)`` on a temporary file beside ``path``, then rename it into place.

    The temporary file is removed if ``write`` fails; ``path`` is never half-written and
    an existing ``path`` is only replaced with ``force``. The file gets the mode a plain
    ``open`` would give (``mkstemp`` makes 0600 files).
    """
    path = check_can_write(path, force)
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        write(tmp)
        os.chmod(tmp, _umask_mode())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def write_bytes_atomic(data: bytes, path: str | os.PathLike[str], force: bool = False) -> Path:
    """Write raw bytes atomically (same rules as :func:`write_atomic`)."""
    return write_atomic(path, lambda tmp: tmp.write_bytes(data), force)


def json_safe(obj: object) -> object:
    """``obj`` with non-finite floats replaced by ``None`` (strict JSON has no NaN)."""
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_safe(v) for v in obj]
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    return obj


def write_json_atomic(obj: object, path: str | os.PathLike[str], force: bool = False) -> Path:
    """Write ``obj`` as indented strict JSON, atomically."""
    text = json.dumps(json_safe(obj), indent=2, allow_nan=False) + "\n"
    return write_atomic(path, lambda tmp: tmp.write_text(text), force)
