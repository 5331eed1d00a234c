"""Peak memory and time of ``vairdata estimate`` on a long continuous log (issue 25).

Run::

    PYTHONPATH=src .venv/bin/python benchmarks/long_log.py [--hours 3] [--work DIR] [--repeat 3] \
        [--configs default fit_off]

The flight: one continuous JSBSim flight simulated by ``vairdata.simulation.simulate``
(no tiles): JSBSim's ``sgs126`` sailplane (Schweizer SGS 1-26, unpowered, so the filter's
force model is the whole story: vairdata has no thrust model) released at 30 km, Mach 0.3,
gliding at 5 deg angle of attack in a 15 deg banked circle through moderate Dryden
turbulence down to 30 m above sea level, at 100 Hz. The thin air high up makes the glide
fast (110 m/s at 25 km) and slow low down (20 m/s). Its inertial sensors (``--ins``,
:data:`INS_SENSORS`) are navigation grade by default: the scenario's MEMS set is made for the
minutes of a drop, and over hours its unaided INS drifts far beyond what the filter assumes.
The built-in limit of a scenario's ``stop.max_time_s`` (1000 s) is widened here, in this
process only, to the asked duration.
Measured: 3 h take sgs126 from 30 km to 5.9 km (1,080,001 samples, simulated in 3-6 min,
3.7 GB for the simulation itself); a longer ``--hours`` ends where it reaches 30 m. The flight
log and its forecast (GRIB2, 3 deg around the launch point, hourly) are written by the
repo's writers (``simulate.write_result``); the first ten minutes are written as a second
log (``write_flight_log``).

Then ``vairdata estimate --method ekf`` (the default configuration: turbulence fit on) runs
in a child process on each log; each child's peak resident memory and CPU (user + sys) and
wall time come from ``os.wait4``. The issue's target: at most 2 GB on the 3-hour log, and
``t_long / (N_long / N_10min t_10min)`` at most 1.15 (18 for exactly 3 h). Two 10-minute
references are measured, because the fit's number of passes depends on the log:

* the first ten minutes (``--repeat`` times, the median of CPU time): above 20 km, where the
  moderate curve is zero, so the fit has nothing to fit and runs no pass;
* like for like: 10-minute slices of the turbulent part of the same flight
  (:data:`SLICES_MIN`, once each; the median), each fitted as the whole log is.

A 1-hour log (the first hour) is estimated too. Everything is measured twice: with the
default settings and with the turbulence fit off (:data:`CONFIGS`). A first ten-minute run
warms numba's cache (not counted). A run that fails is reported with its exit code and last
line, not counted in a median. The generated files are kept in ``--work`` and reused by a
later run (``--regenerate`` to redo them). Figures: docs/notes/2026-12-22-long-log-linearity.md.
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

import numpy as np

RATE_HZ = 100.0
TEN_MIN = int(600 * RATE_HZ)


#: Inertial sensors of the flight (``--ins``): ``navigation`` (the default) a navigation-grade
#: set (accelerometer bias 25 ug, AHRS bias 0.005 deg, gyro 0.01 deg/h), whose unaided
#: velocity error stays within a few m/s over 3 h, as a long flight's navigation must; ``mems``
#: the DTFT's MEMS set of the scenario defaults (0.015 m/s^2, 0.05 deg, 3 deg/h), made for
#: minutes of flight: unaided it drifts by 80-227 m/s vertically in 1-3 h, and the filter,
#: told its INS was just aligned, cannot follow (alpha RMS 0.2 rad on the 3-hour glide;
#: docs/notes/2026-12-22-mid-flight-slices.md).
INS_SENSORS: dict[str, dict[str, Any]] = {
    "navigation": {"accelerometer": {"bias_sigma_m_s2": 2.5e-4}, "ahrs": {"bias_sigma_deg": 0.005},
                   "gyro": {"bias_sigma_deg_h": 0.01}},
    "mems": {},
}  # fmt: skip


def glider_scenario(hours: float, ins: str = "navigation") -> Any:
    """The long glide (module docstring), ``hours`` at most, with the inertial set ``ins``."""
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
        "sensors": INS_SENSORS[ins],
    }, "benchmarks/long_log.py")  # fmt: skip


def generate(work: Path, hours: float, ins: str) -> None:
    """Simulate the flight and write ``flight.nc``, ``forecast.grib2`` and ``flight_10min.nc``."""
    from vairdata.io.flight_log import write_flight_log
    from vairdata.simulation.simulate import simulate, write_result

    t0 = time.perf_counter()
    result = simulate(glider_scenario(hours, ins), seed=1)
    print(f"simulated {result.flight.sizes['time']} samples in {time.perf_counter() - t0:.0f} s", flush=True)
    write_result(result, work, force=True)
    write_flight_log(result.flight.isel(time=slice(0, TEN_MIN)), work / "flight_10min.nc", force=True)


#: Starts (min) of the like-for-like 10-minute slices: the turbulent part (below 20 km from
#: about 45 min on). Until 22 Dec 2026 the filter diverged to NaN on the slices from 60 and
#: 170 min (docs/notes/2026-12-22-mid-flight-slices.md): kept, a failure is reported.
SLICES_MIN = (60, 90, 120, 150, 170)
PREFIX_MIN = 60


def derived_logs(work: Path) -> dict[str, Path]:
    """The logs cut from ``flight.nc``: the 1-hour prefix and the slices (name -> path)."""
    logs = {f"first {PREFIX_MIN} min": work / f"flight_{PREFIX_MIN}min.nc"}
    logs.update({f"slice {m}-{m + 10} min": work / f"slice_{m}min.nc" for m in SLICES_MIN})
    return logs


def derive(work: Path) -> None:
    """Write :func:`derived_logs` from ``flight.nc`` (through the repo's reader and writer)."""
    from vairdata.io.flight_log import read_flight_log, write_flight_log

    flight = read_flight_log(work / "flight.nc")
    n = int(RATE_HZ * 60)
    write_flight_log(
        flight.isel(time=slice(0, PREFIX_MIN * n)), work / f"flight_{PREFIX_MIN}min.nc", force=True
    )
    for m in SLICES_MIN:
        write_flight_log(
            flight.isel(time=slice(m * n, m * n + TEN_MIN)), work / f"slice_{m}min.nc", force=True
        )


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
    res: dict[str, Any] = {"peak_rss_gb": usage.ru_maxrss / 1e6, "cpu_s": usage.ru_utime + usage.ru_stime,
                           "wall_s": wall, "exit": code}  # fmt: skip
    if code != 0:
        lines = err.read_text(errors="replace").strip().splitlines()
        res["error"] = lines[-1] if lines else ""
    else:
        import xarray as xr  # in the child's wake: the parent stays small while children run

        with xr.open_dataset(out) as ds:
            res["samples"] = int(ds.sizes["time"])
            res["fit_passes"] = int(ds.attrs.get("turbulence_fit_passes", 0))
            res["fitted"] = float(ds.attrs.get("turbulence_scale_fitted", float("nan")))
            res["applied"] = (
                f"{ds.attrs.get('turbulence_class', '-')} x {ds.attrs.get('turbulence_scale', 1.0):.3g}"
            )
            res["nan_alpha"] = int(np.isnan(ds["alpha"].values).sum())
    return res


CONFIGS = {"default": None, "fit_off": "turbulence_fit = false\n"}
"""Filter settings measured: the default (the turbulence fit's number of passes depends on the
log: the first ten minutes, above 20 km, have no turbulence to fit) and the fit off (one pass
each: the scaling of the filter itself)."""


def _row(name: str, r: dict[str, Any]) -> str:
    if r["exit"] != 0:
        return f"  {name:<22} failed (exit {r['exit']}, {r['cpu_s']:.1f} s CPU): {r.get('error', '')[:90]}"
    return (f"  {name:<22} {r['samples']:>9} samples  {r['cpu_s']:7.1f} s CPU  {r['wall_s']:7.1f} s wall  "
            f"{r['peak_rss_gb']:.2f} GB  fit passes {r['fit_passes']:>2}  {r['applied']}  "
            f"CPU per sample {1e6 * r['cpu_s'] / r['samples']:.0f} us"
            + (f"  NaN alpha on {r['nan_alpha']} samples" if r["nan_alpha"] else ""))  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=3.0, help="longest flight to simulate (h)")
    ap.add_argument("--work", type=Path, default=Path("long-log-bench"), help="folder for the files")
    ap.add_argument("--ins", choices=list(INS_SENSORS), default="navigation",
                    help="the flight's inertial sensors (INS_SENSORS; a new --work or --regenerate)")
    ap.add_argument("--repeat", type=int, default=3, help="runs of the first ten minutes (median)")
    ap.add_argument("--regenerate", action="store_true", help="simulate again even if the files exist")
    ap.add_argument("--generate-only", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--derive-only", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--json", type=Path, default=None, help="also write the figures here")
    ap.add_argument("--configs", nargs="+", choices=list(CONFIGS), default=list(CONFIGS), help="settings")
    args = ap.parse_args()
    work = args.work
    work.mkdir(parents=True, exist_ok=True)
    if args.generate_only:
        generate(work, args.hours, args.ins)
        return
    if args.derive_only:
        derive(work)
        return
    long_log, short_log, forecast = work / "flight.nc", work / "flight_10min.nc", work / "forecast.grib2"
    if args.regenerate or not (long_log.exists() and short_log.exists() and forecast.exists()):
        subprocess.run([sys.executable, __file__, "--generate-only", "--hours", str(args.hours), "--work",
                        str(work), "--ins", args.ins], check=True)  # fmt: skip
    derived = derived_logs(work)
    if args.regenerate or not all(p.exists() for p in derived.values()):  # in a child: the parent stays small
        subprocess.run([sys.executable, __file__, "--derive-only", "--work", str(work)], check=True)
    res: dict[str, Any] = {"load_average_start": [round(x, 2) for x in os.getloadavg()]}
    for name in args.configs:
        text = CONFIGS[name]
        cfg = None
        if text is not None:
            cfg = work / f"{name}.toml"
            cfg.write_text(text)

        def est(log: Path, tag: str, cfg: Path | None = cfg, name: str = name) -> dict[str, Any]:
            return run_estimate(log, forecast, work / f"est_{tag}_{name}.nc", cfg)

        est(short_log, "10min")  # warms numba's cache
        shorts = [est(short_log, "10min") for _ in range(max(1, args.repeat))]
        ok = [r for r in shorts if r["exit"] == 0]
        first = sorted(ok, key=lambda r: r["cpu_s"])[len(ok) // 2] if ok else shorts[0]
        runs = {"first 10 min": first}
        runs.update({label: est(path, path.stem) for label, path in derived.items()})
        runs["whole log"] = est(long_log, "long")
        slices = [r for label, r in runs.items() if label.startswith("slice") and r["exit"] == 0]
        res[name] = {
            "runs": runs,
            "first_10min_cpu_s_all": [r["cpu_s"] for r in shorts],
            "slices_cpu_s_median": statistics.median(r["cpu_s"] for r in slices) if slices else None,
        }
        lo = runs["whole log"]
        if lo["exit"] == 0:
            scale = lo["samples"] / TEN_MIN
            res[name]["ratio_first_10min"] = lo["cpu_s"] / (scale * first["cpu_s"])
            if slices:
                res[name]["ratio_slices"] = lo["cpu_s"] / (scale * res[name]["slices_cpu_s_median"])
    res["load_average_end"] = [round(x, 2) for x in os.getloadavg()]
    for name in args.configs:
        r = res[name]
        print(f"[{name}]")
        for label, run in r["runs"].items():
            print(_row(label, run))
        lo = r["runs"]["whole log"]
        if "ratio_first_10min" in r:
            n = lo["samples"] / TEN_MIN
            print(
                f"  t_long / ({n:.2f} t_10min), CPU: against the first ten minutes "
                f"{r['ratio_first_10min']:.3f}",
                end="",
            )
            if "ratio_slices" in r:
                print(
                    f"; against the median turbulent slice ({r['slices_cpu_s_median']:.1f} s) "
                    f"{r['ratio_slices']:.3f}",
                    end="",
                )
            print()
    print(f"load average: start {res['load_average_start']}, end {res['load_average_end']}")
    if args.json is not None:
        args.json.write_text(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
