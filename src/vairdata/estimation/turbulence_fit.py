"""Fit the Dryden intensity to a flight log (post-flight, before the filter's final pass).

The filter's turbulence model (Eq. 5, 29-32) takes its intensity from the MIL-F-8785C
curve of a severity class (``FilterConfig.turbulence_severity``). A flight in lighter or
heavier turbulence than that class gets bounds that are too wide or too narrow
(docs/estimation.md, "Robustness": light turbulence against the moderate curve gave an
RMS-error / RMS-sigma ratio of 0.24, severe turbulence 23-33 % of the samples inside
2 sigma). Post-flight the whole log is there, so :func:`fit_turbulence_scale` scales the
curve by one factor ``s`` chosen by covariance matching: for a stationary Gauss-Markov
(Dryden) state of variance ``sigma^2``, the filtered estimate and its variance satisfy
``E[x_hat^2] + E[P] = sigma^2``. With ``r(s)`` the mean over the log and the three
channels of ``(x_hat^2 + P) / (s sigma)^2``, the fit solves ``log r(s) = 0`` in ``log s``
(a few filter passes): a search in the direction ``r(1)`` points until the sign changes,
then regula falsi (:func:`_bracketed_root`; ``r -> 1`` trivially as ``s -> 0``, so a free
secant can end there).

The fit is not exact: the turbulence states also absorb other model errors. On the
built-in missions in moderate turbulence (the filter's own class) it returned 0.69-1.52
(JSBSim's gusts: 0.92-1.07 of the curve). So the configured class is kept unless the log
contradicts it by more than that spread, a factor :data:`KEEP_WITHIN` (1.6) either way
(:func:`applied_scale`); beyond it the fitted factor is used. Measured (dtft1/dtft2,
docs/estimation.md): light turbulence 0.05-0.6, severe 3.2, and 2.0-2.2 where the truth's
lift and drag were both 10 % above the ADB (the inflation then also covers that error).
Beyond that band the next heavier class's curve replaces the configured one where the
log holds that class's turbulence (:func:`heavier_class_sigma`: the classes differ in
shape, and the moderate curve is zero above 65 kft). The streaming filter and the Monte
Carlo batch use the curve as configured (they cannot look ahead).

The fit's root search filters the log's means over blocks of ``k`` samples, about
:data:`FIT_RATE_HZ` (:func:`fit_decimation`, :class:`vairdata.estimation.batch.FitPasses`),
with the white measurement noise of a mean (:func:`averaged_noise_config`); at most
:data:`MAX_REFINE_PASSES` passes at the log's own rate then refine its root
(:func:`_refine`), and the final pass filters every sample. What the fit estimates is the
power of the Dryden states, whose band is ``V / L`` (``tau = L / V``, Eq. 7): below 2 rad/s
(0.3 Hz) for any speed under 1000 m/s with ``L = 533 m``; a block of 0.05 s carries the
same gust information as its samples. On the built-in missions the block means' root is
within 10 % of the full-rate one; on the 3-hour sgs126 glide it was 1.65 against 2.0 (the
filter on block means, with 5 times longer steps and a noise sqrt(5) smaller, is not the
same filter), hence the refinement; where a block pass diverges the search ends at its best
point so far, refined the same way (:func:`fit_turbulence_scale`). So the fit costs a fifth
of a final pass per search pass on a 100 Hz log and at most three full passes per factor:
at most 2 x (8 / 5 + 3) passes' worth at 100 Hz on a 100 Hz log, linear in its length (issue 25:
docs/notes/2026-12-22-turbulence-fit-rate.md, docs/notes/2026-12-22-long-log-linearity.md).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vairdata.atmosphere.turbulence import Severity, dryden_sigma
from vairdata.estimation import state as st

FloatArray = NDArray[np.float64]
log = logging.getLogger(__name__)

#: Range of the fitted scale of the intensity curve. Below a tenth of the curve (about the
#: light class at these altitudes) the statistic goes flat (``r -> 1`` as the states stop
#: moving): in light turbulence on dtft1 it drifted to 0.03 against JSBSim's 0.11.
SCALE_MIN, SCALE_MAX = 0.1, 20.0
#: Largest Dryden intensity (m/s) a fit gives any sample: twice the severe class's largest
#: (7.2 m/s at 2300 m). Unbounded, a log joined from pieces pushed the fit to 20 times the
#: severe curve (46 m/s) and the filter's pass diverged there to NaN (issue 25).
MAX_SIGMA = 15.0
#: Stop when ``|log r| <`` this (2 % in variance).
TOLERANCE = 0.02
#: Most filter passes of the fit's root search (on block means, :data:`FIT_RATE_HZ`).
MAX_PASSES = 8
#: Most passes at the log's own rate refining that root (:func:`_refine`).
MAX_REFINE_PASSES = 3
#: The configured severity class is kept while the fitted factor is within this factor of 1.
KEEP_WITHIN = 1.6
#: Rate (Hz) of the fit's filter passes (module docstring); a log sampled more slowly is
#: filtered at its own rate.
FIT_RATE_HZ = 20.0
#: Samples whose curve intensity is below this (m/s) do not enter the statistic (above
#: about 65 kft the moderate curve is zero and only the floor remains).
MIN_CURVE_SIGMA = 0.2
#: The next heavier MIL-F-8785C class of a configured one (:func:`heavier_class_sigma`).
HEAVIER_CLASS: dict[str, Severity] = {"light": "moderate", "moderate": "severe"}
#: The heavier class replaces the configured one when its own fitted factor is at least
#: ``1 / SWITCH_WITHIN``: the log then holds that class's turbulence, not a model error.
SWITCH_WITHIN = 1.3


def fit_turbulence_scale(
    run_pass: Callable[[FloatArray], Any], base_sigma: FloatArray, floor: float,
    full: tuple[Callable[[FloatArray], Any], FloatArray] | None = None,
) -> tuple[float, int]:  # fmt: skip
    """Scale of the Dryden intensity curve that matches the log (module docstring).

    Parameters
    ----------
    run_pass
        One forward pass over the log (screened measurements) for an intensity per
        sample: :class:`vairdata.estimation.batch.FitPasses` (on block means).
    base_sigma
        The configured intensity per sample of ``run_pass``, m/s (N,).
    floor
        ``FilterConfig.turbulence_sigma_min``.
    full
        ``(run_pass, base_sigma)`` at the log's own rate: the root found with ``run_pass``
        is refined there in at most :data:`MAX_REFINE_PASSES` passes (:func:`_refine`).
        Where a pass of ``run_pass`` diverges (non-finite states), the search's evaluated
        point with the smallest ``|log r|`` (``s = 1`` if none) is refined instead.

    Returns
    -------
    scale, passes
        The factor (1.0 when the log has no sample with ``base_sigma > 0.2`` m/s) and
        the number of filter passes it took (both rates).
    """
    if not _fits(base_sigma):
        return 1.0, 0
    lo, hi = math.log(SCALE_MIN), math.log(SCALE_MAX)
    g = _statistic(run_pass, base_sigma, floor)
    use_full = full is not None and _fits(full[1])
    seen: list[tuple[float, float]] = []  # the search's (log s, g) before a pass diverged

    def g_seen(log_s: float) -> float:
        value = g(math.exp(log_s))
        seen.append((log_s, value))
        return value

    try:
        scale, passes = _bracketed_root(g_seen, lo, hi)
    except FloatingPointError:
        if full is None or not use_full:
            raise
        # The block means' filter diverged: its prediction steps are k times longer and its
        # noise sqrt(k) smaller, so it is less robust than the log's (measured: the 3-hour
        # glide, both classes). The search ends there, at its evaluated point with the
        # smallest |g| (s = 1 if none), and is refined at the log's own rate as any block
        # root is: at most MAX_REFINE_PASSES passes there (a whole search at the log's rate
        # took 8 and 5 passes for the two classes on the glide, its statistic steep and not
        # monotone there).
        log.debug("turbulence fit: a pass on block means diverged after %d passes; refined at the log's rate",
                  len(seen))  # fmt: skip
        scale = math.exp(min(seen, key=lambda p: abs(p[1]))[0]) if seen else 1.0
        passes = len(seen) + 1
    if full is None or not use_full:
        return scale, passes
    g_full = _statistic(full[0], full[1], floor)
    log_s, more = _refine(lambda log_s: g_full(math.exp(log_s)), math.log(scale), lo, hi)
    log.debug("turbulence fit: block means' root %.4g (%d passes), at the log's rate %.4g (%d)",
              scale, passes, math.exp(log_s), more)  # fmt: skip
    return math.exp(log_s), passes + more


def _fits(base_sigma: FloatArray) -> bool:
    """Whether a log has a statistic to fit: 100 samples, some above :data:`MIN_CURVE_SIGMA`."""
    return base_sigma.shape[0] >= 100 and bool(np.any(base_sigma > MIN_CURVE_SIGMA))


def _statistic(
    run_pass: Callable[[FloatArray], Any], base_sigma: FloatArray, floor: float
) -> Callable[[float], float]:
    """``g(scale) = log r(scale)`` of the module docstring, one filter pass per call."""
    mask = base_sigma > MIN_CURVE_SIGMA
    cols = np.arange(st.DU, st.DW + 1)

    def g(scale: float) -> float:
        sigma = bounded_sigma(base_sigma * scale, floor)
        run = run_pass(sigma)
        x = run.x[:, cols][mask]
        # the diagonal of the Dryden block: a compact pass stores only the diagonal of P
        P = run.P_diag[:, cols][mask] if hasattr(run, "P_diag") else run.P[mask][:, cols, cols]
        r = float(np.mean((x * x + P) / (sigma[mask, None] ** 2)))
        if not math.isfinite(r):
            # never a NaN intensity: a pass that left finite numbers is a bug to report
            raise FloatingPointError("the turbulence fit's filter pass returned non-finite states")
        return math.log(max(r, 1e-12))

    return g


def _refine(g: Callable[[float], float], x0: float, lo: float, hi: float) -> tuple[float, int]:
    """The root of ``g(log s)`` near ``x0`` in at most :data:`MAX_REFINE_PASSES` evaluations.

    ``g`` is the statistic at the log's own rate, ``x0`` the root found on block means (close
    to it: on the built-in missions within 10 % in ``s``). First the fixed-point update
    ``s <- s sqrt(r)`` (``g`` falls by 2 per unit of ``log s`` where the states hold the
    log's power), then the secant while it falls, else the fixed-point update again; at most a
    factor 2 in ``s`` per step, inside ``[lo, hi]``. Returns the evaluated point with the
    smallest ``|g|`` and the number of evaluations.
    """
    xs, gs = [x0], [g(x0)]
    while abs(gs[-1]) >= TOLERANCE and len(xs) < MAX_REFINE_PASSES:
        step = 0.5 * gs[-1]
        if len(xs) > 1:
            slope = (gs[-1] - gs[-2]) / (xs[-1] - xs[-2])
            if slope < 0.0:
                step = -gs[-1] / slope
        x = min(max(xs[-1] + min(max(step, -math.log(2.0)), math.log(2.0)), lo), hi)
        if x == xs[-1]:
            break
        xs.append(x)
        gs.append(g(x))
    best = min(range(len(xs)), key=lambda i: abs(gs[i]))
    return xs[best], len(xs)


def _bracketed_root(g: Callable[[float], float], lo: float, hi: float) -> tuple[float, int]:
    """Root of ``g(log s)`` searched from ``log s = 0`` in the direction ``g(0)`` points.

    ``g`` is not monotone: as ``s -> 0`` the Dryden states cannot move, ``x_hat -> 0`` and
    ``P -> (s sigma)^2``, so ``r -> 1`` whatever the log holds (a spurious root at the
    lower end), and in between ``g`` may rise and fall. A plain secant from ``s = 1``
    walked into that spurious root (``s = 0.02``, the range's end, on dtft1 in a 4 m/s
    wind error with lift and drag 10 % off, where ``g > 0`` from 0.02 to 3: bounds 5x too
    narrow). ``r > 1`` means more variance in the states than the intensity allows, so
    the search only goes up while ``g > 0`` and only down while ``g < 0`` (steps growing
    up to a factor 4 per pass) until ``g`` changes sign, then the Illinois variant of
    regula falsi inside that bracket. Returns ``(s, passes)``.
    """
    a, ga = 0.0, g(0.0)
    passes = 1
    if abs(ga) < TOLERANCE:
        return 1.0, passes
    direction = 1.0 if ga > 0.0 else -1.0
    # First step: the fixed-point update s <- s sqrt(r), at least 10 % in s.
    step = direction * max(0.5 * abs(ga), 0.1)
    b: float | None = None
    gb = 0.0
    while passes < MAX_PASSES:
        c = min(max(a + step, lo), hi)
        gc = g(c)
        passes += 1
        if abs(gc) < TOLERANCE:
            return math.exp(c), passes
        if (gc > 0.0) != (ga > 0.0):
            b, gb = c, gc
            break
        if c in (lo, hi):
            return math.exp(c), passes  # no sign change inside the range
        # Same sign: the secant's extrapolation if it points on (at least the last step),
        # else double the step; at most x4 per pass.
        slope = (gc - ga) / (c - a)
        guess = direction * (-gc / slope) if slope != 0.0 else -1.0
        step = direction * min(max(guess, abs(step)) if guess > 0.0 else 2.0 * abs(step), 1.4)
        a, ga = c, gc
    if b is None:
        return math.exp(a), passes
    # Illinois: regula falsi on [a, b], halving the weight of an end kept twice.
    side = 0
    while passes < MAX_PASSES:
        c = (a * gb - b * ga) / (gb - ga)
        gc = g(c)
        passes += 1
        if abs(gc) < TOLERANCE:
            return math.exp(c), passes
        if (gc > 0.0) == (gb > 0.0):
            b, gb = c, gc
            if side == -1:
                ga *= 0.5
            side = -1
        else:
            a, ga = c, gc
            if side == 1:
                gb *= 0.5
            side = 1
    # Out of passes: the end with the smaller |g|.
    return math.exp(a if abs(ga) <= abs(gb) else b), passes


def bounded_sigma(sigma: FloatArray, floor: float) -> FloatArray:
    """A fitted intensity per sample within ``[floor, MAX_SIGMA]``."""
    return np.clip(sigma, floor, max(MAX_SIGMA, floor))


def applied_scale(fitted: float) -> float:
    """The factor applied to the intensity curve: 1 while ``fitted`` is within :data:`KEEP_WITHIN`."""
    return 1.0 if abs(math.log(fitted)) < math.log(KEEP_WITHIN) else fitted


def heavier_class_sigma(
    run_pass: Callable[[FloatArray], Any], alt_m: FloatArray, config: Any, fitted: float,
    full: tuple[Callable[[FloatArray], Any], FloatArray] | None = None,
) -> tuple[FloatArray, Severity, float] | None:  # fmt: skip
    """The next heavier class's curve where the log holds its turbulence, else ``None``.

    Called when the configured class's curve needed a factor ``fitted`` above
    :data:`KEEP_WITHIN`. The classes differ in shape, not only in level: the moderate
    curve is zero above 65 kft where the severe one is 2-4 m/s, so a log in severe
    turbulence at release (dtft1 at 20 km) gets no gusts from a scaled moderate curve,
    and the filter puts them into its drag and wind-error states (docs/estimation.md,
    "Robustness"). The heavier class's own factor tells the two causes of a large
    ``fitted`` apart: 0.90-1.13 on logs in severe turbulence, 0.58-0.67 where the excess
    came from aerodynamic or forecast errors in moderate turbulence (dtft1/dtft2); it
    replaces the configured class when at least ``1 / SWITCH_WITHIN``.

    ``full``: ``(run_pass, alt_m)`` at the log's own rate, to refine the factor there
    (:func:`fit_turbulence_scale`).

    Returns
    -------
    sigma, class, factor
        The intensity per sample of ``alt_m`` (the heavier curve times :func:`applied_scale`
        of its factor, floored at ``turbulence_sigma_min``), the class and its fitted factor.
    """
    heavier = HEAVIER_CLASS.get(str(config.turbulence_severity))
    if heavier is None or applied_scale(fitted) <= 1.0:  # inside the kept band, or below it
        return None
    floor = float(config.turbulence_sigma_min)
    base = np.maximum(dryden_sigma(alt_m, heavier), floor)
    refine = None if full is None else (full[0], np.maximum(dryden_sigma(full[1], heavier), floor))
    factor, _ = fit_turbulence_scale(run_pass, base, floor, refine)
    if factor < 1.0 / SWITCH_WITHIN:
        return None
    return class_sigma(alt_m, heavier, factor, floor), heavier, float(factor)


def class_sigma(alt_m: FloatArray, severity: Severity, fitted: float, floor: float) -> FloatArray:
    """The intensity per sample of a class's curve times :func:`applied_scale` of its fitted
    factor, within ``[floor, MAX_SIGMA]`` (what :func:`heavier_class_sigma` returns)."""
    return bounded_sigma(np.maximum(dryden_sigma(alt_m, severity), floor) * applied_scale(fitted), floor)


def fit_decimation(time: FloatArray, rate_hz: float = FIT_RATE_HZ) -> int:
    """Samples of the log per sample of the fit's passes: the largest ``k`` with the log's
    median rate ``/ k >= rate_hz`` (1: the log's own rate; a 100 Hz log: 5)."""
    t = np.asarray(time, dtype=float)
    step = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    if not step > 0.0 or not math.isfinite(step):
        return 1
    return max(1, math.floor(1.0 / (step * float(rate_hz)) + 1e-6))


def averaged_noise_config(config: Any, k: int) -> Any:
    """The filter settings of a pass on measurements averaged over ``k`` samples: the white
    measurement noises (``sigma_v_meas``, ``sigma_f_meas`` and the force-model term
    ``f_model_rel``, white per sample in the filter's model, Eq. 19) divided by ``sqrt(k)``,
    so the pass gets the information of the ``k`` samples it replaces."""
    if k <= 1:
        return config
    r = 1.0 / math.sqrt(k)
    return config.replace(
        sigma_v_meas=config.sigma_v_meas * r, sigma_f_meas=config.sigma_f_meas * r,
        f_model_rel=config.f_model_rel * r,
    )  # fmt: skip
