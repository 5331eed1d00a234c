"""Filter performance figures (the same as ``vairdata bench``), written to a JSON file.

Usage::

    .venv/bin/python benchmarks/perf_filter.py [--quick] [--no-hour] [--out perf.json]
    .venv/bin/python benchmarks/perf_filter.py --batch-only [--repeat 3] [--out batch.json]

Run it on an otherwise idle machine: the rates use the process CPU time, but the
streaming latency percentiles and the batch rate (two threads) are wall clock.
``--batch-only`` measures just the batch figures of ``vairdata bench`` (lockstep and
per-run batch of the default filter, the 64-run and 16-state lockstep figures), each
``--repeat`` times, with the machine block (load average, parallel capacity) per repeat.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path
from typing import Any

from vairdata.cli.bench import _batch_figures, _flight, _machine, _report, measure, parallel_capacity


def batch_only(repeat: int) -> dict[str, Any]:
    """The batch figures ``repeat`` times (fresh machine block each time)."""
    from vairdata.aero import load_vehicle
    from vairdata.estimation.config import FilterConfig

    flight, forecast = _flight()
    vehicle = load_vehicle("X15")
    rounds = []
    for _ in range(repeat):
        machine = _machine()
        machine["parallel_capacity_cores"] = parallel_capacity()
        machine["utc"] = time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime())
        figs = _batch_figures(flight, forecast, vehicle, FilterConfig(), False, None)
        b16 = _batch_figures(
            flight, forecast, vehicle, FilterConfig(aero_error=False), False, None, per_run=False
        )
        figs.update({f"batch16_{k[6:]}": v for k, v in b16.items() if k.startswith("batch_")})
        machine["load_average_after"] = [round(x, 2) for x in os.getloadavg()]
        rounds.append({"machine": machine, **figs})
    return {"rounds": rounds}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--no-hour", action="store_true")
    ap.add_argument("--batch-only", action="store_true")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    if args.batch_only:
        res = batch_only(args.repeat)
        for r in res["rounds"]:
            m = r["machine"]
            print(
                f"{m['utc']} load {m['load_average']} -> {m['load_average_after']}, "
                f"capacity {m['parallel_capacity_cores']:.2f} cores: "
                f"32 runs {r['batch_steps_per_s']:,.0f}/s ({r['batch_step_us_cpu']:.2f} us CPU/step), "
                f"64 runs {r['batch64_steps_per_s']:,.0f}/s ({r['batch64_step_us_cpu']:.2f}), "
                f"per-run {r['batch_per_run_steps_per_s']:,.0f}/s, "
                f"16-state 32 runs {r['batch16_steps_per_s']:,.0f}/s ({r['batch16_step_us_cpu']:.2f})"
            )
    else:
        res = measure(quick=args.quick, hour=not args.no_hour)
        print(_report(res))
    if args.out is not None:
        args.out.write_text(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
