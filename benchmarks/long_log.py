"""Peak memory and time of ``vairdata estimate`` on a long continuous log (issue 25).

Run::

    PYTHONPATH=src .venv/bin/python benchmarks/long_log.py [--hours 3] [--work DIR] [--repeat 3]

The flight: one continuous JSBSim flight simulated by ``vairdata.simulation.simulate``
(no tiles): JSBSim's ``sgs126`` sailplane (Schweizer SGS 1-26, unpowered, so the filter's
force model is the whole story: vairdata has no thrust model) released at 30 km, Mach 0.3,
gliding at 5 deg angle of attack in a 15 deg banked circle through moderate Dryden
turbulence down to 30 m above sea level, at 100 Hz. The thin air high up makes the glide
fast (110 m/s at 25 km) and slow low down (20 m/s). The built-in limit of a scenario's
``stop.max_time_s`` (1000 s) is widened here, in this process only, to the asked duration.
Measured: 3 h take sgs126 from 30 km to 5.9 km (1,080,001 samples, simulated in 3-6 min,
3.7 GB for the simulation itself); a longer ``--hours`` ends where it reaches 30 m. The flight
log and its forecast (GRIB2, 3 deg around the launch point, hourly) are written by the
repo's writers (``simulate.write_result``); the first ten minutes are written as a second
log (``write_flight_log``).

Then ``vairdata estimate --method ekf`` (the default configuration: turbulence fit on) runs
in a child process on the ten-minute log (``--repeat`` times, the median of CPU time) and
on the long log; each child's peak resident memory and CPU and wall time come from
``os.wait4``. The issue's target: at most 2 GB on the 3-hour log, and
``t_long / (N_long / N_10min t_10min)`` at most 1.15 (18 for exactly 3 h). Both are measured
twice: with the default settings and with the turbulence fit off (:data:`CONFIGS`). A first
ten-minute run warms numba's cache (not counted). The generated files are kept in
``--work`` and reused by a later run (``--regenerate`` to redo them).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

RATE_HZ = 100.0
TEN_MIN = int(600 * RATE_HZ)


def glider_scenario(hours: float) -> Any:
    """The long glide (module docstring), ``hours`` at most."""
    from vairdata.simulation import scenario as sc

    spec = sc.SCHEMA["stop"]["max_time_s"]  # widened in this process only (module docstring)
    sc.SCHEMA["stop"]["max_time_s"] = dataclasses.replace(spec, check=sc._within(1.0, 24 * 3600.0))
    return sc.scenario_from_dict({
        "name": "glider-long",
        "description": "sgs126 sailplane, 30 km to sea level in a banked circle (benchmarks/long_log.py)",
        "seed": 1,
        "vehicle": {"name": "sgs126"},
        "launch": {"time_utc": "2021-06-15T06:00:00Z", "lat_deg": 46.0, "lon_deg": 8.0, "alt_m": 30000.0,
                   "mach": 0.3, "pitch_deg": -15.0, "alpha_deg": 5.0, "heading_deg": 90.0},
        "stop": {"max_time_s": 3600.0 * hours, "min_alt_m": 30.0},
        "simulation": {"rate_hz": RATE_HZ},
        "guidance": {"phases": [{"name": "glide", "alpha_deg": 5.0, "duration_s": 1e9,
                                 "bank_deg": [[0.0, 0.0], [20.0, 15.0], [600.0, 15.0], [620.0, -15.0]]}]},
        "weather": {"forecast": {"grid_half_width_deg": 3.0}},
    }, "benchmarks/long_log.py")  # fmt: skip


def generate(work: Path, hours: float) -> None:
    """Simulate the flight and write ``flight.nc``, ``forecast.grib2`` and ``flight_10min.nc``."""
    from vairdata.io.flight_log import write_flight_log
    from vairdata.simulation.simulate import simulate, write_result

    t0 = time.perf_counter()
    result = simulate(glider_scenario(hours), seed=1)
    print(f"simulated {result.flight.sizes['time']} samples in {time.perf_counter() - t0:.0f} s", flush=True)
    write_result(result, work, force=True)
    write_flight_log(result.flight.isel(time=slice(0, TEN_MIN)), work / "flight_10min.nc", force=True)


def run_estimate(flight: Path, forecast: Path, out: Path, config: Path | None) -> dict[str, float]:
    """``vairdata estimate`` in a child process: its peak RSS (GB), CPU and wall seconds.

    The parent stays small: Linux counts the parent's resident memory at the moment of the
    spawn in the child's ``ru_maxrss`` (the simulation runs in its own process for that).
    """
    exe = Path(sys.executable).parent / "vairdata"
    head = [str(exe)] if exe.exists() else [sys.executable, "-m", "vairdata.cli.main"]
    cmd = [*head, "estimate", str(flight), "--forecast", str(forecast), "--vehicle", "sgs126",
           "--method", "ekf", "--out", str(out), "--force"]  # fmt: skip
    if config is not None:
        cmd += ["--config", str(config)]
    err = out.with_suffix(".stderr.txt")
    w0 = time.perf_counter()
    with err.open("wb") as stderr:  # a file, not a pipe: wait4 must not wait on a full pipe
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=stderr)
        _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - w0
    proc.returncode = code = os.waitstatus_to_exitcode(status)
    if code != 0:
        raise SystemExit(f"estimate failed ({code}): {err.read_text(errors='replace').strip()}")
    return {"peak_rss_gb": usage.ru_maxrss / 1e6, "cpu_s": usage.ru_utime + usage.ru_stime, "wall_s": wall}


CONFIGS = {"default": None, "fit_off": "turbulence_fit = false\n"}
"""Filter settings measured: the default (the turbulence fit's number of passes depends on the
log: the first ten minutes, above 20 km, have no turbulence to fit, the 3 hours several
passes, each on 20 Hz block means: a fifth of a 100 Hz pass) and the fit off (one pass each:
the scaling of the filter itself)."""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=3.0, help="longest flight to simulate (h)")
    ap.add_argument("--work", type=Path, default=Path("long-log-bench"), help="folder for the files")
    ap.add_argument("--repeat", type=int, default=3, help="ten-minute runs (median)")
    ap.add_argument("--regenerate", action="store_true", help="simulate again even if the files exist")
    ap.add_argument("--generate-only", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--json", type=Path, default=None, help="also write the figures here")
    args = ap.parse_args()
    work = args.work
    work.mkdir(parents=True, exist_ok=True)
    if args.generate_only:
        generate(work, args.hours)
        return
    long_log, short_log, forecast = work / "flight.nc", work / "flight_10min.nc", work / "forecast.grib2"
    if args.regenerate or not (long_log.exists() and short_log.exists() and forecast.exists()):
        subprocess.run([sys.executable, __file__, "--generate-only", "--hours", str(args.hours), "--work",
                        str(work)], check=True)  # fmt: skip
    res: dict[str, Any] = {"load_average_start": [round(x, 2) for x in os.getloadavg()]}
    for name, text in CONFIGS.items():
        cfg = None
        if text is not None:
            cfg = work / f"{name}.toml"
            cfg.write_text(text)
        short_out, long_out = work / f"est_10min_{name}.nc", work / f"est_long_{name}.nc"
        run_estimate(short_log, forecast, short_out, cfg)  # warms numba's cache
        shorts = [run_estimate(short_log, forecast, short_out, cfg) for _ in range(max(1, args.repeat))]
        short = sorted(shorts, key=lambda r: r["cpu_s"])[len(shorts) // 2]
        long = run_estimate(long_log, forecast, long_out, cfg)
        res[name] = {"long": long, "10min": short, "10min_cpu_s_all": [r["cpu_s"] for r in shorts],
                     "10min_wall_s_median": statistics.median(r["wall_s"] for r in shorts)}  # fmt: skip
    import xarray as xr  # after the children: the parent stays small while they run

    with xr.open_dataset(long_log) as ds:
        n_long = int(ds.sizes["time"])
    with xr.open_dataset(short_log) as ds:
        n_short = int(ds.sizes["time"])
    scale = n_long / n_short
    res.update(samples_long=n_long, hours_long=n_long / RATE_HZ / 3600.0, samples_10min=n_short)
    print(f"long log: {n_long} samples ({res['hours_long']:.2f} h); ten minutes: {n_short}")
    for name in CONFIGS:
        r = res[name]
        for which in ("long", "10min"):
            with xr.open_dataset(work / f"est_{which}_{name}.nc") as ds:
                r[which]["fit_passes"] = int(ds.attrs.get("turbulence_fit_passes", 0))
        r["ratio_cpu"] = r["long"]["cpu_s"] / (scale * r["10min"]["cpu_s"])
        r["ratio_wall"] = r["long"]["wall_s"] / (scale * r["10min_wall_s_median"])
        lo, sh = r["long"], r["10min"]
        print(f"[{name}] peak RSS: long {lo['peak_rss_gb']:.2f} GB, 10 min {sh['peak_rss_gb']:.2f} GB; "
              f"turbulence-fit passes (20 Hz block means) + final pass: long {lo['fit_passes']} + 1, "
              f"10 min {sh['fit_passes']} + 1")
        print(f"[{name}] time: long {lo['cpu_s']:.1f} s CPU ({lo['wall_s']:.1f} s wall); "
              f"10 min {sh['cpu_s']:.2f} s CPU ({r['10min_wall_s_median']:.2f} s wall)")
        print(f"[{name}] t_long / ({scale:.2f} t_10min): {r['ratio_cpu']:.3f} (CPU), "
              f"{r['ratio_wall']:.3f} (wall)")
    res["load_average_end"] = [round(x, 2) for x in os.getloadavg()]
    if args.json is not None:
        args.json.write_text(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
