"""Speed of ForecastField.sample: interpolated points per second on one core.

Run: ``.venv/bin/python benchmarks/forecast_sample.py [--points N] [--repeat R]``

The grid is ERA5-like: 37 pressure levels, 0.25 deg over 10 x 10 deg (41 x 41 points),
5 hourly valid times. Two sets of points: random over the whole grid (worst case for
the caches) and a trajectory (a 100 Hz drop: consecutive samples close together). The
kernel is single-threaded (numba, no parallel loops); the figure includes the Python
wrapper (input conversion, output arrays). The best of R repeats is reported, as CPU
time of this process (what one core delivers) and as wall clock (lower when other jobs
share the core; the load average is printed).
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import time

import numpy as np
import xarray as xr

from vairdata.atmosphere.forecast_field import GridForecastField, hydrostatic_geopotential
from vairdata.io.forecast import ERA5_LEVELS_HPA


def era5_like_grid(rng: np.random.Generator) -> xr.Dataset:
    levels = np.array(ERA5_LEVELS_HPA, dtype=float)
    times = np.datetime64("2007-02-24T06:00", "ns") + np.arange(5) * np.timedelta64(1, "h")
    lats = np.arange(50.0, 39.99, -0.25)
    lons = np.arange(5.0, 15.01, 0.25)
    shape = (times.size, levels.size, lats.size, lons.size)
    from ambiance import Atmosphere

    t_col = np.asarray(Atmosphere.from_pressure(levels * 100.0).temperature)
    t = t_col[None, :, None, None] + rng.normal(0.0, 1.0, shape)
    z = hydrostatic_geopotential(t, levels)
    u = 10.0 + 20.0 * rng.standard_normal(shape)
    v = 5.0 * rng.standard_normal(shape)
    dims = ("valid_time", "pressure_level", "latitude", "longitude")
    return xr.Dataset(
        {"u": (dims, u), "v": (dims, v), "t": (dims, t), "z": (dims, z)},
        coords={"valid_time": times, "pressure_level": levels, "latitude": lats, "longitude": lons},
    )


def cpu_model() -> str:
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        for line in out.splitlines():
            if line.startswith("Model name"):
                return line.split(":", 1)[1].strip()
    except (OSError, subprocess.CalledProcessError):
        pass
    return platform.processor() or "unknown"


def best_rate(field: GridForecastField, args: tuple[np.ndarray, ...], repeat: int) -> tuple[float, float]:
    """Best points/s over ``repeat`` runs: (CPU time of this process, wall clock)."""
    field.sample(*(a[:10] for a in args))  # compile / load the numba cache
    best_cpu = best_wall = np.inf
    for _ in range(repeat):
        c0, w0 = time.process_time(), time.perf_counter()
        field.sample(*args)
        best_cpu = min(best_cpu, time.process_time() - c0)
        best_wall = min(best_wall, time.perf_counter() - w0)
    return args[0].size / best_cpu, args[0].size / best_wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=1_000_000)
    parser.add_argument("--repeat", type=int, default=5)
    opts = parser.parse_args()
    rng = np.random.default_rng(1)
    field = GridForecastField.from_grid(era5_like_grid(rng))
    n = opts.points
    t0 = field.valid_time[0]
    random_pts = (
        t0 + (rng.uniform(0, 4 * 3600, n) * 1e9).astype("timedelta64[ns]"),
        rng.uniform(40.0, 50.0, n),
        rng.uniform(5.0, 15.0, n),
        rng.uniform(0.0, 40000.0, n),
    )
    # a drop from 24 km at 100 Hz, drifting east, repeated to n samples
    k = np.arange(n)
    s = (k % 14000) / 100.0
    traj_pts = (
        t0 + np.timedelta64(3600, "s") + (s * 1e9).astype("timedelta64[ns]"),
        45.0 + 1e-4 * s,
        10.0 + 2e-3 * s,
        24000.0 - 140.0 * s,
    )
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    cpu_r, wall_r = best_rate(field, random_pts, opts.repeat)
    cpu_t, wall_t = best_rate(field, traj_pts, opts.repeat)
    print(f"machine: {cpu_model()}, {os.cpu_count()} cores, load average {load:.1f}; numpy {np.__version__}")
    print("grid: 5 times x 37 levels x 41 x 41 (ERA5-like, 0.25 deg); single-threaded kernel")
    print(
        f"{n} random points:     {cpu_r / 1e6:6.2f} million points/s (CPU time), {wall_r / 1e6:6.2f} (wall)"
    )
    print(
        f"{n} trajectory points: {cpu_t / 1e6:6.2f} million points/s (CPU time), {wall_t / 1e6:6.2f} (wall)"
    )
    status = "meets" if min(cpu_r, cpu_t) >= 1e6 else "MISSES"
    print(f"target 1e6 points/s on one core (CPU time): {status}")


if __name__ == "__main__":
    main()
