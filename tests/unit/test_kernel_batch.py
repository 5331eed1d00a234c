"""Batch (parallel, many runs) and long-log estimation against ``estimate`` at run time."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from vairdata.aero import load_vehicle
from vairdata.estimation import estimate
from vairdata.estimation.config import FilterConfig

batch = pytest.importorskip("vairdata.estimation.batch")


@pytest.fixture(scope="module")
def runs() -> list[Any]:
    from vairdata.atmosphere.forecast_field import GridForecastField
    from vairdata.simulation.simulate import simulate

    out = []
    for seed, n in ((1, 1500), (2, 900), (3, 1200)):
        r = simulate("dtft1", seed=seed)
        out.append((r.flight.isel(time=slice(0, n)), GridForecastField.from_grid(r.forecast_grid)))
    return out


@pytest.mark.parametrize(
    "extra",
    [{}, {"force_jacobian": "estimate", "jacobian_lowpass_s": 0.0}],
    ids=["default", "textbook-jacobian"],
)
def test_batch_equals_estimate_for_every_run(runs: list[Any], extra: dict[str, Any]) -> None:
    vehicle = load_vehicle("X15")
    cfg = FilterConfig(turbulence_fit=False, **extra)  # the batch uses the configured intensity
    prepared = [batch.prepare_run(f, fc, vehicle, cfg) for f, fc in runs]
    results = batch.run_batch(prepared, vehicle, cfg, threads=2)
    assert len(results) == len(runs)
    for (flight, fc), res in zip(runs, results, strict=True):
        ref = estimate(flight, fc, vehicle, "ekf", cfg)
        for name in ("alpha", "beta", "mach", "tas", "wind_n", "wind_e"):
            scale = np.maximum(np.abs(ref[name].values), ref[f"{name}_std"].values)
            assert np.max(np.abs(res[name] - ref[name].values) / scale) < 1e-9, name
            np.testing.assert_allclose(res[f"{name}_std"], ref[f"{name}_std"].values, rtol=1e-8)
        np.testing.assert_array_equal(res["quality"].astype(int), ref["quality"].values)
        np.testing.assert_allclose(res.x[:, 3], ref["state_delta_e"].values, rtol=1e-8, atol=1e-10)
        np.testing.assert_allclose(np.sqrt(res.P_diag[:, 3]), ref["state_delta_e_std"].values, rtol=1e-8)
    long = batch.run_long(prepared[1], vehicle, cfg)
    per_run = batch.run_batch(prepared, vehicle, cfg, threads=2, lockstep=False)
    np.testing.assert_array_equal(long.air, per_run[1].air)  # the same scalar kernel, bit for bit
    assert batch.run_batch([], vehicle, cfg) == []


def test_estimate_long_in_chunks_equals_one_run(runs: list[Any]) -> None:
    vehicle = load_vehicle("X15")
    cfg = FilterConfig(turbulence_fit=False)  # the batch uses the configured intensity
    flight, fc = runs[0]
    whole = batch.run_long(batch.prepare_run(flight, fc, vehicle, cfg), vehicle, cfg)
    for chunk in (500, 749):  # 1500 samples: even chunks; a last chunk of 2 samples
        part = batch.estimate_long(flight, fc, vehicle, cfg, chunk=chunk)
        np.testing.assert_allclose(part.air, whole.air, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(part.x, whole.x, rtol=1e-12, atol=1e-14)
    part = batch.estimate_long(flight.isel(time=slice(0, 1001)), fc, vehicle, cfg, chunk=500)  # last chunk: 1
    np.testing.assert_allclose(part.air, whole.air[:1001], rtol=1e-12, atol=1e-14)
