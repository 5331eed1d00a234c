"""Measurement screening before the filters: frozen accelerometer axes and data gaps.

Applied by :func:`vairdata.estimation.api.estimate` to every method (and, sample by
sample, by the streaming filter: :func:`vairdata.estimation.streaming.screen_sample`).
See docs/reliability.md.

- **Frozen axis**: an accelerometer axis that has repeated exactly the same value for
  ``window_s`` while at least one other axis changed. A noisy MEMS axis never repeats
  a float for tens of samples; a stuck converter does. From that sample on, as long as
  the value stays the same, the axis is withheld from the filter (``NaN``: the force
  update uses the other two axes) and the
  sample is flagged (``quality`` bit 64). The detection is causal (a streaming filter
  can do the same), so the first ``window_s`` of a freeze are used, then flagged.
  All three axes repeating (a constant synthetic log) is not a fault of one axis.
- **Data gap**: a step longer than ``GAP_FACTOR`` median steps (rows missing); the
  sample after it is flagged (bit 32). The reader refuses gaps over ``MAX_GAP_S``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from vairdata.estimation.layout import Q_FROZEN, Q_GAP
from vairdata.io.flight_log import data_gaps

FloatArray = NDArray[np.float64]

__all__ = ["FROZEN_WINDOW_S", "Q_FROZEN", "Q_GAP", "frozen_axes", "screen"]
#: Default ``FilterConfig.frozen_window_s``.
FROZEN_WINDOW_S = 0.25


def frozen_axes(f_meas: FloatArray, time: FloatArray, window_s: float = FROZEN_WINDOW_S) -> NDArray[np.bool_]:
    """(N, 3) mask of frozen accelerometer samples (module docstring); causal.

    Parameters
    ----------
    f_meas
        Specific force, (N, 3), m/s^2.
    time
        Sample times, s, strictly increasing, (N,).
    window_s
        How long an axis must repeat one value to be frozen; 0 disables the check.
    """
    f = np.asarray(f_meas, dtype=float)
    t = np.asarray(time, dtype=float)
    N = t.shape[0]
    if window_s <= 0 or N < 2:
        return np.zeros((N, 3), dtype=bool)
    same = np.zeros((N, 3), dtype=bool)
    same[1:] = f[1:] == f[:-1]  # NaN never repeats
    idx = np.arange(N)[:, None]
    start = np.maximum.accumulate(np.where(same, 0, idx), axis=0)  # first sample of the current run
    held_s = t[:, None] - t[start]
    stuck = held_s >= window_s * (1.0 - 1e-9)
    return stuck & ~np.all(stuck, axis=1, keepdims=True)


def screen(
    time: FloatArray, f_meas: FloatArray, window_s: float = FROZEN_WINDOW_S
) -> tuple[FloatArray, NDArray[np.int32]]:
    """Specific force with frozen axes withheld (NaN), and the quality bits (frozen, gap) per sample."""
    frozen = frozen_axes(f_meas, time, window_s)
    f_used = np.where(frozen, np.nan, np.asarray(f_meas, dtype=float))
    bits = np.where(frozen.any(axis=1), Q_FROZEN, 0).astype(np.int32)
    bits[data_gaps(time)[0]] |= Q_GAP
    return f_used, bits
