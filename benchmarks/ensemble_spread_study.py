"""What the ensemble spread gains as the filter's wind-error RMS (``--member spread``).

Run: ``.venv/bin/python benchmarks/ensemble_spread_study.py [--sigma 6] [--seeds 1,2,3]``

An ensemble GRIB2 (control + 10 members) around the dtft1 launch is written through
ecCodes: every member is the fixture forecast plus an independent Gauss-Markov wind
error profile in altitude (RMS ``--sigma`` m/s, 3 km scale) and a small temperature
error. The truth of each run is simulated from the members' mean with the same wind
error model (``weather.wind_error`` = the ensemble's): the mean's error is then what
the spread says. Each run is estimated (EKF) twice: with the mean alone (the filter's
default wind-error RMS, 2.5 m/s) and with ``--member spread`` (the spread along the
flight). Reported: RMS error and the share of samples within 2 sigma for alpha, beta,
TAS (``vairdata evaluate``).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parents[1] / "tests"))
import forecast_fixtures as fx
from vairdata.atmosphere.forecast_error import GaussMarkovWindError
from vairdata.atmosphere.forecast_field import geopotential_to_height, hydrostatic_geopotential
from vairdata.io.forecast import write_grib


def write_ensemble(folder: Path, sigma: float, n: int, seed: int) -> tuple[Path, Path]:
    import eccodes

    rng = np.random.default_rng(seed)
    g = fx.base_grid()
    h = geopotential_to_height(g["z"].values, 40.0)  # (time, level, lat, lon)
    gm = GaussMarkovWindError(sigma, sigma, 3000.0, 3000.0)
    members = []
    for _ in range(n):
        m = g.copy(deep=True)
        alt = np.linspace(-1000.0, 40000.0, 4101)
        e, nn = gm.sample_profile(alt, rng)
        m["u"] = m["u"] + np.interp(h, alt, e)
        m["v"] = m["v"] + np.interp(h, alt, nn)
        m["t"] = m["t"] + rng.normal(0.0, 0.3, m["t"].shape)
        m["z"] = (m["t"].dims, hydrostatic_geopotential(m["t"].values, m["pressure_level"].values))
        members.append(m)
    mean = g.copy(deep=True)
    for name in ("u", "v", "t", "z"):
        mean[name] = sum(m[name] for m in members) / n
    mean_path = folder / "mean.grib2"
    write_grib(mean, mean_path, bits_per_value=32, force=True)
    out = []
    tmp = folder / "member.tmp"
    for number, m in enumerate(members):
        write_grib(m, tmp, bits_per_value=32, force=True)
        with open(tmp, "rb") as f:
            while (hd := eccodes.codes_grib_new_from_file(f)) is not None:
                eccodes.codes_set(hd, "productDefinitionTemplateNumber", 1)
                eccodes.codes_set(hd, "typeOfProcessedData", 3 if number == 0 else 4)
                eccodes.codes_set(hd, "typeOfEnsembleForecast", 1 if number == 0 else 3)
                eccodes.codes_set(hd, "perturbationNumber", number)
                eccodes.codes_set(hd, "numberOfForecastsInEnsemble", n)
                out.append(eccodes.codes_get_message(hd))
                eccodes.codes_release(hd)
    tmp.unlink()
    ens_path = folder / "ens.grib2"
    ens_path.write_bytes(b"".join(out))
    return mean_path, ens_path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sigma", type=float, default=6.0)
    parser.add_argument("--members", type=int, default=11)
    parser.add_argument("--seeds", default="1,2,3")
    args = parser.parse_args()
    exe = str(Path(sys.executable).with_name("vairdata"))
    work = Path(tempfile.mkdtemp(prefix="vairdata-spread-"))
    mean, ens = write_ensemble(work, args.sigma, args.members, 7)
    scenario = work / "mission.toml"
    sig = args.sigma * np.sqrt(1.0 + 1.0 / args.members)  # the mean's error against a new draw
    from vairdata.simulation.scenario import load_scenario

    scenario.write_text(load_scenario("dtft1").with_overrides({
        "weather.forecast_file": str(mean),
        "weather.wind_error.sigma_east_m_s": float(sig), "weather.wind_error.sigma_north_m_s": float(sig),
        "weather.wind_error.scale_east_m": 3000.0, "weather.wind_error.scale_north_m": 3000.0,
    }).to_toml())
    rows = []
    for seed in (int(s) for s in args.seeds.split(",")):
        run = work / f"run{seed}"
        subprocess.run([exe, "simulate", "--scenario", str(scenario), "--seed", str(seed), "--out", str(run)],
                       check=True, capture_output=True)
        for label, extra in (("mean, default RMS", ["--forecast", str(mean)]),
                             ("--member spread", ["--forecast", str(ens), "--member", "spread"])):
            out = run / ("ekf_spread.nc" if "spread" in label else "ekf_mean.nc")
            subprocess.run([exe, "estimate", str(run / "flight.nc"), *extra, "--vehicle", "X15", "--out",
                            str(out), "--force"], check=True, capture_output=True)
            ev = subprocess.run([exe, "evaluate", str(out), "--truth", str(run / "truth.nc"), "--json"],
                                check=True, capture_output=True, text=True)
            rows.append((seed, label, json.loads(ev.stdout)))
    print(f"ensemble of {args.members}, wind-error RMS {args.sigma:g} m/s (3 km), truth error RMS {sig:.2f}")
    print(f"{'seed':>4} {'forecast':<20}{'alpha deg':>10}{'in 2s':>7}{'beta deg':>10}{'in 2s':>7}"
          f"{'TAS m/s':>9}{'in 2s':>7}")
    for seed, label, ev in rows:
        def cell(name: str, scale: float, ev: dict = ev) -> str:
            d = ev[name]
            return f"{d['rms'] * scale:>10.4f}{100 * d['within_2sigma']:>6.0f}%"

        deg = 180 / np.pi
        print(f"{seed:>4} {label:<20}{cell('alpha', deg)}{cell('beta', deg)}{cell('tas', 1.0)}")


if __name__ == "__main__":
    main()
