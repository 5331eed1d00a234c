"""A cheap linear-Gaussian run function: checks a cluster, the engine and the statistics.

``run_one(scenario, run_index, seed, options)`` with ``scenario["synthetic"]`` holding

``n_steps`` (default 2000), ``dt`` (0.01 s)
    Length and step of the run.
``accel_sigma`` ([0.2, 0.2, 0.2] m/s^2), ``accel_tau`` (0.05 s)
    The true acceleration-model error along north, east, down: first-order
    Gauss-Markov, standard deviation ``accel_sigma``, time constant ``accel_tau``
    (exact discretisation). Its zero-frequency PSD is ``2 sigma^2 tau``.
``sigma_v_meas`` (0.1 m/s)
    White noise of the velocity measurement at every step.
``sleep_s`` (0), ``fail_runs`` ([]), ``crash_runs`` ([])
    Wall time spent per run, run indices that raise, and run indices that kill their
    worker process (to exercise the engine).

The truth velocity integrates the error; a Kalman filter per axis models the velocity
as a random walk driven by white noise of intensity ``accel_noise_psd`` of
``options["config"]`` (or of ``options``; default: the exact ``2 sigma^2 tau``) and
measures it. The RunResult has the filter's error statistics, the NEES (3 dof) and
NIS (3 dof) series every 0.1 s after ``options["t_start"]`` (default 1 s), and the
acceleration-model error spectrum (:func:`vairdata.montecarlo.tuning.zero_frequency_psd`).
With the exact intensity the filter is nearly consistent (the error is coloured, not
white).
"""

from __future__ import annotations

import os
import time
from typing import Any

import numpy as np

from vairdata.montecarlo.tuning import zero_frequency_psd

DEFAULTS: dict[str, Any] = {
    "n_steps": 2000,
    "dt": 0.01,
    "accel_sigma": [0.2, 0.2, 0.2],
    "accel_tau": 0.05,
    "sigma_v_meas": 0.1,
    "sleep_s": 0.0,
    "fail_runs": [],
    "crash_runs": [],
}


def run_one(scenario: dict[str, Any], run_index: int, seed: int, options: dict[str, Any]) -> dict[str, Any]:
    """One synthetic run (see the module docstring)."""
    p = {**DEFAULTS, **(scenario.get("synthetic") or {})}
    if run_index in p["fail_runs"]:
        raise RuntimeError(f"synthetic failure of run {run_index}")
    if run_index in p["crash_runs"]:
        os._exit(3)  # the worker process dies (as on a segfault): the engine must record it
    if p["sleep_s"] > 0:
        time.sleep(float(p["sleep_s"]))
    rng = np.random.default_rng(seed)
    n, dt = int(p["n_steps"]), float(p["dt"])
    sigma = np.asarray(p["accel_sigma"], float) * np.ones(3)
    tau = float(p["accel_tau"])
    r = float(p["sigma_v_meas"]) ** 2
    config = options.get("config") or {}
    default_psd = float(np.mean(2.0 * sigma**2 * tau))
    q = float(config.get("accel_noise_psd", options.get("accel_noise_psd", default_psd)))
    t_start = float(options.get("t_start", 1.0))

    phi = np.exp(-dt / tau)
    gain = sigma * np.sqrt(1.0 - phi**2)
    accel_err = np.empty((n, 3))
    e = sigma * rng.standard_normal(3)
    v_true = np.empty((n, 3))
    v = np.zeros(3)
    for k in range(n):
        accel_err[k] = e
        v_true[k] = v
        v = v + e * dt
        e = phi * e + gain * rng.standard_normal(3)
    z = v_true + np.sqrt(r) * rng.standard_normal((n, 3))

    x = z[0].copy()
    P = np.full(3, r)
    est = np.empty((n, 3))
    std = np.empty((n, 3))
    nis = np.empty(n)
    nis[0] = np.nan
    est[0], std[0] = x, np.sqrt(P)
    for k in range(1, n):
        P = P + q * dt
        y = z[k] - x
        S = P + r
        nis[k] = float(np.sum(y * y / S))
        K = P / S
        x = x + K * y
        P = (1.0 - K) * P
        est[k], std[k] = x, np.sqrt(P)
    err = est - v_true
    nees = np.sum(err**2 / std**2, axis=1)

    t = np.arange(n) * dt
    keep = t >= t_start
    every = max(1, round(0.1 / dt))
    idx = np.nonzero(keep)[0][::every]
    metrics = {
        "kf": {
            axis: {
                "rms": float(np.sqrt(np.mean(err[keep, j] ** 2))),
                "max": float(np.max(np.abs(err[keep, j]))),
                "within_2sigma": float(np.mean(np.abs(err[keep, j]) <= 2.0 * std[keep, j])),
            }
            for j, axis in enumerate(("v_n", "v_e", "v_d"))
        }
    }
    return {
        "metrics": metrics,
        "consistency": {
            "nees": {"dof": 3, "time": t[idx], "values": nees[idx]},
            "nis": {"dof": 3, "time": t[idx], "values": nis[idx]},
        },
        "accel_error": zero_frequency_psd(accel_err, dt).to_dict(),
    }
