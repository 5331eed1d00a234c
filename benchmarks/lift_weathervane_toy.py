"""The learnt lift on the toy drop of the unit tests: the attitude weathervaning or not.

Issue 20 study (docs/notes/2026-12-22-learnt-lift-honesty.md). The toy drop
(``tests/synthetic.py``) is the filter's own model: the ADB, the forecast-error and Dryden
models and the sensor noise are the filter's. The only thing the filter does not model is
how the attitude (an input it takes as exact and independent of its states) follows the
air. ``attitude_air`` chooses it: ``true`` (the vehicle holds its angles against the true
air, so the attitude weathervanes into the forecast wind error: the default of the unit
tests), ``forecast`` (the attitude does not depend on the wind error), ``gusty`` (it
weathervanes into the gusts too). Prints, per case and seed, the share of alpha samples
inside 2 sigma after 8 s and the lift state's end error +- its sigma, for the lift
estimated (``estimate,consider,estimate``).

    python benchmarks/lift_weathervane_toy.py
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from synthetic import SyntheticForecast, ToyAero, simulate_drop, toy_vehicle
from vairdata.estimation import FilterConfig, estimate, evaluate

L, D = "estimate,consider,estimate", "consider,consider,estimate"
CASES = (
    # name, truth scales, turbulence m/s, attitude_air, aero_error_mode
    ("exact ADB, no gusts, weathervane", (1.0, 1.0, 1.0), 0.0, "true", L),
    ("exact ADB, no gusts, no weathervane", (1.0, 1.0, 1.0), 0.0, "forecast", L),
    ("ADB errors, no gusts, weathervane", (1.08, 0.92, 0.93), 0.0, "true", L),
    ("ADB errors, no gusts, no weathervane", (1.08, 0.92, 0.93), 0.0, "forecast", L),
    ("exact ADB, no gusts, weathervane, drag consider", (1.0, 1.0, 1.0), 0.0, "true", D),
    ("exact ADB, no gusts, no weathervane, drag consider", (1.0, 1.0, 1.0), 0.0, "forecast",
     D),
    ("exact ADB, 1 m/s gusts, attitude ignores them", (1.0, 1.0, 1.0), 1.0, "forecast", L),
    ("exact ADB, 1 m/s gusts, attitude follows them", (1.0, 1.0, 1.0), 1.0, "gusty", L),
)  # fmt: skip


def main() -> None:
    toy = toy_vehicle()
    for name, scales, turb, air, mode in CASES:
        cells = []
        for seed in (8, 9, 10, 11):
            flight, truth = simulate_drop(
                ToyAero(scales=scales), np.random.default_rng(seed), duration=25.0, turb_sigma=turb,
                attitude_air=air,
            )  # fmt: skip
            cfg = FilterConfig(
                coriolis=False, turbulence_sigma=max(turb, 0.05), sigma_v_meas=0.05, sigma_f_meas=0.03,
                aero_error_mode=mode,
            )  # fmt: skip
            est = estimate(flight, SyntheticForecast(), toy, "ekf", cfg)
            r = evaluate(est, truth, 8.0)
            kz = float(est["state_k_z"].values[-1]) - (scales[2] - 1.0)
            cells.append(
                f"{100 * r['alpha']['within_2sigma']:3.0f}% {kz:+.3f}+-{est['state_k_z_std'].values[-1]:.3f}"
            )
        print(f"{name:>52}: " + " | ".join(cells), flush=True)


if __name__ == "__main__":
    main()
