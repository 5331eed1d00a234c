"""The along-track study of issue 20: filter variants on the same simulated validation flights.

Simulates the flights of a validation matrix once (the ``tuning`` seed set by default:
this script is for studies that change the filter; never point it at ``reporting`` while
tuning), keeps them in ``--cache``, then runs the EKF of every ``--config`` and the basic
VAD on each and prints, per variant, the figures issue 20 judges:

- the share of flights whose EKF Mach and TAS RMS are at most the basic VAD's;
- the share of flights with at least 85 % of alpha, beta and Mach samples inside 2 sigma;
- mean RMS of alpha, beta, Mach and TAS over the exact-ADB and the ADB-error halves;
- the drag state at the end of the flight against the truth's drag error.

Example::

    nice -n 10 python benchmarks/drag_drift_study.py --vehicles F4N,A4,global5000 \\
        --seeds 4 --config base= --config mach03=aero_mach_scale=0.3 --workers 2

A ``--config NAME=KEY=VALUE[;KEY=VALUE...]`` names a variant and its settings (empty: the
defaults).
"""

from __future__ import annotations

import argparse
import math
import pickle
import tomllib
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

RAD2DEG = 180.0 / math.pi


def parse_variant(text: str) -> tuple[str, dict[str, Any]]:
    name, _, body = text.partition("=")
    settings: dict[str, Any] = {}
    for item in filter(None, body.split(";")):
        settings.update(tomllib.loads(item))
    return name, settings


def simulate_flight(args: tuple[dict[str, Any], int, int, str]) -> str:
    """Simulate one flight of the matrix into the cache (skipped if there)."""
    from vairdata.montecarlo.scenario_io import load_campaign_scenario
    from vairdata.montecarlo.validation import FAMILIES, flight_scenario
    from vairdata.simulation.scenario import scenario_from_dict
    from vairdata.simulation.simulate import simulate

    flight, index, seed, cache = args
    path = Path(cache) / f"flight{index:03d}.pkl"
    if path.exists():
        return str(path)
    templates = {flight["family"]: load_campaign_scenario(FAMILIES[flight["family"]]).scenario}
    scen_d, drawn = flight_scenario(templates, flight, seed, {})
    scen = scenario_from_dict(scen_d, f"run {index}")
    sim = simulate(scen, seed)
    wind_model = (
        scen["weather.wind_error.sigma_east_m_s"],
        scen["weather.wind_error.sigma_north_m_s"],
        scen["weather.wind_error.scale_east_m"],
        scen["weather.wind_error.scale_north_m"],
    )
    blob = {
        "flight": flight, "drawn": drawn, "seed": seed, "wind_model": wind_model,
        "log": sim.flight.load(), "truth": sim.truth.load(), "grid": sim.forecast_grid.load(),
    }  # fmt: skip
    tmp = path.with_suffix(".tmp")
    with open(tmp, "wb") as fh:
        pickle.dump(blob, fh)
    tmp.rename(path)
    return str(path)


def _inside(err: np.ndarray, sig: np.ndarray) -> float:
    ok = np.isfinite(err) & np.isfinite(sig)
    return float(np.mean(np.abs(err[ok]) <= 2 * sig[ok])) if ok.any() else math.nan


def estimate_flight(args: tuple[str, dict[str, dict[str, Any]], float]) -> dict[str, Any]:
    """Every variant's EKF and the basic VAD on one cached flight."""
    from vairdata.atmosphere.forecast_error import GaussMarkovWindError
    from vairdata.estimation.api import estimate
    from vairdata.estimation.config import FilterConfig
    from vairdata.estimation.metrics import evaluate
    from vairdata.io.forecast import open_forecast
    from vairdata.montecarlo.runner import _vehicle

    path, variants, t_start = args
    with open(path, "rb") as fh:
        blob = pickle.load(fh)
    forecast = open_forecast(blob["grid"], wind_error_model=GaussMarkovWindError(*blob["wind_model"]))
    vehicle = _vehicle(blob["flight"]["vehicle"])
    log, truth = blob["log"], blob["truth"]
    t = np.asarray(log["time"].values, float)
    keep = t >= t[0] + t_start
    out: dict[str, Any] = {"flight": blob["flight"], "adb_error": blob["drawn"]["adb_error"]}
    tt = np.asarray(truth["time"].values, float)
    alt = np.asarray(truth["alt"].values, float)[tt >= tt[0] + t_start]
    out["alt_span_m"] = float(alt.max() - alt.min()) if alt.size else math.nan
    # the forecast's wind error along the horizontal air-relative track (the basic VAD's TAS error)
    sel = tt >= tt[0] + t_start
    an = np.asarray(truth["v_n"].values - truth["wind_n"].values, float)[sel]
    ae = np.asarray(truth["v_e"].values - truth["wind_e"].values, float)[sel]
    norm = np.maximum(np.hypot(an, ae), 1e-9)
    along = (np.asarray(truth["wind_error_n"].values, float)[sel] * an
             + np.asarray(truth["wind_error_e"].values, float)[sel] * ae) / norm  # fmt: skip
    out["along_wind_error_rms"] = float(np.sqrt(np.mean(along**2))) if along.size else math.nan
    out["along_wind_error_mean"] = float(np.mean(along)) if along.size else math.nan

    def figures(est: Any) -> dict[str, Any]:
        stats = evaluate(est, truth, t_start)
        row = {q: float(stats[q]["rms"]) for q in ("alpha", "beta", "mach", "tas")}
        for q in ("alpha", "beta", "mach", "tas"):
            if f"{q}_std" in est:
                row[f"sigma_{q}"] = float(np.sqrt(np.nanmean(np.square(est[f"{q}_std"].values[keep]))))
        for q in ("alpha", "beta", "mach"):
            if f"{q}_std" in est:
                err = np.asarray(est[q].values, float) - np.interp(t, truth["time"].values, truth[q].values)
                row[f"in2_{q}"] = _inside(err[keep], np.asarray(est[f"{q}_std"].values, float)[keep])
        if "state_k_x" in est:
            row["k_x"] = float(est["state_k_x"].values[-1])
            row["k_x_std"] = float(est["state_k_x_std"].values[-1])
        for name in ("nis_velocity", "nis_force"):
            if name in est:
                row[name] = float(np.nanmean(np.asarray(est[name].values, float)[keep]))
        if "quality" in est:
            row["guard"] = float(np.sum((np.asarray(est["quality"].values).astype(int) & 128) != 0))
        return row

    out["basic"] = figures(estimate(log, forecast, vehicle, "basic", FilterConfig()))
    for name, settings in variants.items():
        out[name] = figures(
            estimate(log, forecast, vehicle, "ekf", FilterConfig.from_mapping(dict(settings)))
        )
    return out


def summarise(rows: list[dict[str, Any]], name: str) -> str:
    def mean(sel: list[dict[str, Any]], q: str) -> float:
        return float(np.mean([r[name][q] for r in sel])) if sel else math.nan

    n = len(rows)
    le = [r[name]["mach"] <= r["basic"]["mach"] and r[name]["tas"] <= r["basic"]["tas"] for r in rows]
    cov = [min(r[name].get(f"in2_{q}", 0.0) for q in ("alpha", "beta", "mach")) >= 0.85 for r in rows]
    half = [
        r[name]["alpha"] <= 0.5 * r["basic"]["alpha"] and r[name]["beta"] <= 0.5 * r["basic"]["beta"]
        for r in rows
    ]
    exact = [r for r in rows if r["flight"]["adb"] == "exact"]
    errs = [r for r in rows if r["flight"]["adb"] == "errors"]
    kx = [r[name].get("k_x", math.nan) - r["adb_error"]["drag"] for r in rows]
    kz = [
        (r[name].get("k_x", math.nan) - r["adb_error"]["drag"]) / max(r[name].get("k_x_std", math.nan), 1e-9)
        for r in rows
    ]
    text = (
        f"{name:>12}: <=basic {np.mean(le):5.1%}  in2s {np.mean(cov):5.1%}  half {np.mean(half):5.1%}  "
        f"exact a/b/M/V {mean(exact, 'alpha') * RAD2DEG:.3f}/{mean(exact, 'beta') * RAD2DEG:.3f}/"
        f"{mean(exact, 'mach'):.4f}/{mean(exact, 'tas'):.2f}  "
        f"errors {mean(errs, 'alpha') * RAD2DEG:.3f}/{mean(errs, 'beta') * RAD2DEG:.3f}/"
        f"{mean(errs, 'mach'):.4f}/{mean(errs, 'tas'):.2f}  "
        f"kx err rms {np.sqrt(np.nanmean(np.square(kx))):.3f} "
        f"(z rms {np.sqrt(np.nanmean(np.square(kz))):.1f})"
    )
    if n and "nis_force" in rows[0][name]:
        text += f"  NIS v/f {mean(rows, 'nis_velocity'):.2f}/{mean(rows, 'nis_force'):.2f}"
    if n and "guard" in rows[0][name]:
        text += f"  guard {mean(rows, 'guard'):.3f}"
    return text


def main() -> None:
    from vairdata.montecarlo.validation import DEFAULT_VEHICLES, FAMILIES, flight_matrix, flight_seeds

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--vehicles", default=",".join(DEFAULT_VEHICLES))
    ap.add_argument("--families", default=",".join(FAMILIES))
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--seed-set", default="tuning", choices=("tuning", "reporting"))
    ap.add_argument("--config", action="append", default=[], help="NAME=KEY=VALUE[;KEY=VALUE]")
    ap.add_argument("--cache", default="/tmp/drag_drift_cache")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--t-start", type=float, default=15.0)
    ap.add_argument("--per-flight", action="store_true")
    ap.add_argument("--json", type=Path, default=None, help="also write every flight's figures here")
    args = ap.parse_args()

    matrix = flight_matrix(args.vehicles.split(","), args.families.split(","), args.seeds)
    seeds = flight_seeds(args.seed_set, len(matrix))
    cache = Path(args.cache) / args.seed_set
    cache.mkdir(parents=True, exist_ok=True)
    variants = dict(parse_variant(v) for v in (args.config or ["default="]))
    # seeds by the index in this (sub)matrix; the cache is keyed by cell, replicate and seed
    jobs = []
    for f, s in zip(matrix, seeds, strict=True):
        d = cache / f"{f['vehicle']}-{f['family']}-{f['replicate']}-{s}"
        d.mkdir(exist_ok=True)
        jobs.append((f, 0, s, str(d)))
    with ProcessPoolExecutor(args.workers) as pool:
        paths = list(pool.map(simulate_flight, jobs))
        rows = list(pool.map(estimate_flight, [(p, variants, args.t_start) for p in paths]))
    for name in variants:
        print(summarise(rows, name))
    if args.json is not None:
        import json

        args.json.write_text(json.dumps(rows, indent=1, default=float))
    if args.per_flight:
        for r in rows:
            f = r["flight"]
            cells = "  ".join(
                f"{name}: M {r[name]['mach']:.4f} V {r[name]['tas']:.2f} "
                f"kx {r[name].get('k_x', math.nan):+.3f}"
                for name in variants
            )
            print(
                f"{f['vehicle']:>10} {f['family']:>14} {f['replicate']} drag {r['adb_error']['drag']:+.3f}  "
                f"basic M {r['basic']['mach']:.4f} V {r['basic']['tas']:.2f}  {cells}"
            )


if __name__ == "__main__":
    main()
