"""Sensors of the DTFT set (paper Sec. V, Table 1), applied to the JSBSim truth.

- **Accelerometers** (MEMS): specific force at the CG + a constant bias per axis
  (``N(0, 0.015 m/s^2)`` by default) + white noise.
- **Gyros** (fibre-optic): body rates + bias (``N(0, 3 deg/h)``) + white noise. The
  rates are JSBSim's ``velocities/{p,q,r}-rad_sec`` (relative to the Earth, what the
  aerodynamics use); the Earth's rate is not added.
- **AHRS** Euler angles: truth + bias + white noise.
- **INS velocity**: the true velocity plus the error of integrating the measured
  specific force with the measured attitude, ``e_v(t) = e_v(0) + int (C_ned_from_body(eul_meas)
  f_meas - C_ned_from_body(eul) f) dt`` (exact gravity), plus white noise; latitude and
  longitude carry the integral of that error. No GPS (paper Sec. V).
- **Altitude**: truth + bias + white noise.
- **Control positions**: truth + bias + white noise.
- **Vanes**: a lightly damped second-order system per vane,
  ``x'' + 2 zeta w_n x' + w_n^2 x = w_n^2 a_local``, whose natural frequency follows the
  aerodynamic spring, ``w_n = 2 pi f_ref sqrt(qbar / qbar_ref)``: at the low airspeed
  just after release the vanes swing slowly and widely from their resting angle (the
  large early oscillations of Fig. 7). ``a_local`` includes the flow curvature at a vane
  on a nose boom ``arm`` ahead of the CG: ``w - q arm``, ``v + r arm``. Mechanical stops
  at ``limit_deg``. Then a positioning bias and noise (Table 1: 0.5 deg).
- **Mach probe**: pitot-static pressures from the truth (isentropic below Mach 1, the
  Rayleigh pitot formula above), a static-source error outside the calibrated range
  (a bump peaking at Mach 1, zero inside ``calibrated_min_mach .. calibrated_max_mach``),
  a first-order pneumatic lag, a floor and noise on the impact pressure (the low
  saturation of the transducers), Mach recovered with the air-data-computer formulas;
  then a bias and noise (Table 1: 0.01 in the calibrated range). ``tas_meas`` uses a
  temperature with a constant error.
- **Vane readings** ``alpha_meas``, ``beta_meas``: the vane angle above times ``1 + k_up``,
  a residual upwash-calibration scale error per vane (``N(0, upwash_scale_sigma)``), plus
  the positioning bias and the noise.
- **Pitot** ``pt_meas`` (issue 21): the total pressure of the truth, ``p (1 + q_c/p)`` with
  :func:`impact_pressure_ratio` (isentropic below Mach 1, Rayleigh pitot above), through a
  first-order pneumatic lag, plus a transducer bias and noise.
- **Static port** ``ps_meas``: the static pressure plus a residual position error that
  depends on Mach, ``dp = qbar (k_0 + k_t b(M))`` with ``b`` the transonic bump of the Mach
  probe above (0 up to ``calibrated_max_mach``, 1 at Mach 1), ``k_0 ~ N(0,
  position_error_sigma)``, ``k_t ~ N(0, transonic_error_sigma)``; lagged, plus a bias and
  noise. The pitot and static-port draws come after every other draw, so that adding them
  left the other columns of a seed unchanged.
- Both pressure transducers read nothing below :data:`TRANSDUCER_FLOOR_PA` (``NaN``: the
  contract's "no reading on that row"): high on a reentry the pressure is a fraction of a
  pascal, smaller than the transducer's bias.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vairdata.constants import GAMMA_AIR, R_AIR
from vairdata.frames import C_ned_from_body

FloatArray = NDArray[np.float64]

DEG = math.pi / 180.0
EARTH_RADIUS_M = 6371000.0


def impact_pressure_ratio(mach: FloatArray) -> FloatArray:
    """``q_c / p`` of a pitot-static probe: isentropic below Mach 1, Rayleigh above."""
    m = np.asarray(mach, dtype=float)
    g = GAMMA_AIR
    sub = (1.0 + 0.5 * (g - 1.0) * m * m) ** (g / (g - 1.0)) - 1.0
    with np.errstate(divide="ignore", invalid="ignore"):
        m2 = np.maximum(m * m, 1.0)
        sup = (((g + 1.0) ** 2 * m2) / (4.0 * g * m2 - 2.0 * (g - 1.0))) ** (g / (g - 1.0)) * (
            (1.0 - g + 2.0 * g * m2) / (g + 1.0)
        ) - 1.0
    return np.where(m < 1.0, sub, sup)


_MACH_TABLE = np.linspace(0.0, 5.0, 50001)
_RATIO_TABLE = impact_pressure_ratio(_MACH_TABLE)


def mach_from_impact_ratio(ratio: FloatArray) -> FloatArray:
    """Inverse of :func:`impact_pressure_ratio` (table, 1e-4 in Mach)."""
    return np.interp(np.asarray(ratio, dtype=float), _RATIO_TABLE, _MACH_TABLE)


def transonic_bump(mach: FloatArray, calibrated_max_mach: float) -> FloatArray:
    """Shape of the transonic static-source error: 0 up to ``calibrated_max_mach``, a
    sine-squared rise to 1 at Mach 1, then a Gaussian fall (width 0.15 in Mach)."""
    m = np.asarray(mach, dtype=float)
    hi = calibrated_max_mach
    return np.where(
        m <= hi,
        0.0,
        np.where(
            m <= 1.0,
            np.sin(0.5 * math.pi * (m - hi) / max(1.0 - hi, 1e-6)) ** 2,
            np.exp(-(((m - 1.0) / 0.15) ** 2)),
        ),
    )


def pneumatic_lag(x: FloatArray, tau: float, dt: float) -> FloatArray:
    """First-order lag ``tau y' + y = x`` (exact for an input held over each step), starting
    in steady state on ``x[0]``."""
    return _lag(np.asarray(x, dtype=float), tau, dt)


def _lag(x: FloatArray, tau: float, dt: float) -> FloatArray:
    if tau <= 0.0:
        return x.copy()
    from scipy.signal import lfilter

    a = math.exp(-dt / tau)
    return lfilter([1.0 - a], [1.0, -a], x, zi=[a * x[0]])[0]


def vane_response(
    local_angle: FloatArray, omega_n: FloatArray, zeta: float, x0: float, limit: float, dt: float
) -> FloatArray:
    """Integrate a second-order vane with time-varying natural frequency.

    Semi-implicit Euler on sub-steps of at most ``0.05 / w_n``; the input is held over
    each step; mechanical stops at ``+-limit`` stop the vane.
    """
    n = local_angle.size
    out = np.empty(n)
    x, v = float(x0), 0.0
    for k in range(n):
        out[k] = x
        w = float(omega_n[k])
        target = float(local_angle[k])
        n_sub = max(1, math.ceil(w * dt / 0.05))
        h = dt / n_sub
        w2, c = w * w, 2.0 * zeta * w
        for _ in range(n_sub):
            v += h * (w2 * (target - x) - c * v)
            x += h * v
            if x > limit:
                x, v = limit, 0.0
            elif x < -limit:
                x, v = -limit, 0.0
    return out


def measure(
    truth: dict[str, FloatArray], sensors: dict[str, Any], dt: float, rng: np.random.Generator
) -> tuple[dict[str, FloatArray], dict[str, Any]]:
    """Sensor outputs (contract names) and the realised sensor errors.

    Random draws come from ``rng`` in a fixed order (accelerometer, gyro, AHRS, INS,
    altimeter, controls, vanes, Mach probe), so that one seed gives one flight log.
    """
    n = truth["t"].size
    out: dict[str, FloatArray] = {}
    realised: dict[str, Any] = {}

    acc = sensors["accelerometer"]
    f_true = np.stack([truth["f_x"], truth["f_y"], truth["f_z"]], axis=-1)
    acc_bias = rng.normal(0.0, acc["bias_sigma_m_s2"], 3)
    f_meas = f_true + acc_bias + rng.normal(0.0, acc["noise_sigma_m_s2"], (n, 3))
    realised["accelerometer_bias_m_s2"] = acc_bias

    gyro = sensors["gyro"]
    pqr = np.stack([truth["p"], truth["q"], truth["r"]], axis=-1)
    gyro_bias = rng.normal(0.0, gyro["bias_sigma_deg_h"] * DEG / 3600.0, 3)
    pqr_meas = pqr + gyro_bias + rng.normal(0.0, gyro["noise_sigma_deg_s"] * DEG, (n, 3))
    realised["gyro_bias_rad_s"] = gyro_bias

    ahrs = sensors["ahrs"]
    eul = np.stack([truth["roll"], truth["pitch"], truth["yaw"]], axis=-1)
    eul_bias = rng.normal(0.0, ahrs["bias_sigma_deg"] * DEG, 3)
    eul_meas = eul + eul_bias + rng.normal(0.0, ahrs["noise_sigma_deg"] * DEG, (n, 3))
    eul_meas[:, 0] = (eul_meas[:, 0] + math.pi) % (2.0 * math.pi) - math.pi
    eul_meas[:, 2] = eul_meas[:, 2] % (2.0 * math.pi)
    realised["ahrs_bias_rad"] = eul_bias

    ins = sensors["ins"]
    a_meas = np.einsum("kij,kj->ki", C_ned_from_body(eul_meas[:, 0], eul_meas[:, 1], eul_meas[:, 2]), f_meas)
    a_true = np.einsum("kij,kj->ki", C_ned_from_body(eul[:, 0], eul[:, 1], eul[:, 2]), f_true)
    da = a_meas - a_true
    v0_err = rng.normal(0.0, ins["initial_velocity_sigma_m_s"], 3)
    e_v = v0_err + np.concatenate([np.zeros((1, 3)), np.cumsum(0.5 * (da[1:] + da[:-1]) * dt, axis=0)])
    v_true = np.stack([truth["v_n"], truth["v_e"], truth["v_d"]], axis=-1)
    v_meas = v_true + e_v + rng.normal(0.0, ins["noise_sigma_m_s"], (n, 3))
    e_pos = np.concatenate([np.zeros((1, 3)), np.cumsum(0.5 * (e_v[1:] + e_v[:-1]) * dt, axis=0)])
    realised["ins_initial_velocity_error_m_s"] = v0_err

    alt_cfg = sensors["altimeter"]
    alt_bias = float(rng.normal(0.0, alt_cfg["bias_sigma_m"]))
    alt_meas = truth["alt"] + alt_bias + rng.normal(0.0, alt_cfg["noise_sigma_m"], n)
    realised["altimeter_bias_m"] = alt_bias

    out["lat"] = truth["lat"] + np.degrees(e_pos[:, 0] / EARTH_RADIUS_M)
    out["lon"] = truth["lon"] + np.degrees(e_pos[:, 1] / (EARTH_RADIUS_M * np.cos(np.radians(truth["lat"]))))
    out["alt"] = alt_meas
    out["v_n"], out["v_e"], out["v_d"] = v_meas[:, 0], v_meas[:, 1], v_meas[:, 2]
    out["roll"], out["pitch"], out["yaw"] = eul_meas[:, 0], eul_meas[:, 1], eul_meas[:, 2]
    out["p"], out["q"], out["r"] = pqr_meas[:, 0], pqr_meas[:, 1], pqr_meas[:, 2]
    out["f_x"], out["f_y"], out["f_z"] = f_meas[:, 0], f_meas[:, 1], f_meas[:, 2]

    ctl = sensors["controls"]
    control_bias = {}
    for name in sorted(k for k in truth if k.startswith("delta_")):
        bias = float(rng.normal(0.0, ctl["bias_sigma_deg"] * DEG))
        out[name] = truth[name] + bias + rng.normal(0.0, ctl["noise_sigma_deg"] * DEG, n)
        control_bias[name] = bias
    realised["control_bias_rad"] = control_bias

    out["mass"] = truth["mass"] * (1.0 + sensors["mass"]["bias_fraction"])

    # Vanes.
    vane = sensors["vanes"]
    u, v, w = truth["u_air"], truth["v_air"], truth["w_air"]
    arm = vane["arm_m"]
    w_loc = w - truth["q"] * arm
    v_loc = v + truth["r"] * arm
    speed = np.sqrt(u * u + v_loc * v_loc + w_loc * w_loc)
    alpha_local = np.arctan2(w_loc, u)
    beta_local = np.arcsin(np.clip(v_loc / np.maximum(speed, 1e-9), -1.0, 1.0))
    omega = (
        2.0
        * math.pi
        * vane["natural_frequency_hz"]
        * np.sqrt(np.maximum(truth["qbar"], 0.0) / vane["reference_qbar_pa"])
    )
    limit = vane["limit_deg"] * DEG
    zeta = vane["damping_ratio"]
    a_vane = vane_response(alpha_local, omega, zeta, vane["initial_alpha_deg"] * DEG, limit, dt)
    b_vane = vane_response(beta_local, omega, zeta, vane["initial_beta_deg"] * DEG, limit, dt)
    vane_bias = rng.normal(0.0, vane["bias_sigma_deg"] * DEG, 2)
    out["alpha_meas"] = a_vane + vane_bias[0] + rng.normal(0.0, vane["noise_sigma_deg"] * DEG, n)
    out["beta_meas"] = b_vane + vane_bias[1] + rng.normal(0.0, vane["noise_sigma_deg"] * DEG, n)
    realised["vane_bias_rad"] = vane_bias
    realised["vane_angle_rad"] = np.stack([a_vane, b_vane])  # the vanes' own angles (not written)

    # Mach probe.
    probe = sensors["mach_probe"]
    mach = truth["mach"]
    p_true = truth["pressure"]
    qc_true = p_true * impact_pressure_ratio(mach)
    lo, hi = probe["calibrated_min_mach"], probe["calibrated_max_mach"]
    # Static-source error: zero in the calibrated range, a bump peaking at Mach 1 above it.
    bump = transonic_bump(mach, hi)
    p_meas = p_true * (1.0 + probe["transonic_static_error"] * bump)
    qc_meas = qc_true + p_true - p_meas  # total pressure unaffected by the static-source error
    p_lag = _lag(p_meas, probe["lag_s"], dt)
    qc_lag = _lag(qc_meas, probe["lag_s"], dt)
    qc_noisy = np.maximum(qc_lag, probe["min_qc_pa"]) + rng.normal(0.0, probe["qc_noise_pa"], n)
    mach_probe = mach_from_impact_ratio(np.maximum(qc_noisy, 0.0) / p_lag)
    mach_bias = float(rng.normal(0.0, probe["bias_sigma"]))
    out["mach_meas"] = mach_probe + mach_bias + rng.normal(0.0, probe["noise_sigma"], n)
    t_bias = float(rng.normal(0.0, probe["temperature_sigma_k"]))
    out["tas_meas"] = out["mach_meas"] * np.sqrt(GAMMA_AIR * R_AIR * (truth["temperature"] + t_bias))
    realised["mach_bias"] = mach_bias
    realised["probe_temperature_bias_k"] = t_bias
    realised["mach_probe_calibrated"] = [lo, hi]
    _air_data_system(truth, sensors, dt, rng, out, realised)
    return out, realised


#: Lowest pressure the simulated pitot and static transducers read, Pa (below: ``NaN``).
TRANSDUCER_FLOOR_PA = 50.0


def _air_data_system(
    truth: dict[str, FloatArray],
    sensors: dict[str, Any],
    dt: float,
    rng: np.random.Generator,
    out: dict[str, FloatArray],
    realised: dict[str, Any],
) -> None:
    """The ADS errors of issue 21, drawn after every other sensor: vane upwash scale, pitot
    ``pt_meas``, static port ``ps_meas`` (module docstring)."""
    n = truth["t"].size
    vane = sensors["vanes"]
    a_vane, b_vane = realised.pop("vane_angle_rad")
    scale = rng.normal(0.0, vane["upwash_scale_sigma"], 2)
    out["alpha_meas"] = out["alpha_meas"] + scale[0] * a_vane
    out["beta_meas"] = out["beta_meas"] + scale[1] * b_vane
    realised["vane_scale"] = scale

    p_true, mach, qbar = truth["pressure"], truth["mach"], truth["qbar"]
    pitot = sensors["pitot"]
    pt_true = p_true * (1.0 + impact_pressure_ratio(mach))
    pt_bias = float(rng.normal(0.0, pitot["bias_sigma_pa"]))
    out["pt_meas"] = (
        pneumatic_lag(pt_true, pitot["lag_s"], dt) + pt_bias + rng.normal(0.0, pitot["noise_sigma_pa"], n)
    )
    realised["pitot_bias_pa"] = pt_bias

    port = sensors["static_port"]
    k0 = float(rng.normal(0.0, port["position_error_sigma"]))
    kt = float(rng.normal(0.0, port["transonic_error_sigma"]))
    ps_local = p_true + qbar * (k0 + kt * transonic_bump(mach, port["calibrated_max_mach"]))
    ps_bias = float(rng.normal(0.0, port["bias_sigma_pa"]))
    out["ps_meas"] = (
        pneumatic_lag(ps_local, port["lag_s"], dt) + ps_bias + rng.normal(0.0, port["noise_sigma_pa"], n)
    )
    realised["static_position_error"] = [k0, kt]
    realised["static_bias_pa"] = ps_bias
    for name in ("pt_meas", "ps_meas"):
        out[name] = np.where(out[name] >= TRANSDUCER_FLOOR_PA, out[name], np.nan)
