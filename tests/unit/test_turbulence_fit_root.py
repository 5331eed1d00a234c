"""The root search of the Dryden-intensity fit (``turbulence_fit._bracketed_root``).

The covariance-matching statistic ``g(log s) = log r(s)`` has a spurious root at the
lower end of the range (as ``s -> 0`` the states cannot move, ``r -> 1``) and is not
monotone in between. The search must find the sign change in the direction ``g(0)``
points, not the spurious root.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from vairdata.estimation.turbulence_fit import MAX_PASSES, SCALE_MAX, SCALE_MIN, TOLERANCE, _bracketed_root

LO, HI = math.log(SCALE_MIN), math.log(SCALE_MAX)

#: ``log r(s)`` measured on dtft1 seed 2 with lift and drag 10 % high and a 4 m/s, 1500 m
#: forecast wind error (the case where a secant from s = 1 ended at s = 0.02): positive
#: from 0.02 to 3, rising between 0.5 and 1.3 (which sent the secant down), close to 0
#: at the lower end.
MEASURED_S = np.array([0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 1.284, 1.5, 2.0, 4.0])
MEASURED_G = np.array([0.035, 0.071, 0.210, 0.501, 0.524, 0.561, 0.575, 0.570, 0.438, -0.299])


def _counted(g: Callable[[float], float]) -> tuple[Callable[[float], float], list[float]]:
    calls: list[float] = []

    def wrapped(log_s: float) -> float:
        calls.append(log_s)
        return float(g(log_s))

    return wrapped, calls


def test_finds_the_sign_change_above_not_the_spurious_root_below() -> None:
    g, calls = _counted(lambda ls: np.interp(ls, np.log(MEASURED_S), MEASURED_G))
    s, passes = _bracketed_root(g, LO, HI)
    # The root of the piecewise-linear table, between s = 2 and s = 4.
    ls2, ls4 = math.log(2.0), math.log(4.0)
    root = ls2 + 0.438 / (0.438 + 0.299) * (ls4 - ls2)
    assert abs(math.log(s) - root) < 0.05, (s, math.exp(root))
    assert passes == len(calls) <= MAX_PASSES
    assert min(calls) >= 0.0  # never searched below s = 1 while g > 0


def test_searches_down_when_the_log_is_calmer_than_the_curve() -> None:
    # Light turbulence: g < 0 at s = 1, root at s = 0.3, and g -> 0 again as s -> 0.
    def g_light(ls: float) -> float:
        s = math.exp(ls)
        return -0.8 * math.tanh(ls - math.log(0.3)) * (1.0 - math.exp(-(s**2) / 0.01))

    g, calls = _counted(g_light)
    s, passes = _bracketed_root(g, LO, HI)
    assert abs(g_light(math.log(s))) < TOLERANCE or abs(math.log(s / 0.3)) < 0.05, s
    assert max(calls) <= 0.0 and passes <= MAX_PASSES


def test_keeps_one_when_the_log_matches_and_stops_at_the_range_end() -> None:
    s, passes = _bracketed_root(lambda ls: 0.001, LO, HI)
    assert (s, passes) == (1.0, 1)
    # More variance than any intensity in the range explains: the upper end.
    s, passes = _bracketed_root(lambda ls: 1.0, LO, HI)
    assert math.isclose(s, SCALE_MAX) and passes < MAX_PASSES


def _ideal_pass(true_sigma: np.ndarray) -> Callable[[np.ndarray], object]:
    """A filter pass whose gust states hold exactly the truth's power: ``x^2 + P = true^2``
    on every channel, whatever the intensity it is given (the matched statistic's limit)."""
    from types import SimpleNamespace

    from vairdata.estimation import state as st

    def run_pass(sigma: np.ndarray) -> object:
        n = true_sigma.shape[0]
        x = np.zeros((n, st.DW + 1))
        x[:, st.DU : st.DW + 1] = true_sigma[:, None]
        return SimpleNamespace(x=x, P=np.zeros((n, st.DW + 1, st.DW + 1)))

    return run_pass


def test_heavier_class_replaces_the_configured_one_only_where_the_log_holds_it() -> None:
    """``heavier_class_sigma``: the severe curve's shape (gusts above 65 kft, where the
    moderate curve is zero) where the log's gust power is the severe class's, the scaled
    moderate curve where a large factor has another cause (its severe factor is small)."""
    from vairdata.atmosphere.turbulence import dryden_sigma
    from vairdata.estimation import FilterConfig
    from vairdata.estimation.turbulence_fit import SWITCH_WITHIN, fit_turbulence_scale, heavier_class_sigma

    alt = np.linspace(20_200.0, 9_000.0, 3000)
    cfg = FilterConfig()
    floor = cfg.turbulence_sigma_min
    moderate = np.maximum(dryden_sigma(alt, "moderate"), floor)
    severe = np.maximum(dryden_sigma(alt, "severe"), floor)
    for level, switches in ((1.0, True), (0.9, True), (0.65, False)):
        run_pass = _ideal_pass(level * severe)
        fitted, _ = fit_turbulence_scale(run_pass, moderate, floor)
        # the ideal statistic's root: the RMS power ratio where the curve exceeds 0.2 m/s
        m = moderate > 0.2
        assert abs(math.log(fitted) - 0.5 * math.log(np.mean((level * severe[m] / moderate[m]) ** 2))) < 0.03
        out = heavier_class_sigma(run_pass, alt, cfg, fitted)
        assert (out is not None) == switches, (level, fitted)
        if out is not None:
            sigma, heavier, factor = out
            assert heavier == "severe" and abs(factor - level) < 0.03 and factor >= 1 / SWITCH_WITHIN
            np.testing.assert_allclose(sigma, severe)  # within the kept band: the curve itself
    # a fit inside the kept band, or a configured class with no heavier one, never switches
    assert heavier_class_sigma(_ideal_pass(severe), alt, cfg, 1.5) is None
    told_severe = FilterConfig(turbulence_severity="severe")
    assert heavier_class_sigma(_ideal_pass(severe), alt, told_severe, 3.0) is None
