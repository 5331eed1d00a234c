"""The fused vanes (issue 21, ``--air-data fuse``) on a simulated dtft1 flight in severe
turbulence with the Monte Carlo's default ADB errors: the vanes' second-order dynamics as
states predict their ringing, and with the side force learnt while the ADS is fused the
sideslip is better than with the ringing as white noise and the side force a consider state
(the model before), and not worse than the pure VAD's (on this flight the two are equal,
0.084 deg; over seeds 6-15 the study, docs/notes/2026-12-22-ads-fuse-2.md, has the fused
sideslip better)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from vairdata.aero import load_vehicle
from vairdata.atmosphere.forecast_field import GridForecastField
from vairdata.estimation import estimate
from vairdata.estimation.config import FilterConfig

DEG = math.pi / 180.0


@pytest.fixture(scope="module")
def runs() -> dict[str, Any]:
    from vairdata.montecarlo.dispersions import DEFAULT_DISPERSIONS, apply_dispersions, parse_dispersions
    from vairdata.simulation.scenario import load_scenario, scenario_from_dict
    from vairdata.simulation.simulate import simulate

    data, _ = apply_dispersions(load_scenario("dtft1").to_dict(), parse_dispersions(DEFAULT_DISPERSIONS),
                                np.random.SeedSequence([31, 21]))  # fmt: skip
    data["weather"]["turbulence"]["severity"] = "severe"
    sim = simulate(scenario_from_dict(data, "scenario:dtft1"), seed=31)
    fc, veh = GridForecastField.from_grid(sim.forecast_grid), load_vehicle("X15")
    out = {"truth": sim.truth, "vad": estimate(sim.flight, fc, veh, "ekf")}
    out["fused"] = estimate(sim.flight, fc, veh, "ekf", FilterConfig(ads_fuse=True, ads_vane_arm_m=8.0))
    white = FilterConfig(ads_fuse=True, ads_vane_arm_m=8.0, ads_vane_frequency_hz=0.0,
                         ads_vane_sigma=math.radians(0.3), ads_aero_error_mode="estimate,consider,estimate")
    out["white"] = estimate(sim.flight, fc, veh, "ekf", white)  # the model before the vane states
    return out


def _after(ds: Any, t0: float = 15.0) -> np.ndarray:
    t = np.asarray(ds["time"].values, dtype=float)
    return t - t[0] >= t0


def test_vane_states_predict_the_ringing(runs: dict[str, Any]) -> None:
    """The vane innovations: near the vane's own noise (0.1 deg) with the dynamics as states,
    and at least 1.5 times larger when the ringing is left to white noise."""
    for col in ("alpha_meas", "beta_meas"):
        rms = {}
        for key in ("fused", "white"):
            y = np.asarray(runs[key][f"innovation_{col}"].values, dtype=float)[_after(runs[key])]
            rms[key] = float(np.sqrt(np.nanmean(y**2))) / DEG
        assert rms["fused"] < 0.2, (col, rms)
        assert rms["white"] > 1.5 * rms["fused"], (col, rms)


def test_fused_sideslip_beats_the_white_noise_vanes(runs: dict[str, Any]) -> None:
    truth, m = runs["truth"], _after(runs["fused"])
    err = {k: float(np.sqrt(np.mean(((runs[k]["beta"].values - truth["beta"].values)[m]) ** 2))) / DEG
           for k in ("fused", "white", "vad")}  # fmt: skip
    assert err["fused"] < 0.95 * err["white"] and err["fused"] < 1.02 * err["vad"], err
    fused = runs["fused"]
    e = (fused["beta"].values - truth["beta"].values)[m]
    inside = np.mean(np.abs(e) <= 2 * fused["beta_std"].values[m])
    assert inside >= 0.85
    assert not any(k.startswith("ads_fault_time_") for k in fused.attrs)  # no false alarm
