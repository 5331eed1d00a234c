"""The estimators against JSBSim's truth on a simulated DTFT1 mission (exact and wrong ADB).

Thresholds are looser than issue 6's benchmark targets (``benchmarks/accuracy.py`` measures
those over several seeds and both missions, docs/estimation.md): this test guards the
physics on one flight per case in the default run.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from vairdata.aero import load_vehicle
from vairdata.estimation import FilterConfig, estimate, evaluate
from vairdata.io.forecast import open_forecast
from vairdata.simulation.scenario import load_scenario
from vairdata.simulation.simulate import simulate

CASES = {
    "exact": {},
    "aero-error": {
        "vehicle.aero_scale.lift": 0.93,
        "vehicle.aero_scale.drag": 1.08,
        "vehicle.aero_scale.side": 0.92,
    },
}


@pytest.fixture(scope="module", params=sorted(CASES))
def results(request: pytest.FixtureRequest) -> dict[str, Any]:
    scenario = load_scenario("dtft1").with_overrides(CASES[request.param])
    sim = simulate(scenario, seed=2)
    forecast = open_forecast(sim.forecast_grid)
    vehicle = load_vehicle("X15")
    out: dict[str, Any] = {"case": request.param}
    for method in ("basic", "ekf", "smoother"):
        est = estimate(sim.flight, forecast, vehicle, method, FilterConfig())
        out[method] = evaluate(est, sim.truth, t_start=15.0)
        if method == "ekf":
            out["k_x"] = float(est["state_k_x"].values[-1])
    return out


def test_ekf_accuracy_against_jsbsim_truth(results: dict[str, Any]) -> None:
    ekf, basic = results["ekf"], results["basic"]
    assert np.degrees(ekf["alpha"]["rms"]) < 0.3, ekf["alpha"]
    assert np.degrees(ekf["beta"]["rms"]) < 0.15, ekf["beta"]
    assert ekf["mach"]["rms"] < 0.007, ekf["mach"]
    assert ekf["tas"]["rms"] < 2.5, ekf["tas"]
    assert ekf["beta"]["rms"] < 0.5 * basic["beta"]["rms"], (ekf["beta"], basic["beta"])
    # With a 7 % lift error (a consider state) alpha is 0.28 deg against the basic VAD's
    # 0.51 on this flight: better, not always half (the benchmark's mean is, docs/estimation.md).
    factor = 0.5 if results["case"] == "exact" else 0.75
    assert ekf["alpha"]["rms"] < factor * basic["alpha"]["rms"], (ekf["alpha"], basic["alpha"])


def test_bounds_are_honest_against_jsbsim_truth(results: dict[str, Any]) -> None:
    for method in ("ekf", "smoother"):
        for q in ("alpha", "beta", "mach"):
            r = results[method][q]
            assert r["within_2sigma"] >= 0.85, (method, q, r)
            assert r["rms"] >= 0.3 * r["sigma_rms"], (method, q, r)  # not grossly inflated


def test_drag_error_is_estimated(results: dict[str, Any]) -> None:
    # Drag 1.08 of the ADB's: k_x (scale form) near +0.08; exact ADB: near 0.
    expected = 0.08 if results["case"] == "aero-error" else 0.0
    assert abs(results["k_x"] - expected) < 0.03, results["k_x"]
