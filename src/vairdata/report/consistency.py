"""Consistency checks of one run, in words: NIS, NEES and 2-sigma coverage.

A filter is consistent when its errors and innovations are as large as it says
(Bar-Shalom, Li & Kirubarajan 2001, Sec. 5.4). On a single flight the samples are
correlated in time, so the strict chi-square bounds of a time average are far too tight;
the report uses tolerances that a consistent filter meets on the built-in missions and
that a mistuned one fails:

- **NIS** (normalized innovation squared, ``nis`` / ``nis_<group>``, chi-square with
  ``dof`` degrees of freedom): fails when its mean after ``t_from`` lies outside
  ``[dof / MEAN_FACTOR, dof * MEAN_FACTOR]``.
- **NEES** (normalized estimation error squared of ``(alpha, beta, tas)`` with the
  estimate's published 1-sigma, 3 degrees of freedom; needs the truth): the same rule.
  The estimate carries no cross-covariances, so the three errors are taken as
  uncorrelated (as :func:`vairdata.montecarlo.runner.nees_air_data` does).
- **2-sigma coverage** (share of samples whose error against the truth lies within
  +/- 2 sigma; about 95 % if the sigma is honest): fails below :data:`COVERAGE_MIN`.

Each failed check comes with a sentence that says what it means for the user.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import xarray as xr

from vairdata.report.data import series_on

MEAN_FACTOR = 2.0
"""A mean NIS or NEES within a factor of 2 of its degrees of freedom passes."""
COVERAGE_MIN = 0.85
"""Least share of errors within +/- 2 sigma that passes (95 % expected)."""
NEES_QUANTITIES = ("alpha", "beta", "tas")

_SYMBOL = {
    "alpha": "α",
    "beta": "β",
    "mach": "Mach",
    "tas": "TAS",
    "wind_n": "wind north",
    "wind_e": "wind east",
}


@dataclass(frozen=True)
class Check:
    """One consistency check of one estimate.

    Attributes
    ----------
    kind
        ``"NIS"``, ``"NEES"`` or ``"2σ coverage"``.
    method, series
        The estimate's label and the variable checked (``nis_velocity``, ``alpha``...).
    value
        Mean NIS or NEES, or the share (0-1) within 2 sigma.
    expected
        Degrees of freedom (NIS, NEES) or 0.95 (coverage).
    passed
        Whether the check holds (module docstring).
    text
        One sentence for the reader.
    """

    kind: str
    method: str
    series: str
    value: float
    expected: float
    passed: bool
    text: str


def _mean_check(kind: str, method: str, series: str, values: np.ndarray, dof: int, what: str) -> Check | None:
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return None
    mean = float(np.mean(finite))
    low, high = dof / MEAN_FACTOR, dof * MEAN_FACTOR
    passed = low <= mean <= high
    head = f"{method} {series}: mean {kind} {mean:.3g} against an expected {dof} ({what})"
    if passed:
        text = f"{head}: within a factor {MEAN_FACTOR:g}, consistent."
    elif mean < low:
        text = (
            f"{head}: {dof / max(mean, 1e-12):.1f} times too small. The filter predicts larger "
            + (
                "innovations than it sees: its measurement or process noise is set too large"
                if kind == "NIS"
                else "errors than it makes: its σ is too large"
            )
            + ", so its σ bounds are pessimistic."
        )
    else:
        text = (
            f"{head}: {mean / dof:.1f} times too large. The "
            + (
                "innovations are larger than the filter predicts: noise set too small, or a model error"
                if kind == "NIS"
                else "errors are larger than the published σ"
            )
            + ", so its σ bounds are optimistic."
        )
    return Check(kind, method, series, mean, float(dof), passed, text)


def nis_checks(estimates: Mapping[str, xr.Dataset], t_from: float) -> tuple[list[Check], list[str]]:
    """NIS checks of every estimate's ``nis`` / ``nis_<group>`` with known degrees of freedom.

    A series identical to one already checked (the smoother carries its forward pass's
    innovations) is not checked again; the second list says which were skipped.
    """
    from vairdata.report.figures import nis_dof, nis_variables

    checks: list[Check] = []
    notes: list[str] = []
    seen: list[tuple[str, str, np.ndarray]] = []
    for method, est in estimates.items():
        t = np.asarray(est["time"].values, float)
        for name in nis_variables(est):
            values = np.asarray(est[name].values, float)
            twin = next(
                (m for m, n, v in seen if n == name and np.array_equal(v, values, equal_nan=True)), None
            )
            if twin is not None:
                notes.append(f"{method} {name} is the same series as {twin}'s (checked once).")
                continue
            seen.append((method, name, values))
            dof = nis_dof(est, name)
            if dof is None:
                notes.append(f"{method} {name}: degrees of freedom unknown, not checked.")
                continue
            check = _mean_check("NIS", method, name, values[t >= t_from], dof, f"{dof} measurements")
            if check is not None:
                checks.append(check)
    return checks, notes


def nees_checks(estimates: Mapping[str, xr.Dataset], truth: xr.Dataset | None, t_from: float) -> list[Check]:
    """NEES of ``(alpha, beta, tas)`` of every estimate that publishes their 1-sigma (needs the truth)."""
    if truth is None:
        return []
    checks = []
    for method, est in estimates.items():
        t = np.asarray(est["time"].values, float)
        keep = t >= t_from
        total = np.zeros(int(keep.sum()))
        ok = True
        for q in NEES_QUANTITIES:
            est_q, std_q, true_q = (
                series_on(est, q, t),
                series_on(est, f"{q}_std", t),
                series_on(truth, q, t),
            )
            if est_q is None or std_q is None or true_q is None:
                ok = False
                break
            with np.errstate(invalid="ignore", divide="ignore"):
                total = total + ((est_q - true_q)[keep] / std_q[keep]) ** 2
        if not ok:
            continue
        check = _mean_check("NEES", method, "(α, β, TAS)", total, 3, "3 errors, against the truth")
        if check is not None:
            checks.append(check)
    return checks


def coverage_checks(shares: Mapping[str, Mapping[str, float]]) -> list[Check]:
    """2-sigma coverage checks from ``{method: {quantity: share within 2 sigma}}`` (NaN: skipped)."""
    checks = []
    for method, by_q in shares.items():
        for q, share in by_q.items():
            if share is None or not np.isfinite(share):
                continue
            passed = share >= COVERAGE_MIN
            symbol = _SYMBOL.get(q, q)
            text = (
                f"{method} {symbol}: {100 * share:.0f} % of the errors lie within ± 2σ (about 95 % expected)"
                + (
                    "."
                    if passed
                    else f", below {100 * COVERAGE_MIN:.0f} %: the published σ of {symbol} is too small "
                    "(optimistic); trust the estimate less than its σ says."
                )
            )
            checks.append(Check("2σ coverage", method, q, float(share), 0.95, passed, text))
    return checks
