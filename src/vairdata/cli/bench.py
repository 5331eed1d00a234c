"""``vairdata bench``: the filter's speed, measured side by side in one run.

Figures (JSON keys with ``--json``):

- ``ekf_steps_per_s``: compiled kernel, full filter (default configuration: 19 states,
  consider aero errors, ADB tables), one core, over the bundled dtft1 flight;
- ``ekf_speedup_vs_filterpy``: FilterPy's ``ExtendedKalmanFilter`` driven with exactly our
  model (16 states, ADB surrogates, no gate: what FilterPy can express) against the kernel
  on the same configuration and log; their largest difference is reported too;
- ``stream_p99_us``: latency of one :class:`~vairdata.estimation.streaming.StreamingVad` step;
- ``batch_steps_per_s``: many runs at once (:func:`~vairdata.estimation.batch.run_batch`,
  lockstep: 32 runs on two threads, 16 per thread advanced together), default filter;
  ``batch64_*`` 64 runs (32 per thread); ``batch16_*`` 32 runs of the 16-state filter (no
  aero-error states); ``batch_per_run_*`` the one-run-per-thread batch;
- ``hour_peak_memory_gb``, ``hour_time_ratio``: a one-hour 100 Hz log (360,000 samples)
  estimated in a fresh process (peak resident memory), and its time over 6x the time of
  the first ten minutes;
- ``help_s``: ``vairdata --help`` in a fresh process.

Rates use the process CPU time where the wall clock is polluted by other work on the
machine (both are reported: ``*_cpu``/``*_wall``); the batch rate is wall clock (it uses
several threads) with its CPU time alongside.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import time
from typing import Any

import click

NAIVE_C_STEP_US = 2.0
"""The issue's figure for a naive C step of a 10-state, 6-measurement EKF with a small tanh model."""


def _machine() -> dict[str, Any]:
    model = platform.processor() or "unknown"
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, timeout=10).stdout
        for line in out.splitlines():
            if line.startswith("Model name:"):
                model = line.split(":", 1)[1].strip()
    except (OSError, subprocess.SubprocessError):
        pass
    commit = None
    try:  # the source's commit when run from a git checkout (None otherwise)
        src = os.path.dirname(os.path.abspath(__file__))
        rev = subprocess.run(["git", "-C", src, "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, timeout=10)  # fmt: skip
        commit = rev.stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        pass
    return {
        "cpu_model": model,
        "cpus": os.cpu_count(),
        "load_average": [round(x, 2) for x in os.getloadavg()],
        "python": platform.python_version(),
        "utc": time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime()),
        "commit": commit,
    }


_BUSY = "import time\nw = time.perf_counter()\nx = 0\nfor i in range(8_000_000):\n    x += i\n" + (
    "print(time.perf_counter() - w)"
)


def parallel_capacity() -> float:
    """Cores' worth of throughput the machine gives two processes at once (2.0: two free cores).

    One pure-Python busy loop alone, then two at once: ``2 t_alone / t_together``.
    """

    def run(k: int) -> float:
        procs = [subprocess.Popen([sys.executable, "-c", _BUSY], stdout=subprocess.PIPE, text=True)
                 for _ in range(k)]  # fmt: skip
        return max(float(p.communicate()[0]) for p in procs)

    alone = run(1)
    together = run(2)
    return 2.0 * alone / together


def _flight() -> Any:
    from vairdata.atmosphere.forecast_field import GridForecastField
    from vairdata.simulation.simulate import simulate

    r = simulate("dtft1", seed=1)
    return r.flight, GridForecastField.from_grid(r.forecast_grid)


def _timed(fn: Any, repeat: int = 3) -> tuple[float, float]:
    """Best (CPU, wall) seconds of ``repeat`` calls."""
    best_c, best_w = float("inf"), float("inf")
    for _ in range(repeat):
        c0, w0 = time.process_time(), time.perf_counter()
        fn()
        best_c = min(best_c, time.process_time() - c0)
        best_w = min(best_w, time.perf_counter() - w0)
    return best_c, best_w


def measure(quick: bool = False, hour: bool = True) -> dict[str, Any]:
    """All figures (see the module notes); ``quick`` shrinks every size (for tests)."""
    import numpy as np

    from vairdata.aero import load_vehicle
    from vairdata.estimation.config import FilterConfig
    from vairdata.estimation.inputs import VehicleAero, prepare_inputs
    from vairdata.estimation.kernel import ekf as kernel
    from vairdata.estimation.kernel.baseline import FilterPyBaseline, baseline_config, run_filterpy
    from vairdata.estimation.streaming import AtmosphereColumn, StreamingVad
    from vairdata.estimation.vad_ekf import VadEkf

    res: dict[str, Any] = {"machine": _machine(), "quick": quick}
    res["machine"]["parallel_capacity_cores"] = parallel_capacity()
    flight, forecast = _flight()
    vehicle = load_vehicle("X15")
    n_all = flight.sizes["time"]

    # --- full filter on the kernel ---------------------------------------------------
    cfg = FilterConfig()
    inp = prepare_inputs(flight, forecast, vehicle, cfg)
    model = kernel.CompiledModel(vehicle, cfg, inp.wind_sigma, inp.wind_scale_m)
    U = kernel.input_matrix(inp, model.control_names)
    ekf = VadEkf(cfg, VehicleAero(vehicle, cfg.representation), inp.wind_sigma, inp.wind_scale_m)
    n = 1500 if quick else n_all

    def run_full() -> None:
        kernel.run_ekf_fast(ekf, inp.time[:n], [], inp.v_meas[:n], inp.f_meas[:n], inp.turb_sigma[:n],
                            store_for_smoother=False, U=U[:n], model=model)  # fmt: skip

    run_full()  # compile / load the cache
    c, w = _timed(run_full)
    res["ekf_states"] = model.n
    res["ekf_steps_per_s"] = n / c
    res["ekf_steps_per_s_wall"] = n / w
    res["ekf_step_us_cpu"] = 1e6 * c / n
    res["ekf_step_vs_naive_c"] = res["ekf_step_us_cpu"] / NAIVE_C_STEP_US

    # --- FilterPy baseline, exactly our model ------------------------------------------
    bcfg = baseline_config()
    binp = prepare_inputs(flight, forecast, vehicle, bcfg)
    aero = VehicleAero(vehicle, bcfg.representation)
    n_fp = 300 if quick else 1500
    steps = binp.step_inputs()[:n_fp]
    args = (binp.time[:n_fp], steps, binp.v_meas[:n_fp], binp.f_meas[:n_fp], binp.turb_sigma[:n_fp])
    bekf = VadEkf(bcfg, aero, binp.wind_sigma, binp.wind_scale_m)
    x0, P0 = bekf.prior(binp.v_meas[0], float(binp.turb_sigma[0]))
    fp = FilterPyBaseline(bcfg, aero, binp.wind_sigma, binp.wind_scale_m)
    out: dict[str, Any] = {}

    def run_fp() -> None:
        out["fp"] = run_filterpy(fp, x0, P0, *args)

    c_fp, w_fp = _timed(run_fp, repeat=1)
    bmodel = kernel.CompiledModel(vehicle, bcfg, binp.wind_sigma, binp.wind_scale_m)
    bU = kernel.input_matrix(binp, bmodel.control_names)
    nb = binp.time.shape[0] if not quick else 1500

    def run_kernel_baseline() -> None:
        out["k"] = kernel.run_ekf_fast(
            bekf,
            binp.time[:nb],
            [],
            binp.v_meas[:nb],
            binp.f_meas[:nb],
            binp.turb_sigma[:nb],
            store_for_smoother=False,
            U=bU[:nb],
            model=bmodel,
        )

    run_kernel_baseline()
    c_k, w_k = _timed(run_kernel_baseline)
    xs, Ps = out["fp"]
    kx, kP = out["k"].x[:n_fp], out["k"].P[:n_fp]
    sd = np.sqrt(np.diagonal(Ps, axis1=1, axis2=2))
    err_x = float(np.max(np.abs(kx - xs) / np.maximum(np.abs(xs), sd)))
    err_P = float(np.max(np.abs(kP - Ps) / (sd[:, :, None] * sd[:, None, :])))
    res["filterpy_states"] = bmodel.n
    res["filterpy_step_us_cpu"] = 1e6 * c_fp / n_fp
    res["filterpy_step_us_wall"] = 1e6 * w_fp / n_fp
    res["kernel_baseline_step_us_cpu"] = 1e6 * c_k / nb
    res["ekf_speedup_vs_filterpy"] = (c_fp / n_fp) / (c_k / nb)
    res["ekf_speedup_vs_filterpy_wall"] = (w_fp / n_fp) / (w_k / nb)
    res["filterpy_max_rel_error_x"] = err_x
    res["filterpy_max_rel_error_P"] = err_P

    # --- streaming latency ---------------------------------------------------------------
    from vairdata.estimation.inputs import utc_times

    t0 = utc_times(flight["time"].values[:1], flight.attrs)[0]
    column = AtmosphereColumn.from_forecast(forecast, t0, float(flight["lat"][0]), float(flight["lon"][0]))
    vad = StreamingVad(vehicle, column, cfg, dt=float(np.median(np.diff(inp.time))))
    rows = np.stack(
        [
            np.asarray(flight[f].values, dtype=float) if f in flight else np.full(n_all, np.nan)
            for f in vad.fields
        ],
        axis=1,
    )
    ns = 1000 if quick else n_all
    sample = vad.new_sample()
    lat = np.empty(ns)
    for _rep in range(2):  # the first pass loads the compiled code
        vad.reset()
        c0 = time.process_time()
        for k in range(ns):
            sample[:] = rows[k]
            t1 = time.perf_counter_ns()
            vad.step(sample)
            lat[k] = time.perf_counter_ns() - t1
        c_stream = time.process_time() - c0
    lat_us = lat[10:] / 1e3
    res["stream_p50_us"] = float(np.percentile(lat_us, 50))
    res["stream_p99_us"] = float(np.percentile(lat_us, 99))
    res["stream_max_us"] = float(lat_us.max())
    res["stream_mean_us_cpu"] = 1e6 * c_stream / ns

    # --- batch ---------------------------------------------------------------------------
    res.update(_batch_figures(flight, forecast, vehicle, cfg, quick, res["ekf_steps_per_s"]))
    bcfg16 = FilterConfig(aero_error=False)
    b16 = _batch_figures(flight, forecast, vehicle, bcfg16, quick, None, per_run=False)
    res["batch16_states"] = b16["batch_states"]
    res["batch16_steps_per_s"] = b16["batch_steps_per_s"]
    res["batch16_step_us_cpu"] = b16["batch_step_us_cpu"]

    # --- one hour at 100 Hz --------------------------------------------------------------
    if hour:
        minutes = (1, 6) if quick else (10, 60)
        # median of several fresh processes: the short run is a fraction of a second of CPU,
        # and other jobs on a shared machine disturb single measurements by +-10 %
        children = {m: _best_child(m, 3) for m in minutes}
        small, big = children[minutes[0]], children[minutes[1]]
        ratio = big["estimate_cpu_s"] / ((minutes[1] / minutes[0]) * small["estimate_cpu_s"])
        res["hour_minutes"] = list(minutes)
        res["hour_samples"] = big["samples"]
        res["hour_peak_memory_gb"] = big["peak_rss_gb"]
        res["hour_time_s_cpu"] = big["estimate_cpu_s"]
        res["hour_time_s_wall"] = big["estimate_wall_s"]
        res["ten_min_time_s_cpu"] = small["estimate_cpu_s"]
        res["hour_time_ratio"] = ratio

    # --- vairdata --help -------------------------------------------------------------------
    from pathlib import Path

    script = Path(sys.executable).parent / "vairdata"
    cmd = (
        [str(script), "--help"] if script.exists() else [sys.executable, "-m", "vairdata.cli.main", "--help"]
    )
    best = float("inf")
    for _ in range(3):
        w0 = time.perf_counter()
        subprocess.run(cmd, capture_output=True, check=True)
        best = min(best, time.perf_counter() - w0)
    res["help_s"] = best
    res["targets"] = {
        "ekf_speedup_vs_filterpy": [">=", 30],
        "ekf_steps_per_s": [">=", 100000],
        "stream_p99_us": ["<=", 50],
        "batch_steps_per_s": [">=", 1000000],
        "hour_peak_memory_gb": ["<=", 1.5],
        "hour_time_ratio": ["within", [0.85, 1.15]],
        "help_s": ["<", 0.5],
    }
    return res


def _batch_figures(
    flight: Any, forecast: Any, vehicle: Any, cfg: Any, quick: bool, ekf_steps_per_s: float | None,
    per_run: bool = True,
) -> dict[str, Any]:  # fmt: skip
    """``batch_steps_per_s``: 32 copies of the flight through :func:`run_batch` on two threads.

    The default lockstep batch (16 runs per thread advanced together), best wall clock of
    three calls, with its CPU time per step; with ``per_run`` also the one-run-per-thread
    batch (``lockstep=False``) on the same runs and the lockstep batch of 64 runs (32 per
    thread: full groups of ``lockstep.LANES``). Wall clock includes everything ``run_batch``
    does: its set-up (compiled ADB, per-run configuration, the lane self-check) and the
    fresh output arrays (the lockstep batch reads the runs' inputs in place).
    """
    from vairdata.estimation.batch import prepare_run, run_batch

    run0 = prepare_run(flight, forecast, vehicle, cfg)
    if quick:
        run0.time, run0.U, run0.v_meas, run0.f_meas = (
            run0.time[:800],
            run0.U[:800],
            run0.v_meas[:800],
            run0.f_meas[:800],
        )
    n_runs = 4 if quick else 32
    runs = [run0] * n_runs
    total = sum(r.time.shape[0] for r in runs)
    out: dict[str, Any] = {"batch_runs": n_runs, "batch_threads": 2, "batch_states": int(run0.x0.shape[0])}
    run_batch(runs[:2], vehicle, cfg, threads=2)  # compile / load
    c_b, w_b = _timed(lambda: run_batch(runs, vehicle, cfg, threads=2), repeat=3)
    out["batch_steps_per_s"] = total / w_b
    out["batch_steps_per_s_cpu"] = total / c_b  # per CPU-second (all threads)
    out["batch_step_us_cpu"] = 1e6 * c_b / total
    if per_run:
        run_batch(runs[:2], vehicle, cfg, threads=2, lockstep=False)
        c_p, w_p = _timed(lambda: run_batch(runs, vehicle, cfg, threads=2, lockstep=False), repeat=2)
        out["batch_per_run_steps_per_s"] = total / w_p
        out["batch_per_run_step_us_cpu"] = 1e6 * c_p / total
    if per_run and not quick:
        # twice the runs: 32 per thread, i.e. full lockstep groups of LANES = 32
        runs64 = [run0] * (2 * n_runs)
        c_6, w_6 = _timed(lambda: run_batch(runs64, vehicle, cfg, threads=2), repeat=3)
        out["batch64_steps_per_s"] = 2 * total / w_6
        out["batch64_step_us_cpu"] = 1e6 * c_6 / (2 * total)
    if ekf_steps_per_s:
        # wall-clock rate over what two cores of the single-run kernel would give
        out["batch_vs_two_scalar_cores"] = out["batch_steps_per_s"] / (2.0 * ekf_steps_per_s)
    return out


def _best_child(minutes: int, repeat: int) -> dict[str, Any]:
    """The run of median CPU time over ``repeat`` fresh processes (peak memory: the largest).

    The median, not the minimum: on a shared machine the short run's minimum is a lucky
    draw the long run (the sum of many such stretches) cannot have.
    """
    runs = sorted((_child(minutes) for _ in range(repeat)), key=lambda r: float(r["estimate_cpu_s"]))
    best = runs[len(runs) // 2]
    best["peak_rss_gb"] = max(float(r["peak_rss_gb"]) for r in runs)
    best["repeats"] = repeat
    return best


def _child(minutes: int) -> dict[str, Any]:
    """Run :func:`hour_child` in a fresh interpreter (its own peak memory)."""
    code = (
        "import json; from vairdata.cli.bench import hour_child; "
        f"print(json.dumps(hour_child({int(minutes)})))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return dict(json.loads(out.stdout.strip().splitlines()[-1]))


def hour_child(minutes: int) -> dict[str, Any]:
    """Estimate a ``minutes``-long 100 Hz log in this process; CPU time and peak memory.

    The log is the dtft1 flight (70 s) repeated with the time running on (a synthetic
    long log: the filter re-converges at each seam; this measures cost, not accuracy).
    The forecast is the column at the release point (time-independent, so the long log
    stays inside it). Timed: :func:`vairdata.estimation.batch.estimate_long`, i.e. the model
    inputs (``prepare_inputs``: forecast sampling, gravity, attitude matrices) and the
    compiled filter with its per-sample air data, in chunks of 60,000 samples.
    """
    import resource

    import numpy as np
    import xarray as xr

    from vairdata.aero import load_vehicle
    from vairdata.estimation.batch import estimate_long
    from vairdata.estimation.config import FilterConfig
    from vairdata.estimation.inputs import utc_times
    from vairdata.estimation.streaming import AtmosphereColumn

    flight, forecast = _flight()
    vehicle = load_vehicle("X15")
    t0 = utc_times(flight["time"].values[:1], flight.attrs)[0]
    column = AtmosphereColumn.from_forecast(forecast, t0, float(flight["lat"][0]), float(flight["lon"][0]))
    N = int(minutes * 60 * 100)
    n0 = flight.sizes["time"]
    reps = -(-N // n0)
    dt = float(np.median(np.diff(flight["time"].values)))
    data = {}
    for name, var in flight.data_vars.items():
        if var.dims == ("time",):
            data[name] = (("time",), np.tile(np.asarray(var.values), reps)[:N], dict(var.attrs))
    long = xr.Dataset(
        data, coords={"time": ("time", np.arange(N) * dt, {"units": "s"})}, attrs=dict(flight.attrs)
    )
    del flight
    cfg = FilterConfig()
    # warm the compiled code on a short slice (not timed)
    estimate_long(long.isel(time=slice(0, 200)), column, vehicle, cfg)
    c0, w0 = time.process_time(), time.perf_counter()
    result = estimate_long(long, column, vehicle, cfg)
    c2, w2 = time.process_time(), time.perf_counter()
    assert result.air.shape[0] == N
    peak_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return {
        "samples": N,
        "estimate_cpu_s": c2 - c0,
        "estimate_wall_s": w2 - w0,
        "peak_rss_gb": peak_kb / 1024**2,
    }


def _report(res: dict[str, Any]) -> str:
    lines = [f"machine: {res['machine']['cpu_model']}, {res['machine']['cpus']} CPUs, "
             f"load {res['machine']['load_average']}, "
             f"two processes get {res['machine']['parallel_capacity_cores']:.2f} cores"]  # fmt: skip
    targets = res["targets"]
    for key, (op, goal) in targets.items():
        if key not in res:
            continue
        v = res[key]
        if op == ">=":
            ok = v >= goal
        elif op == "<=":
            ok = v <= goal
        elif op == "<":
            ok = v < goal
        else:
            ok = goal[0] <= v <= goal[1]
        lines.append(f"{key:28s} {v:14.4g}   target {op} {goal}   {'ok' if ok else 'NOT MET'}")
    for key in ("ekf_step_us_cpu", "ekf_step_vs_naive_c", "filterpy_step_us_cpu",
                "kernel_baseline_step_us_cpu",
                "filterpy_max_rel_error_x", "filterpy_max_rel_error_P", "stream_p50_us", "stream_max_us",
                "batch_steps_per_s_cpu", "batch_step_us_cpu", "batch_per_run_steps_per_s",
                "batch64_steps_per_s", "batch64_step_us_cpu", "batch16_steps_per_s", "batch16_step_us_cpu",
                "hour_time_s_cpu", "ten_min_time_s_cpu"):  # fmt: skip
        if key in res:
            lines.append(f"  {key:26s} {res[key]:14.4g}")
    return "\n".join(lines)


@click.command("bench")
@click.option("--json", "as_json", is_flag=True, help="Print the figures as JSON.")
@click.option("--quick", is_flag=True, help="Small sizes (seconds, for tests); figures not representative.")
@click.option("--no-hour", is_flag=True, help="Skip the one-hour log (two child processes, about a minute).")
def bench(as_json: bool, quick: bool, no_hour: bool) -> None:
    """Measure the filter's speed: kernel, FilterPy baseline, streaming, batch, long log, --help."""
    res = measure(quick=quick, hour=not no_hour)
    click.echo(json.dumps(res, indent=2) if as_json else _report(res))
