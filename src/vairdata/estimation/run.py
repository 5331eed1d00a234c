"""Drivers of the compiled filter: a vehicle compiled once, the prior, and whole-log passes.

:class:`CompiledModel` holds what the compiled step (:mod:`vairdata.estimation.step`) needs
for one (vehicle, configuration, wind-error model): the ADB program, the settings and fresh
memory and scratch. :func:`run_filter` is the offline forward pass (``estimate``, the
smoother, the turbulence fit); :func:`run_compact` the Monte Carlo runs and long logs.
"""

from __future__ import annotations

import logging
import os
import time as _time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vairdata.atmosphere.turbulence import DrydenTurbulence
from vairdata.constants import GAMMA_AIR, R_AIR
from vairdata.estimation import state as st
from vairdata.estimation.airdata import N_OUT
from vairdata.estimation.layout import (
    U_A,
    U_ALT,
    U_CTRL,
    U_G,
    U_OM,
    U_P,
    U_PS,
    U_RGROW,
    U_RHO,
    U_RSIG,
    U_SM,
    U_T,
    U_TSIG,
    U_TURB,
    U_VD,
    U_WE,
    U_WGROW,
    U_WN,
    U_WSCALE,
    Memory,
    Settings,
    Work,
    new_memory,
    new_work,
    settings_from_config,
)  # fmt: skip

FloatArray = NDArray[np.float64]
log = logging.getLogger(__name__)


@dataclass
class EkfRun:
    """A stored forward pass (what the smoother and the output need)."""

    x: FloatArray  # (N, n) filtered
    P: FloatArray  # (N, n, n) filtered
    x_pred: FloatArray  # (N, n) predicted (row 0: prior); (0, n) unless stored
    P_pred: FloatArray  # (N, n, n)
    F: FloatArray  # (N, n, n): transition from k-1 to k (row 0: identity)
    nis: FloatArray  # (N, 2) velocity, force
    innovation: FloatArray  # (N, 6)
    innovation_std: FloatArray  # (N, 6) predicted 1-sigma of the innovations
    quality: NDArray[np.int32]  # (N,)


def prior(
    config: Any, wind_sigma: Any, v_ned: Any, turb_sigma: float, wind_scale: float = 1.0,
    density_sigma: float | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Initial state and covariance: V from the INS, zero errors, stationary priors.

    ``wind_sigma``: the forecast's wind-error RMS (east, north); the filter carries it times
    ``wind_error_inflation`` (:meth:`~vairdata.estimation.config.FilterConfig.carried_wind_sigma`),
    and times ``wind_scale`` (the first sample's ``wind_sigma_scale``: above a forecast's top);
    ``density_sigma``: the first sample's of ``e_rho`` (default ``config.density_sigma``).
    """
    density_sigma = config.density_sigma if density_sigma is None else density_sigma
    layout = st.StateLayout.of(config)
    n = layout.n
    sig_e, sig_n = (wind_scale * s for s in config.carried_wind_sigma(wind_sigma))
    v = np.asarray(v_ned, dtype=float)
    x = np.zeros(n)
    x[st.VEL] = np.where(np.isfinite(v), v, 0.0)
    P = np.zeros((n, n))
    P[st.VEL, st.VEL] = np.eye(3) * config.sigma_v_meas**2
    P[st.DELTA_E, st.DELTA_E] = sig_e**2
    P[st.DELTA_N, st.DELTA_N] = sig_n**2
    P[st.TURB, st.TURB] = DrydenTurbulence(turb_sigma).stationary_covariance()
    P[st.TURB, st.TURB] += np.eye(5) * 1e-8  # keep PD where the intensity is zero
    P[st.INS_ERR, st.INS_ERR] = np.eye(3) * config.sigma_ins_v0**2
    P[st.ACC_BIAS, st.ACC_BIAS] = np.eye(3) * config.sigma_accel_bias**2
    if config.aero_error:
        P[st.AERO, st.AERO] = np.diag(np.asarray(config.sigma_aero_scale) ** 2)
    if layout.density_error:
        P[layout.i_rho, layout.i_rho] = density_sigma**2
    if layout.ads:
        a0 = layout.ads0
        sd = np.zeros(st.N_ADS)
        sd[st.A_BA] = sd[st.A_BB] = config.ads_sigma_vane_bias
        sd[st.A_KA] = sd[st.A_KB] = config.ads_sigma_vane_scale
        sd[st.A_BPT] = config.ads_sigma_pitot_bias_pa
        sd[st.A_DP] = config.ads_sigma_pressure_rel
        sd[st.A_KPS] = config.ads_sigma_position_error
        P[a0 : a0 + st.N_ADS, a0 : a0 + st.N_ADS] = np.diag(sd**2)
    return x, P


class CompiledModel:
    """A vehicle's ADB compiled for the filter, with the settings of one configuration.

    Parameters
    ----------
    vehicle
        A :class:`vairdata.aero.Vehicle`.
    config
        :class:`~vairdata.estimation.config.FilterConfig`.
    wind_sigma, wind_scale_m
        The forecast's Gauss-Markov wind-error model (east, north), m/s and m.
    """

    def __init__(self, vehicle: Any, config: Any, wind_sigma: Any, wind_scale_m: Any) -> None:
        from vairdata.aero import Vehicle
        from vairdata.errors import InputError
        from vairdata.estimation.aero_program import compile_vehicle

        if not isinstance(vehicle, Vehicle):
            raise InputError(
                f"the filter needs a vairdata.aero.Vehicle (load_vehicle), got {type(vehicle).__name__}",
                field="vehicle",
            )
        self.config = config
        self.vehicle = vehicle
        self.wind_sigma = np.asarray(wind_sigma, dtype=float)
        self.wind_scale_m = np.asarray(wind_scale_m, dtype=float)
        try:
            self.program = compile_vehicle(
                vehicle, config.representation, induced=config.aero_error_induced_drag
            )
        except NotImplementedError as exc:  # a construct the compiled ADB program lacks: one line
            raise InputError(
                f"the filter cannot compile this vehicle's aerodynamics: {exc}",
                getattr(vehicle, "source", None) or getattr(vehicle, "name", None), "vehicle",
            ) from None
        self.prog = self.program.compiled()
        self.settings: Settings = settings_from_config(config, self.wind_sigma, self.wind_scale_m)
        self.n = st.StateLayout.of(config).n
        self.control_names = self.program.control_names

    def prior(self, v_ned: Any, u0: Any) -> tuple[FloatArray, FloatArray]:
        """:func:`prior` of this model at the first sample (``u0``: its input row)."""
        return prior(self.config, self.wind_sigma, v_ned, float(u0[U_TURB]), float(u0[U_WSCALE]),
                     float(u0[U_RSIG]))  # fmt: skip

    def scratch(self) -> tuple[Memory, Any, Work]:
        """Fresh filter memory, ADB scratch and filter scratch."""
        return new_memory(self.n), self.program.work(), new_work(self.n)


def input_matrix(inp: Any, control_names: tuple[str, ...]) -> FloatArray:
    """The (N, U_CTRL + n_controls) input matrix (:data:`~vairdata.estimation.layout.U_COLUMNS`) of a
    :class:`~vairdata.estimation.inputs.FlightInputs`."""
    N = inp.time.shape[0]
    U = np.zeros((N, U_CTRL + len(control_names)))
    U[:, 0:9] = np.asarray(inp.C_bn, dtype=float).reshape(N, 9)
    U[:, U_WN], U[:, U_WE], U[:, U_T], U[:, U_PS] = inp.wind_n, inp.wind_e, inp.temperature, inp.pressure
    U[:, U_G], U[:, U_ALT] = inp.g, inp.alt
    U[:, U_P : U_P + 3] = inp.rates
    U[:, U_SM] = np.broadcast_to(inp.s_over_m, (N,))
    U[:, U_OM : U_OM + 3] = inp.omega_c
    vd = inp.v_meas[:, 2]
    U[:, U_VD] = np.where(np.isfinite(vd), vd, 0.0)
    U[:, U_A] = np.sqrt(GAMMA_AIR * R_AIR * U[:, U_T])
    U[:, U_RHO] = 0.5 * U[:, U_PS] / (R_AIR * U[:, U_T])
    U[:, U_TURB] = inp.turb_sigma
    U[:, U_WSCALE], U[:, U_WGROW] = inp.wind_sigma_scale, inp.dln_wind_sigma_dalt
    U[:, U_TSIG] = inp.temperature_sigma
    U[:, U_RSIG], U[:, U_RGROW] = inp.density_sigma, inp.dln_density_sigma_dalt
    for j, name in enumerate(control_names):
        if name in inp.controls:
            U[:, U_CTRL + j] = inp.controls[name]
    return U


_COMPILED = False


@contextmanager
def compiling(driver: Any = None) -> Iterator[None]:
    """Around a call into the compiled filter: say so (once per process, on the ``vairdata``
    logger) when the filter is about to be compiled rather than loaded from numba's cache,
    and compile it at LLVM -O1 (``numba.config.OPT``, unless the user set ``NUMBA_OPT``; the
    same step time as numba's default -O3, less compile time). Other numba code of the process
    is unaffected once it returns. ``driver``: the compiled driver about to be called (default
    :func:`~vairdata.estimation.step.run_log`), whose cache decides the message."""
    global _COMPILED
    fresh = not _COMPILED
    _COMPILED = True
    if fresh:
        from vairdata.estimation import step

        d = step.run_log if driver is None else driver
        if not d.signatures and not _cache_present(d):
            log.warning("compiling the filter (once, about a minute; later runs load it from the cache)")
    from numba.core import config as numba_config

    old = numba_config.OPT  # type: ignore[attr-defined]
    if "NUMBA_OPT" not in os.environ:
        numba_config.OPT = type(old)(1)  # type: ignore[attr-defined]
    try:
        yield
    finally:
        numba_config.OPT = old  # type: ignore[attr-defined]


def _cache_present(dispatcher: Any) -> bool:
    """Whether numba's on-disk cache of a dispatcher holds an entry (numba internals, guarded)."""
    try:
        return bool(dispatcher._cache._cache_file._load_index())
    except Exception:  # pragma: no cover - numba internals changed: say nothing
        return True


def driver_array(a: Any, dtype: Any = float) -> FloatArray:
    """``a`` as a C-contiguous, writable array for the compiled drivers (a copy only if needed).

    A read-only array (a NetCDF variable's values) is another numba type than a writable
    one: passed as is, it would compile the driver a second time in a process that also
    runs it on arrays of its own (the Monte Carlo runs, ``bench``)."""
    return np.require(a, dtype=dtype, requirements=["C", "W"])


def run_filter(
    model: CompiledModel, time: FloatArray, U: FloatArray, v_meas: FloatArray, f_meas: FloatArray,
    keep: bool = False,
) -> EkfRun:  # fmt: skip
    """The forward pass over a log from :meth:`CompiledModel.prior` (the Dryden intensity of
    the first sample's input row); ``keep``: store what the smoother needs."""
    from vairdata.estimation.step import run_log

    N, n = time.shape[0], model.n
    x_out, P_out = np.empty((N, n)), np.empty((N, n, n))
    x_pred = np.empty((N, n)) if keep else np.empty((0, n))
    P_pred = np.empty((N, n, n)) if keep else np.empty((0, n, n))
    F_out = np.empty((N, n, n)) if keep else np.empty((0, n, n))
    nis, innov, innov_std = np.full((N, 2), np.nan), np.full((N, 6), np.nan), np.full((N, 6), np.nan)
    quality = np.zeros(N, dtype=np.int32)
    x, P = model.prior(v_meas[0], U[0])
    dt_nominal = float(np.median(np.diff(time))) if N > 1 else 0.01
    mem, aw, wk = model.scratch()
    t0 = _time.perf_counter()
    c = driver_array
    with compiling():
        run_log(
            c(time, dtype=float), c(U), c(v_meas, dtype=float), c(f_meas, dtype=float), x, P, dt_nominal,
            model.settings, mem, model.prog, aw, wk,
            keep, x_out, P_out, x_pred, P_pred, F_out, nis, innov, innov_std, quality, None, None,
        )  # fmt: skip
    log.debug("filter pass: %d samples in %.3f s", N, _time.perf_counter() - t0)
    return EkfRun(x_out, P_out, x_pred, P_pred, F_out, nis, innov, innov_std, quality)


@dataclass
class CompactRun:
    """Filtered states, the diagonal of their covariance and the air-data rows of one run."""

    time: FloatArray
    x: FloatArray  # (N, n)
    P_diag: FloatArray  # (N, n)
    air: FloatArray  # (N, len(airdata.OUTPUTS))

    def __getitem__(self, name: str) -> FloatArray:
        """An air-data column by its contract name (``alpha``, ``tas_std``, ``quality`` ...)."""
        from vairdata.estimation.airdata import OUTPUTS

        return self.air[:, OUTPUTS.index(name)]


#: Zero-row buffers: :func:`~vairdata.estimation.step.run_compact` stores no per-sample extras.
_NONE2, _NONE3, _NONE6 = np.empty((0, 2)), np.empty((0, 3)), np.empty((0, 6))


class CompactFilter:
    """The forward pass of :func:`~vairdata.estimation.step.run_compact`, resumable chunk by chunk."""

    def __init__(self, model: CompiledModel, dt_nominal: float) -> None:
        self.model = model
        self.dt_nominal = float(dt_nominal)
        self.mem, self.aw, self.wk = model.scratch()
        self.carry = np.zeros(2)
        self.u_prev = np.zeros(U_CTRL + len(model.control_names))
        self.x: FloatArray | None = None
        self.P: FloatArray | None = None

    def run(
        self, time: FloatArray, U: FloatArray, v_meas: FloatArray, f_meas: FloatArray,
        out: tuple[FloatArray, FloatArray, FloatArray] | None = None,
    ) -> CompactRun:  # fmt: skip
        """Filter the next chunk (the first from the prior); ``out``: (x, diag P, air) rows to fill."""
        from vairdata.estimation.step import run_compact

        m = self.model
        if self.x is None or self.P is None:
            self.x, self.P = m.prior(v_meas[0], U[0])
        N, n = time.shape[0], m.n
        x_out, Pd_out, air_out = out or (np.empty((N, n)), np.empty((N, n)), np.empty((N, N_OUT)))
        c = driver_array
        with compiling(run_compact):
            run_compact(
                c(time, dtype=float), c(U), c(v_meas, dtype=float), c(f_meas, dtype=float), self.x, self.P,
                self.dt_nominal, m.settings, self.mem, m.prog, self.aw, self.wk, self.carry,
                self.u_prev, x_out, Pd_out, air_out, _NONE3, _NONE2, _NONE6, _NONE6, None, None,
            )  # fmt: skip
        return CompactRun(np.asarray(time, dtype=float), x_out, Pd_out, air_out)
