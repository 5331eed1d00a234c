"""Flight logs: read, validate and write (data contract, "Flight log").

NetCDF is canonical (dimension ``time``, CF time units, a ``units`` attribute on each
variable); CSV and Parquet carry the same column names and units, with time in
seconds and the UTC origin given separately (``--t0``). Everything read is checked: a
missing or mis-united variable, a non-finite sample, a time axis that is not strictly
increasing or a value out of its physical range is an :class:`InputError` naming the
file and the field.

Documented exceptions (docs/reliability.md), each a warning, then a flag in the estimate:

- **INS velocity dropout**: ``NaN`` in ``v_n``, ``v_e`` or ``v_d`` (a NetCDF fill value,
  an empty CSV cell) is the INS without a velocity solution on that row: the filter
  skips the velocity measurement there (``quality`` bit 8). The first sample must have
  a velocity (the filter starts from it); ``inf`` is always an error.
- **Jittered rate**: any strictly increasing time axis is accepted; each prediction
  uses its own step.
- **Data gaps**: a step longer than :data:`GAP_FACTOR` times the median step is a gap
  (missing rows). Up to :data:`MAX_GAP_S` it is bridged by the filter's prediction (a
  warning; the sample after the gap is flagged, ``quality`` bit 32); longer is an error.
- **Air-data-system dropout**: ``NaN`` in ``alpha_meas``, ``beta_meas``, ``pt_meas`` or
  ``ps_meas`` is that sensor without a reading on that row (a warning); ``inf`` is an error.
- **Jumps**: a position step farther than the INS velocity moves the vehicle in that step,
  by more than :data:`JUMP_M` (1 km), is an error naming ``lat, lon`` or ``alt``: the log is
  not one continuous flight (logs joined end to end). A jump of the INS velocity itself is a
  sensor fault the filter gates and recovers from (docs/reliability.md).
- **Unknown columns**: a column that is not in the contract is ignored, with a warning.
- **Angular rates the vehicle does not use**: ``p``, ``q``, ``r`` are required only where
  the vehicle's aerodynamic model reads them (:func:`vehicle_columns`; give ``vehicle``
  to :func:`read_flight_log`, or call :func:`check_vehicle_columns`). Absent, the
  estimator takes them as 0 rad/s.

Units at the edge: an angular rate above :data:`MAX_RATE_RAD_S` (10 rad/s, 573 deg/s) or a
control deflection above pi/2 rad is not physical for these vehicles and is refused as a
column given in degrees; a deflection or measured vane angle above
:data:`DEGREE_WARNING_RAD` (40 deg when read as rad) is accepted with a warning that it
looks like degrees. A pitot total pressure ``pt_meas`` or static-port pressure ``ps_meas``
outside (0, :data:`MAX_TOTAL_PRESSURE_PA`] resp. (0, :data:`MAX_STATIC_PRESSURE_PA`] Pa is
refused, and so is a column whose median ratio to the standard-atmosphere pressure at ``alt``
says it is not in Pa (hPa, kPa, psi).
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

from vairdata.errors import InputError
from vairdata.io.netcdf import iso_utc, open_time_series, write_netcdf_atomic
from vairdata.io.variables import (
    ADS_COLUMNS,
    CONTROL_PREFIX,
    CONTROL_UNITS,
    FLIGHT_LOG_OPTIONAL,
    FLIGHT_LOG_REQUIRED,
    units_match,
)

log = logging.getLogger(__name__)

#: INS velocity columns: NaN there is a documented dropout, not an error.
INS_VELOCITY: tuple[str, ...] = ("v_n", "v_e", "v_d")
#: A time step longer than this many median steps is a data gap (missing rows).
GAP_FACTOR = 2.0
#: Longest data gap (s) bridged by prediction; a longer one is an input error.
MAX_GAP_S = 1.0

#: A position step farther than the INS velocity moves the vehicle in that step by more than
#: this (m) is a jump: not one continuous flight (logs joined end to end, a position reset).
JUMP_M = 1000.0

#: Angular rates the estimator can do without (taken as 0) where the vehicle does not use them.
RATES: tuple[str, ...] = ("p", "q", "r")
#: Largest plausible angular rate, rad/s: above it the column is taken to be in deg/s (refused).
MAX_RATE_RAD_S = 10.0
#: A deflection or vane angle above this (rad) is accepted with a "looks like degrees" warning.
DEGREE_WARNING_RAD = float(np.radians(40.0))
#: Largest plausible control deflection, rad: above it the column is taken to be in degrees.
MAX_DEFLECTION_RAD = float(np.pi / 2)

#: Largest plausible pitot total pressure, Pa (Rayleigh pitot at Mach 4 at sea level is ~2.1 MPa).
MAX_TOTAL_PRESSURE_PA = 3.0e6
#: Largest plausible static pressure, Pa (the standard atmosphere 1.5 km below sea level).
MAX_STATIC_PRESSURE_PA = 1.2e5
#: Plausible median ratio of ``ps_meas`` resp. ``pt_meas`` to the standard pressure at ``alt``.
_PRESSURE_RATIO: dict[str, tuple[float, float]] = {"ps_meas": (0.5, 2.0), "pt_meas": (0.5, 200.0)}

#: Physical range of each variable: values outside are an input error.
_RANGES: dict[str, tuple[float, float]] = {
    "lat": (-90.0, 90.0),
    "lon": (-360.0, 360.0),
    "alt": (-1000.0, 150_000.0),  # to 150 km since 22 Dec 2026 (reentry; was 100 km)
    "roll": (-2 * np.pi, 2 * np.pi),
    "pitch": (-np.pi / 2 - 1e-9, np.pi / 2 + 1e-9),
    "yaw": (-2 * np.pi, 2 * np.pi),
    "v_n": (-1e4, 1e4),
    "v_e": (-1e4, 1e4),
    "v_d": (-1e4, 1e4),
    "p": (-MAX_RATE_RAD_S, MAX_RATE_RAD_S),
    "q": (-MAX_RATE_RAD_S, MAX_RATE_RAD_S),
    "r": (-MAX_RATE_RAD_S, MAX_RATE_RAD_S),
    "f_x": (-2000.0, 2000.0),
    "f_y": (-2000.0, 2000.0),
    "f_z": (-2000.0, 2000.0),
    "mass": (0.0, 1e7),
    "alpha_meas": (-np.pi, np.pi),
    "beta_meas": (-np.pi, np.pi),
    "mach_meas": (0.0, 50.0),
    "tas_meas": (0.0, 2e4),
    "pt_meas": (1e-9, MAX_TOTAL_PRESSURE_PA),
    "ps_meas": (1e-9, MAX_STATIC_PRESSURE_PA),
}

#: What a value outside its range most likely means (added to the error message).
_RANGE_HINT: dict[str, str] = {
    **{n: f"above {MAX_RATE_RAD_S:g} rad/s: looks like deg/s (the contract wants rad/s)" for n in RATES},
    "roll": "looks like degrees (the contract wants rad)",
    "pitch": "looks like degrees (the contract wants rad)",
    "yaw": "looks like degrees (the contract wants rad)",
    "alpha_meas": "looks like degrees (the contract wants rad)",
    "beta_meas": "looks like degrees (the contract wants rad)",
}


def vehicle_columns(vehicle: object) -> tuple[list[str], list[str]]:
    """The angular rates and the controls a vehicle's aerodynamic model reads.

    Returns
    -------
    rates, controls
        Subsets of ``p, q, r`` and the ``delta_*`` contract names. A vehicle that does not
        say what it reads (no ``_used`` set) is taken to read every rate.
    """
    used = getattr(vehicle, "_used", None)
    rates = list(RATES) if used is None else [n for n in RATES if n in used]
    return rates, [str(c) for c in getattr(vehicle, "control_names", ())]


def check_vehicle_columns(
    ds: xr.Dataset, vehicle: object, path: str | os.PathLike[str] | None = None, controls: bool = True
) -> None:
    """Raise :class:`InputError` if the log lacks an angular rate or a control the vehicle's
    force model reads (a control the moments alone read is not among them: the filter uses
    no moments). ``controls``: check the controls too (the filters' methods; the algebraic ones
    use no force model). The command line's ``--assume NAME=VALUE`` supplies a control the log
    lacks; the Python ``estimate`` takes a missing control as 0 rad with a warning.
    """
    rates, read = vehicle_columns(vehicle)
    for name in rates:
        if name not in ds.variables:
            raise InputError("missing variable (the vehicle's aerodynamic model reads it)", path, name)
    for name in read if controls else ():
        if name not in ds.variables:
            raise InputError(
                f"missing control: the vehicle's force model reads it; give the column, or say what to "
                f"assume (--assume {name}=0, rad)", path, name,
            )  # fmt: skip
    if controls:
        for name in getattr(vehicle, "moment_controls", ()):
            if name not in ds.variables:
                log.info("%s: no column %r; only the vehicle's moments read it and the filter uses no "
                         "moments, so it is not needed", path or "flight log", name)  # fmt: skip


def _expected_units(name: str) -> str | None:
    if name in FLIGHT_LOG_REQUIRED:
        return FLIGHT_LOG_REQUIRED[name]
    if name in FLIGHT_LOG_OPTIONAL:
        return FLIGHT_LOG_OPTIONAL[name]
    if name.startswith(CONTROL_PREFIX):
        return CONTROL_UNITS
    return None


def data_gaps(time: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Data gaps of a strictly increasing time axis.

    Returns
    -------
    index, length_s
        The sample right after each gap (a step longer than :data:`GAP_FACTOR` median
        steps) and the length of that step, s.
    """
    time = np.asarray(time, dtype=float)
    if time.size < 3:
        return np.zeros(0, dtype=np.intp), np.zeros(0)
    steps = np.diff(time)
    k = np.flatnonzero(steps > GAP_FACTOR * float(np.median(steps)))
    return k + 1, steps[k]


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) index pairs of the runs of True in a boolean array."""
    edges = np.diff(np.r_[0, mask.astype(np.int8), 0])
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist(), strict=True))


def validate_flight_log(
    ds: xr.Dataset, path: str | os.PathLike[str] | None = None, vehicle: object | None = None
) -> xr.Dataset:
    """Check a flight log against the contract; return it with float64 variables.

    ``p``, ``q``, ``r`` may be absent (the estimator takes 0 rad/s); with ``vehicle``, those
    its aerodynamic model reads are required (:func:`check_vehicle_columns`). A data gap
    (missing rows) up to :data:`MAX_GAP_S` and ``NaN`` INS velocity rows
    (a dropout) are accepted with a warning (module docstring); a column outside the
    contract is ignored with a warning.

    Raises
    ------
    InputError
        Naming ``path`` and the offending field.
    """
    if "time" not in ds.coords and "time" not in ds.variables:
        raise InputError("missing variable", path, "time")
    time = np.asarray(ds["time"].values, dtype=float)
    if time.size < 2:
        raise InputError(f"needs at least 2 samples, has {time.size}", path, "time")
    if not np.all(np.isfinite(time)):
        bad = int(np.flatnonzero(~np.isfinite(time))[0])
        raise InputError(f"non-finite time at sample {bad}", path, "time")
    steps = np.diff(time)
    if np.any(steps <= 0):
        k = int(np.flatnonzero(steps <= 0)[0])
        kind = "duplicate" if steps[k] == 0 else "decreasing"
        raise InputError(f"{kind} time at sample {k + 1} (t = {time[k + 1]:.6g} s)", path, "time")
    gap_at, gap_len = data_gaps(time)
    if gap_at.size:
        worst = int(np.argmax(gap_len))
        where = f"{gap_len[worst]:.3g} s before t = {time[gap_at[worst]]:.6g} s"
        if gap_len[worst] > MAX_GAP_S:
            raise InputError(
                f"data gap of {where} (rows missing; at most {MAX_GAP_S:g} s is bridged by prediction)",
                path,
                "time",
            )
        log.warning(
            "%s: 'time': %d data gap(s), longest %s: bridged by prediction, the sample after each "
            "gap flagged in 'quality' (bit 32)", path, gap_at.size, where,
        )
    for name in FLIGHT_LOG_REQUIRED:
        if name not in ds.variables and name not in RATES:
            raise InputError("missing variable", path, name)
    if vehicle is not None:
        check_vehicle_columns(ds, vehicle, path)
    out = ds.copy()
    for var_name in list(ds.data_vars):
        name = str(var_name)
        expected = _expected_units(name)
        if expected is None:
            log.warning("%s: '%s' is not a flight-log variable of the contract; ignored", path, name)
            continue
        var = ds[name]
        if var.dims != ("time",):
            raise InputError(f"must have the single dimension 'time', has {var.dims}", path, str(name))
        units = var.attrs.get("units")
        if units is None:
            raise InputError(f"no 'units' attribute (expected '{expected}')", path, str(name))
        if not units_match(str(units), expected):
            raise InputError(f"units '{units}' but the contract says '{expected}'", path, str(name))
        values = np.asarray(var.values, dtype=float)
        finite = np.isfinite(values)
        if name in INS_VELOCITY or name in ADS_COLUMNS:
            finite |= np.isnan(values)  # a dropout, checked below; inf stays an error
        if not np.all(finite):
            k = int(np.flatnonzero(~finite)[0])
            raise InputError(
                f"non-finite value ({values[k]}) at sample {k} (t = {time[k]:.6g} s)", path, str(name)
            )
        lo, hi = _RANGES.get(str(name), (-np.inf, np.inf))
        if name == "mass" and np.any(values <= 0):
            raise InputError("must be > 0", path, "mass")
        if name.startswith(CONTROL_PREFIX):
            lo, hi = -MAX_DEFLECTION_RAD, MAX_DEFLECTION_RAD
        with np.errstate(invalid="ignore"):
            outside = (values < lo) | (values > hi)
        if np.any(outside):
            k = int(np.flatnonzero(outside)[0])
            hint = _RANGE_HINT.get(
                name, "looks like degrees (the contract wants rad)" if name.startswith(CONTROL_PREFIX) else ""
            )
            raise InputError(
                f"value {values[k]:.6g} at sample {k} is outside [{lo:.6g}, {hi:.6g}] {expected}"
                + (f"; {hint}" if hint else ""),
                path,
                str(name),
            )
        if name.startswith(CONTROL_PREFIX) or name in ("alpha_meas", "beta_meas"):
            largest = float(np.nanmax(np.abs(values))) if np.isfinite(values).any() else 0.0
            if largest > DEGREE_WARNING_RAD:
                log.warning(
                    "%s: '%s': largest value %.3g rad (%.0f deg): looks like degrees; the contract wants rad",
                    path, name, largest, np.degrees(largest),
                )
        if name in _PRESSURE_RATIO:
            _check_pressure_units(name, values, ds, path)
        if name in ADS_COLUMNS and np.isnan(values).any():
            log.warning(
                "%s: '%s': %d sample(s) missing (NaN): a sensor dropout, not used there",
                path, name, int(np.isnan(values).sum()),
            )
        out[name] = ("time", values, {**var.attrs, "units": expected})
    _check_ins_dropouts(out, time, path)
    _check_position_jumps(out, time, path)
    out = out.assign_coords(time=("time", time, {"units": "s"}))
    return out


def _check_pressure_units(
    name: str, values: np.ndarray, ds: xr.Dataset, path: str | os.PathLike[str] | None
) -> None:
    """Refuse an ADS pressure column whose median ratio to the standard pressure at ``alt``
    says it is not in Pa (a per-flight units check; a faulted sensor moves some samples, not
    the unit of the whole column)."""
    if "alt" not in ds.variables or np.isnan(values).all():
        return
    from vairdata.atmosphere.standard import ALTITUDE_RANGE_M, standard_atmosphere

    alt = np.clip(np.asarray(ds["alt"].values, dtype=float), *ALTITUDE_RANGE_M)
    if not np.isfinite(alt).all():
        return  # the altitude's own check reports it
    ratio = float(np.nanmedian(values / standard_atmosphere(alt).pressure))
    lo, hi = _PRESSURE_RATIO[name]
    if lo <= ratio <= hi:
        return
    hint = ""
    for unit, factor in (("hPa", 1e-2), ("kPa", 1e-3), ("psi", 1.0 / 6894.757), ("mbar", 1e-2)):
        if lo <= ratio / factor <= hi:
            hint = f"; looks like {unit} (the contract wants Pa)"
            break
    raise InputError(
        f"median ratio {ratio:.3g} to the standard-atmosphere pressure at 'alt' is outside "
        f"[{lo:g}, {hi:g}]{hint}", path, name,
    )  # fmt: skip


def _check_position_jumps(ds: xr.Dataset, time: np.ndarray, path: str | os.PathLike[str] | None) -> None:
    """A position step farther than the INS velocity can move the vehicle (plus :data:`JUMP_M`)
    is bad input: the log is not one continuous flight (module docstring).

    Horizontal: the chord between successive positions against the larger horizontal INS
    speed of the two samples times the step; vertical: the height step against the larger
    ``|v_d|``. Rows without a velocity (a dropout) are not checked. Valid at the poles: the
    chord does not depend on the longitude's convention.
    """
    if not all(n in ds.variables for n in ("lat", "lon", "alt", *INS_VELOCITY)) or time.size < 2:
        return
    lat = np.radians(np.asarray(ds["lat"].values, dtype=float))
    lon = np.radians(np.asarray(ds["lon"].values, dtype=float))
    alt = np.asarray(ds["alt"].values, dtype=float)
    r = 6.371e6 + alt
    xyz = np.stack([r * np.cos(lat) * np.cos(lon), r * np.cos(lat) * np.sin(lon), r * np.sin(lat)], axis=1)
    d = np.diff(xyz, axis=0)
    dz = np.diff(alt)
    horizontal = np.sqrt(np.maximum(np.sum(d * d, axis=1) - dz * dz, 0.0))  # chord less its vertical part
    dt = np.diff(time)
    vn, ve, vd = (np.asarray(ds[n].values, dtype=float) for n in INS_VELOCITY)
    speed_h = np.hypot(vn, ve)
    with np.errstate(invalid="ignore"):
        reach_h = np.fmax(speed_h[1:], speed_h[:-1]) * dt
        reach_v = np.fmax(np.abs(vd[1:]), np.abs(vd[:-1])) * dt
    reach_h = np.where(np.isfinite(reach_h), reach_h, np.inf)  # a dropout: not checked
    reach_v = np.where(np.isfinite(reach_v), reach_v, np.inf)
    for field, step, reach in (("lat, lon", horizontal, reach_h), ("alt", np.abs(dz), reach_v)):
        over = step - reach > JUMP_M
        if np.any(over):
            k = int(np.flatnonzero(over)[0])
            raise InputError(
                f"the position jumps by {step[k]:.0f} m between t = {time[k]:.6g} s and {time[k + 1]:.6g} s, "
                f"farther than the INS velocity moves it ({reach[k]:.0f} m): not one continuous flight "
                "(logs joined end to end?); split the log there", path, field,
            )  # fmt: skip


def _check_ins_dropouts(ds: xr.Dataset, time: np.ndarray, path: str | os.PathLike[str] | None) -> None:
    """NaN INS velocity rows: a documented dropout (warning), but not at the first sample."""
    missing = np.zeros(time.size, dtype=bool)
    for name in INS_VELOCITY:
        missing |= np.isnan(np.asarray(ds[name].values, dtype=float))
    if not missing.any():
        return
    if missing[0]:
        name = next(n for n in INS_VELOCITY if np.isnan(float(ds[n].values[0])))
        raise InputError(
            "INS velocity missing (NaN) at the first sample: the filter starts from it; "
            "trim the log to start with a velocity", path, name,
        )
    runs = _runs(missing)
    start, stop = max(runs, key=lambda r: time[r[1] - 1] - time[r[0]])
    log.warning(
        "%s: 'v_n, v_e, v_d': INS velocity missing (NaN) on %d samples in %d dropout(s), longest "
        "%.3g s from t = %.6g s: bridged by prediction, flagged in 'quality' (bit 8)",
        path, int(missing.sum()), len(runs), time[stop - 1] - time[start], time[start],
    )


def control_names(ds: xr.Dataset) -> list[str]:
    """The ``delta_*`` control columns of a flight log."""
    return sorted(str(n) for n in ds.data_vars if str(n).startswith(CONTROL_PREFIX))


def read_flight_log(
    path: str | os.PathLike[str], t0: str | None = None, vehicle: object | None = None
) -> xr.Dataset:
    """Read and validate a flight log (NetCDF, CSV or Parquet).

    Parameters
    ----------
    path
        ``.nc``/``.nc4``/``.netcdf``, ``.csv`` or ``.parquet``/``.pq``.
    t0
        UTC origin (ISO 8601) of the time column of a CSV or Parquet log; ignored
        for NetCDF, whose ``time`` units carry it.
    vehicle
        The vehicle the log will be estimated with: the angular rates its model reads
        are required (otherwise ``p``, ``q``, ``r`` may be absent).

    Returns
    -------
    xarray.Dataset
        Contract variables on coordinate ``time`` (float s since
        ``attrs['time_origin']``).
    """
    path = Path(path)
    if not path.is_file():
        raise InputError("no such file", path)
    suffix = path.suffix.lower()
    if suffix in (".csv", ".parquet", ".pq"):
        ds = _read_table(path, t0)
    else:
        ds = open_time_series(path)
    return validate_flight_log(ds, path, vehicle)


def _read_table(path: Path, t0: str | None) -> xr.Dataset:
    if t0 is None:
        raise InputError("a CSV or Parquet log needs its UTC time origin (--t0 ISO-8601)", path, "time")
    try:
        frame = pd.read_csv(path) if path.suffix.lower() == ".csv" else pd.read_parquet(path)
    except Exception as exc:  # pandas/pyarrow raise many kinds on corrupt input
        raise InputError(
            f"cannot be read as a table ({type(exc).__name__}: {exc})".splitlines()[0], path
        ) from exc
    if frame.empty:
        raise InputError("has no rows", path)
    if "time" not in frame.columns:
        raise InputError("missing column", path, "time")
    data_vars = {}
    for column in frame.columns:
        if column == "time":
            continue
        expected = _expected_units(str(column))
        if expected is None:
            continue
        try:
            values = pd.to_numeric(frame[column], errors="raise").to_numpy(dtype=float)
        except (ValueError, TypeError) as exc:
            raise InputError("has non-numeric values", path, str(column)) from exc
        data_vars[str(column)] = ("time", values, {"units": expected})
    try:
        time = pd.to_numeric(frame["time"], errors="raise").to_numpy(dtype=float)
    except (ValueError, TypeError) as exc:
        raise InputError("has non-numeric values", path, "time") from exc
    try:
        origin = iso_utc(t0)
    except (ValueError, TypeError) as exc:
        raise InputError(f"--t0 {t0!r} is not an ISO 8601 time", path, "time") from exc
    return xr.Dataset(
        data_vars, coords={"time": ("time", time, {"units": "s"})}, attrs={"time_origin": origin}
    )


def write_flight_log(ds: xr.Dataset, path: str | os.PathLike[str], force: bool = False) -> Path:
    """Validate and write a flight log as contract NetCDF (atomically)."""
    checked = validate_flight_log(ds, path)
    checked.attrs.setdefault("Conventions", "CF-1.8")
    return write_netcdf_atomic(checked, path, force=force)
