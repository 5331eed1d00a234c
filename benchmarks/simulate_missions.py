"""Speed of ``vairdata simulate``: each built-in mission, in memory and with its files.

Run: ``.venv/bin/python benchmarks/simulate_missions.py [--repeat R] [--cli]``

For each scenario (dtft1, dtft2) and seed 1 it reports the best of R repeats of
``simulate()`` (weather draw, JSBSim flight with guidance, sensors) and of
``write_result()`` (flight.nc, truth.nc, forecast.grib2, scenario.toml), as CPU time of
this process and as wall clock (the load average is printed: the machine is shared).
``--cli`` also times the whole command in a fresh process (imports included), which
is what a user waits for; the target is under 10 s per mission.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _timed(fn):  # type: ignore[no-untyped-def]
    w0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w0, time.process_time() - c0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--cli", action="store_true")
    args = parser.parse_args()

    from vairdata.simulation.scenario import load_scenario
    from vairdata.simulation.simulate import simulate, write_result

    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    for name in ("dtft1", "dtft2"):
        scenario = load_scenario(name)
        best_sim = best_write = (float("inf"), float("inf"))
        result = None
        for _ in range(args.repeat):
            result, wall, cpu = _timed(lambda: simulate(scenario, 1))  # noqa: B023
            best_sim = min(best_sim, (wall, cpu))
            with tempfile.TemporaryDirectory() as tmp:
                _, wall, cpu = _timed(lambda: write_result(result, Path(tmp)))  # noqa: B023
            best_write = min(best_write, (wall, cpu))
        assert result is not None
        n = result.flight.sizes["time"]
        print(
            f"{name}: {n} samples ({n / 100:.0f} s of flight); simulate {best_sim[0]:.2f} s wall "
            f"{best_sim[1]:.2f} s CPU; write {best_write[0]:.2f} s wall {best_write[1]:.2f} s CPU"
        )
        if args.cli:
            with tempfile.TemporaryDirectory() as tmp:
                exe = Path(sys.executable).with_name("vairdata")
                cmd = [str(exe), "-q", "simulate", "--scenario", name, "--seed", "1", "--out", tmp]
                _, wall, _cpu = _timed(lambda: subprocess.run(cmd, check=True))  # noqa: B023
            print(f"  vairdata simulate --scenario {name}: {wall:.2f} s wall (fresh process)")


if __name__ == "__main__":
    main()
