"""Error statistics of an estimate against the truth (contract ``evaluate``).

For each of alpha, beta, mach, tas after ``t_start`` (s since the log's start,
samples where both are finite): RMS error, maximum absolute error, mean error (bias),
share of samples with ``|error| <= 2 sigma``, and the RMS of the stated sigma
(the bounds are honest when ``rms`` is comparable with ``sigma_rms``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import xarray as xr

from vairdata.errors import InputError

QUANTITIES = ("alpha", "beta", "mach", "tas")
UNITS = {"alpha": "rad", "beta": "rad", "mach": "1", "tas": "m/s"}


def evaluate(estimate: xr.Dataset, truth: xr.Dataset, t_start: float = 15.0) -> dict[str, Any]:
    """RMS, max error and share within 2 sigma for alpha, beta, Mach and TAS.

    Parameters
    ----------
    estimate
        An Estimate dataset (``estimate()`` or a file written by ``vairdata estimate``).
    truth
        A Truth dataset; interpolated to the estimate's times if the axes differ.
    t_start
        Seconds after the first sample of the estimate before which samples are ignored
        (the paper trusts vanes only after 15 s).

    Returns
    -------
    dict
        ``{quantity: {"rms", "max", "bias", "within_2sigma", "sigma_rms", "n", "units"},
        "method": ..., "t_start": ...}`` in SI units (rad for angles).
    """
    for name in ("time", *QUANTITIES):
        if name not in estimate.variables:
            raise InputError("missing variable in the estimate", field=name)
    t_est = np.asarray(estimate["time"].values, dtype=float)
    t_true = np.asarray(truth["time"].values, dtype=float)
    t0 = t_est[0] + float(t_start)
    out: dict[str, Any] = {"method": estimate.attrs.get("method", "unknown"), "t_start": float(t_start)}
    for q in QUANTITIES:
        if q not in truth.variables:
            raise InputError("missing variable in the truth", field=q)
        est = np.asarray(estimate[q].values, dtype=float)
        tru = np.asarray(truth[q].values, dtype=float)
        if t_true.shape != t_est.shape or not np.allclose(t_true, t_est, rtol=0, atol=1e-6):
            if t_est[-1] < t_true[0] or t_est[0] > t_true[-1]:
                raise InputError("truth and estimate do not overlap in time", field="time")
            tru = np.interp(t_est, t_true, tru, left=np.nan, right=np.nan)
        std_name = f"{q}_std"
        std = (
            np.asarray(estimate[std_name].values, dtype=float) if std_name in estimate
            else np.full_like(est, np.nan)
        )
        err = est - tru
        ok = (t_est >= t0) & np.isfinite(err)
        e = err[ok]
        s = std[ok]
        n = int(e.size)
        if n == 0:
            out[q] = {"rms": float("nan"), "max": float("nan"), "bias": float("nan"),
                      "within_2sigma": float("nan"), "sigma_rms": float("nan"), "n": 0, "units": UNITS[q]}
            continue
        within = float(np.mean(np.abs(e) <= 2.0 * s)) if np.all(np.isfinite(s)) else float("nan")
        out[q] = {
            "rms": float(np.sqrt(np.mean(e * e))),
            "max": float(np.max(np.abs(e))),
            "bias": float(np.mean(e)),
            "within_2sigma": within,
            "sigma_rms": float(np.sqrt(np.mean(s * s))) if np.all(np.isfinite(s)) else float("nan"),
            "n": n,
            "units": UNITS[q],
        }
    return out


def format_table(result: dict[str, Any]) -> str:
    """Human-readable table (angles in degrees)."""
    lines = [f"method: {result.get('method')}, after t = {result.get('t_start'):g} s",
             f"{'':6s} {'rms':>10s} {'max':>10s} {'bias':>10s} {'sigma_rms':>10s} {'in 2sig':>8s}  unit"]
    for q in QUANTITIES:
        r = result[q]
        f = np.degrees(1.0) if q in ("alpha", "beta") else 1.0
        unit = "deg" if q in ("alpha", "beta") else r["units"]
        lines.append(
            f"{q:6s} {r['rms'] * f:10.4f} {r['max'] * f:10.4f} {r['bias'] * f:10.4f}"
            f" {r['sigma_rms'] * f:10.4f}"
            f" {100 * r['within_2sigma']:7.1f}%  {unit}"
        )
    return "\n".join(lines)
