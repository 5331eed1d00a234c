"""The fused air-data system (``--air-data fuse``, issue 21) on simulated flights.

For each mission (dtft1, dtft2) and seed, the flight of :mod:`ads_monitor_study` (the Monte
Carlo's default dispersions: ADB lift, drag, side force, moments 5 % 1-sigma, mass, release
state; turbulence moderate on even seeds, severe on odd ones), then:

- **healthy**: the pure VAD (``ekf``, defaults) and the fused filter (``ads_fuse``, vanes
  8 m ahead of the CG) on the healthy log; after 15 s, the RMS of alpha, beta and Mach and
  the share of samples inside 2 sigma, against the ADS alone (the vane readings corrected
  for the flow curvature with the logged rates and the truth's TAS; the Mach of ``pt_meas``
  and ``ps_meas``) and the pure VAD. A false alarm: any sensor excluded on the healthy log.
- **faults**: one fused run per fault kind at a random time in [15 s, end - 10 s]
  (:func:`vairdata.simulation.ads_faults.inject_ads_faults`, the scenario's ``faults.*``):
  stuck vane (alpha, beta), blocked pitot (drain open, closed), bias ramp 0.2 deg/s on
  alpha; the detection delay from the reference time of :mod:`ads_monitor_study` (target
  1.0, 2.0, 2.0, 3.0 s) and whether the first sensor excluded is the faulted one.
- **after failure**: every ADS reading removed from t = 40 s (the ADS lost; the filter
  carries on as the pure VAD with what it learnt); alpha, Mach RMS and 2-sigma coverage
  after 40 s, against the pure VAD over the same samples.

    PYTHONPATH=src .venv/bin/python benchmarks/ads_fuse_study.py --first 1 --seeds 5 \
        --cache /tmp/fuse-cache --json fuse.json

``--parts`` selects healthy, faults, failure. ``--config`` holds FilterConfig overrides (JSON).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ads_monitor_study as ms

DEG = math.pi / 180.0
T_SKIP = 15.0
T_FAIL = 40.0
KINDS = tuple(ms.TARGET_S)
COLUMN = {"vane_stuck_alpha": "alpha_meas", "vane_stuck_beta": "beta_meas", "vane_bias_ramp": "alpha_meas",
          "pitot_blocked_drain_open": "pt_meas", "pitot_blocked_drain_closed": "pt_meas"}  # fmt: skip


class Flight:
    def __init__(self, flight: xr.Dataset, truth: xr.Dataset, grid: xr.Dataset, vad: xr.Dataset,
                 scenario: Any) -> None:  # fmt: skip
        self.flight, self.truth, self.grid, self.vad, self.scenario = flight, truth, grid, vad, scenario


def _forecast(grid: xr.Dataset) -> Any:
    from vairdata.atmosphere.forecast_field import GridForecastField

    return GridForecastField.from_grid(grid)


def load(mission: str, seed: int, cache: str | None) -> Flight:
    from vairdata.aero import load_vehicle
    from vairdata.estimation import estimate
    from vairdata.simulation.scenario import load_scenario

    folder = Path(cache) / f"{mission}-{seed}" if cache else None
    names = ("flight", "truth", "grid", "vad")
    if folder is not None and all((folder / f"{n}.nc").exists() for n in names):
        d = {n: xr.load_dataset(folder / f"{n}.nc") for n in names}
        return Flight(d["flight"], d["truth"], d["grid"], d["vad"], load_scenario(mission))
    sim, _ = ms._simulate(mission, seed)
    vad = estimate(sim.flight, _forecast(sim.forecast_grid), load_vehicle("X15"), "ekf")
    if folder is not None:
        folder.mkdir(parents=True, exist_ok=True)
        for n, ds in zip(names, (sim.flight, sim.truth, sim.forecast_grid, vad), strict=True):
            ds.to_netcdf(folder / f"{n}.nc")
    return Flight(sim.flight, sim.truth, sim.forecast_grid, vad, load_scenario(mission))


def fused(fl: Flight, flight: xr.Dataset, over: dict[str, Any]) -> xr.Dataset:
    from vairdata.aero import load_vehicle
    from vairdata.estimation import estimate
    from vairdata.estimation.config import FilterConfig

    cfg = FilterConfig(**{"ads_fuse": True, "ads_vane_arm_m": 8.0, **over})
    return estimate(flight, _forecast(fl.grid), load_vehicle("X15"), "ekf", cfg)


def _errors(est: xr.Dataset, truth: xr.Dataset, mask: np.ndarray) -> dict[str, float]:
    out: dict[str, float] = {}
    for v in ("alpha", "beta", "mach"):
        e = np.asarray(est[v].values - truth[v].values, dtype=float)[mask]
        s = np.asarray(est[f"{v}_std"].values, dtype=float)[mask]
        scale = 1.0 / DEG if v != "mach" else 1.0
        out[f"{v}_rms"] = float(np.sqrt(np.mean(e**2)) * scale)
        out[f"{v}_cov2"] = float(np.mean(np.abs(e) <= 2 * s))
    return out


def ads_alone(fl: Flight, mask: np.ndarray) -> dict[str, float]:
    """The ADS's own air data: vanes corrected for the flow curvature, Mach of pt/ps."""
    f, tr = fl.flight, fl.truth
    tas = np.maximum(np.asarray(tr["tas"].values, dtype=float), 1.0)
    a = np.asarray(f["alpha_meas"].values) + np.asarray(f["q"].values) * 8.0 / tas
    b = np.asarray(f["beta_meas"].values) - np.asarray(f["r"].values) * 8.0 / tas
    m = ms._implied_mach(np.asarray(f["pt_meas"].values), np.asarray(f["ps_meas"].values))
    out = {}
    for v, val in (("alpha", a), ("beta", b), ("mach", m)):
        e = (val - np.asarray(tr[v].values))[mask]
        out[f"{v}_rms"] = float(np.sqrt(np.nanmean(e**2)) * (1.0 / DEG if v != "mach" else 1.0))
    return out


def _dump(folder: str | None, name: str, est: xr.Dataset, flight: xr.Dataset, **meta: Any) -> None:
    """The fused run's ADS innovations, for tuning the fault tests offline."""
    if not folder:
        return
    Path(folder).mkdir(parents=True, exist_ok=True)
    arrays: dict[str, Any] = {"time": est["time"].values - est["time"].values[0]}
    for c in ("alpha_meas", "beta_meas", "pt_meas", "ps_meas"):
        if f"innovation_{c}" in est:
            arrays[f"y_{c}"] = est[f"innovation_{c}"].values
            arrays[f"s_{c}"] = est[f"innovation_std_{c}"].values
            arrays[f"m_{c}"] = flight[c].values
    np.savez(Path(folder) / f"{name}.npz", meta=json.dumps(meta), **arrays)


def _alarms(est: xr.Dataset) -> dict[str, float]:
    key = "ads_fault_time_"
    return {k[len(key) :]: float(v) for k, v in est.attrs.items() if k.startswith(key)}


def run(missions: list[str], first: int, last: int, over: dict[str, Any], cache: str | None,
        parts: list[str], dump: str | None = None) -> dict[str, Any]:  # fmt: skip
    rows: list[dict[str, Any]] = []
    for mission in missions:
        for seed in range(first, last + 1):
            t_start = time.time()
            fl = load(mission, seed, cache)
            t = np.asarray(fl.flight["time"].values, dtype=float)
            rel = t - t[0]
            after = rel >= T_SKIP
            if "healthy" in parts:
                est = fused(fl, fl.flight, over)
                _dump(dump, f"{mission}-{seed}-healthy", est, fl.flight, kind="healthy")
                rows.append({"mission": mission, "seed": seed, "kind": "healthy", "alarms": _alarms(est),
                             "fused": _errors(est, fl.truth, after), "vad": _errors(fl.vad, fl.truth, after),
                             "ads": ads_alone(fl, after)})  # fmt: skip
            if "faults" in parts:
                rng = np.random.default_rng([seed, 2112])
                t_end = float(rel[-1])
                for kind in KINDS:
                    start = float(np.round(rng.uniform(15.0, t_end - 10.0), 2))
                    sim_like = ms._Cached(fl.flight, fl.truth, fl.scenario)
                    flight, faults, k0 = ms._faulted(sim_like, kind, start, seed)
                    est = fused(fl, flight, over)
                    alarms = _alarms(est)
                    ref = ms._reference_time(kind, sim_like, k0, faults)
                    _dump(dump, f"{mission}-{seed}-{kind}", est, flight, kind=kind, start=start, ref=ref)
                    col = COLUMN[kind]
                    named = min(alarms, key=lambda c: alarms[c]) if alarms else None
                    tf = alarms.get(col)
                    rows.append({"mission": mission, "seed": seed, "kind": kind, "start_s": start,
                                 "reference_s": ref, "alarms": alarms, "named_first": named,
                                 "delay_s": None if (tf is None or ref is None) else tf - ref,
                                 "before_start": bool(tf is not None and tf < start - 1e-6)})  # fmt: skip
            if "failure" in parts:
                flight = fl.flight.copy()
                for c in ("alpha_meas", "beta_meas", "pt_meas", "ps_meas"):
                    v = np.asarray(flight[c].values, dtype=float).copy()
                    v[rel >= T_FAIL] = np.nan
                    flight[c] = ("time", v, dict(fl.flight[c].attrs))
                est = fused(fl, flight, over)
                late = rel >= T_FAIL
                rows.append({"mission": mission, "seed": seed, "kind": "failure",
                             "fused": _errors(est, fl.truth, late),
                             "vad": _errors(fl.vad, fl.truth, late)})  # fmt: skip
            print(f"{mission} seed {seed}: {time.time() - t_start:.1f} s", file=sys.stderr, flush=True)
    return {"config": over, "rows": rows}


def _agg(rows: list[dict[str, Any]], key: str) -> dict[str, float]:
    names = rows[0][key].keys()
    out = {}
    for n in names:
        vals = np.array([r[key][n] for r in rows])
        out[n] = float(np.sqrt(np.mean(vals**2))) if n.endswith("_rms") else float(np.mean(vals))
    return out


def summary(result: dict[str, Any]) -> str:
    rows = result["rows"]
    lines = []
    for mission in sorted({r["mission"] for r in rows}):
        mine = [r for r in rows if r["mission"] == mission]
        healthy = [r for r in mine if r["kind"] == "healthy"]
        if healthy:
            fa = [r for r in healthy if r["alarms"]]
            which = sorted({c for r in fa for c in r["alarms"]})
            lines.append(f"{mission}: healthy flights {len(healthy)}, with a false alarm {len(fa)}"
                         + (f" ({', '.join(which)})" if fa else ""))  # fmt: skip
            for key in ("fused", "ads", "vad"):
                a = _agg(healthy, key)
                lines.append(f"  {key:6s} alpha {a['alpha_rms']:.3f} deg, beta {a['beta_rms']:.3f} deg, "
                             f"Mach {a['mach_rms']:.4f}"
                             + (f"; inside 2 sigma: alpha {a['alpha_cov2']:.0%}, beta {a['beta_cov2']:.0%}, "
                                f"Mach {a['mach_cov2']:.0%}" if "alpha_cov2" in a else ""))  # fmt: skip
        for kind in KINDS:
            rs = [r for r in mine if r["kind"] == kind]
            if not rs:
                continue
            target = ms.TARGET_S[kind]
            applicable = [r for r in rs if r["reference_s"] is not None]
            found = [r for r in applicable if r["delay_s"] is not None]
            within = [r for r in found if r["delay_s"] <= target]
            d = np.array([r["delay_s"] for r in found]) if found else np.zeros(0)
            named = [r for r in rs if r["named_first"] is not None]
            right = [r for r in named if r["named_first"] == COLUMN[kind]]
            early = [r for r in rs if r["before_start"]]
            lines.append(
                f"  {kind:28s} runs {len(rs):3d}, applicable {len(applicable):3d}, detected {len(found):3d}, "
                f"within {target:.0f} s {len(within):3d}"
                + (f"; delay median {np.median(d):.2f} s, 90% {np.quantile(d, 0.9):.2f} s, "
                   f"max {d.max():.2f} s" if d.size else "")
                + f"; right sensor first {len(right)}/{len(named)}; alarm before the fault {len(early)}"
            )  # fmt: skip
        fail = [r for r in mine if r["kind"] == "failure"]
        if fail:
            for key in ("fused", "vad"):
                a = _agg(fail, key)
                lines.append(f"  after failure at {T_FAIL:.0f} s, {key:5s}: alpha {a['alpha_rms']:.3f} deg, "
                             f"Mach {a['mach_rms']:.4f}; inside 2 sigma: alpha {a['alpha_cov2']:.0%}, "
                             f"Mach {a['mach_cov2']:.0%}")  # fmt: skip
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--missions", nargs="+", default=["dtft1", "dtft2"])
    ap.add_argument("--first", type=int, default=1)
    ap.add_argument("--seeds", type=int, default=5, help="last seed")
    ap.add_argument("--parts", nargs="+", default=["healthy", "faults", "failure"])
    ap.add_argument("--config", default="{}", help="FilterConfig overrides, JSON")
    ap.add_argument("--json")
    ap.add_argument("--cache")
    ap.add_argument("--from-json")
    ap.add_argument("--dump", help="save each fused run's ADS innovations here (offline tuning)")
    a = ap.parse_args()
    if a.from_json:
        with open(a.from_json) as fh:
            print(summary(json.load(fh)))
        return
    result = run(a.missions, a.first, a.seeds, json.loads(a.config), a.cache, a.parts, a.dump)
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(result, fh, indent=1)
    print(summary(result))


if __name__ == "__main__":
    main()
