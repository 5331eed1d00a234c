"""Monte Carlo runs and long logs through the compiled filter, with a compact output.

Each run is the forward pass of :func:`vairdata.estimation.step.run_compact` (the filter
step every path runs) storing only what a campaign needs per sample: the state, the
diagonal of its covariance and the air-data row of :data:`vairdata.estimation.airdata.
OUTPUTS` (alpha, beta, Mach, TAS, winds, 1-sigma, quality): about 0.4 kB per sample for
19 states, so one hour at 100 Hz (360,000 samples) is about 150 MB of results. A Monte
Carlo campaign maps runs over Dask workers (:mod:`vairdata.montecarlo`), one run each.

>>> res = run_long(prepare_run(flight, forecast, vehicle, cfg), vehicle, cfg)  # doctest: +SKIP
>>> res["alpha"], res["tas_std"]
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vairdata.estimation.airdata import N_OUT
from vairdata.estimation.config import FilterConfig
from vairdata.estimation.run import CompactFilter, CompactRun, CompiledModel, input_matrix

FloatArray = NDArray[np.float64]
RunResult = CompactRun
"""A run's compact result (``res["alpha"]``, ``res.x``, ``res.P_diag``)."""


@dataclass
class RunInput:
    """One run, ready for the filter."""

    time: FloatArray  # (N,)
    U: FloatArray  # (N, nu) input matrix (layout.U_COLUMNS + controls)
    v_meas: FloatArray  # (N, 3)
    f_meas: FloatArray  # (N, 3)
    wind_sigma: FloatArray  # (2,)
    wind_scale_m: FloatArray  # (2,)
    sigma_temperature: float = 1.0


def prepare_run(flight: Any, forecast: Any, vehicle: Any, config: FilterConfig | None = None) -> RunInput:
    """Model inputs of one flight (``prepare_inputs``)."""
    from vairdata.estimation.inputs import prepare_inputs

    config = config or FilterConfig()
    inp = prepare_inputs(flight, forecast, vehicle, config)
    U = input_matrix(inp, tuple(vehicle.control_names))
    return RunInput(
        inp.time, U, inp.v_meas, inp.f_meas, inp.wind_sigma, inp.wind_scale_m, config.sigma_temperature
    )


def run_long(run: RunInput, vehicle: Any, config: FilterConfig | None = None) -> CompactRun:
    """One (long) run on one core with the compact per-sample output."""
    config = config or FilterConfig()
    model = CompiledModel(vehicle, config, run.wind_sigma, run.wind_scale_m)
    dt_nom = float(np.median(np.diff(run.time))) if run.time.size > 1 else 0.01
    return CompactFilter(model, run.sigma_temperature, dt_nom).run(run.time, run.U, run.v_meas, run.f_meas)


def estimate_long(
    flight: Any, forecast: Any, vehicle: Any, config: FilterConfig | None = None, chunk: int = 60000
) -> CompactRun:
    """A long log through the compiled filter in chunks of ``chunk`` samples.

    The model inputs (``prepare_inputs``) are computed chunk by chunk and the filter carries
    its state across the chunks, so the result equals one whole run (:func:`run_long` of
    :func:`prepare_run`) while the temporaries stay the size of a chunk: memory and time
    grow linearly with the log.
    """
    from vairdata.errors import InputError
    from vairdata.estimation.inputs import prepare_inputs

    config = config or FilterConfig()
    N = int(flight.sizes["time"])
    if N < 2:
        raise InputError("time must have at least two strictly increasing samples", field="time")
    chunk = max(int(chunk), 2)
    t_all = np.asarray(flight["time"].values, dtype=float)
    dt_nom = float(np.median(np.diff(t_all)))
    names = tuple(vehicle.control_names)
    filt: CompactFilter | None = None
    out: tuple[FloatArray, FloatArray, FloatArray] | None = None
    for a in range(0, N, chunk):
        b = min(N, a + chunk)
        start = a - 1 if b - a < 2 else a  # prepare_inputs wants two samples: take a predecessor
        inp = prepare_inputs(flight.isel(time=slice(start, b)), forecast, vehicle, config)
        U = input_matrix(inp, names)
        if filt is None:
            model = CompiledModel(vehicle, config, inp.wind_sigma, inp.wind_scale_m)
            filt = CompactFilter(model, config.sigma_temperature, dt_nom)
            out = (np.empty((N, model.n)), np.empty((N, model.n)), np.empty((N, N_OUT)))
        assert out is not None
        skip = a - start
        rows = (out[0][a:b], out[1][a:b], out[2][a:b])
        filt.run(inp.time[skip:], U[skip:], inp.v_meas[skip:], inp.f_meas[skip:], rows)
    assert out is not None
    return CompactRun(t_all, *out)
