"""The along-track drift of the EKF and where its force Jacobian is taken (issue 6).

Every case below is a JSBSim flight where the textbook filter's true airspeed drifts low
along the weakly observable direction in which lift, drag and dynamic pressure scale
together (docs/notes/2026-12-13-force-jacobian-drift.md). The script runs the EKF with the
force Jacobian at the mean flow (the Dryden gust states zeroed) and with the default (the
mean flow and the Jacobian's force-proportional terms low-passed, ``jacobian_lowpass_s =
0.2``), and prints alpha, Mach and the TAS bias after the first 15 s. The textbook filter
(Jacobian at the estimate) left the package on 22 Dec 2026; its figures are in that note,
and tests/integration/test_force_jacobian_drift.py reproduces its drift with the numpy
oracle (tests/oracle).

    .venv/bin/python benchmarks/jacobian_drift.py [--cases f16-clean x15-perfect ...]

Cases: ``f16-clean`` (F-16 on f16-glide, no sensor, control, forecast or aerodynamic
error, constant 1.5 m/s turbulence the filter is told exactly); ``x15-perfect`` (the X15
on the f16-glide phases, no turbulence, only the control deflections' 0.05 deg and the
altimeter's 1 m of noise); ``f16``, ``global5000``, ``f4n-aero`` (lift 0.93, drag 1.08,
side 0.92), ``x15-dive``: those aircraft on f16-glide with the default errors; ``dtft1``:
the built-in mission. All seed 2.
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

import numpy as np

from vairdata.simulation.scenario import NO_SENSOR_OR_FORECAST_ERRORS

#: name: (scenario, overrides, filter settings)
CASES: dict[str, tuple[str, dict[str, Any], dict[str, Any]]] = {
    "f16-clean": (
        "f16-glide",
        {**NO_SENSOR_OR_FORECAST_ERRORS, "sensors.controls.noise_sigma_deg": 0.0,
         "sensors.altimeter.noise_sigma_m": 0.0, "weather.turbulence.sigma_m_s": 1.5},
        {"turbulence_sigma": 1.5, "turbulence_fit": False},
    ),
    "x15-perfect": (
        "f16-glide",
        {**NO_SENSOR_OR_FORECAST_ERRORS, "vehicle.name": "X15", "weather.turbulence.severity": "none"},
        {},
    ),
    "f16": ("f16-glide", {}, {}),
    "global5000": ("f16-glide", {"vehicle.name": "global5000"}, {}),
    "f4n-aero": (
        "f16-glide",
        {"vehicle.name": "F4N", "vehicle.aero_scale.lift": 0.93, "vehicle.aero_scale.drag": 1.08,
         "vehicle.aero_scale.side": 0.92},
        {},
    ),
    "x15-dive": ("f16-glide", {"vehicle.name": "X15"}, {}),
    "dtft1": ("dtft1", {}, {}),
}  # fmt: skip

#: label: filter settings compared
MODES: dict[str, dict[str, Any]] = {
    "mean-flow only": {"jacobian_lowpass_s": 0.0},
    "default (mean-flow, low-pass 0.2 s)": {},
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    parser.add_argument("--seed", type=int, default=2)
    args = parser.parse_args(argv)

    from vairdata.aero import load_vehicle
    from vairdata.atmosphere.forecast_field import GridForecastField
    from vairdata.estimation import FilterConfig, estimate, evaluate
    from vairdata.simulation.scenario import load_scenario
    from vairdata.simulation.simulate import simulate

    print(f"seed {args.seed}; EKF after 15 s; alpha RMS deg / Mach RMS / TAS bias m/s / Mach inside 2 sigma")
    print("| case | " + " | ".join(MODES) + " |")
    print("|---|" + "---|" * len(MODES))
    for name in args.cases:
        scenario, overrides, settings = CASES[name]
        t0 = time.perf_counter()
        res = simulate(load_scenario(scenario).with_overrides(overrides), seed=args.seed)
        forecast = GridForecastField.from_grid(res.forecast_grid)
        vehicle = load_vehicle(str(res.flight.attrs["vehicle"]))
        cells = []
        for mode in MODES.values():
            config = FilterConfig.from_mapping({**settings, **mode})
            r = evaluate(estimate(res.flight, forecast, vehicle, "ekf", config), res.truth, t_start=15.0)
            cells.append(
                f"{np.degrees(r['alpha']['rms']):.3f} / {r['mach']['rms']:.4f} / {r['tas']['bias']:+.2f} / "
                f"{100 * r['mach']['within_2sigma']:.0f}%"
            )
        print(f"| {name} | " + " | ".join(cells) + " |", flush=True)
        print(f"  ({time.perf_counter() - t0:.1f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
