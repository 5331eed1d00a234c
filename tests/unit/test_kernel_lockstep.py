"""Lockstep batch filter (runs advanced together, vectorised across runs) vs the scalar kernel.

The reference is computed at run time by the scalar kernel (``run_long``, the forward pass
of ``ekf.run_kernel``, itself tested against the Python ``VadEkf``), on JSBSim-simulated
dtft1 flights: states, covariance diagonals and air data to 1e-9 relative.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from vairdata.aero import load_vehicle
from vairdata.estimation.config import FilterConfig

batch = pytest.importorskip("vairdata.estimation.batch")
LS = pytest.importorskip("vairdata.estimation.kernel.lockstep")


@pytest.fixture(scope="module")
def flights() -> list[Any]:
    from vairdata.atmosphere.forecast_field import GridForecastField
    from vairdata.simulation.simulate import simulate

    out = []
    for seed in (1, 2):
        r = simulate("dtft1", seed=seed)
        out.append((r.flight, GridForecastField.from_grid(r.forecast_grid)))
    return out


def _assert_close(res: Any, ref: Any) -> None:
    sd = np.sqrt(ref.P_diag)
    assert np.max(np.abs(res.x - ref.x) / np.maximum(np.abs(ref.x), sd)) < 1e-9
    assert np.max(np.abs(res.P_diag - ref.P_diag) / ref.P_diag) < 1e-9
    air, rair = res.air[:, :-1], ref.air[:, :-1]
    assert np.max(np.abs(air - rair) / np.maximum(np.abs(rair), 1e-300)) < 1e-9
    np.testing.assert_array_equal(res.air[:, -1], ref.air[:, -1])  # quality bits


def _with_faults(run: Any, seed: int) -> Any:
    """Outliers (gated groups, divergence recovery) and missing groups in a copy of a run."""
    import copy

    rng = np.random.default_rng(seed)
    r = copy.deepcopy(run)
    N = r.time.shape[0]
    for k in rng.choice(np.arange(50, N), 40, replace=False):
        r.f_meas[k] += rng.normal(0.0, 30.0, 3)
    r.v_meas[600:760] += 25.0  # a long velocity outlier: gate, then divergence recovery
    r.f_meas[1000:1010] = np.nan  # missing force group: the next prediction re-evaluates the force
    r.v_meas[1300:1305] = np.nan
    return r


@pytest.mark.parametrize(
    "cfg",
    [
        FilterConfig(),
        FilterConfig(aero_error_mode="estimate"),
        FilterConfig(aero_error=False, representation="surrogate"),
        FilterConfig(aero_error_form="scale"),
        FilterConfig(force_jacobian="estimate", jacobian_lowpass_s=0.0),
        FilterConfig(force_jacobian="mean-flow", jacobian_lowpass_s=0.0),
        FilterConfig(force_jacobian="estimate", jacobian_lowpass_s=0.1, aero_error_form="bias"),
        FilterConfig(aero_error_mode="partial,consider,partial", aero_partial_weight=(0.3, 0.2, 0.3)),
        FilterConfig(aero_error_mode="estimate,consider,estimate", wind_error_inflation=1.4),
    ],
    ids=[
        "default", "estimate", "16-state-surrogate", "scale-form", "textbook-jacobian", "mean-flow-only",
        "lowpass-at-estimate-bias-form", "partial-update", "learnt-lift-inflated-wind-error",
    ],
)
def test_lockstep_equals_scalar_kernel(flights: list[Any], cfg: FilterConfig) -> None:
    vehicle = load_vehicle("X15")
    (f1, fc1), (f2, fc2) = flights
    prepared = [
        batch.prepare_run(f1, fc1, vehicle, cfg),
        batch.prepare_run(f2.isel(time=slice(0, 2500)), fc2, vehicle, cfg),
        batch.prepare_run(f1.isel(time=slice(0, 1200)), fc1, vehicle, cfg),
    ]
    prepared.append(_with_faults(prepared[2], 7))
    # four runs, two lanes per group: lanes are refilled with later runs of other lengths
    results = batch.run_batch(prepared, vehicle, cfg, threads=2, lanes=2)
    assert len(results) == len(prepared)
    for run, res in zip(prepared, results, strict=True):
        ref = batch.run_long(run, vehicle, cfg)
        _assert_close(res, ref)
    q = results[3]["quality"].astype(int)
    assert (q & 2).any() and (q & 8).any() and (q & 16).any()  # the faults were exercised


def test_lockstep_lane_counts_and_threads(flights: list[Any]) -> None:
    vehicle = load_vehicle("X15")
    cfg = FilterConfig()
    f1, fc1 = flights[0]
    runs = [batch.prepare_run(f1.isel(time=slice(0, n)), fc1, vehicle, cfg) for n in (700, 300, 500, 2, 450)]
    ref = [batch.run_long(r, vehicle, cfg) for r in runs]
    for threads, lanes in ((1, 1), (1, 16), (2, 3)):
        res = batch.run_batch(runs, vehicle, cfg, threads=threads, lanes=lanes)
        for a, b in zip(res, ref, strict=True):
            _assert_close(a, b)


def test_patterns_cover_the_scalar_transition(flights: list[Any]) -> None:
    """Every entry the scalar kernel's prediction sets nonzero in F is in the lockstep pattern."""
    from vairdata.estimation.kernel import ekf as K  # noqa: N812

    vehicle = load_vehicle("X15")
    f1, fc1 = flights[0]
    for cfg in (FilterConfig(), FilterConfig(aero_error=False)):
        run = batch.prepare_run(f1.isel(time=slice(0, 400)), fc1, vehicle, cfg)
        model = K.CompiledModel(vehicle, cfg, run.wind_sigma, run.wind_scale_m)
        n = model.n
        aw, w = model.workspace()
        x, P, F = run.x0.copy(), run.P0.copy(), np.eye(n)
        s, cf, cH = np.zeros(K.N_SCAL), np.zeros(3), np.zeros((3, n))
        ptr, col = LS.f_pattern(n)
        pattern = np.zeros((n, n), dtype=bool)
        for i in range(n):
            assert np.all(np.diff(col[ptr[i] : ptr[i + 1]]) > 0)  # ascending, as the scalar kernel sums
            pattern[i, col[ptr[i] : ptr[i + 1]]] = True
        seen = np.zeros((n, n), dtype=bool)
        for k in range(1, 400):
            K.update(0.01, run.U[k - 1], run.v_meas[k - 1], run.f_meas[k - 1], x, P, s, cf, cH, model.cfg,
                     model.flags, model.prog, model.program.other_values, aw, w)  # fmt: skip
            hc = np.abs(cH).sum(axis=0) != 0
            assert not np.any(hc & ~np.isin(np.arange(n), LS.h_columns(n)))
            K.predict(0.01, run.U[k - 1], x, P, F, s, cf, cH, model.cfg, model.flags, model.prog,
                      model.program.other_values, aw, w)  # fmt: skip
            seen |= F != 0
        assert not np.any(seen & ~pattern)
        assert seen[:3, :8].all()  # the pattern is not much wider than what occurs
        # predict_lanes leaves the block of the bias and aero-error rows as it is: identity rows
        from vairdata.estimation import state as st

        np.testing.assert_array_equal(F[st.B_X :], np.eye(n)[st.B_X :])


def test_lockstep_reads_inputs_in_place_any_layout(flights: list[Any]) -> None:
    """Inputs that are views or not C-contiguous (copied for the kernel) give the same numbers."""
    import copy

    vehicle = load_vehicle("X15")
    cfg = FilterConfig()
    f1, fc1 = flights[0]
    run = batch.prepare_run(f1.isel(time=slice(0, 600)), fc1, vehicle, cfg)
    odd = copy.copy(run)
    odd.U = np.asfortranarray(run.U)
    odd.v_meas = np.repeat(run.v_meas, 2, axis=0)[::2]  # a strided view
    odd.f_meas = np.asfortranarray(run.f_meas)
    odd.time = np.stack([run.time, run.time], axis=1)[:, 0]  # a strided view
    a, b = batch.run_batch([run, odd, run], vehicle, cfg, threads=2, lanes=2)[:2]
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.P_diag, b.P_diag)
    np.testing.assert_array_equal(a.air, b.air)
    short = copy.copy(run)
    short.f_meas = run.f_meas[:-1]  # inconsistent lengths are refused, not read past the end
    with pytest.raises(ValueError, match="run 1"):
        batch.run_batch([run, short], vehicle, cfg, threads=1)
