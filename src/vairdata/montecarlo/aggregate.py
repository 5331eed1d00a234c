"""Aggregate a campaign's run records into ``campaign.nc`` and ``summary.json``.

The record of a successful run (``runs/run_NNNNN.json``) carries the run function's
*RunResult*, a dictionary with any of

``metrics``
    ``{method: {quantity: {statistic: value}}}`` (e.g. ``evaluate()``'s RMS, max and
    share within 2 sigma of alpha, beta, mach, tas per method). Deeper levels are
    joined with ``_`` into the statistic name.
``consistency``
    ``{name: {"dof": n, "time": [...], "values": [...]}}``: series of a chi-square
    statistic with ``n`` degrees of freedom under a consistent filter (NEES of the
    estimation error, NIS of the innovations), sampled at the given times (s).
``accel_error``
    ``{"psd": [3], "std": [3], "mean": [3], "corr_time": [3], "dt": s, "n": int}``:
    the acceleration-model error of the run along north, east, down
    (:mod:`vairdata.montecarlo.tuning`).

Consistency (Bar-Shalom, Li & Kirubarajan 2001, Sec. 5.4): with ``N`` runs, the
run-average of a chi-square(``n``) statistic at one time is ``chi2(N n) / N``; its 95 %
two-sided bounds are ``chi2.ppf([0.025, 0.975], N n) / N``. The summary gives the
average over runs and times (``mean``) against the bounds for all ``N`` runs, and the
fraction of the sampled times whose run-average lies inside its bounds (about 0.95
for a consistent filter, fewer if the samples of one run are correlated in time).
``summary["warnings"]`` says each failed check (average outside its bounds) in words.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr
from scipy import stats

from vairdata.io.netcdf import write_bytes_atomic, write_netcdf_atomic

AXES = ("north", "east", "down")


def load_records(out_dir: str | os.PathLike[str], runs: int) -> list[dict[str, Any] | None]:
    """The record of each run ``0 .. runs-1`` (``None`` where there is none yet)."""
    from vairdata.montecarlo.campaign import read_record, run_path

    out: list[dict[str, Any] | None] = []
    for i in range(runs):
        ok, bad = run_path(Path(out_dir), i), run_path(Path(out_dir), i, True)
        if ok.exists():
            out.append(read_record(ok))
        elif bad.exists():
            out.append(read_record(bad))
        else:
            out.append(None)
    return out


def _flatten_metrics(metrics: Any) -> dict[tuple[str, str, str], float]:
    flat: dict[tuple[str, str, str], float] = {}
    if not isinstance(metrics, dict):
        return flat
    for method, by_q in metrics.items():
        if not isinstance(by_q, dict):
            continue
        for quantity, by_s in by_q.items():
            if isinstance(by_s, dict):
                for stat, value in _leaves(by_s, ""):
                    flat[(str(method), str(quantity), stat)] = value
            elif _is_number(by_s):
                flat[(str(method), str(quantity), "value")] = float(by_s)
    return flat


def _leaves(node: dict[str, Any], prefix: str) -> list[tuple[str, float]]:
    out = []
    for k, v in node.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            out.extend(_leaves(v, name + "_"))
        elif _is_number(v) or v is None:
            out.append((name, math.nan if v is None else float(v)))
    return out


def _is_number(v: Any) -> bool:
    return (isinstance(v, int | float) and not isinstance(v, bool)) or isinstance(v, np.number)


def chi2_bounds(dof: int, runs: int, probability: float = 0.95) -> tuple[float, float]:
    """Two-sided bounds of the ``runs``-average of a chi-square(``dof``) statistic."""
    if runs <= 0 or dof <= 0:
        return math.nan, math.nan
    tail = (1.0 - probability) / 2.0
    lo, hi = stats.chi2.ppf([tail, 1.0 - tail], dof * runs) / runs
    return float(lo), float(hi)


def _consistency(records: list[dict[str, Any]]) -> tuple[dict[str, Any], dict[str, xr.DataArray]]:
    """Per-name run-by-time matrices, their averages, bounds and verdicts."""
    names = sorted({n for r in records for n in (r["result"].get("consistency") or {})})
    summary: dict[str, Any] = {}
    arrays: dict[str, xr.DataArray] = {}
    for name in names:
        series = [(r["result"].get("consistency") or {}).get(name) for r in records]
        dofs = {int(s["dof"]) for s in series if s}
        dof = max(dofs) if dofs else 0
        times = sorted({round(float(t), 6) for s in series if s for t in s["time"]})
        col = {t: j for j, t in enumerate(times)}
        mat = np.full((len(records), len(times)), np.nan)
        for i, s in enumerate(series):
            if not s:
                continue
            for t, v in zip(s["time"], s["values"], strict=True):
                mat[i, col[round(float(t), 6)]] = np.nan if v is None else float(v)
        count = np.sum(np.isfinite(mat), axis=0)
        with np.errstate(invalid="ignore", divide="ignore"):
            mean_t = np.where(count > 0, np.nansum(mat, axis=0) / np.maximum(count, 1), np.nan)
        lo_t = np.array([chi2_bounds(dof, int(c))[0] for c in count])
        hi_t = np.array([chi2_bounds(dof, int(c))[1] for c in count])
        valid = np.isfinite(mean_t)
        n_runs = int(np.sum(np.any(np.isfinite(mat), axis=1)))
        lo, hi = chi2_bounds(dof, n_runs)
        mean = float(np.nanmean(mat)) if np.any(np.isfinite(mat)) else math.nan
        inside_t = (mean_t >= lo_t) & (mean_t <= hi_t) & valid
        summary[name] = {
            "dof": dof,
            "runs": n_runs,
            "mean": mean,
            "lower": lo,
            "upper": hi,
            "inside": bool(lo <= mean <= hi) if math.isfinite(mean) else False,
            "fraction_of_time_inside": float(np.sum(inside_t) / max(int(np.sum(valid)), 1)),
            "fraction_of_time_below": float(np.sum((mean_t < lo_t) & valid) / max(int(np.sum(valid)), 1)),
            "fraction_of_time_above": float(np.sum((mean_t > hi_t) & valid) / max(int(np.sum(valid)), 1)),
        }
        tdim = f"{name}_time"
        attrs = {"dof": dof, "long_name": f"{name} (chi-square with {dof} dof if consistent)"}
        arrays[name] = xr.DataArray(mat, dims=("run", tdim), coords={tdim: np.asarray(times)}, attrs=attrs)
        arrays[f"{name}_mean"] = xr.DataArray(mean_t, dims=(tdim,), attrs={"long_name": "average over runs"})
        arrays[f"{name}_lower"] = xr.DataArray(lo_t, dims=(tdim,), attrs={"long_name": "95 % lower bound"})
        arrays[f"{name}_upper"] = xr.DataArray(hi_t, dims=(tdim,), attrs={"long_name": "95 % upper bound"})
        arrays[tdim] = xr.DataArray(np.asarray(times), dims=(tdim,), attrs={"units": "s"})
    return summary, arrays


def consistency_warnings(consistency: dict[str, Any]) -> list[str]:
    """Each failed consistency check of a campaign summary, as one sentence.

    A check fails when the average over runs and times of a chi-square statistic lies
    outside its 95 % bounds for the number of runs (``inside`` false). NEES measures the
    estimation error against its published sigma, NIS the innovations against their
    predicted covariance.
    """
    out = []
    for name, c in sorted(consistency.items()):
        mean, dof = c.get("mean"), c.get("dof")
        if c.get("inside", True) or mean is None or not dof or not math.isfinite(float(mean)):
            continue
        mean, dof = float(mean), int(dof)
        low = name.lower()
        kind = "NEES" if low.startswith("nees") else "NIS" if low.startswith("nis") else name
        head = (
            f"{name}: average {kind} {mean:.3g} over {c.get('runs', 0)} runs against an expected {dof} "
            f"(95 % bounds {float(c['lower']):.3g} to {float(c['upper']):.3g})"
        )
        if mean < float(c["lower"]):
            what = (
                "the innovations are smaller than the filter predicts: its measurement or process noise is "
                "set too large"
                if kind == "NIS"
                else "the errors are smaller than the published sigma"
            )
            out.append(f"{head}: {dof / max(mean, 1e-12):.1f} times too small; {what} (pessimistic bounds).")
        else:
            what = (
                "the innovations are larger than the filter predicts: noise set too small, or a model error"
                if kind == "NIS"
                else "the errors are larger than the published sigma"
            )
            out.append(f"{head}: {mean / dof:.1f} times too large; {what} (optimistic bounds).")
    return out


def _accel(records: list[dict[str, Any] | None], nrun: int) -> tuple[dict[str, Any], dict[str, xr.DataArray]]:
    fields = ("psd", "std", "mean", "corr_time")
    units = {"psd": "m2 s-3", "std": "m s-2", "mean": "m s-2", "corr_time": "s"}
    mats = {f: np.full((nrun, 3), np.nan) for f in fields}
    any_data = False
    for i, r in enumerate(records):
        acc = (r or {}).get("result", {}).get("accel_error") if r and r.get("status") == "ok" else None
        if not acc:
            continue
        any_data = True
        for f in fields:
            if acc.get(f) is not None:
                mats[f][i] = [np.nan if v is None else float(v) for v in acc[f]]
    if not any_data:
        return {}, {}
    arrays = {
        f"accel_error_{f}": xr.DataArray(mats[f], dims=("run", "axis"), attrs={"units": units[f]})
        for f in fields
    }
    psd = mats["psd"]
    summary = {
        "axes": list(AXES),
        "runs": int(np.sum(np.all(np.isfinite(psd), axis=1))),
        "psd_mean_m2_s3": _list(np.nanmean(psd, axis=0)),
        "psd_median_m2_s3": _list(np.nanmedian(psd, axis=0)),
        "psd_p95_m2_s3": _list(np.nanpercentile(psd, 95, axis=0)),
        "std_rms_m_s2": _list(np.sqrt(np.nanmean(mats["std"] ** 2, axis=0))),
        "corr_time_median_s": _list(np.nanmedian(mats["corr_time"], axis=0)),
    }
    return summary, arrays


def _list(a: np.ndarray) -> list[float | None]:
    return [float(x) if np.isfinite(x) else None for x in np.asarray(a, float)]


def _num(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def build_campaign(
    records: list[dict[str, Any] | None], name: str = "campaign"
) -> tuple[xr.Dataset, dict[str, Any]]:
    """The campaign dataset and summary from the run records (index = run number)."""
    nrun = len(records)
    status = np.array([-1 if r is None else (1 if r.get("status") == "ok" else 0) for r in records], np.int8)
    seeds = np.array([-1 if r is None else int(r.get("seed", -1)) for r in records], np.int64)
    good = [r for r in records if r is not None and r.get("status") == "ok"]
    good_idx = [i for i, r in enumerate(records) if r is not None and r.get("status") == "ok"]

    ds = xr.Dataset(coords={"run": np.arange(nrun), "axis": list(AXES)})
    ds["status"] = ("run", status, {"flag_values": "1 ok, 0 failed, -1 not run", "long_name": "run status"})
    ds["seed"] = ("run", seeds, {"long_name": "simulation seed of the run"})

    # dispersions
    keys = sorted({k for r in records if r for k in (r.get("dispersion") or {})})
    numeric = [
        k for k in keys if all(_is_number((r or {}).get("dispersion", {}).get(k, 0.0)) for r in records)
    ]
    if numeric:
        mat = np.full((nrun, len(numeric)), np.nan)
        for i, r in enumerate(records):
            for j, k in enumerate(numeric):
                v = (r or {}).get("dispersion", {}).get(k)
                if v is not None:
                    mat[i, j] = float(v)
        ds = ds.assign_coords(parameter=numeric)
        ds["dispersion"] = (("run", "parameter"), mat, {"long_name": "dispersed scenario parameter"})
    for k in keys:
        if k in numeric:
            continue
        values = [str((r or {}).get("dispersion", {}).get(k, "")) for r in records]
        ds["dispersion_" + k.replace(".", "_")] = ("run", np.array(values, dtype=object), {"key": k})

    # error statistics
    flats = {i: _flatten_metrics(records[i]["result"].get("metrics")) for i in good_idx}  # type: ignore[index]
    all_keys = sorted({k for f in flats.values() for k in f})
    errors_summary: dict[str, Any] = {}
    if all_keys:
        methods = sorted({k[0] for k in all_keys})
        quantities = sorted({k[1] for k in all_keys})
        statistics = sorted({k[2] for k in all_keys})
        cube = np.full((nrun, len(methods), len(quantities), len(statistics)), np.nan)
        for i, flat in flats.items():
            for (m, q, s), v in flat.items():
                cube[i, methods.index(m), quantities.index(q), statistics.index(s)] = v
        ds = ds.assign_coords(method=methods, quantity=quantities, statistic=statistics)
        dims = ("run", "method", "quantity", "statistic")
        ds["error"] = (dims, cube, {"long_name": "error statistic of each run (from evaluate)"})
        with np.errstate(all="ignore"):
            import warnings

            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                med = np.nanmedian(cube, axis=0)
                p95 = np.nanpercentile(cube, 95, axis=0)
        count = np.sum(np.isfinite(cube), axis=0)
        ds["error_median"] = (dims[1:], med, {"long_name": "median over the successful runs"})
        ds["error_p95"] = (dims[1:], p95, {"long_name": "95th percentile over the successful runs"})
        for m, q, s in all_keys:
            a, b, c = methods.index(m), quantities.index(q), statistics.index(s)
            errors_summary.setdefault(m, {}).setdefault(q, {})[s] = {
                "median": _num(med[a, b, c]),
                "p95": _num(p95[a, b, c]),
                "runs": int(count[a, b, c]),
            }

    consistency: dict[str, Any] = {}
    if good:
        consistency, arrays = _consistency(good)
        for key, arr in arrays.items():
            if "run" in arr.dims:
                full = np.full((nrun, arr.shape[1]), np.nan)
                full[good_idx] = arr.values
                arr = xr.DataArray(
                    full, dims=arr.dims, coords={arr.dims[1]: arr[arr.dims[1]]}, attrs=arr.attrs
                )
            ds[key] = arr
    accel_summary, accel_arrays = _accel(records, nrun)
    for key, arr in accel_arrays.items():
        ds[key] = arr

    failures = [
        {
            "run": i,
            "seed": int(r.get("seed", -1)),
            "error": str(r.get("error", "")),
            "dispersion": r.get("dispersion"),
        }
        for i, r in enumerate(records)
        if r is not None and r.get("status") != "ok"
    ]
    summary: dict[str, Any] = {
        "campaign": {
            "name": name,
            "runs": nrun,
            "completed": int(np.sum(status == 1)),
            "failed": int(np.sum(status == 0)),
            "missing": int(np.sum(status == -1)),
        },
        "errors": errors_summary,
        "consistency": consistency,
        "accel_model_error": accel_summary,
        "failures": failures,
        "warnings": consistency_warnings(consistency),
    }
    ds.attrs.update(
        title=f"vairdata Monte Carlo campaign {name}",
        runs=nrun,
        completed=summary["campaign"]["completed"],
        failed=summary["campaign"]["failed"],
    )
    return ds, summary


def aggregate_campaign(
    out_dir: str | os.PathLike[str], runs: int, name: str = "campaign", wall_time_s: float | None = None
) -> dict[str, Any]:
    """Read ``runs`` records of ``out_dir`` and write ``campaign.nc`` and ``summary.json``.

    Returns the summary. Timing (``summary["timing"]``) is the only part that differs
    between an interrupted-and-resumed campaign and an uninterrupted one.
    """
    out = Path(out_dir)
    records = load_records(out, runs)
    ds, summary = build_campaign(records, name)
    elapsed = [float(r["elapsed_s"]) for r in records if r and r.get("status") == "ok" and "elapsed_s" in r]
    cpu = [float(r["cpu_s"]) for r in records if r and r.get("status") == "ok" and "cpu_s" in r]
    summary["timing"] = {
        "wall_time_s": wall_time_s,
        "run_time_mean_s": float(np.mean(elapsed)) if elapsed else None,
        "run_time_total_s": float(np.sum(elapsed)) if elapsed else None,
        "run_cpu_mean_s": float(np.mean(cpu)) if cpu else None,
    }
    write_netcdf_atomic(ds, out / "campaign.nc", force=True)
    from vairdata.montecarlo.campaign import _jsonable

    text = json.dumps(_jsonable(summary), indent=1, sort_keys=True, allow_nan=False)
    write_bytes_atomic(text.encode("utf-8"), out / "summary.json", force=True)
    return summary
