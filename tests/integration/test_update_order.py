"""The force is linearised at the predicted state: INS noise alone must not bias the filter.

JSBSim's sgs126 sailplane glides at 28 m/s in calm air for five minutes, with perfect
sensors except the INS velocity's white noise (0.02 m/s, the filter's own ``sigma_v_meas``)
and an exact ADB: the filter's model is then exactly the truth's. Fused before the force,
that noise moved the state before the force model was linearised there, and the shared
noise in the force gain and innovation drove the drag state to -0.26 in five minutes and
alpha 0.75 deg off with a 0.3 deg sigma (docs/notes/2026-12-22-update-order.md). With the
force fused first (the textbook EKF's linearisation at the prior) the drag state must stay
inside its 2 sigma and alpha inside its bound.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest

from vairdata.estimation import FilterConfig

pytestmark = pytest.mark.slow

#: Every sensor error of the scenario schema set to zero but the INS white noise.
PERFECT_BUT_INS_NOISE = {
    "accelerometer": {"bias_sigma_m_s2": 0.0, "noise_sigma_m_s2": 0.0},
    "gyro": {"bias_sigma_deg_h": 0.0, "noise_sigma_deg_s": 0.0},
    "ahrs": {"bias_sigma_deg": 0.0, "noise_sigma_deg": 0.0},
    "ins": {"initial_velocity_sigma_m_s": 0.0, "noise_sigma_m_s": 0.02},
    "altimeter": {"bias_sigma_m": 0.0, "noise_sigma_m": 0.0},
    "controls": {"noise_sigma_deg": 0.0, "bias_sigma_deg": 0.0},
}


@pytest.fixture(scope="module")
def glide() -> Any:
    from vairdata.simulation import scenario as sc
    from vairdata.simulation.simulate import simulate

    scen = sc.scenario_from_dict({
        "name": "calm-glide", "seed": 1, "vehicle": {"name": "sgs126"},
        "launch": {"time_utc": "2021-06-15T06:00:00Z", "lat_deg": 46.0, "lon_deg": 8.0, "alt_m": 9000.0,
                   "mach": 0.095, "pitch_deg": 0.0, "alpha_deg": 5.0, "heading_deg": 90.0},
        "stop": {"max_time_s": 300.0, "min_alt_m": 30.0},
        "guidance": {"phases": [{"name": "glide", "alpha_deg": 5.0, "duration_s": 1e9,
                                 "bank_deg": [[0.0, 0.0], [20.0, 15.0]]}]},
        "weather": {"turbulence": {"severity": "none"},
                    "wind_error": {"sigma_east_m_s": 0.0, "sigma_north_m_s": 0.0},
                    "temperature_error": {"sigma_k": 0.0}},
        "sensors": PERFECT_BUT_INS_NOISE,
    }, "test_update_order")  # fmt: skip
    return simulate(scen, seed=1)


def test_ins_noise_alone_leaves_the_drag_state_and_alpha_unbiased(glide: Any) -> None:
    from vairdata.atmosphere.forecast_field import GridForecastField
    from vairdata.estimation import estimate, evaluate

    config = dataclasses.replace(FilterConfig(), turbulence_fit=False)
    assert config.linearise_at_prior  # the default
    est = estimate(glide.flight, GridForecastField.from_grid(glide.forecast_grid), "sgs126", "ekf", config)
    k_x, s_x = float(est["state_k_x"].values[-1]), float(est["state_k_x_std"].values[-1])
    assert abs(k_x) < 2.0 * s_x, (k_x, s_x)  # the truth's drag scale error is 0
    stats = evaluate(est, glide.truth, t_start=15.0)
    assert stats["alpha"]["within_2sigma"] >= 0.9, stats["alpha"]
    assert np.degrees(stats["alpha"]["rms"]) < 0.2, stats["alpha"]
    assert stats["tas"]["rms"] < 0.5, stats["tas"]
