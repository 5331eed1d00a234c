"""Air-data-system monitor: each ADS sensor checked against the virtual air data (issue 21).

``--air-data monitor`` runs the pure VAD unchanged and then, outside the filter, checks each
air-data-system column of the flight log (``alpha_meas``, ``beta_meas``, ``pt_meas``,
``ps_meas``) against what the VAD's estimate predicts it reads (paper Sec. VI: the VAD as a
backup of a conventional ADS; this is its fault-detection half, without fusion):

- vane ``alpha_meas``: ``alpha - q l / V`` (the flow curvature at a vane ``l`` =
  ``vane_arm_m`` ahead of the CG, ``q`` the logged pitch rate); ``beta_meas``:
  ``beta + r l / V``;
- pitot ``pt_meas``: the total pressure of the VAD's static pressure and Mach
  (:func:`vairdata.estimation.airdata.total_pressure`: isentropic, Rayleigh pitot above Mach 1);
- static port ``ps_meas``: the VAD's static pressure (the forecast's, at the logged altitude).

Each sensor is tested on its own residual ``r = measured - predicted``, so that a fault
names one sensor (the VAD is the common reference; a slow VAD error moves every residual a
little and is absorbed by the baseline below). The residual is tested in units where its
slow part does not grow with the dynamic pressure: rad for the vanes, Mach for the pitot
(divided by ``dpt/dM``), relative for the static port (divided by ``p``). It is taken in
blocks of ``block_s`` (a trimmed mean: a single-sample spike does not move it) and tested
only where the VAD's dynamic pressure is at least ``qbar_min_pa`` (below it real vanes swing
widely at their low natural frequency, paper Fig. 7, and the pressures carry little
information) and the block has readings (``NaN`` is a dropout).

Three tests with persistence, on each gated block after a warm-up of ``warmup_s``:

1. **Absolute chi-square** on ``r / s_abs``, ``s_abs^2 = s_VAD^2 + s_install^2``, with the
   VAD's own 1-sigma (``alpha_std``, ``beta_std``; for the pitot ``dpt/dM mach_std`` and
   ``pressure_rel_sigma`` of the static pressure) and the installation's error budget
   (vane bias and scale, transducer bias, position error): ``persist_n`` of the last
   ``persist_window`` blocks above ``chi2_abs`` (1 dof).
2. **Change test** on ``z = (r - b) / s_d``: ``b`` is a baseline of the residual (the sensor's
   bias and the VAD's slowly varying error), a level and a trend followed by a critically
   damped alpha-beta tracker of time constant ``baseline_tau_s``, learnt by a line fit over
   the warm-up and frozen while a block is suspect (``|z| > suspect_z`` or a CUSUM above half
   its threshold). ``s_d^2 = floor^2 + v + (vad_share s_VAD)^2``: ``v`` the residual's
   short-term scatter about the baseline (exponential mean of ``(r - b)^2`` over
   ``scale_tau_s``, each block clipped at ``suspect_z s_d``, so a fault cannot inflate it
   fast), ``s_VAD`` the VAD's sigma of the tested quantity (Mach sigma for the pitot; for the
   static port the position-error budget ``static_install_sigma qbar / p``, which moves with
   Mach). A two-sided CUSUM ``g = max(0, g +- z - cusum_k)`` alarms at ``cusum_h``;
   ``z^2 > chi2_change`` on ``persist_n`` of ``persist_window`` blocks alarms too (a step).
3. **Stuck test** (vanes): over the last ``stuck_window_s`` of samples, a vane that follows
   the VAD leaves ``var(m - p)`` small against ``var(m)``; a stuck one reads only its noise
   while the VAD's angle moves: ``var(m) < stuck_ratio var(m - p)`` with the VAD's angle
   moving (its standard deviation in the window above ``stuck_min_motion``), on
   ``stuck_persist`` blocks in a row, alarms. It needs the angle to move, which is also when
   a stuck vane starts to mislead.

The defaults were tuned on seeds 1-10 of dtft1 and dtft2 (benchmarks/ads_monitor_study.py;
the figures in docs/estimation.md come from seeds 11-60).

The first alarm flags the sensor for the rest of the flight (it is never trusted again):
``ads_quality`` (per sample, one bit per sensor: :data:`ADS_BITS`) has its bit from the end
of the alarming block on, and the global attribute ``ads_fault_time_<column>`` holds that
time in s since the log's first sample. ``ads_checked_<column>`` counts the blocks tested.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import xarray as xr
from numpy.typing import NDArray

from vairdata.estimation.airdata import total_pressure

FloatArray = NDArray[np.float64]

#: Bit of each ADS column in ``ads_quality`` (the same as the simulator's truth ``ads_fault``).
ADS_BITS: dict[str, int] = {"alpha_meas": 1, "beta_meas": 2, "pt_meas": 4, "ps_meas": 8}

DEG = math.pi / 180.0


@dataclass(frozen=True)
class MonitorConfig:
    """Settings of the ADS monitor (module docstring). Angles in rad, pressures in Pa."""

    vane_arm_m: float = 0.0
    """Distance of the vanes ahead of the CG (a nose boom), m."""
    qbar_min_pa: float = 1500.0
    """Blocks where the VAD's dynamic pressure is below this are not tested."""
    block_s: float = 0.2
    warmup_s: float = 3.0
    """Gated time over which the baseline and the scatter are learnt before testing."""
    baseline_tau_s: float = 5.0
    baseline_trend: bool = True
    """The baseline follows a level and a trend (a critically damped alpha-beta tracker of
    time constant ``baseline_tau_s``), not only a level: a slow drift of the VAD's error or of
    a position error leaves no lag in the tested residual."""
    scale_tau_s: float = 10.0
    vad_share: float = 0.5
    """Share of the VAD's 1-sigma added to the scatter of the change test."""
    suspect_z: float = 3.0
    cusum_k: float = 2.0
    cusum_h: float = 6.0
    chi2_change: float = 25.0
    chi2_abs: float = 25.0
    persist_n: int = 3
    persist_window: int = 5
    stuck_window_s: float = 1.0
    """Vanes: the window of the stuck test (3 below)."""
    stuck_ratio: float = 0.35
    stuck_min_motion: float = 0.1 * DEG
    stuck_persist: int = 2
    pressure_rel_sigma: float = 0.005
    """1-sigma of the VAD's static pressure (forecast and altimeter), relative."""
    vane_install_sigma: float = 0.3 * DEG
    """Vane bias budget (positioning, upwash), rad."""
    vane_scale_sigma: float = 0.02
    pitot_install_sigma_pa: float = 30.0
    static_install_sigma: float = 0.01
    """Static-port position-error budget, as a fraction of qbar (plus 30 Pa of transducer)."""
    floor: dict[str, float] = field(
        default_factory=lambda: {
            "alpha_meas": 0.03 * DEG,
            "beta_meas": 0.03 * DEG,
            "pt_meas": 0.0005,
            "ps_meas": 0.0003,
        }
    )
    """Smallest short-term scatter of each tested residual: rad for the vanes, Mach for the
    pitot, relative for the static port."""


@dataclass
class SensorResult:
    """What the monitor found for one sensor."""

    column: str
    fault_time_s: float | None
    """Time of the alarm, s since the first sample (None: no alarm)."""
    test: str | None
    """Which test alarmed: ``absolute``, ``change`` or ``cusum``."""
    checked_blocks: int
    block_time: FloatArray
    z: FloatArray
    """Change statistic per block (NaN where not tested)."""
    residual: FloatArray
    """Block residual, measured - predicted (NaN where not tested)."""


@dataclass
class Prediction:
    """What the VAD says one ADS column reads.

    Attributes
    ----------
    value
        Predicted reading (the column's units).
    sigma_abs
        Its absolute 1-sigma: the VAD's and the installation's error budget.
    unit
        Per-sample scale of the tested residual: the residual is divided by it (1 for the
        vanes, ``dpt/dM`` for the pitot: Mach-equivalent, ``p`` for the static port: relative),
        so that its slow part does not grow with the dynamic pressure.
    sigma_vad
        The VAD's 1-sigma in those units.
    """

    value: FloatArray
    sigma_abs: FloatArray
    unit: FloatArray
    sigma_vad: FloatArray


def predictions(flight: xr.Dataset, est: xr.Dataset, cfg: MonitorConfig) -> dict[str, Prediction]:
    """Per ADS column of the log, the VAD's prediction of its reading."""
    out: dict[str, Prediction] = {}
    tas = np.maximum(np.asarray(est["tas"].values, dtype=float), 1.0)
    arm = cfg.vane_arm_m
    ones = np.ones(tas.size)

    def rate(name: str) -> FloatArray:
        return np.asarray(flight[name].values, dtype=float) if name in flight else np.zeros(tas.size)

    for col, ang, sign, r in (("alpha_meas", "alpha", -1.0, "q"), ("beta_meas", "beta", 1.0, "r")):
        if col in flight:
            a = np.asarray(est[ang].values, dtype=float)
            pred = a + sign * rate(r) * arm / tas
            std = np.asarray(est[f"{ang}_std"].values, dtype=float)
            s = np.sqrt(std**2 + cfg.vane_install_sigma**2 + (cfg.vane_scale_sigma * a) ** 2)
            out[col] = Prediction(pred, s, ones, std)
    p = np.asarray(est["pressure"].values, dtype=float)
    qbar = np.asarray(est["qbar"].values, dtype=float)
    if "pt_meas" in flight:
        m = np.asarray(est["mach"].values, dtype=float)
        m_std = np.asarray(est["mach_std"].values, dtype=float)
        pt = total_pressure(p, m)
        dm = 1e-4
        dpt_dm = (total_pressure(p, m + dm) - total_pressure(p, np.maximum(m - dm, 0.0))) / (2 * dm)
        dpt_dm = np.maximum(dpt_dm, 1e-6 * p)
        s_vad = np.sqrt((dpt_dm * m_std) ** 2 + (pt * cfg.pressure_rel_sigma) ** 2)
        s = np.sqrt(s_vad**2 + cfg.pitot_install_sigma_pa**2)
        # The change test's VAD scale is the Mach sigma alone: the VAD's static-pressure error is
        # a slow bias (forecast, altimeter) that the baseline takes out.
        out["pt_meas"] = Prediction(pt, s, dpt_dm, m_std)
    if "ps_meas" in flight:
        s = np.sqrt((p * cfg.pressure_rel_sigma) ** 2 + (qbar * cfg.static_install_sigma) ** 2 + 30.0**2)
        # The VAD-and-installation part of the change test's scale: the forecast pressure and the
        # position error (which moves with Mach, fastest through the transonic region).
        s_rel = np.sqrt(cfg.pressure_rel_sigma**2 + (cfg.static_install_sigma * qbar / p) ** 2)
        out["ps_meas"] = Prediction(p.copy(), s, p.copy(), s_rel)
    return out


def _blocks(time: FloatArray, block_s: float) -> list[NDArray[np.intp]]:
    edges = np.floor((time - time[0]) / block_s + 1e-9).astype(np.int64)
    cut = np.flatnonzero(np.diff(edges)) + 1
    return np.split(np.arange(time.size), cut)


def _trimmed_mean(x: FloatArray, cut: float = 0.2) -> float:
    """Mean of the middle of ``x`` (a single-sample spike does not move it)."""
    x = np.sort(x)
    k = int(cut * x.size)
    return float(np.mean(x[k : x.size - k])) if x.size > 2 * k else float(np.median(x))


def check_sensor(
    column: str,
    time: FloatArray,
    measured: FloatArray,
    pred: Prediction,
    qbar: FloatArray,
    cfg: MonitorConfig,
) -> SensorResult:
    """Run the tests of the module docstring on one sensor's residual."""
    blocks = _blocks(time, cfg.block_s)
    nb = len(blocks)
    bt = np.array([time[b[-1]] for b in blocks])
    res = np.full(nb, np.nan)
    zs = np.full(nb, np.nan)
    r_abs = (measured - pred.value) / pred.sigma_abs
    r_all = (measured - pred.value) / pred.unit
    floor = cfg.floor[column]
    a_b = cfg.block_s / cfg.baseline_tau_s
    a_s = cfg.block_s / cfg.scale_tau_s
    n_warm = max(1, round(cfg.warmup_s / cfg.block_s))
    warm: list[float] = []
    base = 0.0
    slope = 0.0
    var = 0.0
    g_pos = g_neg = 0.0
    recent_change: list[bool] = []
    recent_abs: list[bool] = []
    stuck_run = 0
    vane = column in ("alpha_meas", "beta_meas")
    n_stuck = max(3, round(cfg.stuck_window_s / max(float(np.median(np.diff(time))), 1e-9)))
    checked = 0
    for i, idx in enumerate(blocks):
        rb = r_all[idx]
        ok = np.isfinite(rb) & (qbar[idx] >= cfg.qbar_min_pa)
        if ok.sum() < max(1, idx.size // 2):
            continue
        r = _trimmed_mean(rb[ok])
        za = _trimmed_mean(r_abs[idx][ok])
        s_vad = float(np.mean(pred.sigma_vad[idx][ok]))
        res[i] = r
        if len(warm) < n_warm:
            warm.append(r)
            if len(warm) == n_warm:
                w = np.asarray(warm)
                if cfg.baseline_trend:
                    slope, base = (float(c) for c in np.polyfit(np.arange(w.size), w, 1))
                    base += slope * (w.size - 1)
                    var = float(np.var(w - (base + slope * (np.arange(w.size) - (w.size - 1)))))
                else:
                    base, var = float(np.mean(w)), float(np.var(w))
            continue
        if cfg.baseline_trend:
            base += slope  # the baseline's prediction for this block
        checked += 1
        s_d = math.sqrt(floor**2 + var + (cfg.vad_share * s_vad) ** 2)
        d = r - base
        z = d / s_d
        zs[i] = z
        g_pos = max(0.0, g_pos + z - cfg.cusum_k)
        g_neg = max(0.0, g_neg - z - cfg.cusum_k)
        recent_change = [*recent_change[-(cfg.persist_window - 1) :], z * z > cfg.chi2_change]
        recent_abs = [*recent_abs[-(cfg.persist_window - 1) :], za * za > cfg.chi2_abs]
        test = None
        if vane:
            win = slice(max(0, idx[-1] + 1 - n_stuck), idx[-1] + 1)
            m_w, p_w = measured[win], pred.value[win]
            good = np.isfinite(m_w) & (qbar[win] >= cfg.qbar_min_pa)
            moving = good.sum() >= n_stuck // 2 and float(np.std(p_w[good])) > cfg.stuck_min_motion
            if moving and np.var(m_w[good]) < cfg.stuck_ratio * np.var(m_w[good] - p_w[good]):
                stuck_run += 1
            else:
                stuck_run = 0
            if stuck_run >= cfg.stuck_persist:
                test = "stuck"
        if test is not None:
            pass  # stuck
        elif sum(recent_abs) >= cfg.persist_n:
            test = "absolute"
        elif sum(recent_change) >= cfg.persist_n:
            test = "change"
        elif max(g_pos, g_neg) > cfg.cusum_h:
            test = "cusum"
        if test is not None:
            return SensorResult(column, float(bt[i] - time[0]), test, checked, bt, zs, res)
        # The scatter learns from every block, clipped (a fault cannot inflate it fast); the
        # baseline only from blocks that are not suspect.
        var += a_s * (min(d * d, (cfg.suspect_z * s_d) ** 2) - var)
        if abs(z) <= cfg.suspect_z and max(g_pos, g_neg) <= 0.5 * cfg.cusum_h:
            if cfg.baseline_trend:
                base += 2.0 * a_b * d
                slope += a_b * a_b * d
            else:
                base += a_b * d
    return SensorResult(column, None, None, checked, bt, zs, res)


def monitor(
    flight: xr.Dataset, est: xr.Dataset, cfg: MonitorConfig | None = None
) -> tuple[NDArray[np.int64], dict[str, SensorResult]]:
    """Check every ADS column of ``flight`` against the VAD estimate ``est``.

    Returns
    -------
    ads_quality, results
        Per-sample bits of the sensors flagged so far (:data:`ADS_BITS`) and, per column
        present in the log, its :class:`SensorResult`.
    """
    cfg = cfg or MonitorConfig()
    time = np.asarray(flight["time"].values, dtype=float)
    qbar = np.asarray(est["qbar"].values, dtype=float)
    quality = np.zeros(time.size, dtype=np.int64)
    results: dict[str, SensorResult] = {}
    for column, pred in predictions(flight, est, cfg).items():
        meas = np.asarray(flight[column].values, dtype=float)
        out = check_sensor(column, time, meas, pred, qbar, cfg)
        results[column] = out
        if out.fault_time_s is not None:
            quality[time - time[0] >= out.fault_time_s - 1e-9] |= ADS_BITS[column]
    return quality, results


def add_monitor(flight: xr.Dataset, est: xr.Dataset, cfg: MonitorConfig | None = None) -> xr.Dataset:
    """The estimate with ``ads_quality`` and the ``ads_fault_time_<column>`` attributes added."""
    cfg = cfg or MonitorConfig()
    quality, results = monitor(flight, est, cfg)
    out = est.copy()
    faults = {c: (r.fault_time_s, r.test) for c, r in results.items() if r.fault_time_s is not None}
    checked = {c: r.checked_blocks for c, r in results.items()}
    return write_ads_results(out, quality, faults, checked, "monitor")


def write_ads_results(
    est: xr.Dataset, quality: NDArray[np.int64], faults: dict[str, tuple[float, str | None]],
    checked: dict[str, int], mode: str,
) -> xr.Dataset:  # fmt: skip
    """``ads_quality``, ``ads_fault_time_<column>``, ``ads_fault_test_<column>``,
    ``ads_checked_<column>`` and ``air_data`` (``monitor`` or ``fuse``) into ``est`` (in place).

    ``faults``: column -> (time of the alarm in s since the first sample, test); ``checked``:
    column -> blocks (monitor) or samples (fuse) tested.
    """
    flagged = ", ".join(f"{c} {b}" for c, b in ADS_BITS.items())
    est["ads_quality"] = (
        "time",
        np.asarray(quality).astype(np.int32),
        {"units": "1", "long_name": f"air-data-system sensors found faulty (bits: {flagged})"},
    )
    for column, n in checked.items():
        est.attrs[f"ads_checked_{column}"] = np.int32(n)
    for column, (t, test) in faults.items():
        est.attrs[f"ads_fault_time_{column}"] = float(t)
        est.attrs[f"ads_fault_test_{column}"] = str(test)
    est.attrs["air_data"] = mode
    return est
