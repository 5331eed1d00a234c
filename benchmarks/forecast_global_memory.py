"""Peak memory of ``vairdata estimate`` with a global forecast file.

Run: ``.venv/bin/python benchmarks/forecast_global_memory.py [--work DIR] [--bits 16]``

Writes, through ecCodes (sample ``regular_ll_pl_grib2``, one message at a time), a
global 0.25 deg GRIB2 with the 37 ERA5 pressure levels and 3 valid times (6-hourly,
bracketing the flight): u, v, t, z, 444 messages of 1 038 240 points. Temperature is
the US 1976 column plus smooth horizontal variations, z is integrated hydrostatically
level by level, the wind is a jet. Then it simulates the demo flight (dtft1, seed 1)
and runs ``vairdata estimate`` on it with that file in a child process, and reports
the child's peak resident memory (``getrusage(RUSAGE_CHILDREN).ru_maxrss``: the
largest process among estimate and the GRIB check it starts) and its wall time.

Held in memory whole, the file's fields would take 3 x 37 x 721 x 1440 x 4 x 8 B =
3.7 GB; ``estimate`` reads only the flight's region and time window (plus 0.5 deg).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from vairdata.atmosphere.standard import standard_atmosphere
from vairdata.constants import R_AIR
from vairdata.io.forecast import ERA5_LEVELS_HPA


def write_global_grib(path: Path, times: list[np.datetime64], bits: int) -> None:
    import eccodes

    lat = np.linspace(90.0, -90.0, 721)
    lon = np.arange(1440) * 0.25
    y, x = np.meshgrid(np.deg2rad(lat), np.deg2rad(lon), indexing="ij")
    levels = np.array(ERA5_LEVELS_HPA, dtype=float)  # 1000 .. 1 hPa, bottom first
    alt = np.linspace(-1000.0, 60000.0, 3000)
    p_std = standard_atmosphere(alt).pressure
    h_lev = np.interp(np.log(levels * 100.0), np.log(p_std[::-1]), alt[::-1])
    t_lev = standard_atmosphere(h_lev).temperature
    template = eccodes.codes_grib_new_from_samples("regular_ll_pl_grib2")
    keys = {
        "Ni": 1440, "Nj": 721,
        "latitudeOfFirstGridPointInDegrees": 90.0, "latitudeOfLastGridPointInDegrees": -90.0,
        "longitudeOfFirstGridPointInDegrees": 0.0, "longitudeOfLastGridPointInDegrees": 359.75,
        "iDirectionIncrementInDegrees": 0.25, "jDirectionIncrementInDegrees": 0.25,
        "bitsPerValue": bits,
    }  # fmt: skip
    for k, v in keys.items():
        eccodes.codes_set(template, k, v)
    ref = times[0]
    with open(path, "wb") as out:
        for it, vt in enumerate(times):
            step = int((vt - ref) / np.timedelta64(1, "h"))
            day = str(ref)[:10].replace("-", "")
            hhmm = int(str(ref)[11:13]) * 100
            z_prev = t_prev = None
            for k, level in enumerate(levels):
                t = t_lev[k] + 10.0 * np.cos(y) - 5.0 + 2.0 * np.sin(x + 0.1 * it)
                if z_prev is None:
                    z = np.full_like(t, 9.80665 * h_lev[0])
                else:
                    t_mean = 0.5 * (t + t_prev)
                    z = z_prev + R_AIR * t_mean * np.log(levels[k - 1] / level)
                jet = 30.0 * np.exp(-(((h_lev[k] - 11000.0) / 4000.0) ** 2))
                u = (5.0 + jet) * np.cos(y) + 3.0 * np.sin(2 * x)
                v = 4.0 * np.sin(x) * np.cos(y) + 0.5 * it
                for pid, values in ((131, u), (132, v), (130, t), (129, z)):
                    h = eccodes.codes_clone(template)
                    try:
                        eccodes.codes_set(h, "paramId", pid)
                        eccodes.codes_set(h, "level", int(level))
                        eccodes.codes_set(h, "dataDate", int(day))
                        eccodes.codes_set(h, "dataTime", hhmm)
                        eccodes.codes_set(h, "step", step)
                        eccodes.codes_set_values(h, np.ascontiguousarray(values).ravel())
                        out.write(eccodes.codes_get_message(h))
                    finally:
                        eccodes.codes_release(h)
                z_prev, t_prev = z, t
    eccodes.codes_release(template)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", type=Path, default=None, help="Folder for the files (default: a temp dir).")
    parser.add_argument("--bits", type=int, default=16, help="GRIB bits per value (ECMWF's usual 16).")
    args = parser.parse_args()
    work = args.work or Path(tempfile.mkdtemp(prefix="vairdata-global-"))
    work.mkdir(parents=True, exist_ok=True)
    exe = str(Path(sys.executable).with_name("vairdata"))
    run = work / "run"
    if not (run / "flight.nc").exists():
        subprocess.run([exe, "simulate", "--scenario", "dtft1", "--seed", "1", "--out", str(run), "--force"],
                       check=True, capture_output=True)
    grib = work / "global_0p25_37lev_3t.grib2"
    times = [np.datetime64("2007-02-24T06:00", "ns") + np.timedelta64(6 * i, "h") for i in range(3)]
    if not grib.exists():
        t0 = time.perf_counter()
        write_global_grib(grib, times, args.bits)
        print(f"wrote {grib} ({grib.stat().st_size / 1e6:.0f} MB) in {time.perf_counter() - t0:.0f} s")
    out = work / "ekf.nc"
    t0 = time.perf_counter()
    # a wrapper process runs estimate, so that its RUSAGE_CHILDREN holds estimate alone
    wrapper = (
        "import resource, subprocess, sys\n"
        "c = subprocess.run(sys.argv[1:], capture_output=True, text=True)\n"
        "print(c.returncode, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)\n"
        "print((c.stdout.strip() or c.stderr.strip())[-500:])\n"
    )
    child = subprocess.run(
        [sys.executable, "-c", wrapper, exe, "estimate", str(run / "flight.nc"), "--forecast", str(grib),
         "--vehicle", "X15", "--out", str(out), "--force"],
        capture_output=True, text=True, check=True,
    )
    wall = time.perf_counter() - t0
    first, _, rest = child.stdout.partition("\n")
    status, maxrss = (int(x) for x in first.split())
    peak_mb = maxrss / 1024.0
    print(rest.strip())
    print("estimate of the demo flight (dtft1 seed 1) with a global 0.25 deg, 37-level, 3-time GRIB2:")
    print(f"  exit status {status}, wall {wall:.0f} s, peak resident memory {peak_mb:.0f} MB")
    print(f"  (cpu count {os.cpu_count()}, load average {os.getloadavg()[0]:.1f})")


if __name__ == "__main__":
    main()
