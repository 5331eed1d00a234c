"""The streaming API against the batch estimator (``estimate``), sample by sample, at run time."""

from __future__ import annotations

import tracemalloc
from typing import Any

import numpy as np
import pytest

from vairdata.aero import load_vehicle
from vairdata.errors import InputError
from vairdata.estimation import estimate
from vairdata.estimation.config import FilterConfig

streaming = pytest.importorskip("vairdata.estimation.streaming")
AtmosphereColumn, StreamingVad = streaming.AtmosphereColumn, streaming.StreamingVad


@pytest.fixture(scope="module")
def sim() -> Any:
    from vairdata.simulation.simulate import simulate

    return simulate("dtft1", seed=1)


@pytest.fixture(scope="module")
def vehicle() -> Any:
    return load_vehicle("X15")


@pytest.fixture(scope="module")
def column(sim: Any) -> Any:
    from vairdata.atmosphere.forecast_field import GridForecastField
    from vairdata.estimation.inputs import utc_times

    fc = GridForecastField.from_grid(sim.forecast_grid)
    f = sim.flight
    t0 = utc_times(f["time"].values[:1], f.attrs)[0]
    return AtmosphereColumn.from_forecast(fc, t0, float(f["lat"][0]), float(f["lon"][0]), 0.0, 25000.0, 25.0)


def _rows(flight: Any, vad: Any) -> np.ndarray:
    cols = []
    for name in vad.fields:
        cols.append(
            np.asarray(flight[name].values, dtype=float) if name in flight else np.zeros(flight.sizes["time"])
        )
    return np.stack(cols, axis=1)


def _stream(vad: Any, rows: np.ndarray) -> np.ndarray:
    out = np.empty((rows.shape[0], len(vad.outputs)))
    sample = vad.new_sample()
    for k in range(rows.shape[0]):
        sample[:] = rows[k]
        out[k] = vad.step(sample)
    return out


@pytest.mark.parametrize(
    "changes",
    [
        {"turbulence_sigma": 0.5},
        {"aero_error": False, "coriolis": False},
        {"aero_error_mode": "partial,consider,partial", "aero_partial_weight": (0.3, 0.1, 0.1)},
        {"aero_error_mode": "estimate,consider,estimate", "wind_error_inflation": 1.4},
    ],
)
def test_streaming_equals_batch_estimate(
    sim: Any, vehicle: Any, column: Any, changes: dict[str, Any]
) -> None:
    """Same atmosphere (the column as the forecast of ``estimate``): same air data, step by step."""
    cfg = FilterConfig(**{"turbulence_sigma": 0.5, **changes})
    n = 2500
    flight = sim.flight.isel(time=slice(0, n))
    ref = estimate(flight, column, vehicle, "ekf", cfg)
    dt = float(np.median(np.diff(flight["time"].values)))
    vad = StreamingVad(vehicle, column, cfg, dt=dt)
    out = _stream(vad, _rows(flight, vad))
    for name in (
        "alpha",
        "beta",
        "mach",
        "tas",
        "wind_n",
        "wind_e",
        "alpha_std",
        "beta_std",
        "mach_std",
        "tas_std",
        "wind_n_std",
        "wind_e_std",
        "qbar",
        "temperature",
        "pressure",
    ):
        got, want = out[:, vad.index[name]], ref[name].values
        scale = np.maximum(np.abs(want), ref[f"{name}_std"].values if f"{name}_std" in ref else 0.0)
        err = np.max(np.abs(got - want) / np.maximum(scale, 1e-300))
        assert err < 1e-9, (name, err)
    np.testing.assert_array_equal(out[:, vad.index["quality"]].astype(int), ref["quality"].values)


def test_streaming_turbulence_curve_and_callback(sim: Any, vehicle: Any, column: Any) -> None:
    """Tabulated MIL-F-8785C intensity and a Python atmosphere callback give the same filter."""
    n = 800
    flight = sim.flight.isel(time=slice(0, n))
    ref = estimate(flight, column, vehicle, "ekf", FilterConfig())

    def atmosphere(t: float, lat: float, lon: float, alt: float) -> tuple[float, float, float, float]:
        s = column.sample(None, lat, lon, np.array([alt]))
        return float(s.wind_n[0]), float(s.wind_e[0]), float(s.temperature[0]), float(s.pressure[0])

    vad = StreamingVad(vehicle, atmosphere, FilterConfig(), wind_error_model=column.wind_error_model)
    out = _stream(vad, _rows(flight, vad))
    # the intensity table is interpolated on a 5 m grid: close, not identical
    np.testing.assert_allclose(out[:, vad.index["alpha"]], ref["alpha"].values, atol=1e-5)
    np.testing.assert_allclose(out[:, vad.index["tas"]], ref["tas"].values, rtol=1e-5)


def test_streaming_step_is_allocation_free(sim: Any, vehicle: Any, column: Any) -> None:
    vad = StreamingVad(vehicle, column, FilterConfig())
    rows = _rows(sim.flight, vad)
    sample = vad.new_sample()
    out_id = id(vad.out)
    for k in range(50):
        sample[:] = rows[k]
        vad.step(sample)
    tracemalloc.start()
    before = tracemalloc.take_snapshot()
    for k in range(50, 1050):
        sample[:] = rows[k]
        out = vad.step(sample)
    after = tracemalloc.take_snapshot()
    tracemalloc.stop()
    grown = sum(s.size_diff for s in after.compare_to(before, "filename") if s.size_diff > 0)
    assert id(out) == out_id
    assert grown < 4096, grown  # no per-step growth (1000 steps)


def test_streaming_reset_and_bad_input(sim: Any, vehicle: Any, column: Any) -> None:
    vad = StreamingVad(vehicle, column, FilterConfig(turbulence_sigma=0.5))
    rows = _rows(sim.flight, vad)[:200]
    a = _stream(vad, rows).copy()
    vad.reset()
    b = _stream(vad, rows)
    np.testing.assert_array_equal(a, b)
    vad.reset()
    with pytest.raises(InputError):
        vad.step(np.zeros(3))
    with pytest.raises(InputError):
        AtmosphereColumn(np.array([0.0, 0.0]), *np.zeros((4, 2)))


def test_streaming_from_a_forecast_field(sim: Any, vehicle: Any, column: Any) -> None:
    """A forecast field is sampled into a column at the first sample: same as the column given."""
    from vairdata.atmosphere.forecast_field import GridForecastField

    fc = GridForecastField.from_grid(sim.forecast_grid)
    cfg = FilterConfig(turbulence_sigma=0.5)
    with pytest.raises(InputError):
        StreamingVad(vehicle, fc, cfg)
    a = StreamingVad(vehicle, fc, cfg, time_origin=sim.flight.attrs["time_origin"],
                     column_altitudes=(0.0, 25000.0, 25.0))  # fmt: skip
    b = StreamingVad(vehicle, column, cfg)
    rows = _rows(sim.flight, a)[:300]
    np.testing.assert_array_equal(_stream(a, rows), _stream(b, rows))


def test_streaming_screens_like_estimate(sim: Any, vehicle: Any, column: Any) -> None:
    """A frozen accelerometer axis and a data gap: withheld and flagged as ``estimate`` does."""
    from vairdata.estimation.health import Q_FROZEN, Q_GAP

    cfg = FilterConfig(turbulence_sigma=0.5)
    flight = sim.flight.isel(time=slice(0, 2000))
    f_y = flight["f_y"].values.copy()
    f_y[700:780] = f_y[700]  # stuck for 0.8 s: frozen from 0.25 s on
    flight = flight.assign(f_y=(("time",), f_y, dict(flight["f_y"].attrs)))
    keep = np.r_[0:1200, 1230:2000]  # 0.3 s of rows missing
    flight = flight.isel(time=keep)
    ref = estimate(flight, column, vehicle, "ekf", cfg)
    q_ref = ref["quality"].values
    assert np.count_nonzero(q_ref & Q_FROZEN) == 55 and np.count_nonzero(q_ref & Q_GAP) == 1
    dt = float(np.median(np.diff(flight["time"].values)))
    vad = StreamingVad(vehicle, column, cfg, dt=dt)
    out = _stream(vad, _rows(flight, vad))
    np.testing.assert_array_equal(out[:, vad.index["quality"]].astype(int), q_ref)
    for name in ("alpha", "tas", "mach", "alpha_std"):
        np.testing.assert_allclose(out[:, vad.index[name]], ref[name].values, rtol=1e-9, atol=1e-12)
    # without the screening the frozen axis would have been used: the results differ
    plain = estimate(flight, column, vehicle, "ekf", FilterConfig(turbulence_sigma=0.5, frozen_window_s=0.0))
    assert np.max(np.abs(plain["alpha"].values - ref["alpha"].values)) > 1e-9
