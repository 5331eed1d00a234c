"""``vairdata bench``: the filter's speed, measured side by side in one run.

Figures (JSON keys with ``--json``):

- ``ekf_steps_per_s``: the compiled filter (:mod:`vairdata.estimation.step`), default
  configuration (19 states, consider aero errors, ADB tables), one core, over the dtft1 flight;
- ``ekf_speedup_vs_filterpy``: FilterPy's ``ExtendedKalmanFilter`` driven with exactly our
  model (``benchmarks/filterpy_baseline.py`` with the numpy oracle of ``tests/oracle``: 16
  states, ADB surrogates, no gate, what FilterPy can express) against the compiled filter
  on the same configuration and log (``kernel_baseline_step_us_cpu``, the yardstick of a
  run: a fixed workload of the compiled filter); their largest difference is reported too.
  Measured only from a source checkout with filterpy installed (the test extra);
- ``stream_p99_us``: latency of one :class:`~vairdata.estimation.streaming.StreamingVad` step;
- ``cold_start_s``, ``warm_estimate_s``: ``vairdata estimate`` of the demo flight (dtft1
  seed 1, its GRIB2 forecast) in a fresh process, with an empty numba cache (the filter is
  compiled) and then with that cache (loaded); wall clock, and (``_cpu``) the process's CPU
  time with its children (user + system), which other jobs of a loaded host do not enter;
- ``hour_peak_memory_gb``, ``hour_time_ratio``: a one-hour 100 Hz log (360,000 samples)
  estimated in a fresh process (peak resident memory), and its time over 6x the time of
  the first ten minutes;
- ``help_s``: ``vairdata --help`` in a fresh process.

Rates use the process CPU time where the wall clock is polluted by other work on the
machine (both are reported: ``*_cpu``/``*_wall``); the start-up figures are wall clock.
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
    from vairdata.estimation.inputs import prepare_inputs
    from vairdata.estimation.run import CompiledModel, input_matrix, run_filter
    from vairdata.estimation.streaming import AtmosphereColumn, StreamingVad

    res: dict[str, Any] = {"machine": _machine(), "quick": quick}
    res["machine"]["parallel_capacity_cores"] = parallel_capacity()
    flight, forecast = _flight()
    vehicle = load_vehicle("X15")
    n_all = flight.sizes["time"]

    # --- full filter ------------------------------------------------------------------------
    cfg = FilterConfig()
    inp = prepare_inputs(flight, forecast, vehicle, cfg)
    model = CompiledModel(vehicle, cfg, inp.wind_sigma, inp.wind_scale_m)
    U = input_matrix(inp, model.control_names)
    n = 1500 if quick else n_all

    def run_full() -> None:
        run_filter(model, inp.time[:n], U[:n], inp.v_meas[:n], inp.f_meas[:n])

    run_full()  # compile / load the cache
    c, w = _timed(run_full)
    res["ekf_states"] = model.n
    res["ekf_steps_per_s"] = n / c
    res["ekf_steps_per_s_wall"] = n / w
    res["ekf_step_us_cpu"] = 1e6 * c / n
    res["ekf_step_vs_naive_c"] = res["ekf_step_us_cpu"] / NAIVE_C_STEP_US

    # --- FilterPy baseline, exactly our model (from a source checkout) -------------------------
    res.update(_filterpy_figures(flight, forecast, vehicle, quick))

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

    # --- cold start and warm estimate of the demo flight --------------------------------------
    if not quick:
        res.update(_start_figures())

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
        "cold_start_s": ["<=", 20],
        "warm_estimate_s": ["<=", 3],
        "hour_peak_memory_gb": ["<=", 1.5],
        "hour_time_ratio": ["within", [0.85, 1.15]],
        "help_s": ["<", 0.5],
    }
    return res


def _filterpy_figures(flight: Any, forecast: Any, vehicle: Any, quick: bool) -> dict[str, Any]:
    """FilterPy's EKF with our model against the compiled filter on the baseline configuration.

    The baseline lives in the source tree (``benchmarks/filterpy_baseline.py``, with the numpy
    oracle of ``tests/oracle``); filterpy is a test extra. Elsewhere: no figure, and a note.
    """
    import importlib.util
    from pathlib import Path

    import numpy as np

    from vairdata.estimation.inputs import prepare_inputs
    from vairdata.estimation.run import CompiledModel, input_matrix, prior, run_filter

    root = Path(__file__).resolve().parents[3]
    path = root / "benchmarks" / "filterpy_baseline.py"
    if not path.is_file() or importlib.util.find_spec("filterpy") is None:
        note = "not measured: needs a source checkout and filterpy (pip install -e '.[test]')"
        return {"filterpy_note": note}
    spec = importlib.util.spec_from_file_location("vairdata_filterpy_baseline", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    bcfg = mod.baseline_config()
    binp = prepare_inputs(flight, forecast, vehicle, bcfg)
    n_fp = 300 if quick else 1500
    x0, P0 = prior(bcfg, binp.wind_sigma, binp.v_meas[0], float(binp.turb_sigma[0]))
    fp = mod.FilterPyBaseline(bcfg, mod.VehicleAero(vehicle, bcfg.representation), binp.wind_sigma,
                              binp.wind_scale_m)  # fmt: skip
    steps = mod.step_inputs(binp)[:n_fp]
    args = (binp.time[:n_fp], steps, binp.v_meas[:n_fp], binp.f_meas[:n_fp], binp.turb_sigma[:n_fp])
    out: dict[str, Any] = {}

    def run_fp() -> None:
        out["fp"] = mod.run_filterpy(fp, x0, P0, *args)

    c_fp, w_fp = _timed(run_fp, repeat=1)
    bmodel = CompiledModel(vehicle, bcfg, binp.wind_sigma, binp.wind_scale_m)
    bU = input_matrix(binp, bmodel.control_names)
    nb = binp.time.shape[0] if not quick else 1500

    def run_kernel_baseline() -> None:
        out["k"] = run_filter(bmodel, binp.time[:nb], bU[:nb], binp.v_meas[:nb], binp.f_meas[:nb])

    run_kernel_baseline()
    c_k, w_k = _timed(run_kernel_baseline)
    xs, Ps = out["fp"]
    kx, kP = out["k"].x[:n_fp], out["k"].P[:n_fp]
    sd = np.sqrt(np.diagonal(Ps, axis1=1, axis2=2))
    return {
        "filterpy_states": bmodel.n,
        "filterpy_step_us_cpu": 1e6 * c_fp / n_fp,
        "filterpy_step_us_wall": 1e6 * w_fp / n_fp,
        "kernel_baseline_step_us_cpu": 1e6 * c_k / nb,
        "ekf_speedup_vs_filterpy": (c_fp / n_fp) / (c_k / nb),
        "ekf_speedup_vs_filterpy_wall": (w_fp / n_fp) / (w_k / nb),
        "filterpy_max_rel_error_x": float(np.max(np.abs(kx - xs) / np.maximum(np.abs(xs), sd))),
        "filterpy_max_rel_error_P": float(np.max(np.abs(kP - Ps) / (sd[:, :, None] * sd[:, None, :]))),
    }


def _start_figures() -> dict[str, Any]:
    """``cold_start_s`` and ``warm_estimate_s``: ``vairdata estimate`` of the demo flight in a
    fresh process, first with an empty numba cache (``NUMBA_CACHE_DIR``: a new folder, so the
    user's cache is untouched), then with the cache that run left."""
    import tempfile
    from pathlib import Path

    from vairdata.simulation.simulate import simulate, write_result

    with tempfile.TemporaryDirectory(prefix="vairdata-bench-") as tmp:
        run = Path(tmp) / "run"
        write_result(simulate("dtft1", seed=1), run)
        cache = Path(tmp) / "numba-cache"
        cache.mkdir()
        env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
        script = Path(sys.executable).parent / "vairdata"
        exe = [str(script)] if script.exists() else [sys.executable, "-m", "vairdata.cli.main"]
        import resource

        times, cpu = [], []
        for k in range(2):
            out = Path(tmp) / f"est{k}.nc"
            cmd = [*exe, "-q", "estimate", str(run / "flight.nc"), "--forecast", str(run / "forecast.grib2"),
                   "--vehicle", "X15", "--out", str(out)]  # fmt: skip
            r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
            w0 = time.perf_counter()
            subprocess.run(cmd, capture_output=True, check=True, env=env)
            times.append(time.perf_counter() - w0)
            r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpu.append(r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime)
    return {"cold_start_s": times[0], "warm_estimate_s": times[1], "cold_start_s_cpu": cpu[0],
            "warm_estimate_s_cpu": cpu[1]}  # fmt: skip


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
                "hour_time_s_cpu", "ten_min_time_s_cpu",
                "cold_start_s_cpu", "warm_estimate_s_cpu"):  # fmt: skip
        if key in res:
            lines.append(f"  {key:26s} {res[key]:14.4g}")
    return "\n".join(lines)


@click.command("bench")
@click.option("--json", "as_json", is_flag=True, help="Print the figures as JSON.")
@click.option("--quick", is_flag=True, help="Small sizes (seconds, for tests); figures not representative.")
@click.option("--no-hour", is_flag=True, help="Skip the one-hour log (two child processes, about a minute).")
def bench(as_json: bool, quick: bool, no_hour: bool) -> None:
    """Measure the filter's speed: compiled filter, FilterPy baseline, streaming, cold start, long log,
    --help."""
    res = measure(quick=quick, hour=not no_hour)
    click.echo(json.dumps(res, indent=2) if as_json else _report(res))
