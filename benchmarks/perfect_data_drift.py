"""Estimator drift with perfect data: a reproduction case for the along-track TAS bias.

The X15 (ADB exact) flies the ``f16-glide`` phases, which for the X15 means a 20 deg
subsonic dive from 11 to 4.7 km at Mach 0.86-0.6, with every sensor error, the forecast
wind and temperature errors and the turbulence set to zero (the control deflections and
the altimeter keep their noise). A consistent filter started at the truth should stay
there. It does not: the along-track forecast-error state drifts and the EKF's TAS ends
several m/s low (docs/estimation.md, "Other aircraft"). The script prints the EKF's
figures for a few filter settings, so that a fix can be measured.

Found (23:20 UTC, 12 Dec): the drift is driven by the noise of the logged control
deflections (0.05 deg): with it set to zero the default filter's TAS bias is -0.05 m/s
(instead of -5.4). Our reading: the same noise sits in the predicted force and in the Jacobian the
gain is built from (both are evaluated with the sample's deflections), so the gain and
the innovation are correlated and ``E[K nu]`` is not zero; along the weakly observable
lift/drag/dynamic-pressure direction that small push accumulates. Jacobians from the
previous sample's deflections: bias +1.2 m/s; the deflections smoothed before the filter
(Savitzky-Golay, 21 samples): -0.10 m/s (but 0.203 instead of 0.182 deg of alpha on
dtft1 seed 2, where the elevator moves fast). Not fixed in the filter yet.


    .venv/bin/python benchmarks/perfect_data_drift.py [--seed 2] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from vairdata.simulation.scenario import NO_SENSOR_OR_FORECAST_ERRORS

#: Scenario overrides: no sensor biases or noise (but control and altimeter noise), no
#: forecast error, no turbulence; the X15 on the f16-glide phases.
PERFECT: dict[str, Any] = {
    **NO_SENSOR_OR_FORECAST_ERRORS,
    "vehicle.name": "X15",
    "weather.turbulence.severity": "none",
}

#: Filter settings compared (FilterConfig keys).
SETTINGS: dict[str, dict[str, Any]] = {
    "default": {},
    "no aero-error states": {"aero_error": False},
    "no Dryden states": {"turbulence_severity": "none", "turbulence_fit": False},
    "neither": {"aero_error": False, "turbulence_severity": "none", "turbulence_fit": False},
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seed", type=int, default=2)
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--filter", type=json.loads, default=None, help="extra FilterConfig settings, JSON")
    args = parser.parse_args(argv)
    settings = dict(SETTINGS)
    if args.filter:
        settings = {"given": args.filter}

    from vairdata.aero import load_vehicle
    from vairdata.atmosphere.forecast_field import GridForecastField
    from vairdata.estimation import FilterConfig, estimate, evaluate
    from vairdata.simulation.scenario import load_scenario
    from vairdata.simulation.simulate import simulate

    res = simulate(load_scenario("f16-glide").with_overrides(PERFECT), seed=args.seed)
    forecast = GridForecastField.from_grid(res.forecast_grid)
    vehicle = load_vehicle("X15")
    out: dict[str, Any] = {}
    print(f"X15 on f16-glide, perfect data, seed {args.seed}; EKF after 15 s")
    print("| filter | alpha RMS deg | Mach RMS / bias | TAS RMS / bias m/s | in 2 sigma a/M/TAS |")
    print("|---|---|---|---|---|")
    for name, overrides in settings.items():
        t0 = time.perf_counter()
        est = estimate(res.flight, forecast, vehicle, "ekf", FilterConfig.from_mapping(overrides))
        r = evaluate(est, res.truth, t_start=15.0)
        out[name] = r
        print(
            f"| {name} | {np.degrees(r['alpha']['rms']):.3f} "
            f"| {r['mach']['rms']:.4f} / {r['mach']['bias']:+.4f} "
            f"| {r['tas']['rms']:.2f} / {r['tas']['bias']:+.2f} | "
            + "/".join(f"{100 * r[q]['within_2sigma']:.0f}%" for q in ("alpha", "mach", "tas"))
            + " |"
        )
        print(f"  ({time.perf_counter() - t0:.1f} s)", file=sys.stderr)
    if args.json:
        args.json.write_text(json.dumps(out, indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
