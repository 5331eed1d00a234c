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
from vairdata.estimation.layout import U_CTRL, U_TURB
from vairdata.estimation.run import CompactFilter, CompactRun, CompiledModel, input_matrix
from vairdata.estimation.step import run_compact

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
    wander: FloatArray | None = None  # (N,) the filter frame's azimuth near a pole (inputs.wander_angle)
    ads: FloatArray | None = None  # (N, 4) ADS readings (io.variables.ADS_COLUMNS; NaN: none), fuse only


def prepare_run(flight: Any, forecast: Any, vehicle: Any, config: FilterConfig | None = None) -> RunInput:
    """Model inputs of one flight (``prepare_inputs``)."""
    from vairdata.estimation.inputs import prepare_inputs

    config = config or FilterConfig()
    inp = prepare_inputs(flight, forecast, vehicle, config)
    U = input_matrix(inp, tuple(vehicle.control_names))
    return RunInput(
        inp.time, U, inp.v_meas, inp.f_meas, inp.wind_sigma, inp.wind_scale_m, inp.wander,
    )


def run_long(run: RunInput, vehicle: Any, config: FilterConfig | None = None) -> CompactRun:
    """One (long) run on one core with the compact per-sample output."""
    config = config or FilterConfig()
    model = CompiledModel(vehicle, config, run.wind_sigma, run.wind_scale_m)
    dt_nom = float(np.median(np.diff(run.time))) if run.time.size > 1 else 0.01
    return CompactFilter(model, dt_nom).run(run.time, run.U, run.v_meas, run.f_meas)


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
            filt = CompactFilter(model, dt_nom)
            out = (np.empty((N, model.n)), np.empty((N, model.n)), np.empty((N, N_OUT)))
        assert out is not None
        skip = a - start
        rows = (out[0][a:b], out[1][a:b], out[2][a:b])
        filt.run(inp.time[skip:], U[skip:], inp.v_meas[skip:], inp.f_meas[skip:], rows)
    assert out is not None
    return CompactRun(t_all, *out)


# --- estimate's filter (method "ekf") in memory that grows with the output only ----------------------


@dataclass
class FilterOutput:
    """What ``estimate`` writes of a forward pass, per sample, in compact arrays (no (N, n, n))."""

    x: FloatArray  # (N, n) filtered state
    P_diag: FloatArray  # (N, n) diagonal of its covariance
    air: FloatArray  # (N, N_OUT) the air-data row (airdata.OUTPUTS)
    tas_body: FloatArray  # (N, 3) body TAS vector (Eq. 16)
    nis: FloatArray  # (N, 2) velocity, force
    innovation: FloatArray  # (N, 6)
    innovation_std: FloatArray  # (N, 6)
    ads_quality: NDArray[np.int64] | None = None  # (N,) ADS sensors excluded (fuse only)

    @classmethod
    def empty(cls, N: int, n: int, ads: bool = False) -> FilterOutput:
        """Unfilled buffers for ``N`` samples of ``n`` states (``ads``: with the four ADS units'
        NIS and innovations appended, and ``ads_quality``)."""
        e = np.empty
        g, m = (6, 10) if ads else (2, 6)
        return cls(e((N, n)), e((N, n)), e((N, N_OUT)), e((N, 3)), e((N, g)), e((N, m)), e((N, m)),
                   np.zeros(N, dtype=np.int64) if ads else None)  # fmt: skip


def prepare_run_chunked(
    flight: Any, forecast: Any, vehicle: Any, config: FilterConfig | None = None, chunk: int = 60000
) -> tuple[RunInput, dict[str, Any]]:
    """:func:`prepare_run` with the model inputs computed ``chunk`` samples at a time.

    The (N, nu) input matrix and the measurements are the only arrays the size of the log;
    the temporaries of the forecast interpolation and of the frames stay the size of a chunk.
    Returns the run and the attributes the estimate carries (``time_origin`` ...).
    """
    from vairdata.errors import InputError
    from vairdata.estimation.inputs import prepare_inputs, wander_angle

    config = config or FilterConfig()
    N = int(flight.sizes["time"])
    if N < 2:
        raise InputError("time must have at least two strictly increasing samples", field="time")
    chunk = max(int(chunk), 2)
    names = tuple(vehicle.control_names)
    time = np.asarray(flight["time"].values, dtype=float)
    frame = None
    if np.all(np.diff(time) > 0) and "lat" in flight and "lon" in flight:  # else prepare_inputs says why
        frame = wander_angle(time, flight["lat"].values, flight["lon"].values)  # of the whole log
    U = np.empty((N, len(names) + U_CTRL))
    v_meas, f_meas = np.empty((N, 3)), np.empty((N, 3))
    wind: tuple[FloatArray, FloatArray] | None = None
    attrs: dict[str, Any] = {}
    for a in range(0, N, chunk):
        b = min(N, a + chunk)
        start = a - 1 if b - a < 2 else a  # prepare_inputs wants two samples: take a predecessor
        rows = None if frame is None else (frame[0][start:b], frame[1][start:b])
        inp = prepare_inputs(flight.isel(time=slice(start, b)), forecast, vehicle, config, warn=a == 0,
                             wander=rows)  # fmt: skip
        skip = a - start
        U[a:b] = input_matrix(inp, names)[skip:]
        v_meas[a:b], f_meas[a:b] = inp.v_meas[skip:], inp.f_meas[skip:]
        if wind is None:
            wind, attrs = (inp.wind_sigma, inp.wind_scale_m), dict(inp.attrs)
    assert wind is not None
    alpha = None if frame is None else frame[0]
    ads = ads_readings(flight) if config.ads_fuse else None
    return RunInput(time, U, v_meas, f_meas, wind[0], wind[1], alpha, ads), attrs


def ads_readings(flight: Any) -> FloatArray:
    """The (N, 4) ADS readings of a log (:data:`vairdata.io.variables.ADS_COLUMNS`; a column the
    log lacks, or a non-finite reading: NaN, not fused)."""
    from vairdata.io.variables import ADS_COLUMNS

    N = int(flight.sizes["time"])
    out = np.full((N, len(ADS_COLUMNS)), np.nan)
    for i, c in enumerate(ADS_COLUMNS):
        if c in flight:
            v = np.asarray(flight[c].values, dtype=float)
            out[:, i] = np.where(np.isfinite(v), v, np.nan)
    return out


class FitPasses:
    """The turbulence fit's forward passes (:func:`vairdata.estimation.turbulence_fit.
    fit_turbulence_scale`) on the log averaged over blocks of ``k`` samples
    (:func:`~vairdata.estimation.turbulence_fit.fit_decimation`: 20 Hz).

    Block ``j`` is samples ``j k ... j k + k - 1``: its INS velocity and specific force are
    their means (NaN where one is NaN: withheld), its time and inputs those of its middle
    sample ``sel[j] = j k + k // 2`` (no lag for odd ``k``), and the pass's measurement noise
    that of a mean of ``k`` samples (:func:`~vairdata.estimation.turbulence_fit.
    averaged_noise_config`; the model's ADB program is shared, not compiled again). A last
    incomplete block is left out. Each pass starts from the prior, takes a Dryden intensity
    per block and returns a :class:`CompactRun` of the blocks (x, the diagonal of P), in the
    same buffers every time, through the driver every path runs
    (:func:`~vairdata.estimation.step.run_compact`)."""

    def __init__(
        self, model: CompiledModel, time: FloatArray, U: FloatArray, v_meas: FloatArray, f_meas: FloatArray,
        k: int = 1,
    ) -> None:  # fmt: skip
        import copy

        from vairdata.estimation.layout import settings_from_config
        from vairdata.estimation.turbulence_fit import averaged_noise_config

        k = max(1, int(k))
        M = time.shape[0] // k
        self.k = k
        self.sel = np.arange(M) * k + k // 2
        c = np.ascontiguousarray
        if k == 1:  # the log itself, not a copy (U's Dryden column is overwritten by each pass)
            self.time, self.U, self.v_meas, self.f_meas = time, U, v_meas, f_meas
        else:
            self.time, self.U = c(time[self.sel], dtype=float), c(U[self.sel], dtype=float)

            def block_mean(a: FloatArray) -> FloatArray:
                return c(np.asarray(a[: M * k], dtype=float).reshape(M, k, a.shape[1]).mean(axis=1))

            self.v_meas, self.f_meas = block_mean(v_meas), block_mean(f_meas)
            model = copy.copy(model)
            model.config = averaged_noise_config(model.config, k)
            model.settings = settings_from_config(model.config, model.wind_sigma, model.wind_scale_m)
        self.model = model
        n = model.n
        self.dt_nominal = float(np.median(np.diff(self.time))) if M > 1 else 0.01
        self.out = (np.empty((M, n)), np.empty((M, n)), np.empty((M, N_OUT)))
        self.count = 0

    def __call__(self, turb_sigma: FloatArray) -> CompactRun:
        self.count += 1
        self.U[:, U_TURB] = turb_sigma
        filt = CompactFilter(self.model, self.dt_nominal)
        return filt.run(self.time, self.U, self.v_meas, self.f_meas, self.out)


def filter_output(model: CompiledModel, run: RunInput, buffers: FilterOutput | None = None) -> FilterOutput:
    """The forward pass ``estimate`` writes (:class:`FilterOutput`) of a prepared run, from the
    prior; ``buffers``: a :class:`FilterOutput` of the run's shape to fill (reused)."""
    from vairdata.estimation.run import compiling, driver_array

    N, n = run.time.shape[0], model.n
    out = buffers or FilterOutput.empty(N, n, run.ads is not None)
    # without ADS readings both are None: the drivers then do not compile the ADS units
    ads = None if run.ads is None else np.ascontiguousarray(run.ads, dtype=float)
    ads_q = None if ads is None else out.ads_quality
    x, P = model.prior(run.v_meas[0], run.U[0])
    mem, aw, wk = model.scratch()
    dt_nom = float(np.median(np.diff(run.time))) if N > 1 else 0.01
    c = driver_array
    with compiling(run_compact):
        run_compact(
            c(run.time, dtype=float), c(run.U), c(run.v_meas, dtype=float), c(run.f_meas, dtype=float), x, P,
            dt_nom, model.settings, mem, model.prog, aw, wk, np.zeros(2),
            np.zeros(run.U.shape[1]), out.x, out.P_diag, out.air, out.tas_body, out.nis, out.innovation,
            out.innovation_std, ads, ads_q,
        )  # fmt: skip
    return out
