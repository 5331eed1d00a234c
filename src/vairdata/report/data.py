"""Reading a run directory for the report.

A run directory holds (see the data contract) ``flight.nc`` (or the same log as
``flight.csv`` / ``flight.parquet``, time in seconds since the estimates' origin),
``truth.nc``, the forecast file(s) and one estimate per method, ``estimate_<method>.nc``.
Any subset works, except that at least one estimate is needed.

Times are read with ``decode_times=False``: the coordinate ``time`` becomes float64
seconds since the origin of its CF units (``seconds since <ISO-8601>``). When files
carry different origins, every file is shifted onto one common origin (the flight
log's, else the first estimate's), kept in ``attrs["time_origin"]``, as the
architecture's in-memory convention says.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

from vairdata.errors import InputError

METHOD_ORDER: tuple[str, ...] = ("zero-wind", "basic", "ekf", "smoother")
"""The contract's estimation methods, in the order the report shows them."""

AIR_DATA: tuple[str, ...] = ("alpha", "beta", "mach", "tas")
"""The four air-data quantities the report compares and scores."""

FLIGHT_TABLES: tuple[str, ...] = ("flight.csv", "flight.parquet", "flight.pq")
"""Flight logs as tables that the report reads when there is no ``flight.nc`` (time in s)."""

_UNIT_SECONDS = {
    "s": 1.0, "sec": 1.0, "secs": 1.0, "second": 1.0, "seconds": 1.0,
    "min": 60.0, "mins": 60.0, "minute": 60.0, "minutes": 60.0,
    "h": 3600.0, "hr": 3600.0, "hrs": 3600.0, "hour": 3600.0, "hours": 3600.0,
    "d": 86400.0, "day": 86400.0, "days": 86400.0,
}  # fmt: skip

_SINCE = re.compile(r"^\s*(\w+)\s+since\s+(.+?)\s*$", re.IGNORECASE)


@dataclass
class RunData:
    """The files of one run, on one time axis.

    Attributes
    ----------
    run_dir
        The directory read.
    flight, truth
        The flight log and the truth, or ``None`` when the file is absent.
    estimates
        Method label -> estimate, in the report's order (zero-wind, basic, ekf, smoother, others).
    estimate_paths
        Method label -> file the estimate came from.
    time_origin
        Common time origin (ISO 8601) of every ``time`` coordinate, or ``None`` if unknown.
    other_files
        Names of the other files in the directory (forecast files and the like).
    notes
        Remarks for the reader (missing files, shifted origins).
    flight_file
        Name of the file the flight log came from (``flight.nc``, ``flight.csv``,
        ``flight.parquet``), or ``None``.
    """

    run_dir: Path
    flight: xr.Dataset | None
    truth: xr.Dataset | None
    estimates: dict[str, xr.Dataset]
    estimate_paths: dict[str, Path]
    time_origin: str | None
    other_files: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    flight_file: str | None = None


def parse_time_units(units: str | None, path: Path) -> tuple[float, pd.Timestamp | None]:
    """Seconds per unit and origin of CF time units such as ``seconds since 2007-02-24T10:00:00Z``.

    Plain ``s`` (no origin) gives origin ``None``.

    Raises
    ------
    InputError
        Units that are not a time unit.
    """
    if units is None or str(units).strip() == "":
        return 1.0, None
    text = str(units).strip()
    match = _SINCE.match(text)
    if match is None:
        scale = _UNIT_SECONDS.get(text.lower())
        if scale is None:
            raise InputError(f"time units {text!r} are not 'seconds since <ISO-8601>'", path, "time")
        return scale, None
    unit, origin_text = match.group(1).lower(), match.group(2)
    scale = _UNIT_SECONDS.get(unit)
    if scale is None:
        raise InputError(f"time unit {unit!r} in {text!r} is not a time unit", path, "time")
    try:
        origin = pd.Timestamp(origin_text)
    except (ValueError, TypeError) as exc:
        raise InputError(f"time origin {origin_text!r} is not an ISO-8601 date", path, "time") from exc
    if origin.tzinfo is not None:
        origin = origin.tz_convert("UTC").tz_localize(None)
    return scale, origin


def _iso(origin: pd.Timestamp) -> str:
    fraction = f".{origin.microsecond:06d}" if origin.microsecond else ""
    return origin.strftime("%Y-%m-%dT%H:%M:%S") + fraction + "Z"


def open_time_series(path: Path) -> tuple[xr.Dataset, pd.Timestamp | None]:
    """Open one NetCDF time series with time as float seconds; return it and its origin.

    Raises
    ------
    InputError
        The file cannot be read as NetCDF, has no ``time`` or a time that does not increase.
    """
    try:
        with xr.open_dataset(path, decode_times=False) as ds_file:
            ds = ds_file.load()
    except Exception as exc:  # netCDF4/h5py/xarray raise many kinds of errors
        raise InputError(f"cannot read as NetCDF ({type(exc).__name__}: {exc})", path) from exc
    if "time" not in ds.variables:
        raise InputError("no 'time' coordinate", path, "time")
    time = ds["time"]
    if time.ndim != 1:
        raise InputError("'time' must be one-dimensional", path, "time")
    scale, origin = parse_time_units(time.attrs.get("units"), path)
    try:
        seconds = np.asarray(time.values, dtype=np.float64) * scale
    except (TypeError, ValueError) as exc:
        raise InputError("'time' is not numeric", path, "time") from exc
    if seconds.size == 0:
        raise InputError("no samples", path, "time")
    if not np.all(np.isfinite(seconds)):
        raise InputError("'time' has non-finite values", path, "time")
    if seconds.size > 1 and not np.all(np.diff(seconds) > 0):
        raise InputError("'time' is not strictly increasing", path, "time")
    ds = ds.assign_coords(time=("time", seconds, {"units": "s"}))
    check_series(ds, path)
    return ds, origin


_SERIES = (
    *AIR_DATA, *(f"{n}_std" for n in AIR_DATA), *(f"{n}_meas" for n in AIR_DATA),
    "wind_n", "wind_e", "wind_d", "wind_n_std", "wind_e_std", "forecast_wind_n", "forecast_wind_e",
    "alt", "f_y", "pressure_altitude", "temperature", "pressure", "qbar", "quality", "nis",
)  # fmt: skip
"""Variables the report plots as time series: each must be numeric and along ``time`` only."""


def check_series(ds: xr.Dataset, path: Path) -> None:
    """Raise :class:`InputError` if a variable the report plots is not a numeric series along ``time``."""
    for name in ds.data_vars:
        key = str(name)
        if key not in _SERIES and not key.startswith("nis_"):
            continue
        var = ds[name]
        if var.dims != ("time",):
            raise InputError(f"must be a time series, dimension ('time',), not {var.dims}", path, key)
        if not (np.issubdtype(var.dtype, np.number) or np.issubdtype(var.dtype, np.bool_)):
            raise InputError(f"must be numeric, not {var.dtype}", path, key)


def _method_of(path: Path, ds: xr.Dataset) -> str:
    method = ds.attrs.get("method")
    if isinstance(method, str) and method.strip():
        return method.strip()
    stem = path.stem
    return stem[len("estimate_") :] if stem.startswith("estimate_") else stem


def _order_key(label: str) -> tuple[int, str]:
    return (METHOD_ORDER.index(label), "") if label in METHOD_ORDER else (len(METHOD_ORDER), label)


def _estimate_files(run_dir: Path) -> list[Path]:
    """``estimate_*.nc`` plus any other ``*.nc`` whose global attribute ``method`` marks an estimate."""
    named = sorted(run_dir.glob("estimate_*.nc"))
    others = []
    for path in sorted(run_dir.glob("*.nc")):
        if path in named or path.name in ("flight.nc", "truth.nc"):
            continue
        try:
            with xr.open_dataset(path, decode_times=False) as ds:
                if "method" in ds.attrs and "alpha" in ds.variables:
                    others.append(path)
        except Exception:  # not ours to judge: a forecast or anything else
            continue
    return named + others


def load_run(run_dir: str | Path) -> RunData:
    """Read a run directory for the report.

    Parameters
    ----------
    run_dir
        Directory with ``estimate_<method>.nc`` files and optionally ``flight.nc`` and ``truth.nc``.

    Returns
    -------
    RunData
        Every time coordinate in seconds since ``time_origin``.

    Raises
    ------
    InputError
        No such directory, no estimate in it, or a file that cannot be read.
    """
    run_dir = Path(run_dir)
    if not run_dir.exists():
        raise InputError("no such run directory", run_dir)
    if not run_dir.is_dir():
        raise InputError("not a directory (give the run directory)", run_dir)
    estimate_files = _estimate_files(run_dir)
    if not estimate_files:
        raise InputError("no estimate in the run directory (expected estimate_<method>.nc)", run_dir)

    notes: list[str] = []
    opened: list[tuple[str, Path, xr.Dataset, pd.Timestamp | None]] = []
    table = next((run_dir / n for n in FLIGHT_TABLES if (run_dir / n).is_file()), None)
    for name in ("flight", "truth"):
        path = run_dir / f"{name}.nc"
        if path.exists():
            ds, origin = open_time_series(path)
            opened.append((name, path, ds, origin))
        elif not (name == "flight" and table is not None):
            notes.append(
                f"No {name}.nc in the run directory: figures and statistics that need it are skipped."
            )
    estimates_opened = []
    for path in estimate_files:
        ds, origin = open_time_series(path)
        if not any(name in ds.variables for name in AIR_DATA):
            raise InputError("estimate has none of alpha, beta, mach, tas", path, "alpha")
        estimates_opened.append(("estimate", path, ds, origin))
    if table is not None and not (run_dir / "flight.nc").exists():
        origin = next((o for _, _, _, o in estimates_opened if o is not None), None)
        opened.insert(0, ("flight", table, *_read_flight_table(table, origin, notes)))
    opened.extend(estimates_opened)

    origins = [origin for _, _, _, origin in opened if origin is not None]
    reference = origins[0] if origins else None
    flight = truth = None
    estimates: dict[str, xr.Dataset] = {}
    paths: dict[str, Path] = {}
    for kind, path, ds, origin in opened:
        if reference is not None and origin is not None and origin != reference:
            shift = (origin - reference).total_seconds()
            ds = ds.assign_coords(time=("time", ds["time"].values + shift, {"units": "s"}))
            notes.append(
                f"{path.name}: time origin {_iso(origin)} shifted by {shift:+.3f} s to the common origin."
            )
        elif reference is not None and origin is None:
            notes.append(f"{path.name}: time has no origin; taken as seconds since {_iso(reference)}.")
        if reference is not None:
            ds.attrs["time_origin"] = _iso(reference)
        if kind == "flight":
            flight = ds
        elif kind == "truth":
            truth = ds
        else:
            label = _method_of(path, ds)
            if label in estimates:
                label = f"{label} ({path.name})"
            estimates[label] = ds
            paths[label] = path
    order = sorted(estimates, key=_order_key)
    flight_name = next((p.name for k, p, _, _ in opened if k == "flight"), None)
    known = {
        "flight.nc",
        "truth.nc",
        *([flight_name] if flight_name else []),
        *(p.name for p in paths.values()),
    }
    listed = (p for p in run_dir.iterdir() if p.is_file() and not p.name.startswith("."))  # no hidden files
    other_files = sorted(p.name for p in listed if p.name not in known)
    return RunData(
        run_dir=run_dir,
        flight=flight,
        truth=truth,
        estimates={label: estimates[label] for label in order},
        estimate_paths={label: paths[label] for label in order},
        time_origin=None if reference is None else _iso(reference),
        other_files=other_files,
        notes=notes,
        flight_file=flight_name,
    )


def _read_flight_table(
    path: Path, origin: pd.Timestamp | None, notes: list[str]
) -> tuple[xr.Dataset, pd.Timestamp | None]:
    """A CSV or Parquet flight log (time in s) on the estimates' time origin, validated."""
    from vairdata.io.flight_log import read_flight_log

    t0 = _iso(origin) if origin is not None else "1970-01-01T00:00:00Z"
    ds = read_flight_log(path, t0=t0)
    check_series(ds, path)
    notes.append(
        f"Flight log read from {path.name}; its time column taken as seconds since "
        + (f"{t0}, the estimates' time origin." if origin is not None else "an unknown origin.")
    )
    return ds, origin


def series_on(ds: xr.Dataset | None, name: str, time: np.ndarray) -> np.ndarray | None:
    """Variable ``name`` of ``ds`` linearly interpolated onto ``time`` (NaN outside its span).

    Returns ``None`` when ``ds`` is ``None`` or lacks the variable. Used to compare files whose
    time axes differ (the contract puts them on one axis; interpolation makes that a no-op).
    """
    if ds is None or name not in ds.variables or ds[name].dims != ("time",):
        return None
    t_src = np.asarray(ds["time"].values, dtype=np.float64)
    values = np.asarray(ds[name].values, dtype=np.float64)
    if t_src.shape == time.shape and np.array_equal(t_src, time):
        return values
    out = np.interp(time, t_src, values, left=np.nan, right=np.nan)
    return np.asarray(out, dtype=np.float64)


def first_time(run: RunData) -> float:
    """Start of the flight: the flight log's first sample, else the earliest estimate sample."""
    if run.flight is not None:
        return float(run.flight["time"].values[0])
    return float(min(ds["time"].values[0] for ds in run.estimates.values()))


def has_any(datasets: Mapping[str, xr.Dataset], name: str) -> bool:
    """Whether any of ``datasets`` holds variable ``name``."""
    return any(name in ds.variables for ds in datasets.values())
