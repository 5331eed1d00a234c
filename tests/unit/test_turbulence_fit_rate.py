"""The turbulence fit's passes on 20 Hz block means (``turbulence_fit.fit_decimation``,
``batch.FitPasses``): the blocks, their inputs and the noise of a mean of ``k`` samples.

The fit's cost must be linear in the log's length whatever the number of passes its root
search needs (issue 25): each pass filters one block mean per ``k`` samples, and gets the
information of those ``k`` samples (white noise of variance ``sigma^2 / k``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vairdata.estimation.config import FilterConfig
from vairdata.estimation.turbulence_fit import FIT_RATE_HZ, averaged_noise_config, fit_decimation


@pytest.mark.parametrize(("rate", "k"), [(100.0, 5), (50.0, 2), (40.0, 2), (25.0, 1), (20.0, 1), (5.0, 1),
                                         (200.0, 10), (64.0, 3)])  # fmt: skip
def test_fit_decimation_keeps_at_least_the_fit_rate(rate: float, k: int) -> None:
    t = np.arange(2000) / rate
    assert fit_decimation(t) == k
    assert rate / k >= FIT_RATE_HZ or k == 1
    assert rate / (k + 1) < FIT_RATE_HZ  # the largest such k


def test_fit_decimation_of_a_jittered_and_a_degenerate_axis() -> None:
    rng = np.random.default_rng(3)
    t = np.cumsum(0.01 * (1.0 + 0.1 * rng.uniform(-1.0, 1.0, 5000)))  # 100 Hz +- 10 %
    assert fit_decimation(t) == 5
    assert fit_decimation(np.array([0.0])) == 1
    assert fit_decimation(np.array([0.0, 0.0, 0.0])) == 1


def test_noise_of_a_mean_of_k_samples() -> None:
    cfg = FilterConfig()
    assert averaged_noise_config(cfg, 1) is cfg
    avg = averaged_noise_config(cfg, 5)
    for name in ("sigma_v_meas", "sigma_f_meas", "f_model_rel"):
        assert math.isclose(getattr(avg, name), getattr(cfg, name) / math.sqrt(5.0), rel_tol=1e-12), name
    # the sample mean of k white samples has that standard deviation (an independent check)
    rng = np.random.default_rng(1)
    draws = rng.normal(0.0, cfg.sigma_f_meas, (200_000, 5)).mean(axis=1)
    assert abs(np.std(draws) / avg.sigma_f_meas - 1.0) < 0.01
    unchanged = {f: getattr(cfg, f) for f in ("accel_noise_psd", "turbulence_sigma_min", "gate_probability")}
    assert all(getattr(avg, f) == v for f, v in unchanged.items())


def test_fit_passes_filter_block_means() -> None:
    from vairdata.aero import load_vehicle
    from vairdata.estimation.batch import FitPasses
    from vairdata.estimation.layout import U_CTRL
    from vairdata.estimation.run import CompiledModel

    vehicle = load_vehicle("X15")
    cfg = FilterConfig()
    model = CompiledModel(vehicle, cfg, np.array([2.5, 2.5]), np.array([3000.0, 3000.0]))
    settings = model.settings
    N = 1003  # 200 blocks of 5 and 3 samples left out
    rng = np.random.default_rng(7)
    time = np.arange(N) * 0.01
    U = rng.normal(size=(N, U_CTRL + len(model.control_names)))
    v = rng.normal(size=(N, 3))
    f = rng.normal(size=(N, 3))
    f[12, 1] = np.nan  # a withheld axis: withheld in its block only
    p = FitPasses(model, time, U, v, f, fit_decimation(time))
    assert p.k == 5 and p.sel.shape == (200,)
    np.testing.assert_array_equal(p.sel, 5 * np.arange(200) + 2)  # the middle sample of each block
    np.testing.assert_array_equal(p.time, time[p.sel])
    np.testing.assert_array_equal(p.U, U[p.sel])
    for j in (0, 1, 57, 199):
        np.testing.assert_allclose(p.v_meas[j], v[5 * j : 5 * j + 5].mean(axis=0), rtol=1e-12)
    assert np.isnan(p.f_meas[2, 1]) and np.all(np.isfinite(np.delete(p.f_meas, 2, axis=0)))
    assert np.all(np.isfinite(p.f_meas[2, [0, 2]]))
    # the pass's noise is that of a mean of 5; the model given is untouched, its ADB shared
    assert math.isclose(p.model.settings.sigma_f, cfg.sigma_f_meas / math.sqrt(5.0))
    assert math.isclose(p.model.settings.sigma_v, cfg.sigma_v_meas / math.sqrt(5.0))
    assert model.settings is settings and model.settings.sigma_f == cfg.sigma_f_meas
    assert p.model.prog is model.prog
    # k = 1 (a 20 Hz log): the log itself and the model itself
    one = FitPasses(model, time, U, v, f, 1)
    assert one.model is model and one.time.shape == (N,)
    np.testing.assert_array_equal(one.f_meas, f)


def test_refine_at_the_log_rate_finds_a_nearby_root_in_few_passes() -> None:
    """``_refine``: the block means' root moved to the full-rate statistic's root."""
    from vairdata.estimation.turbulence_fit import MAX_REFINE_PASSES, SCALE_MAX, SCALE_MIN, TOLERANCE, _refine

    lo, hi = math.log(SCALE_MIN), math.log(SCALE_MAX)
    calls: list[float] = []

    def ideal(x: float) -> float:  # r = (s_true / s)^2: the matched statistic's shape, root at 1.9
        calls.append(x)
        return -2.0 * (x - math.log(1.9))

    x, n = _refine(ideal, math.log(1.28), lo, hi)
    assert abs(x - math.log(1.9)) < 1e-9 and n == len(calls) == 2  # the fixed-point step is exact here
    # the glide's measured shape (3-hour sgs126 log at 100 Hz): log r = 0.69 at 1.3, 0.30 at 1.6, -0.006 at 2
    s_tab, g_tab = np.log([1.0, 1.3, 1.6, 2.0, 2.5]), np.array([1.224, 0.687, 0.299, -0.006, -0.2])
    x, n = _refine(lambda v: float(np.interp(v, s_tab, g_tab)), math.log(1.284), lo, hi)
    assert n <= MAX_REFINE_PASSES and abs(float(np.interp(x, s_tab, g_tab))) < 0.1 and 1.8 < math.exp(x) < 2.2
    # within the tolerance at once: one pass, the point kept
    x, n = _refine(lambda v: 0.5 * TOLERANCE, 0.3, lo, hi)
    assert (x, n) == (0.3, 1)
    # a statistic that rises (no root nearby): never more than the cap, the best point returned
    seen: list[tuple[float, float]] = []

    def rising(v: float) -> float:
        seen.append((v, 0.5 + v))
        return 0.5 + v

    x, n = _refine(rising, 0.0, lo, hi)
    assert n == len(seen) == MAX_REFINE_PASSES
    assert x == min(seen, key=lambda p: abs(p[1]))[0]


def test_a_diverging_block_pass_falls_back_to_the_log_rate() -> None:
    """A block-means pass with non-finite states (less robust: longer steps, smaller noise)
    never becomes the answer or an error: the search runs at the log's rate instead."""
    from types import SimpleNamespace

    from vairdata.estimation import state as st
    from vairdata.estimation.turbulence_fit import fit_turbulence_scale

    n = 1000
    base = np.full(n, 1.0)

    def full_pass(sigma: np.ndarray) -> object:  # states holding 1.5 times the curve's power
        x = np.zeros((sigma.shape[0], st.DW + 1))
        x[:, st.DU : st.DW + 1] = 1.5
        return SimpleNamespace(x=x, P_diag=np.zeros_like(x))

    def diverging(sigma: np.ndarray) -> object:
        out = full_pass(sigma)
        out.x[-1, st.DU] = np.nan  # type: ignore[attr-defined]
        return out

    scale, _ = fit_turbulence_scale(diverging, base[::5], 0.05, (full_pass, base))
    assert abs(math.log(scale / 1.5)) < 0.02
    with pytest.raises(FloatingPointError):  # without a pass at the log's rate: an internal error
        fit_turbulence_scale(diverging, base, 0.05)


def test_a_block_pass_diverging_late_ends_the_search_at_its_best_point() -> None:
    """Where a block-means pass diverges after some passes, the full-rate refinement starts
    from the search's evaluated point with the smallest ``|log r|`` and takes at most
    ``MAX_REFINE_PASSES`` passes at the log's rate (was: a whole search there, issue 25)."""
    from types import SimpleNamespace

    from vairdata.estimation import state as st
    from vairdata.estimation.turbulence_fit import MAX_REFINE_PASSES, fit_turbulence_scale

    n = 1000
    base = np.full(n, 1.0)
    block_calls: list[float] = []
    full_calls: list[float] = []

    def states(amplitude: np.ndarray) -> object:
        x = np.zeros((amplitude.shape[0], st.DW + 1))
        x[:, st.DU : st.DW + 1] = amplitude[:, None]
        return SimpleNamespace(x=x, P_diag=np.zeros_like(x))

    def block_pass(sigma: np.ndarray) -> object:  # r = 1.69 / s: passes at s = 1, 1.3, then 1.69
        block_calls.append(float(sigma[0]))
        out = states(1.3 * np.sqrt(sigma))
        if len(block_calls) == 3:
            out.x[-1, st.DU] = np.nan  # type: ignore[attr-defined]
        return out

    def full_pass(sigma: np.ndarray) -> object:  # at the log's rate: r = (1.6 / s)^2
        full_calls.append(float(sigma[0]))
        return states(np.full(sigma.shape, 1.6))

    scale, passes = fit_turbulence_scale(block_pass, base[::5], 0.05, (full_pass, base))
    assert len(block_calls) == 3 and 1 <= len(full_calls) <= MAX_REFINE_PASSES
    assert passes == len(block_calls) + len(full_calls)
    assert math.isclose(full_calls[0], block_calls[1])  # the block pass closest to its root (1.3)
    assert abs(math.log(scale / 1.6)) < 0.02
