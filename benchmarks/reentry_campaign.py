"""Monte Carlo campaign of the ``x15-reentry`` mission: EKF and basic VAD per altitude band.

Each run simulates the reentry on JSBSim (82 km, Mach 5.2 down to Mach 0.8; its truth
atmosphere NRLMSIS with density waves, temperature and wind errors above the forecast) and
estimates it as ``vairdata estimate --upper-atmosphere`` does: the issued forecast blended
into NRLMSIS with the scenario's space weather, the EKF with the density-error state
(``density_error = true``) and the basic VAD. Per run and altitude band (above 60 km, 40-60
km, below 40 km) it keeps the sums of squared errors and sigmas and the count inside
2 sigma of alpha, beta, Mach and TAS, and the part of the Mach error the forecast/model
temperature error alone makes (``-M dT / 2T``: a floor no wind or airspeed knowledge
removes). Results are cached per seed in ``--out`` (a campaign resumes).

Usage::

    python benchmarks/reentry_campaign.py --seeds 101-150 --out /tmp/reentry_campaign [--workers 2]
    python benchmarks/reentry_campaign.py --scenario shuttle-entry --seeds 201-212 --out /tmp/shuttle_campaign

Seeds 1-3 are the ones the reentry's filter settings were looked at on; report on others.
``--scenario`` flies another reentry mission (``shuttle-entry``: JSBSim's Shuttle from 65 km,
Mach 8.8 to Mach 2; seed 1 is the one it was set up on); the estimators then take the
scenario's vehicle (``--vehicle`` to override).
Prints the campaign table (pooled over runs) and the share of runs meeting each criterion.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

BANDS = (("above 60 km", 60e3, np.inf), ("40-60 km", 40e3, 60e3), ("below 40 km", -np.inf, 40e3))
VARS = (("alpha", float(np.degrees(1.0))), ("beta", float(np.degrees(1.0))), ("mach", 1.0), ("tas", 1.0))
METHODS = ("ekf", "basic")
T_START_S = 15.0
"""Samples before this time (s from the first) are left out, as in the DTFT campaigns."""
MACH_BANDS = (
    ("Mach >= 6", 6.0, np.inf),
    ("Mach 4-6", 4.0, 6.0),
    ("Mach 2-4", 2.0, 4.0),
    ("Mach < 2", -np.inf, 2.0),
)
"""Mach bands of the second table (the runs' records carry them since ``--scenario``)."""
BIN_M = 2000.0
"""Altitude bins of the figure, m."""


def parse_seeds(text: str) -> list[int]:
    out: list[int] = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out.extend(range(int(a), int(b) + 1) if b else [int(a)])
    return out


def one_run(
    seed: int,
    scenario: str = "x15-reentry",
    vehicle_name: str | None = None,
    ekf_options: dict[str, float] | None = None,
) -> dict[str, Any]:
    """Simulate and estimate one seed; per method and band the error statistics."""
    from vairdata.aero import load_vehicle
    from vairdata.atmosphere.forecast_field import GridForecastField
    from vairdata.atmosphere.upper import SpaceWeather, UpperAtmosphereField
    from vairdata.estimation import FilterConfig
    from vairdata.estimation.api import estimate
    from vairdata.simulation.scenario import load_scenario
    from vairdata.simulation.simulate import simulate

    t0 = time.perf_counter()
    sc = load_scenario(scenario)
    run = simulate(sc, seed)
    ua = run.scenario["weather.upper_atmosphere"]
    field = UpperAtmosphereField(
        GridForecastField.from_grid(run.forecast_grid),
        SpaceWeather(f107=ua["f107"], f107a=ua["f107a"], ap=ua["ap"]),
    )
    vehicle = load_vehicle(vehicle_name or sc["vehicle.name"])
    tr = run.truth
    t = np.asarray(tr["time"].values, dtype=float)
    alt = np.asarray(tr["alt"].values, dtype=float)
    late = t - t[0] >= T_START_S
    out: dict[str, Any] = {"seed": seed, "scenario": scenario, "bands": {}}
    mach = np.asarray(tr["mach"].values, dtype=float)
    ests = {
        "ekf": estimate(
            run.flight, field, vehicle, "ekf", FilterConfig(density_error=True, **(ekf_options or {}))
        ),
        "basic": estimate(run.flight, field, vehicle, "basic", FilterConfig()),
    }
    for band, lo, hi in BANDS:
        m = late & (alt >= lo) & (alt < hi)
        stats: dict[str, Any] = {"n": int(m.sum())}
        if m.any():
            stats["mach_range"] = [float(mach[m].min()), float(mach[m].max())]
        for method, est in ests.items():
            for var, scale in VARS:
                err = (est[var].values[m] - tr[var].values[m]) * scale
                sig = est[f"{var}_std"].values[m] * scale
                stats[f"{method}.{var}"] = {
                    "sse": float(np.sum(err**2)), "sss": float(np.sum(sig**2)),
                    "in2": int(np.sum(np.abs(err) <= 2.0 * sig)), "nan": int(np.sum(~np.isfinite(err + sig))),
                }  # fmt: skip
        dT = ests["ekf"]["temperature"].values[m] - tr["temperature"].values[m]
        floor = -tr["mach"].values[m] * dT / (2.0 * tr["temperature"].values[m])
        stats["mach_floor_sse"] = float(np.sum(floor**2))
        out["bands"][band] = stats
    idx = np.floor(alt / BIN_M).astype(int)
    bins: dict[str, Any] = {}
    for b in np.unique(idx[late]):
        m = late & (idx == b)
        row: dict[str, Any] = {"n": int(m.sum())}
        for method, est in ests.items():
            for var, scale in VARS[:3]:
                err = (est[var].values[m] - tr[var].values[m]) * scale
                sig = est[f"{var}_std"].values[m] * scale
                row[f"{method}.{var}"] = [float(np.sum(err**2)), float(np.sum(sig**2))]
        bins[str(int(b))] = row
    out["bins"] = bins
    # per Mach band (the same statistics as the altitude bands)
    mach_bands: dict[str, Any] = {}
    for band, lo, hi in MACH_BANDS:
        m = late & (mach >= lo) & (mach < hi)
        row = {"n": int(m.sum())}
        for method, est in ests.items():
            for var, scale in VARS:
                err = (est[var].values[m] - tr[var].values[m]) * scale
                sig = est[f"{var}_std"].values[m] * scale
                row[f"{method}.{var}"] = {"sse": float(np.sum(err**2)), "sss": float(np.sum(sig**2)),
                                          "in2": int(np.sum(np.abs(err) <= 2.0 * sig))}  # fmt: skip
        mach_bands[band] = row
    out["mach_bands"] = mach_bands
    out["seconds"] = time.perf_counter() - t0
    return out


def _rms(s: dict[str, Any], n: int, key: str = "sse") -> float:
    return float(np.sqrt(s[key] / n)) if n else float("nan")


def report(results: list[dict[str, Any]]) -> None:
    print(f"{len(results)} runs, seeds {min(r['seed'] for r in results)}-{max(r['seed'] for r in results)}, "
          f"after {T_START_S:.0f} s; alpha, beta in deg, TAS in m/s\n")  # fmt: skip
    print("| band | estimator | alpha RMS / ratio / in 2 sigma | beta | Mach | TAS | Mach from T alone |")
    print("|---|---|---|---|---|---|---|")
    for band, _lo, _hi in BANDS:
        n = sum(r["bands"][band]["n"] for r in results)
        floor = float(np.sqrt(sum(r["bands"][band]["mach_floor_sse"] for r in results) / n))
        for method in METHODS:
            cells = []
            for var, _ in VARS:
                key = f"{method}.{var}"
                tot = {k: sum(r["bands"][band][key][k] for r in results) for k in ("sse", "sss", "in2")}
                rms, sig = _rms(tot, n), _rms(tot, n, "sss")
                fmt = ".4f" if var == "mach" else (".2f" if var == "tas" else ".3f")
                cells.append(f"{rms:{fmt}} / {rms / sig:.2f} / {100 * tot['in2'] / n:.1f} %")
            print(f"| {band} | {method} | " + " | ".join(cells) + f" | {floor:.4f} |")
    print("\nShare of runs (per band) meeting each criterion, EKF:")
    for band, _lo, _hi in BANDS:
        rows = [r["bands"][band] for r in results if r["bands"][band]["n"]]
        share: dict[str, float] = {}
        for var in ("alpha", "beta", "mach"):
            e, b_ = f"ekf.{var}", f"basic.{var}"
            share[f"{var} in 2 sigma >= 85 %"] = float(np.mean([b[e]["in2"] / b["n"] >= 0.85 for b in rows]))
            share[f"{var} ratio >= 0.3"] = float(np.mean([b[e]["sse"] >= 0.09 * b[e]["sss"] for b in rows]))
            share[f"{var} <= basic"] = float(np.mean([b[e]["sse"] <= b[b_]["sse"] for b in rows]))
        print(f"  {band}: " + "; ".join(f"{k} {100 * v:.0f} %" for k, v in share.items()))
    with_mach = [r for r in results if "mach_bands" in r]
    if with_mach:
        print("\nPer Mach band (pooled): alpha, beta deg, TAS m/s; RMS error / ratio / in 2 sigma")
        print("| Mach band | estimator | alpha | beta | Mach | TAS |")
        print("|---|---|---|---|---|---|")
        for band, _lo, _hi in MACH_BANDS:
            n = sum(r["mach_bands"][band]["n"] for r in with_mach)
            if not n:
                continue
            for method in METHODS:
                cells = []
                for var, _ in VARS:
                    key = f"{method}.{var}"
                    tot = {
                        k: sum(r["mach_bands"][band][key][k] for r in with_mach)
                        for k in ("sse", "sss", "in2")
                    }
                    rms, sig = _rms(tot, n), _rms(tot, n, "sss")
                    fmt = ".4f" if var == "mach" else (".2f" if var == "tas" else ".3f")
                    cells.append(f"{rms:{fmt}} / {rms / sig:.2f} / {100 * tot['in2'] / n:.1f} %")
                print(f"| {band} | {method} | " + " | ".join(cells) + " |")
    print(f"\nmean time per run {np.mean([r['seconds'] for r in results]):.1f} s")


def figure(results: list[dict[str, Any]], path: Path, title: str = "x15-reentry") -> None:
    """RMS error and RMS 1-sigma against altitude (pooled over the runs), EKF and basic VAD."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = sorted({int(k) for r in results for k in r["bins"]})
    z = (np.array(keys) + 0.5) * BIN_M / 1000.0
    fig, axes = plt.subplots(1, 3, figsize=(11, 4.8), sharey=True)
    for ax, (var, unit) in zip(axes, (("alpha", "deg"), ("beta", "deg"), ("mach", "1")), strict=True):
        for method, color in (("ekf", "C0"), ("basic", "C1")):
            key = f"{method}.{var}"

            def pooled(i: int, key: str = key) -> np.ndarray:
                return np.array([sum(r["bins"].get(str(k), {}).get(key, [0.0, 0.0])[i] for r in results)
                                 for k in keys])  # fmt: skip

            sse, sss = pooled(0), pooled(1)
            n = np.array([sum(r["bins"].get(str(k), {}).get("n", 0) for r in results) for k in keys])
            ok = n > 0
            ax.plot(np.sqrt(sse[ok] / n[ok]), z[ok], color=color, label=f"{method} RMS error")
            ax.plot(np.sqrt(sss[ok] / n[ok]), z[ok], color=color, ls="--", label=f"{method} RMS 1-sigma")
        ax.set_xscale("log")
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xlabel(f"{var} ({unit})")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("altitude (km)")
    axes[0].legend(fontsize="small")
    fig.suptitle(f"{title}, {len(results)} runs: error and bound against altitude")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="101-150")
    ap.add_argument("--out", type=Path, default=Path("/tmp/reentry_campaign"))
    ap.add_argument("--workers", type=int, default=1, help="dask.distributed local workers (1: in process)")
    ap.add_argument("--figure", type=Path, default=None, help="PNG of error and bound against altitude")
    ap.add_argument("--scenario", default="x15-reentry", help="reentry scenario (built-in name or TOML)")
    ap.add_argument("--vehicle", default=None, help="estimator's vehicle (default: the scenario's)")
    ap.add_argument(
        "--ekf-option",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a numeric FilterConfig field for the EKF (repeatable), e.g. accel_bias_rw=1.1e-3",
    )
    args = ap.parse_args()
    ekf_options = {k: float(v) for k, _, v in (o.partition("=") for o in args.ekf_option)}
    args.out.mkdir(parents=True, exist_ok=True)
    seeds = parse_seeds(args.seeds)
    # x15-reentry keeps its file names (existing caches); another scenario's carry its name
    prefix = "" if args.scenario == "x15-reentry" else f"{Path(args.scenario).stem}_"
    prefix += "".join(f"{k}={v:g}_" for k, v in sorted(ekf_options.items()))

    def cached(seed: int) -> Path:
        return args.out / f"{prefix}seed_{seed}.json"

    todo = [s for s in seeds if not cached(s).exists()]

    def keep(res: dict[str, Any]) -> None:
        path = cached(res["seed"])
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(res))
        tmp.replace(path)
        print(f"seed {res['seed']}: {res['seconds']:.0f} s", flush=True)

    if args.workers > 1 and todo:
        from dask.distributed import Client, LocalCluster, as_completed

        with LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True) as cluster, \
                Client(cluster) as client:  # fmt: skip
            futures = client.map(
                one_run, todo, scenario=args.scenario, vehicle_name=args.vehicle, ekf_options=ekf_options
            )
            for fut in as_completed(futures):
                keep(fut.result())
    else:
        for s in todo:
            keep(one_run(s, args.scenario, args.vehicle, ekf_options))
    results = [json.loads(cached(s).read_text()) for s in seeds]
    report(results)
    if args.figure is not None:
        figure(results, args.figure, Path(args.scenario).stem)


if __name__ == "__main__":
    main()
