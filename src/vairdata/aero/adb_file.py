"""The ADB as a NetCDF file: one DataArray per table, breakpoints as coordinates.

Layout (format ``vairdata-adb-1``)
----------------------------------
* Global attributes: ``name``, ``reference_area_m2``, ``span_m``, ``chord_m``,
  ``mass_kg``, ``force_frame`` (``wind``: terms are C_D, C_Y, C_L; ``body``: C_X, C_Y,
  C_Z; ``stability``; ``axial_normal``), ``term_scale`` (a term's value times this is
  its coefficient; 1 for tables that already hold coefficients), and JSON strings
  ``terms`` (list of ``{"name", "axis": 0|1|2, "source"}``), ``functions`` (name ->
  expression, see :mod:`vairdata.aero.expr`), ``controls`` (contract name -> JSBSim
  property), ``others`` (property -> default).
* Table ``T``: variable ``table_T`` with dims ``T__<input>`` (coordinates = breakpoints
  in SI), attributes ``inputs`` (JSON list of input expressions), ``source``.
* A calibrated ADB (``vairdata adb calibrate``, :mod:`vairdata.aero.calibration`) also has
  ``calibration_scale`` (dim ``calibration_axis``: drag, side, lift), the factors applied
  to the source ADB's coefficients (the functions ``vairdata/calibration/<axis>``, which
  multiply every term of their axis), ``calibration_covariance`` (dims
  ``calibration_axis, calibration_axis_2``), the covariance of the corrected coefficients'
  remaining relative errors, and the attributes ``calibration_flights`` (JSON) and
  ``calibration_note``.
* Its surrogate, if trained: ``nn_T_W1`` (dims ``T__neuron``, ``T__dim``), ``nn_T_b1``,
  ``nn_T_w2`` and attributes ``nn_b2``, ``nn_out_mean``, ``nn_out_scale`` and the fit
  errors on ``table_T``.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from vairdata.aero.expr import GraphError, check_graph, from_json
from vairdata.aero.surrogate import FitReport, TanhNet
from vairdata.aero.tables import GridTable
from vairdata.aero.vehicle import TableEntry, Vehicle, dumps, vehicle_from_parts
from vairdata.errors import InputError

FORMAT = "vairdata-adb-1"
_REQUIRED = ("name", "reference_area_m2", "span_m", "chord_m", "mass_kg", "force_frame", "terms", "functions")


def to_dataset(vehicle: Vehicle) -> xr.Dataset:
    """The vehicle's ADB as an :class:`xarray.Dataset`."""
    parts = vehicle.to_parts()
    ds = xr.Dataset()
    for tid, e in vehicle.tables.items():
        dims = []
        for k, name in enumerate(e.input_names):
            d = f"{tid}__{re.sub(r'[^A-Za-z0-9_]', '_', name)}"  # NetCDF-safe dimension names
            dims.append(d if d not in dims else f"{d}_{k}")
        coords = {d: (d, bp) for d, bp in zip(dims, e.grid.breakpoints, strict=True)}
        attrs: dict[str, Any] = {
            "inputs": dumps([i.to_json() for i in e.inputs]),
            "input_names": dumps(e.input_names),
            "source": e.source,
        }
        if e.net is not None and e.fit is not None:
            attrs.update(
                nn_b2=float(e.net.b2),
                nn_out_mean=float(e.net.out_mean),
                nn_out_scale=float(e.net.out_scale),
                nn_neurons=e.net.neurons,
                fit_rms_breakpoints=e.fit.rms_breakpoints,
                fit_rms_midpoints=e.fit.rms_midpoints,
                fit_max_breakpoints=e.fit.max_breakpoints,
                fit_max_midpoints=e.fit.max_midpoints,
                fit_grew=int(e.fit.grew),
            )
            ds[f"nn_{tid}_W1"] = xr.DataArray(e.net.W1, dims=(f"{tid}__neuron", f"{tid}__dim"))
            ds[f"nn_{tid}_b1"] = xr.DataArray(e.net.b1, dims=(f"{tid}__neuron",))
            ds[f"nn_{tid}_w2"] = xr.DataArray(e.net.w2, dims=(f"{tid}__neuron",))
        ds[f"table_{tid}"] = xr.DataArray(e.grid.values, dims=dims, coords=coords, attrs=attrs)
    ds.attrs.update(
        format=FORMAT,
        name=parts["name"],
        reference_area_m2=parts["reference_area_m2"],
        span_m=parts["span_m"],
        chord_m=parts["chord_m"],
        mass_kg=parts["mass_kg"],
        mass_note=parts["mass_note"],
        force_frame=parts["force_frame"],
        term_scale=parts["term_scale"],
        terms=dumps(parts["terms"]),
        functions=dumps(parts["functions"]),
        controls=dumps(parts["controls"]),
        moment_controls=dumps(parts.get("moment_controls", [])),
        others=dumps(parts["others"]),
        source=parts["source"],
    )
    cal = getattr(vehicle, "calibration", None)
    if cal is not None:  # additive: readers without calibrations evaluate the corrected functions
        from vairdata.aero.calibration import to_variables

        variables, cal_attrs = to_variables(cal)
        for name, (dims, values, var_attrs) in variables.items():
            ds[name] = xr.DataArray(values, dims=dims, attrs=var_attrs)
        ds.attrs.update(cal_attrs)
    return ds


def write_adb(vehicle: Vehicle, path: str | Path, force: bool = False) -> Path:
    """Write the ADB NetCDF atomically (never over an existing file unless ``force``)."""
    from vairdata.io.netcdf import write_netcdf_atomic

    # Temporary file, signals held, a full disk or read-only folder as one line (io.netcdf).
    return write_netcdf_atomic(to_dataset(vehicle), path, force=force)


def from_dataset(ds: xr.Dataset, path: str | Path = "<dataset>") -> Vehicle:
    """A :class:`Vehicle` from an ADB dataset (also one users build from their own tables)."""
    for key in _REQUIRED:
        if key not in ds.attrs:
            raise InputError("not a vairdata ADB: missing global attribute", path, key)

    def js(key: str, default: Any) -> Any:
        raw = ds.attrs.get(key)
        if raw is None:
            return default
        try:
            return json.loads(raw)
        except json.JSONDecodeError as exc:
            raise InputError(f"attribute is not valid JSON: {exc.msg}", path, key) from exc
        except RecursionError:
            raise InputError("attribute nested too deep", path, key) from None

    tables: dict[str, TableEntry] = {}
    for var in ds.data_vars:
        name = str(var)
        if not name.startswith("table_"):
            continue
        tid = name[len("table_") :]
        da = ds[name]
        try:
            inputs = tuple(from_json(x) for x in json.loads(da.attrs["inputs"]))
        except (KeyError, json.JSONDecodeError, TypeError, ValueError, AttributeError, RecursionError):
            raise InputError("table without a valid 'inputs' attribute", path, name) from None
        if len(inputs) != da.ndim:
            raise InputError(f"{len(inputs)} inputs for a {da.ndim}-D table", path, name)
        bps = [np.asarray(da[d].values, dtype=float) for d in da.dims]
        for d, bp in zip(da.dims, bps, strict=True):
            if bp.size > 1 and np.any(np.diff(bp) <= 0):
                raise InputError("breakpoints not strictly increasing", path, str(d))
        names = json.loads(da.attrs.get("input_names", "null")) or [str(d).split("__")[-1] for d in da.dims]
        grid = GridTable(bps, np.asarray(da.values, dtype=float))
        entry = TableEntry(inputs, grid, str(da.attrs.get("source", "")), names)
        if f"nn_{tid}_W1" in ds:
            entry.net = TanhNet(
                np.asarray(ds[f"nn_{tid}_W1"].values, dtype=float),
                np.asarray(ds[f"nn_{tid}_b1"].values, dtype=float),
                np.asarray(ds[f"nn_{tid}_w2"].values, dtype=float),
                float(da.attrs["nn_b2"]),
                bps,
                float(da.attrs["nn_out_mean"]),
                float(da.attrs["nn_out_scale"]),
            )
            entry.fit = FitReport(
                int(da.attrs["nn_neurons"]),
                float(da.attrs["fit_rms_breakpoints"]),
                float(da.attrs["fit_rms_midpoints"]),
                float(da.attrs["fit_max_breakpoints"]),
                float(da.attrs["fit_max_midpoints"]),
                bool(int(da.attrs["fit_grew"])),
            )
        tables[tid] = entry
    parts = {
        "name": ds.attrs["name"],
        "reference_area_m2": ds.attrs["reference_area_m2"],
        "span_m": ds.attrs["span_m"],
        "chord_m": ds.attrs["chord_m"],
        "mass_kg": ds.attrs["mass_kg"],
        "force_frame": ds.attrs["force_frame"],
        "term_scale": ds.attrs.get("term_scale", 1.0),
        "terms": js("terms", []),
        "functions": js("functions", {}),
        "controls": js("controls", {}),
        "moment_controls": js("moment_controls", []),
        "others": js("others", {}),
        "source": ds.attrs.get("source", ""),
        "mass_note": ds.attrs.get("mass_note", ""),
    }
    try:
        missing = [
            n.table
            for f in parts["functions"].values()
            for n in _tables_in(from_json(f))
            if n.table not in tables
        ]
    except (KeyError, ValueError, TypeError, AttributeError, RecursionError) as exc:
        raise InputError(f"invalid ADB functions: {type(exc).__name__}", path, "functions") from None
    if missing:
        raise InputError("a term refers to a table that is not in the file", path, f"table_{missing[0]}")
    try:
        functions = {k: from_json(v) for k, v in dict(parts["functions"]).items()}
        check_graph(functions, {tid: t.inputs for tid, t in tables.items()})
        names = set(functions)
        for term in parts["terms"]:
            if str(term["name"]) not in names:
                raise ValueError(f"term {term['name']!r} has no function")
        vehicle = vehicle_from_parts({**parts, "functions": functions}, tables)
    except GraphError as exc:
        raise InputError(str(exc), path, exc.function) from None
    except (KeyError, ValueError, TypeError, AttributeError, RecursionError) as exc:
        raise InputError(f"invalid ADB: {type(exc).__name__}: {exc}", path, None) from None
    from vairdata.aero.calibration import check_functions, from_variables

    vehicle.calibration = from_variables(ds, path)
    if vehicle.calibration is not None:
        check_functions(vehicle, vehicle.calibration, path)
    return vehicle


def _tables_in(node: Any) -> list[Any]:
    from vairdata.aero.expr import TableRef, walk

    return [n for n in walk(node) if isinstance(n, TableRef)]


def read_adb(path: str | Path) -> Vehicle:
    """Read an ADB NetCDF file."""
    path = Path(path)
    if not path.is_file():
        raise InputError("file not found", path, None)
    from vairdata.aero.validate import check_finite

    try:
        with xr.open_dataset(path, engine="netcdf4") as ds:
            ds.load()
            vehicle = from_dataset(ds, path)
    except OSError as exc:
        raise InputError(f"cannot read NetCDF: {exc}", path, None) from exc
    check_finite(vehicle, path)  # a bad model is bad input, named by its function
    return vehicle
