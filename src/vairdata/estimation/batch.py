"""Batch estimation: many runs (Monte Carlo) through the compiled kernel at once.

The runs are filtered in parallel (numba threads, no pickling, no process start-up) into
one set of output arrays with offsets: by default one group of runs per thread, each
group advanced several runs at a time in lockstep with the run index as the innermost,
vectorised dimension (:mod:`vairdata.estimation.kernel.lockstep`, reading every run's
input arrays in place); or (``lockstep=False``, the inputs concatenated first) one run
per ``prange`` iteration, each the forward pass of
:func:`vairdata.estimation.kernel.ekf.run_kernel`. Both are the prediction and update of
``VadEkf`` and store only what a campaign needs per sample:
the state, the diagonal of its covariance and the air-data row of
:data:`vairdata.estimation.streaming.OUTPUTS` (alpha, beta, Mach, TAS, winds, 1-sigma,
quality), so memory stays linear and small (about 0.4 kB per sample for 19 states).

The same single-run routine estimates long logs (:func:`run_long`): one hour at 100 Hz
is 360,000 samples, about 150 MB of results.

>>> inputs = [prepare_run(flight, forecast, vehicle, cfg) for flight, forecast in runs]  # doctest: +SKIP
>>> results = run_batch(inputs, vehicle, cfg, threads=2)
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit, prange
from numpy.typing import NDArray

from vairdata.estimation.config import FilterConfig
from vairdata.estimation.kernel import ekf as K  # noqa: N812
from vairdata.estimation.kernel.aero_program import MAX_TABLE_DIM, N_SCRATCH
from vairdata.estimation.streaming import N_OUT, OUTPUTS, air_data_out

FloatArray = NDArray[np.float64]


@dataclass
class RunInput:
    """One run, ready for the kernel."""

    time: FloatArray  # (N,)
    U: FloatArray  # (N, nu) input matrix (kernel.ekf.U_COLUMNS + controls)
    v_meas: FloatArray  # (N, 3)
    f_meas: FloatArray  # (N, 3)
    x0: FloatArray  # (n,)
    P0: FloatArray  # (n, n)
    wind_sigma: FloatArray  # (2,)
    wind_scale_m: FloatArray  # (2,)
    sigma_temperature: float = 1.0


@dataclass
class RunResult:
    """Filtered states, the diagonal of their covariance and the air-data rows of one run."""

    time: FloatArray
    x: FloatArray  # (N, n)
    P_diag: FloatArray  # (N, n)
    air: FloatArray  # (N, len(OUTPUTS))

    def __getitem__(self, name: str) -> FloatArray:
        """An air-data column by its contract name (``alpha``, ``tas_std``, ``quality`` ...)."""
        return self.air[:, OUTPUTS.index(name)]


def prepare_run(flight: Any, forecast: Any, vehicle: Any, config: FilterConfig | None = None) -> RunInput:
    """Model inputs of one flight (``prepare_inputs``) and the Python filter's prior."""
    from vairdata.estimation.inputs import VehicleAero, prepare_inputs
    from vairdata.estimation.vad_ekf import VadEkf

    config = config or FilterConfig()
    inp = prepare_inputs(flight, forecast, vehicle, config)
    U = K.input_matrix(inp, tuple(vehicle.control_names))
    ekf = VadEkf(config, VehicleAero(vehicle, config.representation), inp.wind_sigma, inp.wind_scale_m)
    x0, P0 = ekf.prior(inp.v_meas[0], float(inp.turb_sigma[0]))
    return RunInput(
        inp.time,
        U,
        inp.v_meas,
        inp.f_meas,
        x0,
        P0,
        inp.wind_sigma,
        inp.wind_scale_m,
        config.sigma_temperature,
    )


@njit(cache=True)
def _run_air(
    time: FloatArray,
    U: FloatArray,
    v_meas: FloatArray,
    f_meas: FloatArray,
    x: FloatArray,
    P: FloatArray,
    dt_nominal: float,
    cfg: FloatArray,
    flags: Any,
    prog: Any,
    others: FloatArray,
    n_reg: int,
    n_vars: int,
    sigma_t: float,
    x_out: FloatArray,
    Pd_out: FloatArray,
    air_out: FloatArray,
) -> None:
    """Forward pass of one run (as ``run_kernel``), storing x, diag(P) and the air data."""
    n = x.shape[0]
    carry = (np.zeros(K.N_SCAL), np.zeros(3), np.zeros((3, n)), np.zeros(2), np.zeros(U.shape[1]))
    _run_air_resume(time, U, v_meas, f_meas, x, P, dt_nominal, cfg, flags, prog, others, n_reg, n_vars,
                    sigma_t, x_out, Pd_out, air_out, carry)  # fmt: skip


@njit(cache=True)
def _run_air_resume(
    time: FloatArray,
    U: FloatArray,
    v_meas: FloatArray,
    f_meas: FloatArray,
    x: FloatArray,
    P: FloatArray,
    dt_nominal: float,
    cfg: FloatArray,
    flags: Any,
    prog: Any,
    others: FloatArray,
    n_reg: int,
    n_vars: int,
    sigma_t: float,
    x_out: FloatArray,
    Pd_out: FloatArray,
    air_out: FloatArray,
    carry: Any,
) -> None:
    """:func:`_run_air` over one chunk of a log, resuming from ``carry``.

    ``carry = (filter scalars, cached force, cached force Jacobian, (started, t_prev),
    u_prev)``: a chunk after the first starts with the prediction from the previous
    chunk's last sample, so chunked and whole runs are the same filter.
    """
    N, n = time.shape[0], x.shape[0]
    s, cache_f, cache_H, tp, u_prev = carry
    aw = (
        np.zeros(n_reg),
        np.zeros((n_reg, 4)),
        np.zeros((n_vars, 5)),
        np.zeros(N_SCRATCH),
        np.zeros(MAX_TABLE_DIM, dtype=np.int64),
        np.zeros((5, 3)),
        np.zeros(3),
        np.zeros((3, 3)),
    )
    w = K.filter_workspace(n)
    F = np.eye(n)
    for k in range(N):
        if k > 0:
            dt = time[k] - time[k - 1]
            K.predict(dt, U[k - 1], x, P, F, s, cache_f, cache_H, cfg, flags, prog, others, aw, w)
        elif tp[0] != 0.0:
            dt = time[0] - tp[1]
            K.predict(dt, u_prev, x, P, F, s, cache_f, cache_H, cfg, flags, prog, others, aw, w)
        else:
            dt = dt_nominal
        q = K.update(
            dt, U[k], v_meas[k], f_meas[k], x, P, s, cache_f, cache_H, cfg, flags, prog, others, aw, w
        )
        for i in range(n):
            x_out[k, i] = x[i]
            Pd_out[k, i] = P[i, i]
        air_data_out(x, P, U[k], sigma_t, q, air_out[k])
    if N > 0:
        tp[0] = 1.0
        tp[1] = time[N - 1]
        for i in range(u_prev.shape[0]):
            u_prev[i] = U[N - 1, i]


@njit(cache=True, parallel=True)
def _batch(
    offsets: Any,
    time: FloatArray,
    U: FloatArray,
    v_meas: FloatArray,
    f_meas: FloatArray,
    x0: FloatArray,
    P0: FloatArray,
    dt_nominal: FloatArray,
    cfgs: FloatArray,
    flags: Any,
    prog: Any,
    others: FloatArray,
    n_reg: int,
    n_vars: int,
    sigma_t: FloatArray,
    x_out: FloatArray,
    Pd_out: FloatArray,
    air_out: FloatArray,
) -> None:
    for r in prange(offsets.shape[0] - 1):
        a, b = offsets[r], offsets[r + 1]
        _run_air(
            time[a:b], U[a:b], v_meas[a:b], f_meas[a:b], x0[r].copy(), P0[r].copy(), dt_nominal[r], cfgs[r],
            flags, prog, others, n_reg, n_vars, sigma_t[r], x_out[a:b], Pd_out[a:b], air_out[a:b],
        )  # fmt: skip


def run_batch(
    runs: list[RunInput],
    vehicle: Any,
    config: FilterConfig | None = None,
    threads: int | None = None,
    *,
    lockstep: bool = True,
    lanes: int | None = None,
) -> list[RunResult]:
    """Filter many runs of one vehicle and configuration in parallel (numba threads).

    Parameters
    ----------
    runs
        Prepared runs (:func:`prepare_run`); their lengths may differ.
    vehicle
        The vehicle (its ADB is compiled once for all runs).
    config
        Filter settings shared by the runs (the wind-error model is per run).
    threads
        Number of threads (default: numba's, i.e. the cores).
    lockstep
        ``True`` (default): the runs are dealt into one group per thread and each group is
        filtered ``lanes`` runs at a time in lockstep
        (:mod:`vairdata.estimation.kernel.lockstep`, vectorised across the runs);
        ``False``: one scalar run per ``prange`` iteration (the kernel of ``run_long``).
        Both give the scalar kernel's numbers to rounding (about 1e-13 relative).
    lanes
        Runs in lockstep per group (default :data:`~vairdata.estimation.kernel.lockstep.LANES`,
        fewer if a group has fewer runs).
    """
    import numba

    from vairdata.estimation.kernel import lockstep as LS  # noqa: N812

    config = config or FilterConfig()
    if not runs:
        return []
    model = K.CompiledModel(vehicle, config, runs[0].wind_sigma, runs[0].wind_scale_m)
    lengths = np.array([r.time.shape[0] for r in runs], dtype=np.int64)
    offsets = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
    total, n = int(offsets[-1]), model.n
    x0, P0 = np.stack([r.x0 for r in runs]), np.stack([r.P0 for r in runs])
    # per-run scalars, computed once per distinct array (Monte Carlo runs often share them)
    dt_memo: dict[int, float] = {}
    cfg_memo: dict[bytes, FloatArray] = {}
    dt_nom, cfg_rows = np.empty(len(runs)), []
    for q, r in enumerate(runs):
        if id(r.time) not in dt_memo:
            dt_memo[id(r.time)] = float(np.median(np.diff(r.time))) if r.time.size > 1 else 0.01
        dt_nom[q] = dt_memo[id(r.time)]
        key = (
            np.asarray(r.wind_sigma, dtype=float).tobytes()
            + np.asarray(r.wind_scale_m, dtype=float).tobytes()
        )
        if key not in cfg_memo:
            cfg_memo[key] = K.config_vectors(config, r.wind_sigma, r.wind_scale_m)[0]
        cfg_rows.append(cfg_memo[key])
    cfgs = np.stack(cfg_rows)
    sig_t = np.array([r.sigma_temperature for r in runs])
    x_out, Pd_out, air_out = np.empty((total, n)), np.empty((total, n)), np.empty((total, N_OUT))
    old = numba.get_num_threads()
    n_threads = old if threads is None else max(1, min(int(threads), int(numba.config.NUMBA_NUM_THREADS)))  # type: ignore[attr-defined]
    numba.set_num_threads(n_threads)
    try:
        model_args = (
            model.flags,
            model.prog,
            model.program.other_values,
            model.program.n_reg,
            model.program.n_vars,
        )
        if lockstep:
            # the kernel reads each run's arrays where they are (no concatenated copy of the inputs)
            addr, keep = LS.run_addresses(runs)
            nu = int(runs[0].U.shape[1])
            groups, gptr = LS.split_groups(lengths, n_threads)
            max_lanes = LS.LANES if lanes is None else max(1, int(lanes))
            lane_counts = np.minimum(np.diff(gptr), max_lanes).astype(np.int64)
            fptr, fcol = LS.f_pattern(n)
            hcols, est = LS.h_columns(n), LS.estimated_states(config, n)
            lane_adb = LS.lane_force_agrees(model, runs[0])
            LS.run_groups(groups, gptr, offsets, addr, nu, x0, P0, dt_nom, cfgs, *model_args, sig_t, fptr,
                          fcol, hcols, est, x_out, Pd_out, air_out, lane_counts, lane_adb)  # fmt: skip
            del keep
        else:
            cat = np.concatenate
            time, U = cat([r.time for r in runs]), cat([r.U for r in runs])
            v_meas, f_meas = cat([r.v_meas for r in runs]), cat([r.f_meas for r in runs])
            _batch(offsets, time, U, v_meas, f_meas, x0, P0, dt_nom, cfgs, *model_args, sig_t, x_out, Pd_out,
                   air_out)  # fmt: skip
    finally:
        numba.set_num_threads(old)
    return [
        RunResult(r.time, x_out[a:b], Pd_out[a:b], air_out[a:b])
        for r, (a, b) in zip(runs, itertools.pairwise(offsets), strict=True)
    ]


def run_long(run: RunInput, vehicle: Any, config: FilterConfig | None = None) -> RunResult:
    """One (long) run on one core with the compact per-sample output of :func:`run_batch`."""
    config = config or FilterConfig()
    model = K.CompiledModel(vehicle, config, run.wind_sigma, run.wind_scale_m)
    N, n = run.time.shape[0], model.n
    x_out, Pd_out, air_out = np.empty((N, n)), np.empty((N, n)), np.empty((N, N_OUT))
    dt_nom = float(np.median(np.diff(run.time))) if N > 1 else 0.01
    _run_air(
        np.ascontiguousarray(run.time), np.ascontiguousarray(run.U), np.ascontiguousarray(run.v_meas),
        np.ascontiguousarray(run.f_meas), run.x0.copy(), run.P0.copy(), dt_nom, model.cfg, model.flags,
        model.prog, model.program.other_values, model.program.n_reg, model.program.n_vars,
        float(run.sigma_temperature), x_out, Pd_out, air_out,
    )  # fmt: skip
    return RunResult(run.time, x_out, Pd_out, air_out)


def estimate_long(
    flight: Any, forecast: Any, vehicle: Any, config: FilterConfig | None = None, chunk: int = 60000
) -> RunResult:
    """A long log through the compiled filter in chunks of ``chunk`` samples.

    The model inputs (``prepare_inputs``) are computed chunk by chunk and the filter carries
    its state across the chunks, so the result equals one whole run (:func:`run_long` of
    :func:`prepare_run`) while the temporaries stay the size of a chunk: memory and time
    grow linearly with the log. Returns the compact per-sample result.
    """
    from vairdata.estimation.inputs import VehicleAero, prepare_inputs
    from vairdata.estimation.vad_ekf import VadEkf

    config = config or FilterConfig()
    N = int(flight.sizes["time"])
    if N < 2:
        from vairdata.errors import InputError

        raise InputError("time must have at least two strictly increasing samples", field="time")
    chunk = max(int(chunk), 2)
    t_all = np.asarray(flight["time"].values, dtype=float)
    dt_nom = float(np.median(np.diff(t_all)))
    names = tuple(vehicle.control_names)
    model: K.CompiledModel | None = None
    x: Any = None
    P: Any = None
    carry: Any = None
    x_out: Any = None
    Pd_out: Any = None
    air_out: Any = None
    sig_t = float(config.sigma_temperature)
    for a in range(0, N, chunk):
        b = min(N, a + chunk)
        if b - a < 2:  # prepare_inputs wants two samples: take the last one with its predecessor
            a -= 1
        inp = prepare_inputs(flight.isel(time=slice(a, b)), forecast, vehicle, config)
        U = K.input_matrix(inp, names)
        if model is None:
            model = K.CompiledModel(vehicle, config, inp.wind_sigma, inp.wind_scale_m)
            ekf = VadEkf(
                config, VehicleAero(vehicle, config.representation), inp.wind_sigma, inp.wind_scale_m
            )
            x0, P0 = ekf.prior(inp.v_meas[0], float(inp.turb_sigma[0]))
            x, P = np.array(x0, dtype=float), np.array(P0, dtype=float)
            n = model.n
            carry = (np.zeros(K.N_SCAL), np.zeros(3), np.zeros((3, n)), np.zeros(2), np.zeros(U.shape[1]))
            x_out, Pd_out, air_out = np.empty((N, n)), np.empty((N, n)), np.empty((N, N_OUT))
        skip = 1 if (a > 0 and carry[3][0] != 0.0 and float(inp.time[0]) == float(carry[3][1])) else 0
        sl = slice(a + skip, b)
        _run_air_resume(
            np.ascontiguousarray(inp.time[skip:]), np.ascontiguousarray(U[skip:]),
            np.ascontiguousarray(inp.v_meas[skip:]), np.ascontiguousarray(inp.f_meas[skip:]), x, P, dt_nom,
            model.cfg, model.flags, model.prog, model.program.other_values, model.program.n_reg,
            model.program.n_vars, sig_t, x_out[sl], Pd_out[sl], air_out[sl], carry,
        )  # fmt: skip
    return RunResult(t_all, x_out, Pd_out, air_out)
