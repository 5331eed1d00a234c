"""CPU time of the compiled filter step and of the streaming step on the dtft1 flight (warm cache).

One JSON line: ``step_us_cpu`` (``CompactFilter`` over the flight, best of 5),
``stream_mean_us_cpu``, ``stream_p50_us``, ``stream_p99_us`` (``StreamingVad`` over the
flight, third pass). For same-host comparisons of two source trees, alternate fresh processes::

    for t in old new old new; do PYTHONPATH=$t/src python benchmarks/step_and_stream.py; done
"""

import json
import time

import numpy as np

from vairdata.aero import load_vehicle
from vairdata.cli.bench import _flight
from vairdata.estimation.config import FilterConfig
from vairdata.estimation.inputs import prepare_inputs, utc_times
from vairdata.estimation.run import CompactFilter, CompiledModel, input_matrix
from vairdata.estimation.streaming import AtmosphereColumn, StreamingVad

flight, forecast = _flight()
vehicle = load_vehicle("X15")
cfg = FilterConfig()
inp = prepare_inputs(flight, forecast, vehicle, cfg)
model = CompiledModel(vehicle, cfg, inp.wind_sigma, inp.wind_scale_m)
U = input_matrix(inp, model.control_names)
N = inp.time.shape[0]


def run() -> float:
    c0 = time.process_time()
    CompactFilter(model, 0.01).run(inp.time, U, inp.v_meas, inp.f_meas)
    return time.process_time() - c0


run()
best = min(run() for _ in range(5))
t0 = utc_times(flight["time"].values[:1], flight.attrs)[0]
column = AtmosphereColumn.from_forecast(forecast, t0, float(flight["lat"][0]), float(flight["lon"][0]))
vad = StreamingVad(vehicle, column, cfg, dt=float(np.median(np.diff(inp.time))))
rows = np.stack(
    [np.asarray(flight[f].values, dtype=float) if f in flight else np.full(N, np.nan) for f in vad.fields],
    axis=1,
)
sample = vad.new_sample()
lat = np.empty(N)
for _ in range(3):
    vad.reset()
    c0 = time.process_time()
    for k in range(N):
        sample[:] = rows[k]
        t1 = time.perf_counter_ns()
        vad.step(sample)
        lat[k] = time.perf_counter_ns() - t1
    c_stream = time.process_time() - c0
print(json.dumps({
    "step_us_cpu": 1e6 * best / N, "stream_mean_us_cpu": 1e6 * c_stream / N,
    "stream_p50_us": float(np.percentile(lat[10:], 50) / 1e3),
    "stream_p99_us": float(np.percentile(lat[10:], 99) / 1e3),
}))  # fmt: skip
