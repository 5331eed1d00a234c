"""Error statistics shown in the report, computed from the files themselves.

The same three numbers as ``vairdata evaluate`` (data contract): RMS and maximum of the
absolute error, and the share of samples whose error lies within two of the estimate's own
standard deviations (``<name>_std``), for alpha, beta, mach and tas. Samples before
``t_from`` (by default 15 s after the start of the flight: the paper judges the vanes only
after 15 s, Sec. V) are left out. A second table compares the estimate with the measured
vanes and probes against the declared accuracies of the paper's Table 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import xarray as xr

from vairdata.constants import DEG_TO_RAD
from vairdata.errors import InputError
from vairdata.report.data import AIR_DATA, series_on

TABLE1_BOUNDS: dict[str, float] = {"alpha": 0.5 * DEG_TO_RAD, "beta": 0.5 * DEG_TO_RAD, "mach": 0.01}
"""Declared static accuracies of the measured air data (paper, Table 1), SI/radians."""

MEASURED_NAME: dict[str, str] = {
    "alpha": "alpha_meas",
    "beta": "beta_meas",
    "mach": "mach_meas",
    "tas": "tas_meas",
}
"""Flight-log variable holding the measurement of each air-data quantity (data contract)."""


@dataclass(frozen=True)
class ErrorStats:
    """Statistics of one quantity of one estimate (SI units, radians).

    Attributes
    ----------
    rms, max_abs, bias
        RMS, maximum of the absolute value and mean of ``estimate - reference`` over the
        samples where it is finite.
    within
        Share (0-1) of those samples within the band (2 sigma against truth, Table 1 against
        a measurement; samples without a finite band left out), NaN when no band is known.
    sigma_rms
        RMS of the estimate's own 1-sigma over the same samples (NaN without ``<name>_std``):
        the bounds are honest when it is comparable with ``rms``.
    n
        Number of samples with a finite error.
    """

    rms: float
    max_abs: float
    within: float
    n: int
    bias: float = float("nan")
    sigma_rms: float = float("nan")


def _stats(
    error: np.ndarray, band: np.ndarray | float | None, sigma: np.ndarray | None = None
) -> ErrorStats | None:
    error = np.asarray(error, dtype=np.float64)
    finite = np.isfinite(error)
    n = int(finite.sum())
    if n == 0:
        return None
    e = error[finite]
    within = float("nan")
    if band is not None:
        band_arr = np.broadcast_to(np.asarray(band, dtype=np.float64), error.shape)[finite]
        ok = np.isfinite(band_arr)
        if ok.any():
            within = float(np.mean(np.abs(e[ok]) <= band_arr[ok]))
    sigma_rms = float("nan")
    if sigma is not None:
        s = np.asarray(sigma, dtype=np.float64)[finite]
        s = s[np.isfinite(s)]
        if s.size:
            sigma_rms = float(np.sqrt(np.mean(s**2)))
    return ErrorStats(
        rms=float(np.sqrt(np.mean(e**2))),
        max_abs=float(np.max(np.abs(e))),
        within=within,
        n=n,
        bias=float(np.mean(e)),
        sigma_rms=sigma_rms,
    )


def error_statistics(estimate: xr.Dataset, truth: xr.Dataset, t_from: float) -> dict[str, ErrorStats]:
    """RMS, bias, max and share within 2 sigma of the estimate's error against the truth.

    The report's own computation (the same definitions as
    ``vairdata.estimation.metrics.evaluate``; see :func:`truth_statistics`).

    Parameters
    ----------
    estimate, truth
        Datasets whose ``time`` is float seconds on a common origin; the truth is
        interpolated onto the estimate's time if the axes differ.
    t_from
        Samples with ``time < t_from`` are left out.

    Returns
    -------
    dict
        Quantity (alpha, beta, mach, tas present in both) -> statistics; the share within
        2 sigma is NaN when the estimate has no ``<name>_std``.
    """
    time = np.asarray(estimate["time"].values, dtype=np.float64)
    keep = time >= t_from
    out: dict[str, ErrorStats] = {}
    for name in AIR_DATA:
        true = series_on(truth, name, time)
        est = series_on(estimate, name, time)
        if true is None or est is None:
            continue
        std = series_on(estimate, f"{name}_std", time)
        band = None if std is None else 2.0 * std[keep]
        result = _stats((est - true)[keep], band, None if std is None else std[keep])
        if result is not None:
            out[name] = result
    return out


def truth_statistics(
    estimate: xr.Dataset, truth: xr.Dataset, t_from: float
) -> tuple[dict[str, ErrorStats], str]:
    """Error statistics against the truth, from ``vairdata.estimation.metrics.evaluate`` when it applies.

    ``evaluate`` (what ``vairdata evaluate`` prints) is used when it is importable and accepts
    the files (it needs all of alpha, beta, mach, tas); otherwise :func:`error_statistics`.
    Its ``t_start`` counts from the estimate's first sample, so it is given
    ``t_from - time[0]``.

    Returns
    -------
    (dict, str)
        Quantity -> statistics, and which function computed them.
    """
    try:
        from vairdata.estimation.metrics import evaluate
    except ImportError:
        return error_statistics(estimate, truth, t_from), "report"
    t0 = float(estimate["time"].values[0])
    try:
        result = evaluate(estimate, truth, t_start=max(0.0, t_from - t0))
        out = {}
        for name in AIR_DATA:
            r = result[name]
            if int(r["n"]) == 0:
                continue
            out[name] = ErrorStats(
                rms=float(r["rms"]),
                max_abs=float(r["max"]),
                within=float(r["within_2sigma"]),
                n=int(r["n"]),
                bias=float(r.get("bias", float("nan"))),
                sigma_rms=float(r.get("sigma_rms", float("nan"))),
            )
    except (InputError, KeyError, TypeError, ValueError):  # files it refuses, another layout: ours
        return error_statistics(estimate, truth, t_from), "report"
    return out, "evaluate"


def measurement_statistics(estimate: xr.Dataset, flight: xr.Dataset, t_from: float) -> dict[str, ErrorStats]:
    """RMS and max of estimate minus measurement, and the share within the Table 1 accuracy.

    Parameters
    ----------
    estimate, flight
        Datasets whose ``time`` is float seconds on a common origin; the measurements are the
        flight log's optional ``alpha_meas``, ``beta_meas``, ``mach_meas``, ``tas_meas``.
    t_from
        Samples with ``time < t_from`` are left out.

    Returns
    -------
    dict
        Quantity -> statistics; the share is NaN for tas (Table 1 declares no TAS accuracy).
    """
    time = np.asarray(estimate["time"].values, dtype=np.float64)
    keep = time >= t_from
    out: dict[str, ErrorStats] = {}
    for name in AIR_DATA:
        meas = series_on(flight, MEASURED_NAME[name], time)
        est = series_on(estimate, name, time)
        if meas is None or est is None:
            continue
        result = _stats((est - meas)[keep], TABLE1_BOUNDS.get(name))
        if result is not None:
            out[name] = result
    return out
