"""Monte Carlo runs and long logs (compact forward pass) against ``estimate``; one NaN axis
through every path."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from vairdata.aero import load_vehicle
from vairdata.estimation import batch, estimate
from vairdata.estimation.config import FilterConfig
from vairdata.estimation.layout import Q_MISSING


@pytest.fixture(scope="module")
def runs() -> list[Any]:
    from vairdata.atmosphere.forecast_field import GridForecastField
    from vairdata.simulation.simulate import simulate

    out = []
    for seed, n in ((1, 1500), (2, 900)):
        r = simulate("dtft1", seed=seed)
        out.append((r.flight.isel(time=slice(0, n)), GridForecastField.from_grid(r.forecast_grid)))
    return out


def _assert_same(
    res: Any, ref: Any, names: tuple[str, ...] = ("alpha", "beta", "mach", "tas", "wind_n", "wind_e")
) -> None:
    for name in names:
        scale = np.maximum(np.abs(ref[name].values), ref[f"{name}_std"].values)
        assert np.max(np.abs(res[name] - ref[name].values) / scale) < 1e-9, name
        np.testing.assert_allclose(res[f"{name}_std"], ref[f"{name}_std"].values, rtol=1e-8)
    np.testing.assert_array_equal(res["quality"].astype(int), ref["quality"].values)


def test_long_run_equals_estimate_for_every_run(runs: list[Any]) -> None:
    vehicle = load_vehicle("X15")
    cfg = FilterConfig(turbulence_fit=False)  # the compact runs use the configured intensity
    for flight, fc in runs:
        res = batch.run_long(batch.prepare_run(flight, fc, vehicle, cfg), vehicle, cfg)
        ref = estimate(flight, fc, vehicle, "ekf", cfg)
        _assert_same(res, ref)
        np.testing.assert_allclose(res.x[:, 3], ref["state_delta_e"].values, rtol=1e-8, atol=1e-10)
        np.testing.assert_allclose(np.sqrt(res.P_diag[:, 3]), ref["state_delta_e_std"].values, rtol=1e-8)


def test_estimate_long_in_chunks_equals_one_run(runs: list[Any]) -> None:
    vehicle = load_vehicle("X15")
    cfg = FilterConfig(turbulence_fit=False)
    flight, fc = runs[0]
    whole = batch.run_long(batch.prepare_run(flight, fc, vehicle, cfg), vehicle, cfg)
    for chunk in (500, 749):  # 1500 samples: even chunks; a last chunk of 2 samples
        part = batch.estimate_long(flight, fc, vehicle, cfg, chunk=chunk)
        np.testing.assert_allclose(part.air, whole.air, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(part.x, whole.x, rtol=1e-12, atol=1e-14)
    part = batch.estimate_long(flight.isel(time=slice(0, 1001)), fc, vehicle, cfg, chunk=500)  # last chunk: 1
    np.testing.assert_allclose(part.air, whole.air[:1001], rtol=1e-12, atol=1e-14)


def test_one_nan_accelerometer_axis_is_the_same_on_every_path(runs: list[Any]) -> None:
    """Offline ``estimate``, streaming and the Monte Carlo run all update with the two finite
    axes (the NIS with 2 degrees of freedom) and flag the samples; they agree to 1e-9."""
    from vairdata.estimation.inputs import utc_times
    from vairdata.estimation.streaming import AtmosphereColumn, StreamingVad

    vehicle = load_vehicle("X15")
    cfg = FilterConfig(turbulence_fit=False, frozen_window_s=0.0)
    flight, fc = runs[0]
    t0 = utc_times(flight["time"].values[:1], flight.attrs)[0]
    column = AtmosphereColumn.from_forecast(
        fc, t0, float(flight["lat"][0]), float(flight["lon"][0]), 0.0, 25000.0, 25.0
    )
    f_y = flight["f_y"].values.copy()
    gap = slice(400, 700)  # 3 s without the lateral accelerometer
    f_y[gap] = np.nan
    bad = flight.assign(f_y=(("time",), f_y, dict(flight["f_y"].attrs)))
    ref = estimate(bad, column, vehicle, "ekf", cfg)
    clean = estimate(flight, column, vehicle, "ekf", cfg)
    long = batch.run_long(batch.prepare_run(bad, column, vehicle, cfg), vehicle, cfg)
    vad = StreamingVad(vehicle, column, cfg, dt=float(np.median(np.diff(flight["time"].values))))
    rows = np.stack([np.asarray(bad[n].values, dtype=float) if n in bad else np.zeros(bad.sizes["time"])
                     for n in vad.fields], axis=1)  # fmt: skip
    sample = vad.new_sample()
    stream = np.empty((rows.shape[0], len(vad.outputs)))
    for k in range(rows.shape[0]):
        sample[:] = rows[k]
        stream[k] = vad.step(sample)
    streamed = {name: stream[:, vad.index[name]] for name in vad.outputs}
    for res in (long, streamed):
        _assert_same(res, ref)
    q = ref["quality"].values
    assert np.all(q[gap] & Q_MISSING) and not np.any(q[:400] & Q_MISSING)
    # the force update ran on the two finite axes: a 2-dof NIS, and the estimate moved on
    nis = ref["nis_force"].values[gap]
    assert np.all(np.isfinite(nis))
    assert np.all(np.isfinite(ref["innovation"].values[gap, 3])) and np.all(
        np.isnan(ref["innovation"].values[gap, 4])
    )
    assert not np.allclose(ref["alpha"].values[gap], clean["alpha"].values[gap], rtol=0, atol=0)
    assert np.max(np.abs(ref["alpha"].values[gap] - clean["alpha"].values[gap])) < np.radians(0.2)


@pytest.mark.slow
def test_a_glide_cut_mid_flight_stays_finite() -> None:
    """A log that starts where an unaided INS has drifted: the sgs126 glide at 17.2 km (the
    60-70 min slice of benchmarks/long_log.py), 5 min, its vertical velocity 80 m/s off
    (that slice's INS error), estimated from the filter's prior (INS error 0 +- 0.05 m/s).
    The filter cannot follow it (most samples flagged); until 22 Dec 2026 its drag error k_x
    went to -3.8, i.e. a thrust, and on the 10-minute slices the prediction then ran away to
    NaN. Now the aero-error scales stay at ``1 + k >= 0`` and every output is finite."""
    from vairdata.atmosphere.forecast_field import GridForecastField
    from vairdata.simulation import scenario as sc
    from vairdata.simulation.simulate import simulate

    s = sc.scenario_from_dict({
        "name": "glider-mid-flight", "description": "sgs126 at 17.2 km (tests/unit/test_long_runs.py)",
        "seed": 1, "vehicle": {"name": "sgs126"},
        "launch": {"time_utc": "2021-06-15T06:00:00Z", "lat_deg": 46.0, "lon_deg": 8.0, "alt_m": 17200.0,
                   "mach": 0.18, "pitch_deg": 0.0, "alpha_deg": 5.0, "heading_deg": 90.0},
        "stop": {"max_time_s": 300.0, "min_alt_m": 30.0}, "simulation": {"rate_hz": 100.0},
        "guidance": {"phases": [{"name": "glide", "alpha_deg": 5.0, "duration_s": 1e9,
                                 "bank_deg": [[0.0, 15.0], [1e9, 15.0]]}]},
        "weather": {"forecast": {"grid_half_width_deg": 3.0}},
    }, "test")  # fmt: skip
    r = simulate(s, seed=1)
    flight = r.flight.copy()
    flight["v_d"] = flight["v_d"] - 80.0
    vehicle = load_vehicle("sgs126")
    cfg = FilterConfig(turbulence_fit=False).with_adb_prior(vehicle)
    est = estimate(flight, GridForecastField.from_grid(r.forecast_grid), vehicle, "ekf", cfg)
    assert float(est["state_k_x"].min()) >= -1.0
    for name in ("alpha", "beta", "mach", "tas", "wind_n", "wind_e"):
        assert np.all(np.isfinite(est[name].values)) and np.all(np.isfinite(est[f"{name}_std"].values)), name
    assert np.count_nonzero(est["quality"].values) > 0.2 * est.sizes["time"]
