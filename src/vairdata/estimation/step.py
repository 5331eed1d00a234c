"""The advanced-VAD EKF step (paper Sec. IV.A), compiled: the one implementation.

One step per sample of the log (the log's rate; the paper's is 100 Hz):

1. predict from the previous sample (:func:`vairdata.estimation.process.predict`);
2. update with the body specific force (Eq. 19), linearised at the prediction, then the
   ADS units if any, then the INS velocity, each a measurement unit
   (:mod:`vairdata.estimation.measurements`) applied by the shared update
   (:func:`vairdata.estimation.update.apply_group`): R is block diagonal and the velocity
   is linear in the state, so the sequence equals the joint update linearised at the
   prediction (``FilterConfig.linearise_at_prior``; with it off the velocity comes first
   and the force is relinearised after it, the filter until 22 Dec 2026);
3. the guard against the basic VAD (:mod:`vairdata.estimation.guard`).

Every path calls it: ``estimate``'s smoother (its forward pass, which keeps the covariances)
through :func:`run_log`; ``estimate``'s EKF and its turbulence-fit passes, the Monte Carlo
runs and long logs through :func:`run_compact` (x, diag P and the air data only); and
:class:`~vairdata.estimation.streaming.StreamingVad` one sample at a time through
:func:`step`.

``quality`` bit flags (0: all measurements used, filter healthy), from
:mod:`vairdata.estimation.layout`: 1/2 velocity/force rejected by the NIS gate; 4 TAS below
``tas_min``; 8 a measurement or one of its axes missing (NaN): the group is used on its
finite axes, its NIS with as many degrees of freedom; 16 divergence recovery; 32 after a
data gap and 64 a frozen accelerometer axis withheld (set by the screening,
:mod:`vairdata.estimation.health`); 128 the guard against the basic VAD re-opened the
aero-error covariance (:mod:`vairdata.estimation.guard`).
"""

from __future__ import annotations

import math
from typing import Any

from numba import njit

from vairdata.estimation import guard
from vairdata.estimation.airdata import state_air_data
from vairdata.estimation.jitcall import call
from vairdata.estimation.layout import M_CACHE, M_QUALITY, Q_LOW_TAS, Q_MISSING, as_struct
from vairdata.estimation.layout import int64 as _int64
from vairdata.estimation.measurements import air_data_sensors, specific_force, velocity
from vairdata.estimation.process import predict
from vairdata.estimation.update import apply_group


@njit(cache=True, inline="always")
def _velocity_update(dt: float, v_meas: Any, x: Any, P: Any, cfg: Any, mem: Any, wk: Any) -> int:
    """The INS velocity's update (group 0); returns its quality bits."""
    bits = 0
    m = _int64(velocity.measure(x, v_meas, cfg, mem, wk))
    if m < 3:
        bits |= Q_MISSING
    if m > 0:
        bits |= call(apply_group, (_int64(0), m, dt, x, P, cfg, mem, wk))[1]
    return bits


@njit(cache=True)
def update(dt: float, u: Any, v_meas: Any, f_meas: Any, x: Any, P: Any, cfg: Any, mem: Any, prog: Any,
           aw: Any, wk: Any, ads: Any) -> int:  # fmt: skip
    """Update with the INS velocity and the specific force at one sample (then the ADS units with
    the readings in ``wk.ads_row``, where ``cfg.n_ads``); returns quality bits.

    ``ads``: ``None`` without an air-data system (numba then prunes the ADS branch at compile
    time: a run without one does not compile the ADS units), else the run's readings.
    """
    n = x.shape[0]
    bits = 0
    for i in range(mem.nis.shape[0]):
        mem.nis[i] = math.nan
    for i in range(mem.innovation.shape[0]):
        mem.innovation[i] = math.nan
        mem.innovation_std[i] = math.nan
    mem.status[M_CACHE] = 0  # the cached linearisation belongs to this sample's force update
    # the compiled callees are reached through their addresses (jitcall.call: each is compiled
    # once, not again inside every caller), with plain int64 arguments (_int64: never literals)
    m = 0
    applied = False
    # the velocity in phase 0, or in phase 1 after the force: one inlined copy of its update
    for phase in range(2):
        if phase == cfg.force_first:
            bits |= _velocity_update(dt, v_meas, x, P, cfg, mem, wk)
            if phase:  # linear in the state: fused last, the nonlinear units saw the prior
                applied = applied or (m > 0 and mem.status[M_CACHE] != 0)  # the cache follows it
        if phase:
            break
        m = _int64(specific_force.measure(x, P, u, f_meas, dt, cfg, mem, prog, aw, wk))
        if m < 3:
            bits |= Q_MISSING
        if m > 0:
            applied, b = call(apply_group, (_int64(1), m, dt, x, P, cfg, mem, wk))
            bits |= b
        if ads is not None:  # the ADS units (before the force is moved to the posterior: their update too)
            if cfg.n_ads:
                call(air_data_sensors.fuse, (dt, u, x, P, cfg, mem, wk))
                applied = applied or (m > 0 and mem.status[M_CACHE] != 0)
    if applied:  # first-order force at the posterior, reused by the next prediction
        for i in range(3):
            acc = 0.0
            for j in range(n):
                acc += mem.cache_H[i, j] * (x[j] - wk.x_prior[j])
            mem.cache_f[i] += acc
    bits |= guard.check(dt, u, v_meas, x, P, cfg, mem, wk)
    specific_force.tas_body(x, u, wk.uvw)
    if math.sqrt(wk.uvw[0] ** 2 + wk.uvw[1] ** 2 + wk.uvw[2] ** 2) < cfg.tas_min:
        bits |= Q_LOW_TAS
    mem.status[M_QUALITY] = bits
    return bits


@njit(cache=True, inline="always")
def step(first: bool, dt: float, u_prev: Any, u: Any, v_meas: Any, f_meas: Any, x: Any, P: Any, cfg: Any,
         mem: Any, prog: Any, aw: Any, wk: Any, ads: Any) -> int:  # fmt: skip
    """One sample: predict over ``dt`` from ``u_prev`` (unless ``first``), then update (``ads``:
    as :func:`update`'s)."""
    if first:
        mem.F[:, :] = 0.0
        for i in range(x.shape[0]):
            mem.F[i, i] = 1.0
    else:
        call(predict, (dt, u_prev, x, P, cfg, mem, prog, aw, wk))
    return call(update, (dt, u, v_meas, f_meas, x, P, cfg, mem, prog, aw, wk, ads))


@njit(cache=True, inline="always")
def _load_ads(ads_meas: Any, k: int, wk: Any) -> None:
    """Sample ``k``'s ADS readings into ``wk.ads_row`` (where :func:`update` reads them)."""
    for i in range(4):
        wk.ads_row[i] = ads_meas[k, i]


@njit(cache=True, inline="always")
def _store_diagnostics(k: int, mem: Any, nis: Any, innov: Any, innov_std: Any) -> None:
    """Sample ``k``'s NIS and innovations with their 1-sigma, as many columns as the buffers have."""
    for i in range(nis.shape[1]):
        nis[k, i] = mem.nis[i]
    for i in range(innov.shape[1]):
        innov[k, i] = mem.innovation[i]
        innov_std[k, i] = mem.innovation_std[i]


@njit(cache=True)
def run_log(time: Any, U: Any, v_meas: Any, f_meas: Any, x: Any, P: Any, dt_nominal: float, cfg: Any,
            mem: Any, prog: Any, aw: Any, wk: Any, keep: bool, x_out: Any, P_out: Any, x_pred: Any,
            P_pred: Any, F_out: Any, nis: Any, innov: Any, innov_std: Any, quality: Any, ads_meas: Any,
            ads_q: Any) -> None:  # fmt: skip
    """The forward pass over a log (x, P: the prior on entry, the last posterior on exit).

    ``keep``: also store the predictions and transitions (the smoother's). ``ads_meas`` (N, 4):
    the ADS readings per sample, and ``ads_q`` (N,): the ADS sensors excluded after each
    sample; both ``None`` without an air-data system (the ADS units are then not compiled).
    ``nis`` and the innovations store as many columns as they have (2 and 6 without the ADS,
    6 and 10 with it).
    """
    cfg, mem, prog, aw, wk = as_struct(cfg), as_struct(mem), as_struct(prog), as_struct(aw), as_struct(wk)
    for k in range(time.shape[0]):
        if ads_meas is not None:
            _load_ads(ads_meas, k, wk)
        dt = dt_nominal if k == 0 else time[k] - time[k - 1]
        if k > 0:
            call(predict, (dt, U[k - 1], x, P, cfg, mem, prog, aw, wk))
        else:
            mem.F[:, :] = 0.0
            for i in range(x.shape[0]):
                mem.F[i, i] = 1.0
        n = x.shape[0]
        if keep:  # element by element: a whole-array copy compiles a shape-error path
            for i in range(n):
                x_pred[k, i] = x[i]
                for j in range(n):
                    P_pred[k, i, j] = P[i, j]
                    F_out[k, i, j] = mem.F[i, j]
        quality[k] = call(update, (dt, U[k], v_meas[k], f_meas[k], x, P, cfg, mem, prog, aw, wk, ads_meas))
        for i in range(n):
            x_out[k, i] = x[i]
            for j in range(n):
                P_out[k, i, j] = P[i, j]
        _store_diagnostics(k, mem, nis, innov, innov_std)
        if ads_q is not None:
            ads_q[k] = mem.ads_bits[0]


@njit(cache=True)
def run_compact(time: Any, U: Any, v_meas: Any, f_meas: Any, x: Any, P: Any, dt_nominal: float, cfg: Any,
                mem: Any, prog: Any, aw: Any, wk: Any, carry: Any, u_prev: Any, x_out: Any,
                Pd_out: Any, air_out: Any, tas_out: Any, nis: Any, innov: Any,
                innov_std: Any, ads_meas: Any, ads_q: Any) -> None:  # fmt: skip
    """The forward pass storing x, diag(P) and the air-data row (:data:`~vairdata.estimation.
    airdata.OUTPUTS`) per sample, never a covariance matrix: ``estimate``'s EKF and its
    turbulence-fit passes, the Monte Carlo runs and long logs, chunk by chunk.

    ``tas_out`` (N, 3) body TAS, ``nis`` (N, 2), ``innov`` and ``innov_std`` (N, 6) are filled
    too when they have N rows (zero rows: not stored). ``carry`` (2,): (started, time of the
    last sample) and ``u_prev``: its inputs; a chunk after the first starts with the
    prediction from the previous chunk's last sample, so chunked and whole runs are the same
    filter. ``ads_meas``, ``ads_q``: as :func:`run_log`'s.
    """
    N, n = time.shape[0], x.shape[0]
    extras = nis.shape[0] == N
    cfg, mem, prog, aw, wk = as_struct(cfg), as_struct(mem), as_struct(prog), as_struct(aw), as_struct(wk)
    for k in range(N):
        if ads_meas is not None:
            _load_ads(ads_meas, k, wk)
        # one call of step with a run-time ``first``: a literal True or False would compile
        # step once for each
        if k > 0:
            dt, up = time[k] - time[k - 1], U[k - 1]
        elif carry[0] != 0.0:
            dt, up = time[0] - carry[1], u_prev
        else:
            dt, up = dt_nominal, u_prev
        first = k == 0 and carry[0] == 0.0
        q = step(first, dt, up, U[k], v_meas[k], f_meas[k], x, P, cfg, mem, prog, aw, wk, ads_meas)
        for i in range(n):
            x_out[k, i] = x[i]
            Pd_out[k, i] = P[i, i]
        call(state_air_data, (x, P, U[k], q, air_out[k], wk))
        if extras:
            for i in range(3):
                tas_out[k, i] = wk.tas_vec[i]
            _store_diagnostics(k, mem, nis, innov, innov_std)
        if ads_q is not None:
            ads_q[k] = mem.ads_bits[0]
    if N > 0:
        carry[0] = 1.0
        carry[1] = time[N - 1]
        for i in range(u_prev.shape[0]):
            u_prev[i] = U[N - 1, i]
