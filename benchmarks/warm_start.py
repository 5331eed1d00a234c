"""Where a warm ``vairdata estimate`` spends its time, and same-run pairs of two source trees.

``phases``: the steps of ``vairdata estimate`` (``cli/estimate.py``: the GRIB pre-check's
child started first, the imports, the flight log, the forecast, the vehicle, the filter, the
NetCDF write) timed one by one in this process, wall and CPU (``time.process_time``), the
child's CPU (user + system) and the numba dispatchers loaded from the cache, with their CPU::

    vairdata simulate --scenario dtft1 --seed 1 --out run
    python benchmarks/warm_start.py phases run/flight.nc run/forecast.grib2 [--vehicle X15]

``pairs``: ``vairdata estimate`` in fresh processes, alternating the source trees given
(``name=<tree>/src``), a numba cache per tree (warmed first), wall and CPU of the process
and its children, as the bench's ``warm_estimate_s`` runs it::

    python benchmarks/warm_start.py pairs run/flight.nc run/forecast.grib2 \\
        --trees base=/tmp/base/src,new=src --pairs 4
"""

from __future__ import annotations

import argparse
import itertools
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any


def _phases(flight: Path, forecast: str, vehicle: str) -> None:
    marks: list[tuple[str, float, float]] = [("start", time.perf_counter(), time.process_time())]

    def mark(name: str) -> None:
        marks.append((name, time.perf_counter(), time.process_time()))

    loads: list[tuple[str, float]] = []
    from numba.core import caching

    real = caching.Cache.load_overload

    def load_overload(self: Any, sig: Any, target_context: Any) -> Any:
        c0 = time.process_time()
        out = real(self, sig, target_context)
        loads.append((str(getattr(self, "_name", self)), time.process_time() - c0))
        return out

    caching.Cache.load_overload = load_overload  # type: ignore[method-assign]
    mark("import numba (for the load timer)")
    from vairdata.io.grib_check import start_grib_check

    start_grib_check(forecast)
    mark("start the GRIB pre-check")
    from vairdata.aero import load_vehicle
    from vairdata.estimation.api import estimate
    from vairdata.estimation.config import FilterConfig
    from vairdata.io.flight_log import check_vehicle_columns, read_flight_log
    from vairdata.io.forecast import open_forecast
    from vairdata.io.netcdf import write_netcdf_atomic

    mark("imports")
    log_ds = read_flight_log(flight)
    mark("read_flight_log")
    field = open_forecast(forecast, crop_to=log_ds)
    mark("open_forecast (waits for the pre-check)")
    veh = load_vehicle(vehicle)
    config = FilterConfig().with_adb_prior(veh)
    check_vehicle_columns(log_ds, veh, flight, controls=True)
    mark("load_vehicle")
    ds = estimate(log_ds, field, veh, method="ekf", config=config)
    mark("estimate (cache loads, turbulence fit, filter)")
    with tempfile.TemporaryDirectory() as tmp:
        write_netcdf_atomic(ds, Path(tmp) / "est.nc")
    mark("write_netcdf_atomic")
    child = resource.getrusage(resource.RUSAGE_CHILDREN)
    for (_, w0, c0), (name, w1, c1) in itertools.pairwise(marks):
        print(f"{name:48s} wall {w1 - w0:6.3f} s  cpu {c1 - c0:6.3f} s")
    print(f"{'total':48s} wall {marks[-1][1] - marks[0][1]:6.3f} s  cpu {marks[-1][2] - marks[0][2]:6.3f} s")
    print(f"{'the pre-check child (user + system)':48s} cpu {child.ru_utime + child.ru_stime:6.3f} s")
    print(f"numba dispatchers loaded from the cache: {len(loads)}, {sum(c for _, c in loads):.3f} s CPU")
    for name, c in loads:
        print(f"    {name[:70]:70s} {c:.3f} s")


def _pairs(flight: Path, forecast: str, vehicle: str, trees: str, n: int) -> None:
    tree = dict(t.split("=", 1) for t in trees.split(","))
    caches = {name: tempfile.mkdtemp(prefix=f"warm-start-{name}-") for name in tree}

    def run(name: str) -> tuple[float, float]:
        env = {**os.environ, "PYTHONPATH": os.path.abspath(tree[name]), "NUMBA_CACHE_DIR": caches[name]}
        with tempfile.TemporaryDirectory() as tmp:
            out = str(Path(tmp) / "est.nc")
            cmd = [sys.executable, "-m", "vairdata.cli.main", "-q", "estimate", str(flight),
                   "--forecast", forecast, "--vehicle", vehicle, "--out", out]  # fmt: skip
            r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
            w0 = time.perf_counter()
            subprocess.run(cmd, check=True, capture_output=True, env=env)
            wall = time.perf_counter() - w0
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        return wall, r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime

    for name in tree:  # fill each tree's cache
        run(name)
    names = list(tree)
    res: dict[str, list[tuple[float, float]]] = {name: [] for name in names}
    load0 = os.getloadavg()[0]
    for i in range(n):
        for name in names if i % 2 == 0 else names[::-1]:
            res[name].append(run(name))
    print(f"load average {load0:.1f} -> {os.getloadavg()[0]:.1f}")
    for name, v in res.items():
        walls, cpus = (" ".join(f"{x[i]:5.2f}" for x in v) for i in (0, 1))
        print(f"{name:8s} wall {walls}  cpu {cpus}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("what", choices=["phases", "pairs"])
    ap.add_argument("flight", type=Path)
    ap.add_argument("forecast")
    ap.add_argument("--vehicle", default="X15")
    ap.add_argument("--trees", default="new=src", help="pairs: name=<tree>/src,...")
    ap.add_argument("--pairs", type=int, default=3)
    a = ap.parse_args()
    if a.what == "phases":
        _phases(a.flight, a.forecast, a.vehicle)
    else:
        _pairs(a.flight, a.forecast, a.vehicle, a.trees, a.pairs)


if __name__ == "__main__":
    main()
