"""Post-flight identification of the ADB's force corrections (``vairdata adb calibrate``).

For each flight the filter runs with the aero-error states estimated (drag and lift; the
side force too while the beta vane is fused), with the air-data system fused where the
log has it and the user asks; each flight's end-of-flight aero-error estimate and
1-sigma are then combined across the flights (:func:`vairdata.aero.calibration.fuse_flights`:
the ADB error shared, everything else independent per flight) and written as the factors
and covariance of a calibrated ADB (docs/adb_calibration.md).

The end of the flight is where the forward filter has seen every sample, so its estimate
there is the smoothed one (an RTS pass leaves the last sample unchanged); the ``ekf``
method is the one that fuses the ADS, and it is what runs here.

This module sits at the pipeline level: it drives :func:`vairdata.estimation.estimate`
and the pure algebra of :mod:`vairdata.aero.calibration`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import xarray as xr

from vairdata.aero.calibration import AXES, AdbCalibration, apply_scale_factors, current_scale, fuse_flights
from vairdata.estimation.config import FilterConfig

#: Settings of a calibration run (each unless the user's settings file names it), measured on
#: dtft1 (seeds 1-6, docs/adb_calibration.md):
#:
#: * drag and lift estimated, with or without the ADS; the side force a consider state (its
#:   prior kept): estimated while the beta vane was fused, it came out 1.8-4.2 % off with a
#:   1.1-2.5 % sigma, all five the same way (the vane's upwash scale trades with it near zero
#:   sideslip), and without a vane it wandered 2 sigma off;
#: * ``jacobian_lowpass_s = 0``: with the default low-pass of the force Jacobian (0.2 s) the
#:   lift learnt without the ADS was biased by +1.7 % on six flights with an exact ADB (all
#:   six positive, the same on every flight, so it does not average out over a campaign);
#:   without it +0.15 %;
#: * the vanes' ringing as noise (``ads_vane_frequency_hz = 0``, vane sigma 0.3 deg), the
#:   model these figures were measured with: with the vane states (the filter's default
#:   since 22 Dec 2026) the lift learnt from one dtft1 flight with ADS was overconfident
#:   (trial seeds 31-80: error RMS 0.58 %, 1-sigma median 0.37 %, error/sigma RMS 1.54, 86 %
#:   within 2 sigma, against 0.53 %, 0.46 %, 1.04, 96 %; docs/notes/2026-12-22-ads-fuse-2.md).
CALIBRATION_SETTINGS: dict[str, Any] = {
    "aero_error_mode": "estimate,consider,estimate",
    "ads_aero_error_mode": "estimate,consider,estimate",
    "jacobian_lowpass_s": 0.0,
    "ads_vane_frequency_hz": 0.0,
    "ads_vane_sigma": math.radians(0.3),
}
STATES = ("k_x", "k_y", "k_z")


@dataclass
class FlightCorrection:
    """One flight's end-of-flight estimate of the ADB's relative force errors."""

    name: str
    k: np.ndarray  # (3,) drag, side, lift
    k_std: np.ndarray  # (3,)
    air_data: str  # "fuse" or "off"
    samples: int
    excluded: list[str] = field(default_factory=list)  # ADS sensors the filter excluded
    mach_range: tuple[float, float] = (float("nan"), float("nan"))

    def to_json(self) -> dict[str, Any]:
        return {
            "flight": self.name, "air_data": self.air_data, "samples": self.samples,
            "k": [float(v) for v in self.k], "k_std": [float(v) for v in self.k_std],
            "ads_excluded": list(self.excluded), "mach_range": [float(v) for v in self.mach_range],
        }  # fmt: skip


def calibration_config(config: FilterConfig, vehicle: Any, explicit: Iterable[str] = ()) -> FilterConfig:
    """The settings a calibration runs with: the user's, the ADB's prior (a calibrated ADB's
    covariance, unless ``sigma_aero_scale`` is in ``explicit``) and :data:`CALIBRATION_SETTINGS`
    (each unless in ``explicit``)."""
    explicit = set(explicit)
    cfg = config if "sigma_aero_scale" in explicit else config.with_adb_prior(vehicle)
    over = {k: v for k, v in CALIBRATION_SETTINGS.items() if k not in explicit}
    return cfg.replace(**over, aero_error=True)


def has_ads(flight: xr.Dataset) -> bool:
    """Whether the log has an ADS column with a finite reading."""
    from vairdata.io.variables import ADS_COLUMNS

    return any(
        c in flight and bool(np.any(np.isfinite(np.asarray(flight[c].values, float)))) for c in ADS_COLUMNS
    )


def flight_correction(
    flight: xr.Dataset, forecast: Any, vehicle: Any, config: FilterConfig, fuse: bool, name: str = "flight"
) -> FlightCorrection:
    """Run the filter on one flight and take its end-of-flight aero-error estimate.

    ``config`` is the calibration's (:func:`calibration_config`); ``fuse``: fuse the log's
    ADS (it must have one). The estimate and 1-sigma are those of the last sample, where the
    filter has used the whole flight.
    """
    from vairdata.estimation import estimate

    cfg = config.replace(ads_fuse=bool(fuse))
    est = estimate(flight, forecast, vehicle, "ekf", cfg)
    k = np.array([float(est[f"state_{s}"].values[-1]) for s in STATES])
    k_std = np.array([float(est[f"state_{s}_std"].values[-1]) for s in STATES])
    if not (np.all(np.isfinite(k)) and np.all(np.isfinite(k_std)) and np.all(k_std > 0)):
        from vairdata.errors import InputError

        raise InputError("the filter's end-of-flight aero-error estimate is not finite (a log ending in a "
                         "dropout?)", name, "state_k_x/k_y/k_z")  # fmt: skip
    key = "ads_fault_time_"
    excluded = sorted(k_[len(key) :] for k_ in est.attrs if str(k_).startswith(key))
    mach = np.asarray(est["mach"].values, dtype=float)
    rng = (float(np.nanmin(mach)), float(np.nanmax(mach))) if np.any(np.isfinite(mach)) else (np.nan, np.nan)
    return FlightCorrection(name, k, k_std, "fuse" if fuse else "off", int(est.sizes["time"]), excluded, rng)


def combine(
    corrections: Sequence[FlightCorrection], vehicle: Any, config: FilterConfig, scale_factor: bool = True
) -> tuple[Any, AdbCalibration]:
    """The calibrated vehicle and its :class:`AdbCalibration` from the flights' corrections.

    ``config`` is the calibration's: its ``sigma_aero_scale`` is the prior each flight
    started from (zero mean: the ADB as given). The flights' estimates are fused with the
    prior counted once; the fused error ``k`` (relative to ``vehicle``'s coefficients) gives
    the new factors ``scale (1 + k)``, and the covariance of the corrected coefficients'
    remaining relative error ``(k_true - k) / (1 + k)`` is ``P / ((1 + k)(1 + k)^T)``.

    ``scale_factor``: where the flights disagree more than their 1-sigma allow
    (:func:`consistency`, ``chi2 / dof > 1``), the fused 1-sigma of that axis is multiplied
    by ``sqrt(chi2 / dof)`` (the Particle Data Group's rule for combining inconsistent
    measurements, PDG Review, "Introduction": unscaled, an overconfident flight would make
    the combination overconfident).
    """
    P0 = np.diag(np.asarray(config.sigma_aero_scale, dtype=float) ** 2)
    means = np.array([c.k for c in corrections])
    covs = np.array([np.diag(c.k_std**2) for c in corrections])
    k, P, clipped = fuse_flights(means, covs, np.zeros(3), P0)
    agree = consistency(corrections, k, config.sigma_aero_scale)
    S = np.ones(3)
    for i, axis in enumerate(AXES):
        if axis in agree:
            factor = max(1.0, agree[axis]["chi2"] / agree[axis]["dof"]) ** 0.5 if scale_factor else 1.0
            agree[axis]["scale_factor"] = factor
            S[i] = factor
    P = P * np.outer(S, S)
    one = 1.0 + k
    cov = P / np.outer(one, one)
    base = current_scale(vehicle)
    scale = base * one
    flights = []
    for c, cl in zip(corrections, clipped, strict=True):
        row = c.to_json()
        row["information_clipped"] = float(cl)
        row["base_scale"] = [float(v) for v in base]  # the factors k is relative to
        flights.append(row)
    previous = getattr(vehicle, "calibration", None)
    note = (
        f"vairdata adb calibrate: {len(corrections)} flight(s), end-of-flight estimates of the aero-error "
        f"states (drag, side, lift), prior sigma {', '.join(f'{s:.4g}' for s in config.sigma_aero_scale)}, "
        "fused by information with the prior counted once, 1-sigma scaled where the flights disagree "
        "(docs/adb_calibration.md)"
        + ("; on an ADB already calibrated (factors are totals over the source ADB)" if previous else "")
    )
    cal = AdbCalibration(
        scale, 0.5 * (cov + cov.T), (list(previous.flights) if previous else []) + flights, note
    )
    cal.consistency = agree
    return apply_scale_factors(vehicle, cal), cal


def consistency(
    corrections: Sequence[FlightCorrection], k_fused: np.ndarray, prior_sigma: Any
) -> dict[str, dict[str, float]]:
    """Per axis, whether the flights agree with each other within their stated 1-sigma.

    ``chi2 = sum_i (k_i - k) ^ 2 / sigma_i ^ 2`` over the flights that learnt the axis (a
    1-sigma below 0.9 of the prior), ``k`` the fused estimate, with ``dof`` = their number - 1
    and ``p`` its upper-tail probability. A small ``p`` says the flights disagree more than
    their bounds allow (a flight overconfident, or the ADB error not shared: another
    configuration); an error shared by every flight cannot show here.
    """
    from scipy.stats import chi2 as chi2_dist

    out: dict[str, dict[str, float]] = {}
    for i, axis in enumerate(AXES):
        used = [c for c in corrections if c.k_std[i] < 0.9 * float(prior_sigma[i])]
        if len(used) < 2:
            continue
        x2 = float(sum(((c.k[i] - k_fused[i]) / c.k_std[i]) ** 2 for c in used))
        dof = len(used) - 1
        out[axis] = {"chi2": x2, "dof": float(dof), "p": float(chi2_dist.sf(x2, dof))}
    return out


def calibrate(
    flights: Sequence[tuple[str, xr.Dataset, Any]], vehicle: Any, config: FilterConfig | None = None,
    air_data: str = "fuse", explicit: Iterable[str] = (), scale_factor: bool = True,
) -> tuple[Any, AdbCalibration, list[FlightCorrection]]:  # fmt: skip
    """Calibrate ``vehicle``'s ADB from ``flights`` (``(name, log, forecast field)`` each).

    ``air_data``: ``fuse`` fuses the ADS of every log that has one (the others run as the
    pure VAD), ``off`` never. Returns the calibrated vehicle, its calibration and the
    per-flight corrections.
    """
    cfg = calibration_config(config or FilterConfig(), vehicle, explicit)
    corrections = [
        flight_correction(ds, fc, vehicle, cfg, air_data == "fuse" and has_ads(ds), name)
        for name, ds, fc in flights
    ]
    new_vehicle, cal = combine(corrections, vehicle, cfg, scale_factor)
    return new_vehicle, cal, corrections


def summary_lines(corrections: Sequence[FlightCorrection], cal: AdbCalibration) -> list[str]:
    """Human-readable lines: each flight's estimate, the fused factors and their 1-sigma."""
    lines = []
    for c in corrections:
        est = ", ".join(
            f"{a} {100 * v:+.2f} +- {100 * s:.2f} %" for a, v, s in zip(AXES, c.k, c.k_std, strict=True)
        )
        extra = f" (excluded: {', '.join(c.excluded)})" if c.excluded else ""
        lines.append(f"  {c.name}: ADS {c.air_data}{extra}: {est}")
    fac = ", ".join(
        f"{a} x{s:.4f} +- {100 * sd:.2f} %" for a, s, sd in zip(AXES, cal.scale, cal.sigma, strict=True)
    )
    lines.append(f"  calibrated: {fac}")
    return lines
