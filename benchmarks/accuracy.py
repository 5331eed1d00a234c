"""Accuracy benchmark of the four estimators on the built-in missions (issue 6).

Simulates ``dtft1`` and ``dtft2`` for several seeds, with the vehicle's aerodynamics
exact and with the truth aircraft's lift, drag and side force 5-10 % off its model,
runs zero-wind, basic, ekf and smoother, and prints the error statistics after the
first 15 s (mean over runs of the RMS error; worst run's share inside 2 sigma; the
ratio of RMS error to RMS stated sigma).

    .venv/bin/python benchmarks/accuracy.py --seeds 1 2 3 [--json out.json]

Robustness runs (docs/estimation.md, "Robustness"): ``--aero-sets 4`` cycles the four
error sets below over the seeds (the first two are the default; the last two move
lift and drag the same way, +10 %/+10 % and -10 %/-5 %); ``--filter '{"aero_error_mode":
"estimate,consider,estimate"}'`` overrides filter settings (``FilterConfig`` keys);
``--weather '{"weather.wind_error.sigma_east_m_s": 4.0}'`` overrides scenario keys of
the simulated truth (the filter keeps its defaults: a forecast it was not told about).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

METHODS = ("zero-wind", "basic", "ekf", "smoother")
QUANTITIES = ("alpha", "beta", "mach", "tas")
#: Aerodynamic errors of the truth aircraft (scale factors), alternated over seeds.
AERO_ERRORS = (
    {"vehicle.aero_scale.lift": 0.93, "vehicle.aero_scale.drag": 1.08, "vehicle.aero_scale.side": 0.92},
    {"vehicle.aero_scale.lift": 1.06, "vehicle.aero_scale.drag": 0.92, "vehicle.aero_scale.side": 1.10},
    {"vehicle.aero_scale.lift": 1.10, "vehicle.aero_scale.drag": 1.10, "vehicle.aero_scale.side": 0.90},
    {"vehicle.aero_scale.lift": 0.90, "vehicle.aero_scale.drag": 0.95, "vehicle.aero_scale.side": 1.05},
)


def run_case(
    scenario_name: str,
    seed: int,
    aero_error: bool,
    workdir: Path,
    aero_sets: int = 2,
    filter_overrides: dict[str, Any] | None = None,
    weather_overrides: dict[str, Any] | None = None,
) -> dict[str, Any]:
    from vairdata.aero import load_vehicle
    from vairdata.estimation import FilterConfig, estimate, evaluate
    from vairdata.io.forecast import open_forecast
    from vairdata.simulation.scenario import load_scenario
    from vairdata.simulation.simulate import simulate, write_result

    scenario = load_scenario(scenario_name)
    if aero_error:
        scenario = scenario.with_overrides(AERO_ERRORS[seed % aero_sets])
    if weather_overrides:
        scenario = scenario.with_overrides(weather_overrides)
    config = FilterConfig.from_mapping(filter_overrides or {})
    res = simulate(scenario, seed=seed)
    out = workdir / f"{scenario_name}_{seed}_{int(aero_error)}"
    write_result(res, out, force=True)
    forecast = open_forecast(out / "forecast.grib2")
    vehicle = load_vehicle(str(res.flight.attrs.get("vehicle", "X15")))
    results: dict[str, Any] = {}
    for method in METHODS:
        t0 = time.perf_counter()
        est = estimate(res.flight, forecast, vehicle, method=method, config=config)
        r = evaluate(est, res.truth, t_start=15.0)
        r["seconds"] = time.perf_counter() - t0
        r["flagged"] = int((est["quality"].values != 0).sum())
        results[method] = r
    return results


def summarise(cases: list[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for method in METHODS:
        row: dict[str, Any] = {}
        for q in QUANTITIES:
            rms = np.array([c[method][q]["rms"] for c in cases])
            sig = np.array([c[method][q]["sigma_rms"] for c in cases])
            within = np.array([c[method][q]["within_2sigma"] for c in cases])
            row[q] = {
                "rms_mean": float(np.mean(rms)),
                "rms_worst": float(np.max(rms)),
                "within_2sigma_min": float(np.min(within)),
                "within_2sigma_mean": float(np.mean(within)),
                "rms_over_sigma_min": float(np.min(rms / sig)),
            }
        out[method] = row
    return out


def print_table(title: str, summary: dict[str, Any]) -> None:
    deg = float(np.degrees(1.0))
    print(f"\n{title}")
    print(
        "| method | alpha RMS deg | beta RMS deg | Mach RMS | TAS RMS m/s | in 2 sigma (min) a/b/M/TAS "
        "| RMS err / RMS sigma (min) a/b/M/TAS |"
    )
    print("|---|---|---|---|---|---|---|")
    for method, row in summary.items():
        cells = [
            f"{row['alpha']['rms_mean'] * deg:.3f}",
            f"{row['beta']['rms_mean'] * deg:.3f}",
            f"{row['mach']['rms_mean']:.4f}",
            f"{row['tas']['rms_mean']:.2f}",
            "/".join(f"{100 * row[q]['within_2sigma_min']:.0f}%" for q in QUANTITIES),
            "/".join(f"{row[q]['rms_over_sigma_min']:.2f}" for q in QUANTITIES),
        ]
        print(f"| {method} | " + " | ".join(cells) + " |")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    parser.add_argument("--scenarios", nargs="+", default=["dtft1", "dtft2"])
    parser.add_argument("--json", type=Path, default=None, help="write all figures here")
    parser.add_argument(
        "--aero-sets", type=int, default=2, choices=range(1, len(AERO_ERRORS) + 1),
        help="cycle the first N aerodynamic error sets over the seeds (default 2)",
    )
    parser.add_argument("--filter", type=json.loads, default={}, help="FilterConfig overrides, JSON")
    parser.add_argument("--weather", type=json.loads, default={}, help="scenario overrides, JSON")
    args = parser.parse_args(argv)
    all_cases: dict[str, list[dict[str, Any]]] = {"exact": [], "aero-error": []}
    per_run: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory() as tmp:
        for aero_error in (False, True):
            for name in args.scenarios:
                for seed in args.seeds:
                    t0 = time.perf_counter()
                    res = run_case(
                        name, seed, aero_error, Path(tmp), args.aero_sets, args.filter, args.weather
                    )
                    key = "aero-error" if aero_error else "exact"
                    all_cases[key].append(res)
                    per_run.append({"scenario": name, "seed": seed, "aero": key, "results": res})
                    a = {m: np.degrees(res[m]["alpha"]["rms"]) for m in ("basic", "ekf", "smoother")}
                    print(
                        f"{name} seed {seed} {key}: alpha basic {a['basic']:.3f} ekf {a['ekf']:.3f} "
                        f"smoother {a['smoother']:.3f} deg, TAS ekf {res['ekf']['tas']['rms']:.2f} m/s "
                        f"({time.perf_counter() - t0:.0f} s)",
                        file=sys.stderr,
                        flush=True,
                    )
    summaries = {k: summarise(v) for k, v in all_cases.items() if v}
    for key, summary in summaries.items():
        title = f"{key} aerodynamics: {', '.join(args.scenarios)}, seeds {args.seeds}, after 15 s"
        if args.filter or args.weather or args.aero_sets != 2:
            title += f" (aero sets {args.aero_sets}, filter {args.filter}, weather {args.weather})"
        print_table(title, summary)
    if args.json:
        args.json.write_text(json.dumps({"summary": summaries, "runs": per_run}, indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
