"""Named structures of the compiled filter: its inputs, settings, memory and scratch.

:mod:`vairdata.estimation.state` is the only index map of the state vector; this module
names everything else the compiled step (:mod:`vairdata.estimation.step`) reads or
writes, so that a new input, setting or scratch array is added in one place:

- :data:`U_COLUMNS`: one row of the per-sample input matrix (Eq. 18);
- :class:`Settings`: a :class:`~vairdata.estimation.config.FilterConfig` compiled into
  numbers (a numba named tuple);
- :class:`Memory`: what the filter carries from one sample to the next besides ``x`` and
  ``P`` (gate timers, NIS, innovations, the low-passed Jacobian terms, the force
  linearisation reused by the next prediction);
- :class:`Work`: preallocated scratch, so that a step allocates nothing;
- the quality bit flags of the estimate.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from numba import njit, types
from numba.core import cgutils
from numba.experimental import structref
from numba.experimental.jitclass.base import imp_dtor
from numba.extending import intrinsic
from numpy.typing import NDArray

from vairdata.estimation import state as st

FloatArray = NDArray[np.float64]
#: ``np.int64`` in compiled code: a plain (never literal) int64 of its argument (numba compiles a
#: jitted callee once per literal argument value).
int64: Any = np.int64

# --------------------------------------------------------------------------------------
# Quality bit flags of the estimate (``quality``; docs/contract.md)
# --------------------------------------------------------------------------------------
Q_GATE_V = 1
"""INS velocity rejected by the NIS gate."""
Q_GATE_F = 2
"""Specific force rejected by the NIS gate."""
Q_LOW_TAS = 4
"""True airspeed below ``tas_min``."""
Q_MISSING = 8
"""A measurement (or one accelerometer axis) missing."""
Q_DIVERGED = 16
"""Divergence recovery: the covariance was re-inflated after persistent rejection."""
Q_GAP = 32
"""First sample after a data gap."""
Q_FROZEN = 64
"""An accelerometer axis frozen (withheld)."""
Q_GUARD = 128
"""The guard against the basic VAD re-opened the aero-error covariance
(:mod:`vairdata.estimation.guard`)."""

# --------------------------------------------------------------------------------------
# Per-sample input row (Eq. 18)
# --------------------------------------------------------------------------------------
U_COLUMNS: tuple[str, ...] = (
    *(f"C_bn_{i}{j}" for i in range(3) for j in range(3)),
    "wind_n", "wind_e", "temperature", "pressure", "g", "altitude", "p", "q", "r", "s_over_m",
    "omega_n", "omega_e", "omega_d", "v_down_meas", "a_sound", "rho_half", "turb_sigma",
    "wind_sigma_scale", "dln_wind_sigma_dalt", "temperature_sigma", "density_sigma", "dln_density_sigma_dalt",
)  # fmt: skip
"""Columns of the input matrix: ``C_body_from_ned`` row by row, the forecast, gravity,
altitude, body rates, S/m, the Coriolis/transport rate, the measured V_down (Gauss-Markov
rate), speed of sound, rho/2 and the Dryden intensity; the atmosphere's uncertainty at the
sample (the wind-error RMS as a multiple ``s`` of the forecast's, ``d ln s / d alt`` in 1/m,
the static temperature's 1-sigma in K, the density's relative 1-sigma and its ``d ln / d alt``:
1, 0, ``sigma_temperature``, ``density_sigma`` and 0 within a forecast, growing above its top,
:meth:`~vairdata.atmosphere.upper.UpperAtmosphereField.uncertainty`); then the vehicle's
controls."""
U_WN, U_WE, U_T, U_PS, U_G, U_ALT, U_P, U_Q, U_R, U_SM = range(9, 19)
U_OM, U_VD, U_A, U_RHO, U_TURB = 19, 22, 23, 24, 25
U_WSCALE, U_WGROW, U_TSIG, U_RSIG, U_RGROW = 26, 27, 28, 29, 30
U_CTRL = 31


# --------------------------------------------------------------------------------------
# Settings
# --------------------------------------------------------------------------------------
class Settings(NamedTuple):
    """A :class:`~vairdata.estimation.config.FilterConfig` as the compiled step reads it."""

    sigma_v: float  # INS velocity noise, m/s
    sigma_f: float  # accelerometer noise, m/s^2
    f_model_rel: float  # relative force-model error
    accel_psd: float  # Q' of the NED acceleration, m^2/s^3
    ins_rw: float  # INS velocity random walk, m/s/sqrt(s)
    bias_rw: float  # accelerometer bias random walk, m/s^2/sqrt(s)
    aero_rw: float  # aero-error random walk, 1/sqrt(s)
    tas_min: float  # m/s
    gates: FloatArray  # (4,): NIS gate of a group of 0..3 components
    recovery_s: float  # s of rejection before divergence recovery
    turb_length: float  # Dryden L, m
    wind_sigma_e: float  # carried wind-error RMS, m/s
    wind_sigma_n: float
    wind_scale_e: float  # Gauss-Markov altitude scale, m
    wind_scale_n: float
    lowpass_s: float  # Jacobian low-pass time constant, s (0: off)
    n_aero: int  # 0 or 3 aero-error states
    gain_weight: FloatArray  # (3,): share of the gain of k_x, k_y, k_z (1 estimate, 0 consider)
    weighted: int  # bit i: k_i takes a share < 1 of its gain
    aero_sigma: FloatArray  # (3,): prior 1-sigma of k_x, k_y, k_z
    guard_s: float  # s of disagreement with the basic VAD before the guard acts (0: off)
    guard_sigma: float  # the disagreement's threshold, in combined sigmas
    i_rho: int  # index of the density error e_rho (-1: not carried)
    rho_scale: float  # its Gauss-Markov altitude scale, m
    # the air-data-system units (issue 21; n_ads = 0: none)
    n_ads: int  # 0 or st.N_ADS
    ads0: int  # index of the first ADS state
    ads_sigma: FloatArray  # (4,) 1-sigma of alpha vane, beta vane (rad), pitot, static port (Pa)
    ads_rw: FloatArray  # (N_ADS,) random walks of the ADS error states
    ads_arm: float  # vane arm ahead of the CG, m
    ads_lag: float  # pneumatic lag of the pitot and static port, s
    ads_qbar_min: float  # Pa
    ads_gate: float  # per-sample chi-square gate, 1 dof
    ads_fdi: FloatArray  # (12,) warm-up s, block s, CUSUM k, CUSUM h, persist n, persist window,
    # stuck window s, stuck ratio, stuck least motion (rad), stuck persistence (blocks), (Pa),
    # the pitot's flatness ratio
    ads_gain_weight: FloatArray  # (3,) gain shares of k_x, k_y, k_z while the alpha vane and pitot are fused
    ads_weighted: int  # bit mask of ads_gain_weight < 1
    ads_vane_qref: float  # Pa: a vane's variance grows as 1 + ads_vane_qref / qbar
    ads_vane_turb: float  # a vane's ringing in turbulence, 1-sigma per (Dryden sigma / TAS)
    ads_isolation: float  # s a vane's exclusion stays provisional (a pitot alarm re-admits it)
    ads_vane_wn: float  # rad/s, a vane's natural frequency at ads_vane_wn_qbar (0: no vane dynamics)
    ads_vane_wn_qbar: float  # Pa
    ads_vane_zeta: float  # a vane's damping ratio
    ads_vane_sigma0: float  # rad, a vane's angle about the local angle at the first sample
    induced_scaled: int  # 1: the drag scale 1 + k_x multiplies the induced drag's change too
    force_first: int  # 1: force (and ADS) updates before the INS velocity (FilterConfig.linearise_at_prior)
    mach_slr: int  # 1: the force's Mach dependence linearised over sigma_M (mach_statistical_linearisation)


def chi2_quantile(p_false: float, dof: int) -> float:
    """Chi-square quantile with ``dof`` degrees of freedom exceeded with probability ``p_false``
    (``inf`` for 0: no gate)."""
    if p_false <= 0.0:
        return math.inf
    from scipy.special import chdtri  # what scipy.stats.chi2.isf calls, without 0.7 s of import

    return float(chdtri(dof, p_false))


def _ads_fdi(config: Any) -> FloatArray:
    """``Settings.ads_fdi`` of a configuration."""
    names = (
        "warmup_s", "block_s", "cusum_k", "cusum_h", "persist_n", "persist_window", "stuck_window_s",
        "stuck_ratio", "stuck_min_motion", "stuck_persist", "stuck_min_motion_pa", "flat_noise_ratio",
    )  # fmt: skip
    return np.array([getattr(config, f"ads_{n}") for n in names], dtype=float)


def settings_from_config(config: Any, wind_sigma: Any, wind_scale_m: Any) -> Settings:
    """The compiled settings of a configuration and the forecast's wind-error model."""
    n_aero = 3 if config.aero_error else 0
    weights = np.asarray(config.aero_update_weights if n_aero else (1.0, 1.0, 1.0), dtype=float)
    sig_e, sig_n = config.carried_wind_sigma(wind_sigma)
    gates = np.array([math.inf] + [chi2_quantile(config.gate_probability, m) for m in (1, 2, 3)])
    n_ads = st.N_ADS if getattr(config, "ads_fuse", False) else 0
    ads_w = np.asarray(config.ads_update_weights if (n_aero and n_ads) else weights, dtype=float)
    ads_rw = np.zeros(st.N_ADS)
    if n_ads:
        ads_rw[st.A_BA] = ads_rw[st.A_BB] = config.ads_vane_bias_rw
        ads_rw[st.A_DP] = config.ads_pressure_rel_rw
        ads_rw[st.A_KPS] = config.ads_position_error_rw
        if config.ads_vane_frequency_hz > 0:  # (else the vane states are idle)
            ads_rw[st.A_VANE + 1] = ads_rw[st.A_VANE + 3] = config.ads_vane_rate_noise
    vane = config.ads_vane_sigma
    ads_sigma = np.array([vane, vane, config.ads_pitot_sigma_pa, config.ads_static_sigma_pa], dtype=float)
    return Settings(
        sigma_v=float(config.sigma_v_meas),
        sigma_f=float(config.sigma_f_meas),
        f_model_rel=float(config.f_model_rel),
        accel_psd=float(config.accel_noise_psd),
        ins_rw=float(config.ins_velocity_rw),
        bias_rw=float(config.accel_bias_rw),
        aero_rw=float(config.aero_scale_rw),
        tas_min=float(config.tas_min),
        gates=gates,
        recovery_s=float(config.gate_recovery_s),
        turb_length=float(config.turbulence_length_m),
        wind_sigma_e=sig_e,
        wind_sigma_n=sig_n,
        wind_scale_e=float(wind_scale_m[0]),
        wind_scale_n=float(wind_scale_m[1]),
        lowpass_s=float(config.jacobian_lowpass_s),
        n_aero=n_aero,
        gain_weight=weights,
        weighted=sum(1 << i for i in range(3) if n_aero and weights[i] < 1.0),
        aero_sigma=np.asarray(config.sigma_aero_scale, dtype=float),
        guard_s=float(config.basic_guard_s),
        guard_sigma=float(config.basic_guard_sigma),
        i_rho=st.StateLayout.of(config).i_rho,
        rho_scale=float(config.density_scale_m),
        n_ads=n_ads,
        ads0=st.N_CORE + n_aero,
        ads_sigma=ads_sigma,
        ads_rw=ads_rw,
        ads_arm=float(config.ads_vane_arm_m),
        ads_lag=float(config.ads_pressure_lag_s),
        ads_qbar_min=float(config.ads_qbar_min_pa),
        ads_gate=chi2_quantile(config.ads_gate_probability, 1),
        ads_fdi=_ads_fdi(config),
        ads_gain_weight=ads_w,
        ads_weighted=sum(1 << i for i in range(3) if n_aero and ads_w[i] < 1.0),
        ads_vane_qref=float(config.ads_vane_qbar_ref_pa),
        ads_vane_turb=float(config.ads_vane_turbulence_gain),
        ads_isolation=float(config.ads_isolation_s),
        ads_vane_wn=2.0 * math.pi * float(config.ads_vane_frequency_hz),
        ads_vane_wn_qbar=float(config.ads_vane_frequency_qbar_pa),
        ads_vane_zeta=float(config.ads_vane_damping),
        ads_vane_sigma0=float(config.ads_vane_initial_sigma),
        induced_scaled=int(bool(getattr(config, "aero_error_induced_drag_scaled", False))),
        force_first=int(bool(getattr(config, "linearise_at_prior", True))),
        mach_slr=int(bool(getattr(config, "mach_statistical_linearisation", False))),
    )


# --------------------------------------------------------------------------------------
# Memory of the filter between samples
# --------------------------------------------------------------------------------------
class Memory(NamedTuple):
    """What the filter carries between samples besides ``x`` and ``P``."""

    rejected: FloatArray  # (6,) s of consecutive rejection: velocity, force, then the 4 ADS units
    nis: FloatArray  # (6,) NIS of this sample: velocity, force, alpha/beta vane, pitot, static port
    innovation: FloatArray  # (10,) v_n v_e v_d f_x f_y f_z, then the 4 ADS units
    innovation_std: FloatArray  # (10,) their predicted 1-sigma, sqrt of diag(H P H^T + R)
    lowpass: FloatArray  # (12,) low-passed force/qbar (3) and aero-error columns/qbar (3x3)
    status: NDArray[np.int64]  # (3,) cache valid, low-pass set, quality of this sample
    cache_f: FloatArray  # (3,) force at the posterior, reused by the next prediction
    cache_H: FloatArray  # (3, n) its Jacobian
    F: FloatArray  # (n, n) transition of the last prediction
    guard: FloatArray  # (1,) s the EKF has disagreed with the basic VAD (guard)
    ads: FloatArray  # (4, ADS_MEM) per ADS sensor: fault-test state (air_data_sensors.F_*)
    ads_bits: NDArray[np.int64]  # (1,) ADS sensors excluded (ads_quality bits)


M_CACHE, M_LP_SET, M_QUALITY = 0, 1, 2
ADS_MEM = 36
"""Columns of ``Memory.ads`` (:mod:`vairdata.estimation.measurements.air_data_sensors`)."""
ADS_F_TIME, ADS_F_USED, ADS_F_SINCE = 0, 10, 19
"""``Memory.ads`` columns the update reads: s fused; fused at least once; s since the last fused reading."""


def new_memory(n: int) -> Memory:
    """Zeroed memory for ``n`` states (the filter then starts from its prior)."""
    return Memory(
        rejected=np.zeros(6), nis=np.full(6, np.nan), innovation=np.full(10, np.nan),
        innovation_std=np.full(10, np.nan), lowpass=np.zeros(12),
        status=np.zeros(3, dtype=np.int64), cache_f=np.zeros(3), cache_H=np.zeros((3, n)), F=np.eye(n),
        guard=np.zeros(1), ads=np.zeros((4, ADS_MEM)), ads_bits=np.zeros(1, dtype=np.int64),
    )  # fmt: skip


def reset_memory(mem: Memory) -> None:
    """Forget the flight (keep the arrays)."""
    mem.rejected[:] = 0.0
    mem.nis[:] = np.nan
    mem.innovation[:] = np.nan
    mem.innovation_std[:] = np.nan
    mem.lowpass[:] = 0.0
    mem.status[:] = 0
    mem.F[:, :] = np.eye(mem.F.shape[0])
    mem.guard[:] = 0.0
    mem.ads[:, :] = 0.0
    mem.ads_bits[:] = 0


# --------------------------------------------------------------------------------------
# Scratch
# --------------------------------------------------------------------------------------
class Work(NamedTuple):
    """Preallocated scratch of one filter (``n`` states; measurement groups of up to 3)."""

    f: FloatArray  # (3,) predicted specific force
    H: FloatArray  # (3, n) its Jacobian
    acc: FloatArray  # (3,) NED acceleration
    FP: FloatArray  # (n, n) F P
    Phi_t: FloatArray  # (5, 5) Dryden transition
    Q_t: FloatArray  # (5, 5) Dryden noise
    uvw: FloatArray  # (3,) body TAS
    x_old: FloatArray  # (n,) state before the prediction
    Hm: FloatArray  # (3, n) measurement Jacobian of a group
    R: FloatArray  # (3, 3) its noise
    y: FloatArray  # (3,) its innovation
    HP: FloatArray  # (3, n) H P
    S: FloatArray  # (3, 3) innovation covariance
    S_inv: FloatArray  # (3, 3)
    K: FloatArray  # (n, 3) gain
    KS: FloatArray  # (n, 3) K S
    x_prior: FloatArray  # (n,) state before the force update
    x_mean: FloatArray  # (n,) the mean flow (gust states zeroed)
    f_mean: FloatArray  # (3,) force at the mean flow
    terms: FloatArray  # (12,) this sample's force-proportional Jacobian terms
    rows: NDArray[np.int64]  # (3,) the usable components of a group
    tas_vec: FloatArray  # (3,) body TAS (air-data output)
    tas_cov: FloatArray  # (3, 3) its covariance
    tas_jac: FloatArray  # (3, st.DW + 1) d TAS_body / d x (leading block)
    air_row: FloatArray  # (9,) airdata.AIR_COLUMNS
    ads_row: FloatArray  # (4,) this sample's ADS readings (NaN: none), filled by the driver
    ads_grad: FloatArray  # (5,) a sensor model's gradient
    f_plus: FloatArray  # (3,) force at the mean flow with Mach + h (Mach linearisation)
    f_minus: FloatArray  # (3,) ... Mach - h
    dfdm: FloatArray  # (3,) d f / d Mach at the mean flow (airspeed fixed)
    f_var: FloatArray  # (3,) the Mach linearisation's error variance per axis


def new_work(n: int) -> Work:
    """Scratch for ``n`` states."""
    z = np.zeros
    return Work(
        f=z(3), H=z((3, n)), acc=z(3), FP=z((n, n)), Phi_t=z((5, 5)), Q_t=z((5, 5)), uvw=z(3), x_old=z(n),
        Hm=z((3, n)), R=z((3, 3)), y=z(3), HP=z((3, n)), S=z((3, 3)), S_inv=z((3, 3)), K=z((n, 3)),
        KS=z((n, 3)), x_prior=z(n), x_mean=z(n), f_mean=z(3), terms=z(12), rows=np.zeros(3, dtype=np.int64),
        tas_vec=z(3), tas_cov=z((3, 3)), tas_jac=z((3, st.DW + 1)), air_row=z(9), ads_row=np.full(4, np.nan),
        ads_grad=z(5), f_plus=z(3), f_minus=z(3), dfdm=z(3), f_var=z(3),
    )  # fmt: skip


@structref.register
class FilterStruct(types.StructRef):
    """A named tuple's fields behind one pointer (a numba structref, :func:`as_struct`)."""


class FilterStructProxy(structref.StructRefProxy):
    """A :class:`FilterStruct` held by Python (:func:`as_structs`)."""


structref.define_boxing(FilterStruct, FilterStructProxy)


def _as_struct(typingctx: Any, tup: Any) -> Any:
    """A named tuple's fields (:class:`Settings`, :class:`Memory`, :class:`Work`, ``Program``, ``AeroWork``)
    in a :class:`FilterStruct`, sharing its arrays: a named tuple crosses a compiled call as its every field
    (about 500 machine words for the five), a structref as one pointer; its fields read as the tuple's."""
    if not isinstance(tup, types.BaseNamedTuple):
        return None
    fields: list[tuple[str, Any]] = list(zip(tup.fields, tup.types, strict=True))  # type: ignore[attr-defined]
    inst_type = FilterStruct([(name, types.unliteral(t)) for name, t in fields])

    def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
        data_type = inst_type.get_data_type()
        alloc_type = context.data_model_manager[data_type].get_value_type()
        size = context.get_constant(types.uintp, context.get_abi_sizeof(alloc_type))
        meminfo = context.nrt.meminfo_alloc_dtor(builder, size, imp_dtor(context, builder.module, inst_type))
        ptr = builder.bitcast(context.nrt.meminfo_data(builder, meminfo), alloc_type.as_pointer())
        data = cgutils.create_struct_proxy(data_type)(context, builder, ref=ptr)
        for i, (name, t) in enumerate(fields):
            value = builder.extract_value(args[0], i)
            context.nrt.incref(builder, t, value)
            setattr(data, name, value)
        inst = cgutils.create_struct_proxy(inst_type)(context, builder)
        inst.meminfo = meminfo
        return inst._getvalue()

    return inst_type(tup), codegen


as_struct: Any = intrinsic(_as_struct)


@njit(cache=True)
def as_structs(cfg: Any, mem: Any, prog: Any, aw: Any, wk: Any) -> Any:
    """:func:`as_struct` of the filter's settings, memory, ADB program and scratches, from Python."""
    return as_struct(cfg), as_struct(mem), as_struct(prog), as_struct(aw), as_struct(wk)
