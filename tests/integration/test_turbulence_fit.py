"""The Dryden intensity fitted to a log (``FilterConfig.turbulence_fit``) against JSBSim's own gusts.

JSBSim flies dtft1 through its Milspec turbulence (``atmosphere/turb-type`` 3) of a
severity the filter is not told; the truth file holds JSBSim's gust components. The fit
must find the ratio of the truth's gust power to the filter's moderate curve (an
independent reference: JSBSim's turbulence, not the filter's) and give honest alpha bounds.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from vairdata.atmosphere.turbulence import dryden_sigma
from vairdata.estimation import FilterConfig, estimate, evaluate


@pytest.fixture(scope="module")
def vehicle() -> Any:
    from vairdata.aero import load_vehicle

    return load_vehicle("X15")


def _run(severity: str) -> Any:
    from vairdata.atmosphere.forecast_field import GridForecastField
    from vairdata.simulation.scenario import load_scenario
    from vairdata.simulation.simulate import simulate

    scenario = load_scenario("dtft1").with_overrides({"weather.turbulence.severity": severity})
    res = simulate(scenario, seed=1)
    return res, GridForecastField.from_grid(res.forecast_grid)


@pytest.mark.parametrize("severity", ["light", "severe"])
def test_fitted_intensity_follows_jsbsim_turbulence(vehicle: Any, severity: str) -> None:
    res, forecast = _run(severity)
    truth = res.truth
    est = estimate(res.flight, forecast, vehicle, "ekf", FilterConfig())
    scale = float(est.attrs["turbulence_scale_fitted"])
    # The truth's gust power relative to the filter's (moderate) curve, where it is defined.
    curve = np.asarray(dryden_sigma(truth["alt"].values, "moderate"), dtype=float)
    m = curve > 0.2
    gusts = np.stack([truth[f"turbulence_{c}"].values for c in "uvw"], axis=1)
    true_scale = float(np.sqrt(np.mean(gusts[m] ** 2 / curve[m, None] ** 2)))
    assert abs(np.log(scale / true_scale)) < np.log(2.5), (scale, true_scale)
    if severity == "light":  # outside the kept band: the moderate curve scaled
        assert est.attrs["turbulence_class"] == "moderate"
        assert float(est.attrs["turbulence_scale"]) == scale
    else:  # the severe class's shape, gusts above 65 kft too, at about its own level
        assert est.attrs["turbulence_class"] == "severe"
        heavier = float(est.attrs["turbulence_scale_heavier_fitted"])
        severe = np.asarray(dryden_sigma(truth["alt"].values, "severe"), dtype=float)
        ms = severe > 0.2
        true_severe = float(np.sqrt(np.mean(gusts[ms] ** 2 / severe[ms, None] ** 2)))
        assert abs(np.log(heavier / true_severe)) < np.log(2.5), (heavier, true_severe)
    # and the bounds follow: alpha inside 2 sigma, and not inflated
    fixed = estimate(res.flight, forecast, vehicle, "ekf", FilterConfig(turbulence_fit=False))
    r_fit, r_fixed = evaluate(est, truth, 15.0), evaluate(fixed, truth, 15.0)
    assert r_fit["alpha"]["within_2sigma"] >= 0.85
    ratio = r_fit["alpha"]["rms"] / r_fit["alpha"]["sigma_rms"]
    ratio_fixed = r_fixed["alpha"]["rms"] / r_fixed["alpha"]["sigma_rms"]
    if severity == "light":
        assert ratio > 1.5 * ratio_fixed  # the moderate curve's bounds were too wide
    else:
        assert r_fit["alpha"]["within_2sigma"] > r_fixed["alpha"]["within_2sigma"] + 0.3
    assert "turbulence_scale" not in fixed.attrs


def test_the_configured_class_is_kept_near_it(vehicle: Any) -> None:
    """Moderate turbulence (the filter's class): the fit stays within its band, nothing changes."""
    res, forecast = _run("moderate")
    flight = res.flight
    est = estimate(flight, forecast, vehicle, "ekf", FilterConfig())
    fitted = float(est.attrs["turbulence_scale_fitted"])
    assert 1 / 1.6 < fitted < 1.6 and est.attrs["turbulence_scale"] == 1.0
    assert est.attrs["turbulence_class"] == "moderate"
    fixed = estimate(flight, forecast, vehicle, "ekf", FilterConfig(turbulence_fit=False))
    np.testing.assert_array_equal(est["alpha"].values, fixed["alpha"].values)


@pytest.mark.parametrize("severity", ["moderate", "severe"])
def test_fit_on_20_hz_block_means_matches_the_full_rate_fit(
    vehicle: Any, severity: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The fit's root search filters 20 Hz block means with the noise of a mean, and at most
    three passes at the log's own 100 Hz refine it (issue 25: its cost linear in the log's
    length); the factors match those of a search at 100 Hz throughout (the reference: the
    fit as it was, plus the same refinement) to within the fit's own resolution, 10 %."""
    from vairdata.estimation import api
    from vairdata.estimation import turbulence_fit as tf
    from vairdata.estimation.health import screen
    from vairdata.estimation.inputs import prepare_inputs
    from vairdata.estimation.run import CompiledModel, input_matrix

    res, forecast = _run(severity)
    cfg = FilterConfig()
    inp = prepare_inputs(res.flight, forecast, vehicle, cfg)
    inp.f_meas, _ = screen(inp.time, inp.f_meas, cfg.frozen_window_s)
    model = CompiledModel(vehicle, cfg, inp.wind_sigma, inp.wind_scale_m)
    U = input_matrix(inp, model.control_names)

    def fit() -> tuple[Any, dict[str, Any], int]:
        return api._fitted_sigma(model, inp.time, U.copy(), inp.v_meas, inp.f_meas, inp.turb_sigma.copy(),
                                 inp.alt, cfg)  # fmt: skip

    sigma, attrs, _ = fit()
    with monkeypatch.context() as m:
        m.setattr(tf, "fit_decimation", lambda t, rate_hz=tf.FIT_RATE_HZ: 1)
        sigma_full, attrs_full, _ = fit()
    for key in ("turbulence_scale_fitted", "turbulence_scale_heavier_fitted"):
        assert (key in attrs) == (key in attrs_full), key
        if key in attrs:
            assert abs(math.log(attrs[key] / attrs_full[key])) < math.log(1.1), (key, attrs, attrs_full)
    assert attrs["turbulence_class"] == attrs_full["turbulence_class"] == ("severe" if severity == "severe"
                                                                           else "moderate")  # fmt: skip
    assert sigma.shape == sigma_full.shape == inp.time.shape
    np.testing.assert_allclose(sigma, sigma_full, rtol=0.1)
