"""Property-based tests (hypothesis) of the fault-handling invariants and the models.

- The fault injector: never modifies its input, faults exactly what its mask says,
  same seed same faults.
- Data gaps: exactly the steps longer than GAP_FACTOR median steps.
- The EKF under random measurement faults (outliers, NaN): state and covariance stay
  finite, the covariance symmetric positive definite, every unused measurement is
  flagged, every flag is a documented bit.
- Air data: the pitot total pressure is continuous at Mach 1 and increases with Mach.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import xarray as xr
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from synthetic import SyntheticForecast, ToyAero, simulate_drop, toy_vehicle
from vairdata.estimation import FilterConfig
from vairdata.estimation.airdata import total_pressure
from vairdata.estimation.inputs import prepare_inputs
from vairdata.estimation.layout import Q_GATE_F, Q_GATE_V, Q_MISSING
from vairdata.estimation.run import CompiledModel, input_matrix, run_filter
from vairdata.io.flight_log import GAP_FACTOR, data_gaps
from vairdata.simulation.faults import accelerometer_spikes, frozen_axis, ins_dropout

PROPS = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
DOCUMENTED_BITS = 1 | 2 | 4 | 8 | 16 | 32 | 64


@lru_cache(maxsize=1)
def toy() -> object:
    """The toy drop's aerodynamics as the filter's vehicle."""
    return toy_vehicle()


@lru_cache(maxsize=1)
def drop() -> xr.Dataset:
    """A 6 s synthetic drop (toy aerodynamics, no JSBSim)."""
    flight, _ = simulate_drop(ToyAero(), np.random.default_rng(11), duration=6.0)
    return flight


# ------------------------------------------------------------------ fault injector
@PROPS
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 4), magnitude=st.floats(0.1, 100.0),
       start=st.floats(0.5, 4.0), duration=st.floats(0.02, 1.5), axis=st.sampled_from(["f_x", "f_y", "f_z"]))
def test_injector_faults_exactly_its_mask(
    seed: int, n: int, magnitude: float, start: float, duration: float, axis: str
) -> None:
    flight = drop()
    before = flight.copy(deep=True)
    spikes = accelerometer_spikes(flight, np.random.default_rng(seed), n=n, magnitude_m_s2=magnitude,
                                  min_separation_s=0.5)
    again = accelerometer_spikes(flight, np.random.default_rng(seed), n=n, magnitude_m_s2=magnitude,
                                 min_separation_s=0.5)
    assert spikes.flight.identical(again.flight)
    dropout = ins_dropout(spikes.flight, start, duration)
    frozen = frozen_axis(flight, axis, start, duration)
    assert flight.identical(before)
    for fl in (spikes, dropout, frozen):
        assert fl.flight.sizes == flight.sizes
    changed = np.zeros(flight.sizes["time"], dtype=bool)
    for name in ("f_x", "f_y", "f_z"):
        changed |= spikes.flight[name].values != flight[name].values
    np.testing.assert_array_equal(changed, spikes.masks["spikes"])
    assert spikes.masks["spikes"].sum() == n
    t = flight["time"].values
    np.testing.assert_array_equal(dropout.masks["dropout"], (t >= start) & (t < start + duration))
    assert np.all(np.isnan(dropout.flight["v_e"].values[dropout.mask]))
    assert np.all(np.isfinite(dropout.flight["v_e"].values[~dropout.mask]))
    f = frozen.flight[axis].values
    assert np.ptp(f[frozen.mask]) == 0.0
    np.testing.assert_array_equal(f[~frozen.mask], flight[axis].values[~frozen.mask])


# ------------------------------------------------------------------ data gaps
@PROPS
@given(steps=st.lists(st.floats(1e-3, 5.0), min_size=2, max_size=60))
def test_data_gaps_are_the_long_steps(steps: list[float]) -> None:
    time = np.concatenate([[0.0], np.cumsum(steps)])
    at, length = data_gaps(time)
    step = np.diff(time)
    expected = np.flatnonzero(step > GAP_FACTOR * np.median(step)) + 1 if time.size >= 3 else np.zeros(0, int)
    np.testing.assert_array_equal(at, expected)
    np.testing.assert_allclose(length, time[at] - time[at - 1])


# ------------------------------------------------------------------ EKF health
@st.composite
def measurement_faults(draw: st.DrawFn) -> list[tuple[int, str, int, float]]:
    kinds = st.tuples(st.integers(1, 199), st.sampled_from(["f", "v"]), st.integers(0, 2),
                      st.one_of(st.just(np.nan), st.floats(-500.0, 500.0)))
    return draw(st.lists(kinds, max_size=12, unique_by=lambda t: (t[0], t[1])))


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(faults=measurement_faults())
def test_filter_stays_healthy_under_random_measurement_faults(
    faults: list[tuple[int, str, int, float]]
) -> None:
    flight = drop().isel(time=slice(0, 200))
    cfg = FilterConfig(coriolis=False, turbulence_sigma=1.0)
    vehicle = toy()
    inp = prepare_inputs(flight, SyntheticForecast(), vehicle, cfg)
    v, f = inp.v_meas.copy(), inp.f_meas.copy()
    for k, which, axis, value in faults:
        target = f if which == "f" else v
        target[k, axis] = value if np.isnan(value) else target[k, axis] + value
    model = CompiledModel(vehicle, cfg, inp.wind_sigma, inp.wind_scale_m)
    run = run_filter(model, inp.time, input_matrix(inp, model.control_names), v, f)
    assert np.all(np.isfinite(run.x)) and np.all(np.isfinite(run.P))
    np.testing.assert_array_equal(run.P, np.swapaxes(run.P, 1, 2))
    assert np.linalg.eigvalsh(run.P).min() > 0
    q = run.quality
    assert np.all((q & ~DOCUMENTED_BITS) == 0)
    # A measurement the filter could not use is always flagged.
    assert np.all(q[~np.all(np.isfinite(v), axis=1)] & Q_MISSING)
    nan_f = ~np.all(np.isfinite(f), axis=1)
    assert np.all(q[nan_f] & (Q_MISSING | 64))
    # Huge outliers are gated (1e-6 false-alarm gate; 100 m/s or m/s^2 is hundreds of sigma).
    for k, which, _axis, value in faults:
        if np.isfinite(value) and abs(value) > 100.0:
            assert q[k] & (Q_GATE_F if which == "f" else Q_GATE_V | Q_MISSING), (k, which, value, q[k])


# ------------------------------------------------------------------ air data
@given(mach=st.floats(0.0, 10.0), dm=st.floats(1e-6, 1.0), p=st.floats(1.0, 1.1e5))
def test_total_pressure_increases_with_mach(mach: float, dm: float, p: float) -> None:
    lo, hi = total_pressure(np.array([p]), np.array([mach, mach + dm]))
    assert p <= lo < hi or (mach == 0 and lo == p)


def test_total_pressure_is_continuous_at_mach_1() -> None:
    below, above = total_pressure(np.array([1e4]), np.array([1.0 - 1e-9, 1.0 + 1e-9]))
    assert abs(above - below) < 1e-4


# ------------------------------------------------------------------ frozen-axis detection
@PROPS
@given(seed=st.integers(0, 2**32 - 1), axis=st.integers(0, 2), start=st.integers(1, 300),
       length=st.integers(0, 150), window=st.sampled_from([0.05, 0.25, 0.5]))
def test_frozen_axis_detection_is_exact_and_causal(seed: int, axis: int, start: int, length: int,
                                                   window: float) -> None:
    from vairdata.estimation.health import frozen_axes

    rng = np.random.default_rng(seed)
    n = 500
    time = np.asarray(np.arange(n) * 0.01, dtype=np.float64)
    f = rng.normal(0.0, 0.05, (n, 3)) + np.array([0.0, 0.0, -9.8])
    f[start:start + length + 1, axis] = f[start, axis]  # frozen for `length` steps after `start`
    mask = frozen_axes(f, time, window)
    held = np.zeros(n)
    stop = min(start + length + 1, n)
    held[start:stop] = time[start:stop] - time[start]
    expected = np.zeros((n, 3), dtype=bool)
    expected[:, axis] = held >= window * (1 - 1e-9)
    np.testing.assert_array_equal(mask, expected)
    # causal: the detection up to sample k depends only on samples up to k
    k = int(rng.integers(0, n))
    np.testing.assert_array_equal(frozen_axes(f[: k + 1], time[: k + 1], window), mask[: k + 1])
    # all three axes constant is not a fault of one axis
    assert not frozen_axes(np.ones((n, 3)), time, window).any()
