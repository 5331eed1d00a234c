"""The learnt-lift honesty study of issue 20: which mis-modelled truth effect makes the
estimated lift's covariance collapse while its mean is wrong?

Flies chosen flights of the validation matrix (the ``tuning`` seed set; never point this
at ``reporting`` while tuning) with **truth switches** (scenario overrides applied to the
flight's scenario before it is simulated: turbulence off, forecast wind error off,
temperature error off, sensor biases or noise off, ...) and **filter variants**
(``FilterConfig`` settings), and prints per flight and variant: RMS error, RMS sigma,
share inside 2 sigma and RMS error / RMS sigma of alpha and Mach; the lift and drag
states at the end against the truth's ADB error (and their stated sigma); the along-track
forecast wind error of the truth and the filter's estimate of it; and, with ``--windows``,
the same shares over successive windows of the flight.

Example (the X15 glides with and without the forecast wind error)::

    nice -n 10 python benchmarks/lift_honesty_study.py --flights X15/glide \\
        --truth base= \\
        --truth nowind="weather.wind_error.sigma_east_m_s=0;weather.wind_error.sigma_north_m_s=0" \\
        --config lift="aero_error_mode='estimate,consider,estimate'"

``--scan`` instead runs every flight of the matrix (simulated once into ``--cache``) with
the filter variants and prints one line per flight, worst alpha coverage first.

A ``--truth NAME=KEY=VALUE[;KEY=VALUE...]`` gives dotted scenario keys (TOML values); a
``--config NAME=KEY=VALUE[;...]`` gives filter settings (empty: the defaults).
"""

from __future__ import annotations

import argparse
import copy
import math
import pickle
import tomllib
import zlib
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

RAD2DEG = 180.0 / math.pi
LIFT = "aero_error_mode='estimate,consider,estimate'"


def parse_named(text: str) -> tuple[str, dict[str, Any]]:
    """``NAME=KEY=VALUE;KEY=VALUE`` -> (NAME, {KEY: VALUE}) with TOML values."""
    name, _, body = text.partition("=")
    settings: dict[str, Any] = {}
    for item in filter(None, body.split(";")):
        key, _, value = item.partition("=")
        settings[key.strip()] = tomllib.loads(f"v = {value}")["v"]
    return name, settings


def _set_dotted(d: dict[str, Any], key: str, value: Any) -> None:
    parts = key.split(".")
    for p in parts[:-1]:
        d = d.setdefault(p, {})
    d[parts[-1]] = value


def simulate_flight(args: tuple[dict[str, Any], int, dict[str, Any], str]) -> str:
    """Simulate one flight (with the truth switches) into ``path`` (skipped if there)."""
    from vairdata.montecarlo.scenario_io import load_campaign_scenario
    from vairdata.montecarlo.validation import FAMILIES, flight_scenario
    from vairdata.simulation.scenario import scenario_from_dict
    from vairdata.simulation.simulate import simulate

    flight, seed, overrides, path_s = args
    path = Path(path_s)
    if path.exists():
        return str(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    templates = {flight["family"]: load_campaign_scenario(FAMILIES[flight["family"]]).scenario}
    scen_d, drawn = flight_scenario(templates, flight, seed, {})
    scen_d = copy.deepcopy(scen_d)
    for key, value in overrides.items():
        _set_dotted(scen_d, key, value)
    scen = scenario_from_dict(scen_d, "study")
    sim = simulate(scen, seed)
    wind_model = (
        scen["weather.wind_error.sigma_east_m_s"],
        scen["weather.wind_error.sigma_north_m_s"],
        scen["weather.wind_error.scale_east_m"],
        scen["weather.wind_error.scale_north_m"],
    )
    blob = {
        "flight": flight, "drawn": drawn, "seed": seed, "wind_model": wind_model, "overrides": overrides,
        "log": sim.flight.load(), "truth": sim.truth.load(), "grid": sim.forecast_grid.load(),
    }  # fmt: skip
    tmp = path.with_suffix(".tmp")
    with open(tmp, "wb") as fh:
        pickle.dump(blob, fh)
    tmp.rename(path)
    return str(path)


def _share(err: np.ndarray, sig: np.ndarray) -> float:
    ok = np.isfinite(err) & np.isfinite(sig)
    return float(np.mean(np.abs(err[ok]) <= 2 * sig[ok])) if ok.any() else math.nan


def _rms(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x * x))) if x.size else math.nan


def estimate_flight(args: tuple[str, dict[str, dict[str, Any]], float, float, Any]) -> dict[str, Any]:
    """Every filter variant (and the basic VAD) on one simulated flight."""
    from vairdata.atmosphere.forecast_error import GaussMarkovWindError
    from vairdata.estimation.api import estimate
    from vairdata.estimation.config import FilterConfig
    from vairdata.estimation.metrics import evaluate
    from vairdata.io.forecast import open_forecast
    from vairdata.montecarlo.runner import _vehicle

    path, variants, t_start, window_s, filter_wind = args
    with open(path, "rb") as fh:
        blob = pickle.load(fh)
    wind_model = filter_wind if filter_wind is not None else blob["wind_model"]
    forecast = open_forecast(blob["grid"], wind_error_model=GaussMarkovWindError(*wind_model))
    vehicle = _vehicle(blob["flight"]["vehicle"])
    log, truth = blob["log"], blob["truth"]
    t = np.asarray(log["time"].values, float)
    keep = t >= t[0] + t_start
    tt = np.asarray(truth["time"].values, float)

    def tr(name: str) -> np.ndarray:
        return np.interp(t, tt, np.asarray(truth[name].values, float))

    # along-track unit vector of the true airspeed (horizontal), truth's forecast error along it
    vn, ve = tr("v_n") - tr("wind_n"), tr("v_e") - tr("wind_e")
    h = np.hypot(vn, ve)
    un, ue = vn / np.maximum(h, 1e-6), ve / np.maximum(h, 1e-6)
    along_true = tr("wind_error_n") * un + tr("wind_error_e") * ue
    adb = blob["drawn"]["adb_error"]
    out: dict[str, Any] = {
        "flight": blob["flight"], "adb_error": adb, "overrides": blob.get("overrides", {}),
        "along_true_rms": _rms(along_true[keep]),
        "along_true_end": float(along_true[-1]),
    }  # fmt: skip

    def figures(est: Any) -> dict[str, Any]:
        stats = evaluate(est, truth, t_start)
        row: dict[str, Any] = {q: float(stats[q]["rms"]) for q in ("alpha", "beta", "mach", "tas")}
        for q in ("alpha", "beta", "mach", "tas"):
            if f"{q}_std" not in est:
                continue
            err = np.asarray(est[q].values, float) - tr(q)
            sig = np.asarray(est[f"{q}_std"].values, float)
            row[f"in2_{q}"] = _share(err[keep], sig[keep])
            row[f"sig_{q}"] = _rms(sig[keep])
            row[f"bias_{q}"] = float(np.nanmean(err[keep]))
            if window_s > 0:
                edges = np.arange(t[0] + t_start, t[-1] + 1e-9, window_s)
                row[f"win_{q}"] = [
                    (
                        _share(err[(t >= a) & (t < a + window_s)], sig[(t >= a) & (t < a + window_s)]),
                        _rms(err[(t >= a) & (t < a + window_s)]),
                        _rms(sig[(t >= a) & (t < a + window_s)]),
                    )
                    for a in edges
                ]
        for s, truth_k in (("k_x", adb["drag"]), ("k_z", adb["lift"])):
            if f"state_{s}" in est:
                k = np.asarray(est[f"state_{s}"].values, float)
                ks = np.asarray(est[f"state_{s}_std"].values, float)
                row[s] = float(k[-1]) - truth_k
                row[f"{s}_std"] = float(ks[-1])
                row[f"{s}_z_rms"] = _rms(((k - truth_k) / ks)[keep])
                if window_s > 0:
                    edges = np.arange(t[0] + t_start, t[-1] + 1e-9, window_s)
                    row[f"win_{s}"] = [
                        (float(np.mean(k[(t >= a) & (t < a + window_s)]) - truth_k),
                         float(np.mean(ks[(t >= a) & (t < a + window_s)])))
                        for a in edges
                    ]  # fmt: skip
        if "state_delta_n" in est:
            dn = np.asarray(est["state_delta_n"].values, float)
            de = np.asarray(est["state_delta_e"].values, float)
            sn = np.asarray(est["state_delta_n_std"].values, float)
            se = np.asarray(est["state_delta_e_std"].values, float)
            along = dn * un + de * ue
            along_sig = np.sqrt((sn * un) ** 2 + (se * ue) ** 2)  # ignores the n/e correlation
            row["along_err_rms"] = _rms((along - along_true)[keep])
            row["along_in2"] = _share((along - along_true)[keep], along_sig[keep])
        for name in ("nis_velocity", "nis_force"):
            if name in est:
                row[name] = float(np.nanmean(np.asarray(est[name].values, float)[keep]))
        if "quality" in est:
            row["guard"] = int(np.sum((np.asarray(est["quality"].values).astype(int) & 128) != 0))
        return row

    out["basic"] = figures(estimate(log, forecast, vehicle, "basic", FilterConfig()))
    for name, settings in variants.items():
        est = estimate(log, forecast, vehicle, "ekf", FilterConfig.from_mapping(dict(settings)))
        out[name] = figures(est)
    return out


def line(r: dict[str, Any], name: str) -> str:
    f, v, b = r["flight"], r[name], r["basic"]
    kz = f"kz {v['k_z']:+.3f}+-{v['k_z_std']:.3f} (z {v['k_z_z_rms']:.1f})" if "k_z" in v else "kz -"
    kx = f"kx {v['k_x']:+.3f}+-{v['k_x_std']:.3f}" if "k_x" in v else ""
    return (
        f"{f['vehicle']:>10} {f['family']:>14} {f['replicate']} {name:>10}  "
        f"a {v['alpha'] * RAD2DEG:.3f}/{v['sig_alpha'] * RAD2DEG:.3f} {100 * v['in2_alpha']:3.0f}%  "
        f"M {v['mach']:.4f}/{v['sig_mach']:.4f} {100 * v['in2_mach']:3.0f}%  "
        f"V {v['tas']:.2f} ({b['tas']:.2f}) b {100 * v['in2_beta']:3.0f}%  {kz} {kx}  "
        f"along {r['along_true_rms']:.2f}/err {v.get('along_err_rms', math.nan):.2f} "
        f"{100 * v.get('along_in2', math.nan):3.0f}%  g{v.get('guard', 0)}"
    )


def criteria(rows: list[dict[str, Any]], name: str) -> list[str]:
    """The criteria of ``vairdata validate`` (issue 20) for variant ``name`` of the rows
    (EKF only: the smoother's are not measured here), and the worst shares inside 2 sigma."""
    from vairdata.montecarlo.validation import check_criteria

    table = []
    for i, r in enumerate(rows):
        f = r["flight"]
        row: dict[str, Any] = {"run": i, "vehicle": f["vehicle"], "family": f["family"], "adb": f["adb"]}
        for method, v in (("ekf", r[name]), ("basic", r["basic"])):
            for q in ("alpha", "beta", "mach", "tas"):
                scale = RAD2DEG if q in ("alpha", "beta") else 1.0
                row[f"{method}_{q}_rms"] = v[q] * scale
                if method == "ekf" and f"in2_{q}" in v:
                    row[f"ekf_{q}_in2s"] = v[f"in2_{q}"]
                    row[f"ekf_{q}_ratio"] = v[q] / v[f"sig_{q}"] if v[f"sig_{q}"] > 0 else math.nan
        table.append(row)
    out = [c.line() for c in check_criteria(table)]
    met = sum(1 for c in check_criteria(table) if c.met)
    known = sum(1 for c in check_criteria(table) if c.met is not None)
    out.append(f"{met} of {known} measured criteria met")
    return out


def main() -> None:
    from vairdata.montecarlo.validation import DEFAULT_VEHICLES, FAMILIES, flight_matrix, flight_seeds

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--flights", default="", help="VEHICLE/FAMILY[/REPLICATE],... (default: every flight)")
    ap.add_argument(
        "--seeds", type=int, default=4, help="replicates per cell of the matrix the seeds come from"
    )
    ap.add_argument("--seed-set", default="tuning", choices=("tuning", "reporting"))
    ap.add_argument(
        "--truth", action="append", default=[], help="NAME=KEY=VALUE[;KEY=VALUE] scenario overrides"
    )
    ap.add_argument(
        "--config", action="append", default=[], help="NAME=KEY=VALUE[;KEY=VALUE] filter settings"
    )
    ap.add_argument("--filter-wind", default="", help="sigma_e,sigma_n,scale_e,scale_n the filter is told")
    ap.add_argument("--cache", default="/tmp/lift_honesty_cache")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--t-start", type=float, default=15.0)
    ap.add_argument("--windows", type=float, default=0.0, help="print shares over windows of this length (s)")
    ap.add_argument(
        "--scan", action="store_true", help="sort the lines by alpha coverage of the first config"
    )
    ap.add_argument(
        "--criteria", action="store_true", help="print the criteria of vairdata validate per config"
    )
    ap.add_argument("--from-rows", default="", help="re-read the rows of an earlier run (its last_rows.pkl)")
    args = ap.parse_args()
    if args.from_rows:
        with open(args.from_rows, "rb") as fh:
            rows = pickle.load(fh)["rows"]
        for name in [k for k in rows[0] if isinstance(rows[0][k], dict) and "alpha" in rows[0][k]]:
            if name != "basic":
                print(f"== {name}")
                print("\n".join(criteria(rows, name)))
        return
    if args.seed_set != "tuning":
        print("warning: this study is for the tuning seed set")

    matrix = flight_matrix(list(DEFAULT_VEHICLES), list(FAMILIES), args.seeds)
    seeds = flight_seeds(args.seed_set, len(matrix))
    wanted = [w.split("/") for w in filter(None, args.flights.split(","))]

    def chosen(f: dict[str, Any]) -> bool:
        if not wanted:
            return True
        return any(
            w[0] == f["vehicle"] and w[1] == f["family"] and (len(w) < 3 or int(w[2]) == f["replicate"])
            for w in wanted
        )

    truths = dict(parse_named(v) for v in (args.truth or ["base="]))
    variants = dict(parse_named(v) for v in (args.config or [f"lift={LIFT}"]))
    filter_wind = tuple(float(x) for x in args.filter_wind.split(",")) if args.filter_wind else None
    cache = Path(args.cache) / args.seed_set
    jobs, keys = [], []
    for f, s in zip(matrix, seeds, strict=True):
        if not chosen(f):
            continue
        for tname, over in truths.items():
            tag = ";".join(f"{k}={v}" for k, v in sorted(over.items())) or "base"
            d = cache / f"{f['vehicle']}-{f['family']}-{f['replicate']}-{s}"
            fname = "base.pkl" if tag == "base" else f"{zlib.crc32(tag.encode()):010d}.pkl"
            jobs.append((f, s, over, str(d / fname)))
            keys.append(tname)
    with ProcessPoolExecutor(args.workers) as pool:
        paths = list(pool.map(simulate_flight, jobs))
        rows = list(
            pool.map(estimate_flight, [(p, variants, args.t_start, args.windows, filter_wind) for p in paths])
        )
    first = next(iter(variants))
    order = range(len(rows))
    if args.scan:
        order = sorted(order, key=lambda i: min(rows[i][first]["in2_alpha"], rows[i][first]["in2_mach"]))
    for i in order:
        r = rows[i]
        for name in variants:
            print(f"[{keys[i]:>8}] " + line(r, name))
            if args.windows > 0:
                v = r[name]
                for q in ("alpha", "mach"):
                    cells = " ".join(
                        f"{100 * s:3.0f}%({e * (RAD2DEG if q == 'alpha' else 1):.3f}/"
                        f"{g * (RAD2DEG if q == 'alpha' else 1):.3f})"
                        for s, e, g in v[f"win_{q}"]
                    )
                    print(f"{'':>12}{q:>6}: {cells}")
                if "win_k_z" in v:
                    print(f"{'':>12}{'k_z':>6}: " + " ".join(f"{k:+.3f}/{s:.3f}" for k, s in v["win_k_z"]))
    if args.criteria:
        for name in variants:
            print(f"== {name}")
            print("\n".join(criteria(rows, name)))
    with open(cache / "last_rows.pkl", "wb") as fh:
        pickle.dump({"keys": keys, "rows": rows}, fh)


if __name__ == "__main__":
    main()
