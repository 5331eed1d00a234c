"""Fault detection of the fused ADS (issue 21, ``--air-data fuse``) on a simulated dtft1 flight
in severe turbulence, the Monte Carlo's default ADB errors: a pitot blocked with its drain
closed (the filter follows it through its turbulence states, so its innovations stay small;
the pitot's flatness test finds it) and a 0.2 deg/s bias ramp on the alpha vane (taken up by
the vane's bias estimate; the bias-state test finds it), each within issue 21's target and
named first; the healthy flight raises no alarm. The reference time of a blocked pitot is
the study's (benchmarks/ads_monitor_study.py): the true Mach 0.02 away from the Mach the
frozen total pressure and the true static pressure imply."""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
import pytest

from vairdata.aero import load_vehicle
from vairdata.atmosphere.forecast_field import GridForecastField
from vairdata.estimation import estimate
from vairdata.estimation.airdata import total_pressure
from vairdata.estimation.config import FilterConfig
from vairdata.simulation.ads_faults import inject_ads_faults
from vairdata.simulation.sensors import mach_from_impact_ratio

COLUMNS = ("alpha_meas", "beta_meas", "pt_meas", "ps_meas")
START_S = 40.0


@pytest.fixture(scope="module")
def flight() -> Any:
    from vairdata.montecarlo.dispersions import DEFAULT_DISPERSIONS, apply_dispersions, parse_dispersions
    from vairdata.simulation.scenario import load_scenario, scenario_from_dict
    from vairdata.simulation.simulate import simulate

    data, _ = apply_dispersions(load_scenario("dtft1").to_dict(), parse_dispersions(DEFAULT_DISPERSIONS),
                                np.random.SeedSequence([31, 21]))  # fmt: skip
    data["weather"]["turbulence"]["severity"] = "severe"
    scenario = scenario_from_dict(data, "scenario:dtft1")
    return simulate(scenario, seed=31), scenario


def _fused(sim: Any, flight: Any) -> Any:
    fc, veh = GridForecastField.from_grid(sim.forecast_grid), load_vehicle("X15")
    return estimate(flight, fc, veh, "ekf", FilterConfig(ads_fuse=True, ads_vane_arm_m=8.0))


def _faulted(sim: Any, scenario: Any, kind: str) -> tuple[Any, int]:
    faults = copy.deepcopy(scenario["faults"])
    faults[kind]["start_s"] = START_S
    if kind == "vane_bias_ramp":
        faults[kind]["vane"] = "alpha"
    f = sim.flight
    meas = {c: np.asarray(f[c].values, dtype=float).copy() for c in COLUMNS}
    t = np.asarray(f["time"].values, dtype=float)
    truth = {"t": t - t[0], "pressure": np.asarray(sim.truth["pressure"].values, dtype=float)}
    inj = inject_ads_faults(meas, truth, faults, scenario["sensors"], np.random.default_rng(7))
    out = f.copy()
    for c in COLUMNS:
        out[c] = ("time", meas[c], dict(f[c].attrs))
    return out, int(np.flatnonzero(inj.mask)[0])


def _alarms(est: Any) -> dict[str, float]:
    key = "ads_fault_time_"
    return {k[len(key) :]: float(v) for k, v in est.attrs.items() if k.startswith(key)}


def test_healthy_flight_raises_no_alarm(flight: Any) -> None:
    sim, _ = flight
    assert _alarms(_fused(sim, sim.flight)) == {}


def test_pitot_blocked_drain_closed_is_found_within_2_s(flight: Any) -> None:
    sim, scenario = flight
    faulted, k0 = _faulted(sim, scenario, "pitot_blocked_drain_closed")
    t = np.asarray(sim.truth["time"].values, dtype=float)
    p = np.asarray(sim.truth["pressure"].values, dtype=float)
    m = np.asarray(sim.truth["mach"].values, dtype=float)
    pt0 = float(total_pressure(p[k0], m[k0]))
    implied = np.asarray(mach_from_impact_ratio(np.maximum(pt0 / p[k0:] - 1.0, 0.0)))
    hit = np.flatnonzero(np.abs(m[k0:] - implied) >= 0.02)
    assert hit.size, "the true Mach never leaves the frozen reading's by 0.02"
    reference = float(t[k0 + hit[0]] - t[0])
    alarms = _alarms(_fused(sim, faulted))
    assert "pt_meas" in alarms and min(alarms, key=lambda c: alarms[c]) == "pt_meas", alarms
    assert START_S <= alarms["pt_meas"] <= reference + 2.0, (alarms, reference)


def test_vane_bias_ramp_is_found_within_3_s(flight: Any) -> None:
    sim, scenario = flight
    faulted, _ = _faulted(sim, scenario, "vane_bias_ramp")
    alarms = _alarms(_fused(sim, faulted))
    assert "alpha_meas" in alarms and min(alarms, key=lambda c: alarms[c]) == "alpha_meas", alarms
    assert START_S <= alarms["alpha_meas"] <= START_S + 3.0, alarms
