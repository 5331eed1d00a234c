"""Fault injection into a flight log, with the ground truth of what was faulted.

Used to test the estimators' fault handling (issue 10, docs/reliability.md). Each fault
takes a flight log (contract names, :func:`vairdata.io.flight_log.read_flight_log` or
``simulate(...).flight``), never modifies it, and returns a faulted copy together with
a boolean mask of the samples it faulted. Every random draw comes from the
``numpy.random.Generator`` passed in: the same log, faults and seed give the same
faulted log.

What a fault looks like in a log (the contract's reading, docs/reliability.md):

- **Accelerometer spike**: one sample of one axis ``f_x|f_y|f_z`` off by a large
  amount (a bit flip, an electrical transient); the neighbours are untouched.
- **INS velocity dropout**: the INS has no velocity solution for a while. In the log
  it is ``NaN`` in ``v_n``, ``v_e`` and ``v_d`` together on those rows (NetCDF
  fill value, an empty CSV cell); every other column is still there (attitude from
  the AHRS, the accelerometers, the position used to sample the forecast). Rows that
  are missing altogether are a *data gap* instead (see
  :func:`vairdata.io.flight_log.validate_flight_log`).
- **Frozen accelerometer axis**: from some sample on, one axis repeats its last value
  exactly (a stuck converter), while the other axes keep changing.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import xarray as xr
from numpy.typing import NDArray

BoolArray = NDArray[np.bool_]

ACCEL_AXES: tuple[str, ...] = ("f_x", "f_y", "f_z")
INS_VELOCITY: tuple[str, ...] = ("v_n", "v_e", "v_d")


@dataclass
class FaultedLog:
    """A faulted flight log and the ground truth of its faults.

    Attributes
    ----------
    flight
        The faulted copy of the log.
    masks
        Per fault kind (``"spikes"``, ``"dropout"``, ``"frozen"``), the (N,) boolean
        mask of faulted samples.
    details
        What was done, per kind (sample indices, axes, magnitudes, times).
    """

    flight: xr.Dataset
    masks: dict[str, BoolArray] = field(default_factory=dict)
    details: dict[str, dict[str, object]] = field(default_factory=dict)

    @property
    def mask(self) -> BoolArray:
        """Samples touched by any fault."""
        n = self.flight.sizes["time"]
        out = np.zeros(n, dtype=bool)
        for m in self.masks.values():
            out |= m
        return out


def _time(flight: xr.Dataset) -> NDArray[np.float64]:
    return np.asarray(flight["time"].values, dtype=float)


def _replace(flight: xr.Dataset, name: str, values: NDArray[np.float64]) -> xr.Dataset:
    return flight.assign({name: (flight[name].dims, values, dict(flight[name].attrs))})


def _window(time: NDArray[np.float64], start_s: float, duration_s: float | None) -> BoolArray:
    end = np.inf if duration_s is None else start_s + duration_s
    return (time >= start_s) & (time < end)


def accelerometer_spikes(
    flight: xr.Dataset,
    rng: np.random.Generator,
    n: int = 5,
    magnitude_m_s2: float = 50.0,
    t_range_s: tuple[float, float] | None = None,
    min_separation_s: float = 1.0,
    axes: Sequence[str] = ACCEL_AXES,
) -> FaultedLog:
    """Add ``n`` single-sample spikes of ``+-magnitude_m_s2`` to random accelerometer axes.

    Parameters
    ----------
    flight
        Flight log (not modified).
    rng
        Source of the spike times, axes and signs.
    n
        Number of spikes.
    magnitude_m_s2
        Size of each spike, m/s^2 (sign drawn at random).
    t_range_s
        Interval of the log (s) the spikes are drawn in; default the whole log but its
        first and last second.
    min_separation_s
        Minimum time between two spikes.
    axes
        Accelerometer columns eligible.
    """
    time = _time(flight)
    lo, hi = t_range_s if t_range_s is not None else (time[0] + 1.0, time[-1] - 1.0)
    candidates = np.flatnonzero((time >= lo) & (time <= hi))
    chosen: list[int] = []
    for k in rng.permutation(candidates):
        if all(abs(time[k] - time[j]) >= min_separation_s for j in chosen):
            chosen.append(int(k))
        if len(chosen) == n:
            break
    if len(chosen) < n:
        raise ValueError(f"cannot place {n} spikes {min_separation_s} s apart in [{lo}, {hi}] s")
    chosen.sort()
    axis_of = [str(axes[int(i)]) for i in rng.integers(0, len(axes), size=n)]
    signs = rng.choice(np.array([-1.0, 1.0]), size=n)
    out = flight
    for name in set(axis_of):
        values = np.asarray(flight[name].values, dtype=float).copy()
        for k, a, s in zip(chosen, axis_of, signs, strict=True):
            if a == name:
                values[k] += s * magnitude_m_s2
        out = _replace(out, name, values)
    mask = np.zeros(time.size, dtype=bool)
    mask[chosen] = True
    details: dict[str, object] = {
        "index": chosen, "axis": axis_of, "magnitude_m_s2": [float(s * magnitude_m_s2) for s in signs],
        "time_s": [float(time[k]) for k in chosen],
    }
    return FaultedLog(out, {"spikes": mask}, {"spikes": details})


def ins_dropout(flight: xr.Dataset, start_s: float, duration_s: float = 2.0) -> FaultedLog:
    """The INS velocity is lost for ``duration_s`` from ``start_s``: ``NaN`` in ``v_n, v_e, v_d``.

    The rows stay (the other sensors still log); see the module docstring.
    """
    time = _time(flight)
    mask = _window(time, start_s, duration_s)
    if not mask.any():
        raise ValueError(f"no samples in the dropout [{start_s}, {start_s + duration_s}) s")
    out = flight
    for name in INS_VELOCITY:
        values = np.asarray(flight[name].values, dtype=float).copy()
        values[mask] = np.nan
        out = _replace(out, name, values)
    idx = np.flatnonzero(mask)
    details: dict[str, object] = {
        "start_s": float(time[idx[0]]), "end_s": float(time[idx[-1]]), "n": int(idx.size)
    }
    return FaultedLog(out, {"dropout": mask}, {"dropout": details})


def frozen_axis(
    flight: xr.Dataset, axis: str, start_s: float, duration_s: float | None = None
) -> FaultedLog:
    """Accelerometer ``axis`` repeats its value at ``start_s`` for ``duration_s`` (None: to the end).

    The mask marks the frozen samples: the first sample of the window (which still
    reads right) and every later one.
    """
    if axis not in ACCEL_AXES:
        raise ValueError(f"axis must be one of {ACCEL_AXES}, not {axis!r}")
    time = _time(flight)
    mask = _window(time, start_s, duration_s)
    if not mask.any():
        raise ValueError(f"no samples in the frozen window from {start_s} s")
    idx = np.flatnonzero(mask)
    values = np.asarray(flight[axis].values, dtype=float).copy()
    values[mask] = values[idx[0]]
    details: dict[str, object] = {
        "axis": axis, "start_s": float(time[idx[0]]), "end_s": float(time[idx[-1]]),
        "value": float(values[idx[0]]),
    }
    return FaultedLog(_replace(flight, axis, values), {"frozen": mask}, {"frozen": details})


def inject_standard_faults(
    flight: xr.Dataset,
    seed: int,
    *,
    n_spikes: int = 5,
    spike_magnitude_m_s2: float = 50.0,
    dropout_duration_s: float = 2.0,
    frozen: str | None = None,
    frozen_duration_s: float | None = 10.0,
) -> FaultedLog:
    """The issue-10 set on one log: spikes, a 2 s INS dropout and a frozen accelerometer axis.

    The log is split in thirds: spikes in the first, the dropout in the second, the
    frozen axis in the last (so the faults do not overlap and each recovery is seen).
    Times, axes and signs are drawn from ``numpy.random.default_rng(seed)``.

    Parameters
    ----------
    flight
        Flight log (not modified).
    seed
        Seed of every draw.
    frozen
        Axis to freeze; ``None`` draws one.
    frozen_duration_s
        How long the axis stays frozen (``None``: to the end of the log).
    """
    rng = np.random.default_rng(seed)
    time = _time(flight)
    t0, t1 = float(time[0]), float(time[-1])
    third = (t1 - t0) / 3.0
    spikes = accelerometer_spikes(
        flight, rng, n=n_spikes, magnitude_m_s2=spike_magnitude_m_s2, t_range_s=(t0 + 2.0, t0 + third - 1.0)
    )
    d_start = float(rng.uniform(t0 + third + 1.0, t0 + 2 * third - dropout_duration_s - 1.0))
    dropout = ins_dropout(spikes.flight, d_start, dropout_duration_s)
    axis = frozen if frozen is not None else str(ACCEL_AXES[int(rng.integers(0, 3))])
    room = (t1 - (t0 + 2 * third)) - 2.0 - (frozen_duration_s or 0.0)
    f_start = t0 + 2 * third + 1.0 + float(rng.uniform(0.0, max(room, 0.0)))
    freeze = frozen_axis(dropout.flight, axis, f_start, frozen_duration_s)
    parts = (spikes, dropout, freeze)
    return FaultedLog(
        freeze.flight,
        {k: v for p in parts for k, v in p.masks.items()},
        {k: v for p in parts for k, v in p.details.items()},
    )
