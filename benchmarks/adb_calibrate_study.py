"""``vairdata adb calibrate`` (issue 21) on simulated flights: the three "done means" points.

Per trial seed ``s`` one ADB error is drawn as ``vairdata montecarlo`` draws it (the default
dispersions: drag, side force, lift and moments 5 % 1-sigma), and shared by every flight of
the trial (one vehicle); each flight draws its own other dispersions (mass, release state)
and weather (turbulence moderate on even flight seeds, severe on odd ones, as in
benchmarks/ads_fuse_study.py):

1. **one dtft1 flight with ADS** (flight seed ``s``, vanes 8 m ahead of the CG): calibrated
   with ``--air-data fuse``; the lift and drag factors' errors against the truth's
   (``scale / truth - 1``) and their 1-sigma (target: within 1.5 %, honest);
2. **a dtft2 flight estimated with that ADB, no ADS** (flight seed ``50000 + s``): the
   default ``ekf`` with the calibrated ADB and its prior (``FilterConfig.with_adb_prior``),
   alpha RMS after 15 s (target <= 0.15 deg), against the pure VAD with the source ADB;
3. **four dtft1 flights without ADS** (flight seeds ``s`` and ``60000 + 3 s + j``, j = 0..2):
   calibrated with ``--air-data off`` from the first flight alone and from all four; the
   lift factor's 1-sigma of each and their ratio (target >= 2), and the errors against the
   truth over their sigma (honest: about 1 RMS, 95 % within 2).

    PYTHONPATH=src .venv/bin/python benchmarks/adb_calibrate_study.py --first 11 --last 30 \\
        --cache /tmp/calib-cache --json calib.json

``--from-json calib.json [more.json ...]`` prints the summary again (of the rows of all the
files); ``--parts`` selects 1 2 3.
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

DEG = math.pi / 180.0
T_SKIP = 15.0
VANE_ARM_M = 8.0
AXIS_KEYS = {
    "drag": "vehicle.aero_scale.drag",
    "side": "vehicle.aero_scale.side",
    "lift": "vehicle.aero_scale.lift",
}


def adb_error(seed: int) -> dict[str, float]:
    """The trial's ADB error: the Monte Carlo default dispersions' aero scales of ``seed``."""
    from vairdata.montecarlo.dispersions import DEFAULT_DISPERSIONS, apply_dispersions, parse_dispersions
    from vairdata.simulation.scenario import load_scenario

    disp = parse_dispersions(DEFAULT_DISPERSIONS)
    _, drawn = apply_dispersions(load_scenario("dtft1").to_dict(), disp, np.random.SeedSequence([seed, 21]))
    return {k: float(v) for k, v in drawn.items() if k.startswith("vehicle.aero_scale.")}


def flight(mission: str, seed: int, aero: dict[str, float], cache: str | None) -> tuple[xr.Dataset, ...]:
    """Simulated (flight, truth, forecast grid) of ``mission``/``seed`` with the trial's ADB error."""
    tag = "-".join(f"{aero[k]:.6f}" for k in sorted(aero))
    folder = Path(cache) / f"{mission}-{seed}-{tag}" if cache else None
    names = ("flight", "truth", "grid")
    if folder is not None and all((folder / f"{n}.nc").exists() for n in names):
        return tuple(xr.load_dataset(folder / f"{n}.nc") for n in names)
    from vairdata.montecarlo.dispersions import DEFAULT_DISPERSIONS, apply_dispersions, parse_dispersions
    from vairdata.simulation.scenario import load_scenario, scenario_from_dict
    from vairdata.simulation.simulate import simulate

    disp = parse_dispersions(DEFAULT_DISPERSIONS)
    data, _ = apply_dispersions(load_scenario(mission).to_dict(), disp, np.random.SeedSequence([seed, 21]))
    for key, value in aero.items():  # the trial's (shared) ADB error
        axis = key.rpartition(".")[2]
        data["vehicle"]["aero_scale"][axis] = value
    data["weather"]["turbulence"]["severity"] = "severe" if seed % 2 else "moderate"
    sim = simulate(scenario_from_dict(data, f"scenario:{mission}"), seed=seed)
    out = (sim.flight, sim.truth, sim.forecast_grid)
    if folder is not None:
        folder.mkdir(parents=True, exist_ok=True)
        for n, ds in zip(names, out, strict=True):
            ds.to_netcdf(folder / f"{n}.nc")
    return out


def _forecast(grid: xr.Dataset) -> Any:
    from vairdata.atmosphere.forecast_field import GridForecastField

    return GridForecastField.from_grid(grid)


def _errors(est: xr.Dataset, truth: xr.Dataset) -> dict[str, float]:
    t = np.asarray(est["time"].values, dtype=float)
    mask = t - t[0] >= T_SKIP
    out: dict[str, float] = {}
    for v in ("alpha", "beta", "mach"):
        e = np.asarray(est[v].values - truth[v].values, dtype=float)[mask]
        s = np.asarray(est[f"{v}_std"].values, dtype=float)[mask]
        scale = 1.0 / DEG if v != "mach" else 1.0
        out[f"{v}_rms"] = float(np.sqrt(np.mean(e**2)) * scale)
        out[f"{v}_cov2"] = float(np.mean(np.abs(e) <= 2 * s))
    return out


def _factors(cal: Any, aero: dict[str, float]) -> dict[str, dict[str, float]]:
    from vairdata.aero.calibration import AXES

    out = {}
    for i, axis in enumerate(AXES):
        truth = aero[AXIS_KEYS[axis]]
        out[axis] = {"scale": float(cal.scale[i]), "truth": truth, "error": float(cal.scale[i] / truth - 1.0),
                     "sigma": float(cal.sigma[i])}  # fmt: skip
    return out


def trial(seed: int, parts: list[str], cache: str | None, over: dict[str, Any]) -> dict[str, Any]:
    from vairdata.adb_calibration import calibrate, calibration_config, combine
    from vairdata.aero import load_vehicle
    from vairdata.estimation import estimate
    from vairdata.estimation.config import FilterConfig

    aero = adb_error(seed)
    x15 = load_vehicle("X15")
    cfg = FilterConfig(**{"ads_vane_arm_m": VANE_ARM_M, **over})
    row: dict[str, Any] = {"seed": seed, "adb_error": aero}
    if "1" in parts or "2" in parts:
        fl, _tr, grid = flight("dtft1", seed, aero, cache)
        cal_vehicle, cal, corr = calibrate([("dtft1", fl, _forecast(grid))], x15, cfg, "fuse", over)
        row["ads"] = {"factors": _factors(cal, aero), "flights": [c.to_json() for c in corr]}
        if "2" in parts:
            fl2, tr2, grid2 = flight("dtft2", 50000 + seed, aero, cache)
            est = estimate(
                fl2, _forecast(grid2), cal_vehicle, "ekf", FilterConfig().with_adb_prior(cal_vehicle)
            )
            vad = estimate(fl2, _forecast(grid2), x15, "ekf")
            row["dtft2"] = {"calibrated": _errors(est, tr2), "vad": _errors(vad, tr2)}
    if "3" in parts:
        seeds = [seed] + [60000 + 3 * seed + j for j in range(3)]
        runs = []
        for s in seeds:
            fl, _tr, grid = flight("dtft1", s, aero, cache)
            runs.append((f"dtft1-{s}", fl, _forecast(grid)))
        _, cal1, _ = calibrate(runs[:1], x15, cfg, "off", over)
        _, cal4, corr4 = calibrate(runs, x15, cfg, "off", over)
        _, cal4u = combine(corr4, x15, calibration_config(cfg, x15, over), scale_factor=False)
        row["no_ads"] = {"one": _factors(cal1, aero), "four": _factors(cal4, aero),
                         "four_unscaled": _factors(cal4u, aero), "flights": [c.to_json() for c in corr4],
                         "consistency": cal4.consistency}  # fmt: skip
    return row


def run(first: int, last: int, parts: list[str], cache: str | None, over: dict[str, Any]) -> dict[str, Any]:
    rows = []
    for seed in range(first, last + 1):
        t0 = time.time()
        rows.append(trial(seed, parts, cache, over))
        print(f"seed {seed}: {time.time() - t0:.1f} s", file=sys.stderr, flush=True)
    return {"first": first, "last": last, "config": over, "rows": rows}


def _honesty(err: np.ndarray, sig: np.ndarray) -> str:
    z = err / sig
    return f"RMS error/sigma {np.sqrt(np.mean(z**2)):.2f}, within 1 sigma {np.mean(np.abs(z) <= 1):.0%}, " \
           f"within 2 sigma {np.mean(np.abs(z) <= 2):.0%}"  # fmt: skip


def summary(result: dict[str, Any]) -> str:
    rows = result["rows"]
    lines = [f"seeds {result['first']}-{result['last']} ({len(rows)} trials)"]
    with_ads = [r for r in rows if "ads" in r]
    if with_ads:
        lines.append("1. one dtft1 flight with ADS (--air-data fuse): factor error = scale / truth - 1")
        for axis in ("drag", "lift", "side"):
            e = np.array([r["ads"]["factors"][axis]["error"] for r in with_ads])
            s = np.array([r["ads"]["factors"][axis]["sigma"] for r in with_ads])
            rms, worst = 100 * np.sqrt(np.mean(e**2)), 100 * np.max(np.abs(e))
            lines.append(
                f"   {axis:4s}: |error| RMS {rms:.2f} %, max {worst:.2f} %, within 1.5 % "
                f"{np.sum(np.abs(e) <= 0.015)}/{e.size}; 1-sigma median {100 * np.median(s):.2f} %; "
                + _honesty(e, s)
            )  # fmt: skip
    d2 = [r for r in rows if "dtft2" in r]
    if d2:
        lines.append("2. dtft2 flight, no ADS, with the ADB of 1. (default ekf and the ADB's prior):")
        for key in ("calibrated", "vad"):
            a = np.array([r["dtft2"][key]["alpha_rms"] for r in d2])
            m = np.array([r["dtft2"][key]["mach_rms"] for r in d2])
            c = np.array([r["dtft2"][key]["alpha_cov2"] for r in d2])
            cm = np.array([r["dtft2"][key]["mach_cov2"] for r in d2])
            lines.append(
                f"   {key:10s}: alpha RMS {np.sqrt(np.mean(a**2)):.3f} deg (per flight max {a.max():.3f}, "
                f"<= 0.15 deg: {np.sum(a <= 0.15)}/{a.size}), Mach RMS {np.sqrt(np.mean(m**2)):.4f}; "
                f"inside 2 sigma: alpha {np.mean(c):.0%}, Mach {np.mean(cm):.0%}"
            )  # fmt: skip
    d3 = [r for r in rows if "no_ads" in r]
    if d3:
        lines.append("3. dtft1 without ADS (--air-data off): lift factor from one flight and from four")
        for key in ("one", "four", "four_unscaled"):
            if any(key not in r["no_ads"] for r in d3):
                continue
            e = np.array([r["no_ads"][key]["lift"]["error"] for r in d3])
            s = np.array([r["no_ads"][key]["lift"]["sigma"] for r in d3])
            lines.append(f"   {key:13s}: 1-sigma median {100 * np.median(s):.2f} %, |error| RMS "
                         f"{100 * np.sqrt(np.mean(e**2)):.2f} %; " + _honesty(e, s))  # fmt: skip
        e1 = np.array([r["no_ads"]["one"]["lift"]["error"] for r in d3])
        e4 = np.array([r["no_ads"]["four"]["lift"]["error"] for r in d3])
        lines.append(f"   lift |error| RMS one / four: {np.sqrt(np.mean(e1**2) / np.mean(e4**2)):.2f}")
        for four in ("four", "four_unscaled"):
            if any(four not in r["no_ads"] for r in d3):
                continue
            ratio = np.array([r["no_ads"]["one"]["lift"]["sigma"] / r["no_ads"][four]["lift"]["sigma"]
                              for r in d3])  # fmt: skip
            lines.append(f"   sigma(one) / sigma({four}): median {np.median(ratio):.2f}, min "
                         f"{ratio.min():.2f}, >= 2: {np.sum(ratio >= 2)}/{ratio.size}")  # fmt: skip
            e = np.array([r["no_ads"][four]["drag"]["error"] for r in d3])
            s = np.array([r["no_ads"][four]["drag"]["sigma"] for r in d3])
            lines.append(f"   drag from {four}: 1-sigma median {100 * np.median(s):.2f} %, |error| RMS "
                         f"{100 * np.sqrt(np.mean(e**2)):.2f} %; " + _honesty(e, s))  # fmt: skip
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--first", type=int, default=1)
    ap.add_argument("--last", type=int, default=5)
    ap.add_argument("--parts", nargs="+", default=["1", "2", "3"])
    ap.add_argument("--config", default="{}", help="FilterConfig overrides of the calibration runs, JSON")
    ap.add_argument("--cache", help="folder of the simulated flights, kept between runs")
    ap.add_argument("--json")
    ap.add_argument("--from-json", nargs="+", help="print the summary of these results (rows merged)")
    a = ap.parse_args()
    if a.from_json:
        parts = []
        for name in a.from_json:
            with open(name) as fh:
                parts.append(json.load(fh))
        merged = {"first": min(p["first"] for p in parts), "last": max(p["last"] for p in parts),
                  "rows": [r for p in parts for r in p["rows"]]}  # fmt: skip
        print(summary(merged))
        return
    result = run(a.first, a.last, a.parts, a.cache, json.loads(a.config))
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(result, fh, indent=1)
    print(summary(result))


if __name__ == "__main__":
    main()
