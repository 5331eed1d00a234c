"""Benchmark: wall time of a dtft1 Monte Carlo campaign and its 1 -> 2 worker efficiency.

Goal (issue 8): a 200-run ``dtft1`` campaign in under 150 s on a 2-core machine, with a
parallel efficiency of at least 80 % from 1 to 2 workers.

Method: the same campaign (scenario, seed, methods) is run on a LocalCluster with 1
worker and then with 2 workers, each into a fresh directory; the cluster is started
before the clock starts and every worker first does one 3-s run (loading the vehicle
and compiling what is compiled: a one-off per worker process, reported as
``warm_up_per_worker_s``), so the times are those of the runs and their
persistence/aggregation.
Efficiency = T(1 worker) / (2 T(2 workers)). The per-run time is reported too, from
which the time of a 200-run campaign follows when fewer runs are measured:
``T_200 ~= 200 / n * T_n(2 workers)``.

Usage::

    .venv/bin/python benchmarks/montecarlo_campaign.py --runs 200            # the goal
    .venv/bin/python benchmarks/montecarlo_campaign.py --runs 200 --methods ekf,basic,zero-wind \\
        --ekf-backend kernel

Prints a JSON line with the figures (and the machine) to record in docs/montecarlo.md.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path


def _warm(scenario: dict, methods: list[str], backend: str) -> float:
    """One short run on this worker: loads the vehicle, compiles what is compiled."""
    import copy

    from vairdata.montecarlo.runner import run_one

    short = copy.deepcopy(scenario)
    short["stop"]["max_time_s"] = 3.0
    t0 = time.perf_counter()
    run_one(short, 0, 0, {"methods": methods, "t_start": 1.0, "ekf_backend": backend})
    return time.perf_counter() - t0


def measure(
    runs: int, workers: int, methods: list[str], scenario: str, seed: int, root: Path, backend: str
) -> dict:
    from distributed import Client, LocalCluster

    from vairdata.montecarlo.campaign import CampaignSpec, run_campaign
    from vairdata.montecarlo.scenario_io import load_campaign_scenario

    camp = load_campaign_scenario(scenario)
    spec = CampaignSpec(
        scenario=camp.scenario,
        runs=runs,
        seed=seed,
        dispersions=camp.dispersions,
        options={"methods": methods, "ekf_backend": backend},
        name=camp.name,
        source=camp.source,
    )
    with (
        LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address="127.0.0.1:0",
        ) as cluster,
        Client(cluster) as client,
    ):
        warm = client.run(_warm, camp.scenario, methods, backend)
        t0 = time.perf_counter()
        outcome = run_campaign(spec, root / f"w{workers}", client=client)
        wall = time.perf_counter() - t0
    timing = outcome.summary["timing"]
    return {
        "workers": workers,
        "runs": runs,
        "wall_s": wall,
        "run_mean_s": timing["run_time_mean_s"],
        "run_cpu_mean_s": timing["run_cpu_mean_s"],
        # share of the time the workers were busy with runs (the engine's own efficiency)
        "utilisation": timing["run_time_total_s"] / (workers * wall),
        "failed": len(outcome.failed),
        "warm_up_s": max(warm.values()),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--scenario", default="dtft1")
    ap.add_argument("--methods", default="ekf,smoother,basic,zero-wind")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--ekf-backend", default="python", choices=["python", "kernel"])
    ap.add_argument("--out", type=Path, default=None, help="keep the campaign directories here")
    args = ap.parse_args()
    methods = [m for m in args.methods.split(",") if m]
    root = args.out or Path(tempfile.mkdtemp(prefix="vairdata-bench-mc-"))
    one = measure(args.runs, 1, methods, args.scenario, args.seed, root, args.ekf_backend)
    two = measure(args.runs, 2, methods, args.scenario, args.seed, root, args.ekf_backend)
    result = {
        "benchmark": "montecarlo_campaign",
        "scenario": args.scenario,
        "methods": methods,
        "ekf_backend": args.ekf_backend,
        "runs": args.runs,
        "wall_1_worker_s": round(one["wall_s"], 2),
        "wall_2_workers_s": round(two["wall_s"], 2),
        "efficiency_1_to_2": round(one["wall_s"] / (2.0 * two["wall_s"]), 3),
        "run_mean_s_1_worker": round(one["run_mean_s"], 2),
        "run_mean_s_2_workers": round(two["run_mean_s"], 2),
        "run_cpu_mean_s_2_workers": round(two["run_cpu_mean_s"], 2),
        "worker_utilisation": [round(one["utilisation"], 3), round(two["utilisation"], 3)],
        "projected_200_runs_2_workers_s": round(200.0 / args.runs * two["wall_s"], 1),
        "failed": [one["failed"], two["failed"]],
        "warm_up_per_worker_s": round(two["warm_up_s"], 2),
        "machine": {
            "cpus": os.cpu_count(),
            "processor": platform.processor() or platform.machine(),
            "python": platform.python_version(),
            "load_average_1min": os.getloadavg()[0],
        },
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
