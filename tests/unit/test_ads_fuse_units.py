"""The fused ADS units (issue 21, ``--air-data fuse``): the full h(x) of each sensor against
independent formulas, its Jacobian row against central finite differences of h(x), the state
layout with and without the ADS block, and the fault tests on a synthetic stream."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from vairdata.constants import GAMMA_AIR, R_AIR
from vairdata.estimation import state as st
from vairdata.estimation.airdata import total_pressure
from vairdata.estimation.config import FilterConfig
from vairdata.estimation.layout import (
    U_A,
    U_CTRL,
    U_PS,
    U_Q,
    U_R,
    U_RHO,
    U_T,
    U_WE,
    U_WN,
    new_memory,
    new_work,
    settings_from_config,
)  # fmt: skip
from vairdata.estimation.measurements import air_data_sensors as ads
from vairdata.frames import C_ned_from_body

DEG = math.pi / 180.0
ARM = 8.0


def _setup(seed: int = 0, vane_hz: float = 0.0) -> tuple[np.ndarray, np.ndarray, object]:
    """A state and inputs; ``vane_hz`` 0: the readings of the local angles (no vane dynamics)."""
    rng = np.random.default_rng(seed)
    cfg = FilterConfig(ads_fuse=True, ads_vane_arm_m=ARM, ads_vane_frequency_hz=vane_hz)
    settings = settings_from_config(cfg, np.array([2.5, 2.5]), np.array([3000.0, 3000.0]))
    layout = st.StateLayout(True, True)
    x = np.zeros(layout.n)
    x[st.VEL] = [230.0, 40.0, 35.0]
    x[st.DELTA_E], x[st.DELTA_N] = 1.5, -2.0
    x[st.TURB] = rng.normal(0.0, 1.0, 5)
    a0 = layout.ads0
    x[a0 : a0 + st.N_ADS] = [0.004, 0.02, -0.003, -0.015, 12.0, 0.004, 0.01, 0.09, 0.3, 0.02, -0.2]
    u = np.zeros(U_CTRL)
    C_bn = np.asarray(C_ned_from_body(0.1, 0.08, 0.6), dtype=float).reshape(3, 3).T
    u[0:9] = C_bn.reshape(9)
    u[U_WN], u[U_WE] = 10.0, -6.0
    T, p = 225.0, 19000.0
    u[U_T], u[U_PS] = T, p
    u[U_RHO] = 0.5 * p / (R_AIR * T)
    u[U_A] = math.sqrt(GAMMA_AIR * R_AIR * T)
    u[U_Q], u[U_R] = 0.12, -0.05
    return x, u, settings


def _tas(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    C_bn = u[0:9].reshape(3, 3)
    air = np.array([x[0] - u[U_WN] - x[st.DELTA_N], x[1] - u[U_WE] - x[st.DELTA_E], x[2]])
    return C_bn @ air + x[st.DU : st.DU + 3]


def _central_differences(f: Callable[[np.ndarray], float], x: np.ndarray) -> np.ndarray:
    """d f / d x by central differences, a step of 1e-6 relative (at least 1e-6) per state."""
    fd = np.empty(x.size)
    for j in range(x.size):
        step = 1e-6 * max(1.0, abs(x[j]))
        up, dn = x.copy(), x.copy()
        up[j] += step
        dn[j] -= step
        fd[j] = (f(up) - f(dn)) / (2 * step)
    return fd


def _h(s: int, x: np.ndarray, u: np.ndarray, cfg: object) -> tuple[float, np.ndarray]:
    H = np.zeros(x.size)
    h = ads.reading(s, x, u, cfg, np.zeros(3), np.zeros(5), H)
    return h, H


def test_readings_match_independent_formulas() -> None:
    x, u, cfg = _setup()
    a0 = st.StateLayout(True, True).ads0
    b_a, k_a, b_b, k_b, b_pt, dp, k_ps = x[a0 : a0 + st.A_VANE]
    uu, vv, ww = _tas(x, u)
    T, p = u[U_T], u[U_PS] * (1 + dp)
    # vanes: the local flow on a boom ARM ahead of the CG
    wl, vl = ww - u[U_Q] * ARM, vv + u[U_R] * ARM
    assert _h(0, x, u, cfg)[0] == pytest.approx((1 + k_a) * math.atan2(wl, uu) + b_a, abs=1e-13)
    Vl = math.sqrt(uu**2 + vl**2 + ww**2)
    assert _h(1, x, u, cfg)[0] == pytest.approx((1 + k_b) * math.asin(vl / Vl) + b_b, abs=1e-13)
    V = math.sqrt(uu**2 + vv**2 + ww**2)
    mach = V / math.sqrt(GAMMA_AIR * R_AIR * T)
    pt = float(total_pressure(np.array(p), np.array(mach)))
    assert _h(2, x, u, cfg)[0] == pytest.approx(pt + b_pt, rel=1e-12)
    qbar = 0.5 * GAMMA_AIR * p * mach**2
    assert _h(3, x, u, cfg)[0] == pytest.approx(p + k_ps * qbar, rel=1e-12)


@pytest.mark.parametrize("sensor", [0, 1, 2, 3])
@pytest.mark.parametrize("seed", [0, 1])
def test_jacobian_rows_match_finite_differences_of_h(sensor: int, seed: int) -> None:
    x, u, cfg = _setup(seed)
    if seed == 1:  # supersonic: the Rayleigh branch of the pitot
        x[st.VEL] = [330.0, 60.0, 60.0]
    _, H = _h(sensor, x, u, cfg)
    fd = _central_differences(lambda z: _h(sensor, z, u, cfg)[0], x)
    scale = np.max(np.abs(fd))
    np.testing.assert_allclose(H, fd, atol=1e-7 * scale, rtol=1e-6)
    # only the airspeed states and the sensor's own error states enter
    own = {0: (st.A_BA, st.A_KA), 1: (st.A_BB, st.A_KB), 2: (st.A_BPT, st.A_DP),
           3: (st.A_DP, st.A_KPS)}[sensor]  # fmt: skip
    a0 = st.StateLayout(True, True).ads0
    allowed = set(range(st.DW + 1)) | {a0 + i for i in own}
    assert all(H[j] == 0.0 for j in range(x.size) if j not in allowed)


def test_layout_without_the_block_is_unchanged() -> None:
    assert st.StateLayout(True).n == 19 and st.StateLayout(False).n == 16
    lay = st.StateLayout(True, True)
    assert lay.n == 30 and lay.names[19:] == st.ADS_NAMES and lay.ads0 == 19
    assert st.StateLayout(False, True).ads0 == 16
    off = settings_from_config(FilterConfig(), np.array([2.5, 2.5]), np.array([3e3, 3e3]))
    assert off.n_ads == 0


def _stream(cfg_over: dict[str, float], fault: str | None, n: int = 1500) -> tuple[np.ndarray, np.ndarray]:
    """The ADS units alone on a steady flight: readings from the true state with noise; a
    fault from sample 600 on. Returns the ADS quality bits and the alpha-vane bias estimate."""
    x, u, _ = _setup()
    cfg = settings_from_config(FilterConfig(ads_fuse=True, ads_vane_arm_m=ARM, ads_vane_frequency_hz=0.0,
                                            ads_vane_sigma=math.radians(0.3), **cfg_over),
                               np.array([2.5, 2.5]), np.array([3000.0, 3000.0]))  # fmt: skip
    truth = x.copy()
    lay = st.StateLayout(True, True)
    xf = truth.copy()
    xf[lay.ads0 : lay.ads0 + st.N_ADS] = 0.0
    P = np.eye(lay.n) * 1e-4
    a0 = lay.ads0
    P[a0 : a0 + st.A_VANE, a0 : a0 + st.A_VANE] = np.diag([0.005, 0.02, 0.005, 0.02, 30.0, 0.005, 0.015]) ** 2
    mem, wk = new_memory(lay.n), new_work(lay.n)
    rng = np.random.default_rng(3)
    bits = np.zeros(n, dtype=np.int64)
    bias = np.zeros(n)
    sig = (0.1 * DEG, 0.1 * DEG, 3.0, 2.0)
    stuck = None
    base = _tas(truth, u)
    for k in range(n):
        row = np.array([_h(s, truth, u, cfg)[0] + rng.normal(0.0, sig[s]) for s in range(4)])
        if fault == "stuck" and k >= 600:
            stuck = row[0] if stuck is None else stuck
            row[0] = stuck
        if fault == "stuck":  # the true angle of attack moves after the vane sticks, the airspeed not
            d = math.radians(1.2) * math.sin(0.02 * max(0, k - 600))
            c, sn = math.cos(d), math.sin(d)
            uu, ww = base[0] * c - base[2] * sn, base[0] * sn + base[2] * c
            truth[st.DU], truth[st.DW] = x[st.DU] + uu - base[0], x[st.DW] + ww - base[2]
            xf[st.DU], xf[st.DW] = truth[st.DU], truth[st.DW]  # the rest of the filter follows it
        if fault == "blocked" and k >= 600:
            row[2] = row[3]  # drain open, bled: total pressure reads static
        wk.ads_row[:] = row
        ads.fuse(0.01, u, xf, P, cfg, mem, wk)
        bits[k] = mem.ads_bits[0]
        bias[k] = xf[a0 + st.A_BA]
    return bits, bias


def test_fault_tests_name_and_exclude_the_faulty_sensor() -> None:
    bits, bias = _stream({}, None)
    assert not bits.any()
    assert abs(bias[-1] - 0.004) < 3 * 0.1 * DEG  # the bias learnt
    bits, _ = _stream({}, "stuck")
    assert bits[599] == 0 and bits[-1] == 1  # the alpha vane, only
    bits, _ = _stream({}, "blocked")
    first = int(np.flatnonzero(bits)[0])
    assert bits[-1] == 4 and 600 <= first < 700  # the pitot, within a second
    # below the q-bar gate nothing is fused or tested
    bits, bias = _stream({"ads_qbar_min_pa": 1e9}, "blocked")
    assert not bits.any() and np.all(bias == 0.0)


# -- the vane dynamics (ads_vane_frequency_hz > 0): the vanes' angle and rate as states ------------


def test_vane_transition_is_the_exact_second_order_response() -> None:
    """``vane_transition`` against the matrix exponential of the spring-mass-damper
    ``theta'' = -wn^2 (theta - a) - 2 zeta wn theta'``, and its physics: a step of the local
    angle overshoots by ``exp(-pi zeta / sqrt(1 - zeta^2))`` (78 % at zeta = 0.08)."""
    from scipy.linalg import expm

    for wn, zeta, dt in ((50.0, 0.08, 0.01), (12.0, 0.3, 0.01), (100.0, 0.08, 0.02)):
        A = np.array([[0.0, 1.0], [-wn * wn, -2.0 * zeta * wn]])
        np.testing.assert_allclose(np.array(ads.vane_transition(wn, zeta, dt)).reshape(2, 2), expm(A * dt),
                                   rtol=1e-10, atol=1e-12)  # fmt: skip
    wn, zeta, dt = 50.0, 0.08, 0.001
    p11, p12, p21, p22 = ads.vane_transition(wn, zeta, dt)
    d, r, peak = -1.0, 0.0, -1.0  # theta - a after a unit step of a
    for _ in range(2000):
        d, r = p11 * d + p12 * r, p21 * d + p22 * r
        peak = max(peak, d)
    assert peak == pytest.approx(math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2)), rel=1e-3)


def _propagated(x: np.ndarray, u: np.ndarray, cfg: object, dt: float) -> tuple[np.ndarray, np.ndarray]:
    n = x.size
    xn, F = x.copy(), np.eye(n)
    ads.propagate_vanes(dt, x, xn, u, cfg, F, new_work(n))
    return xn, F


def test_vane_states_follow_the_simulated_vane() -> None:
    """The filter's vane states against the simulator's vane (an independent integrator,
    ``simulation.sensors.vane_response``) on the same local angle: a vane released 10 deg away
    rings down onto it, and the two agree to a small fraction of the ringing."""
    from vairdata.simulation.sensors import vane_response

    x, u, cfg = _setup(0, vane_hz=8.0)
    a0 = st.StateLayout(True, True).ads0
    iv = a0 + st.A_VANE
    alpha_l = ads.local_angle(0, x, u, cfg, np.zeros(3), np.zeros(5), np.zeros(x.size))
    tas = _tas(x, u)
    qbar = u[U_RHO] * float(tas @ tas)
    wn = 2 * math.pi * 8.0 * math.sqrt(qbar / 10000.0)
    dt, n = 0.01, 300
    x[iv], x[iv + 1] = alpha_l + 10 * DEG, 0.0
    sim = vane_response(np.full(n, alpha_l), np.full(n, wn), 0.08, alpha_l + 10 * DEG, math.radians(60.0), dt)
    filt = np.empty(n)
    for k in range(n):
        filt[k] = x[iv]
        x, _ = _propagated(x, u, cfg, dt)
    assert np.max(np.abs(filt - alpha_l)) > 5 * DEG and abs(filt[-1] - alpha_l) < 0.5 * DEG  # rings down
    # within the simulator's integration error (semi-implicit Euler, h w_n <= 0.05: a phase lead
    # of a few per cent of the transient), and far closer than a vane 10 % stiffer
    assert np.max(np.abs(filt - sim)) < 0.03 * 10 * DEG and np.max(np.abs(filt - sim)[100:]) < 1e-3
    stiff = vane_response(np.full(n, alpha_l), np.full(n, 1.1 * wn), 0.08, alpha_l + 10 * DEG,
                          math.radians(60.0), dt)  # fmt: skip
    assert np.max(np.abs(stiff - sim)) > 3 * np.max(np.abs(filt - sim))


def test_vane_transition_rows_match_finite_differences() -> None:
    """The F rows of the vane states: d(theta_1, theta'_1)/dx by central differences of the
    propagation (the local angle's Jacobian through the velocity, wind and turbulence)."""
    x, u, cfg = _setup(1, vane_hz=8.0)
    iv = st.StateLayout(True, True).ads0 + st.A_VANE
    for s in range(2):  # near the local angles: w_n's own (undifferentiated) part small
        x[iv + 2 * s] = ads.local_angle(s, x, u, cfg, np.zeros(3), np.zeros(5), np.zeros(x.size)) + 1e-3
        x[iv + 2 * s + 1] = 0.01
    _, F = _propagated(x, u, cfg, 0.01)
    for row in range(iv, iv + 4):
        fd = _central_differences(lambda z, row=row: _propagated(z, u, cfg, 0.01)[0][row], x)
        np.testing.assert_allclose(F[row], fd, atol=1e-3 * np.max(np.abs(fd)), rtol=0)
        assert F[row, iv if row < iv + 2 else iv + 2] != 0.0


def test_vane_reading_is_the_vane_state() -> None:
    x, u, cfg = _setup(0, vane_hz=8.0)
    a0 = st.StateLayout(True, True).ads0
    for s, (ib, ik) in enumerate(((st.A_BA, st.A_KA), (st.A_BB, st.A_KB))):
        h, H = _h(s, x, u, cfg)
        theta = x[a0 + st.A_VANE + 2 * s]
        assert h == pytest.approx((1 + x[a0 + ik]) * theta + x[a0 + ib], abs=1e-15)
        nz = {j for j in range(x.size) if H[j] != 0.0}
        assert nz == {a0 + ib, a0 + ik, a0 + st.A_VANE + 2 * s}
