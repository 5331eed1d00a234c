"""Load-time check of a vehicle's aerodynamics: finite everywhere a flight can reach.

A function that divides by zero, takes the logarithm of a negative number or holds a
non-finite constant gives NaN or infinite force coefficients, and the filters would turn
them into NaN air data. :func:`check_finite` evaluates the whole database once, when the
vehicle is loaded, over the vehicle's table ranges and the flight envelope
(:data:`ENVELOPE`), and names the first function that is not finite there: bad input,
exit status 2 at the command line.

The states evaluated (deterministic):

* every variable's *sample values*: the breakpoints of every table on it, the midpoints
  between them, the envelope's points (with 0 where the envelope holds it);
* one-at-a-time sweeps of each variable over its sample values about a base state;
* every table's full breakpoint grid (its other inputs at the base state);
* :data:`RANDOM_STATES` states drawing each variable from its sample values (seeded).

TAS follows Mach (speed of sound 300 m/s; 280-345 m/s in the random states). The other
inputs (gear, ground effect ...) take their documented defaults, as in the filter.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from vairdata.aero.expr import Context, FuncRef, Leaf, check_graph, evaluate, walk
from vairdata.errors import InputError

Arr = np.ndarray

_D = math.pi / 180.0
ENVELOPE: dict[str, tuple[float, ...]] = {
    "alpha": tuple(x * _D for x in (-20.0, -10.0, -5.0, 0.0, 5.0, 10.0, 15.0, 20.0, 30.0, 40.0, 50.0)),
    "beta": tuple(x * _D for x in (-25.0, -10.0, -3.0, 0.0, 3.0, 10.0, 25.0)),
    "mach": (0.05, 0.2, 0.4, 0.6, 0.8, 0.9, 0.95, 1.05, 1.2, 1.5, 2.0, 3.0),
    "altitude": (0.0, 1000.0, 5000.0, 10000.0, 20000.0, 30000.0),
    "p": (-1.5, -0.3, 0.0, 0.3, 1.5),
    "q": (-1.0, -0.2, 0.0, 0.2, 1.0),
    "r": (-1.0, -0.2, 0.0, 0.2, 1.0),
    "control": (-0.5, -0.2, 0.0, 0.2, 0.5),
}
"""Points of the flight envelope evaluated besides the tables' breakpoints (SI, rad)."""
BASE: dict[str, float] = {"alpha": 2.0 * _D, "beta": 0.0, "mach": 0.8, "altitude": 10000.0,
                          "p": 0.0, "q": 0.0, "r": 0.0, "control": 0.0}  # fmt: skip
RANDOM_STATES = 2000
MAX_GRID = 20000
_STATE = ("alpha", "beta", "mach", "altitude", "p", "q", "r")


def _sample_values(vehicle: Any) -> dict[str, Arr]:
    """Variable -> sorted sample values (see the module docstring)."""
    names = [*_STATE, *(f"ctrl:{c}" for c in vehicle.control_names)]
    values: dict[str, set[float]] = {
        n: set(ENVELOPE.get(n, ENVELOPE["control"] if n.startswith("ctrl:") else ())) for n in names
    }
    for entry in vehicle.tables.values():
        for node, bp in zip(entry.inputs, entry.grid.breakpoints, strict=True):
            if isinstance(node, Leaf) and node.name in values:
                b = np.asarray(bp, dtype=float) / node.scale
                values[node.name].update(float(x) for x in b)
                values[node.name].update(float(x) for x in 0.5 * (b[1:] + b[:-1]))
    out = {}
    for n, v in values.items():
        arr = np.array(sorted(x for x in v if math.isfinite(x)))
        if n == "mach":
            arr = arr[arr > 0.0]  # the filter never flies at Mach 0 (its TAS floor)
        out[n] = arr if arr.size else np.array([BASE.get(n, 0.0)])
    return out


def _base(name: str) -> float:
    return BASE["control"] if name.startswith("ctrl:") else BASE[name]


def states(vehicle: Any, seed: int = 0) -> dict[str, Arr]:
    """The states evaluated: variable -> (N,) array (see the module docstring)."""
    samples = _sample_values(vehicle)
    cols: dict[str, list[Arr]] = {n: [] for n in samples}

    def add(block: dict[str, Arr], n: int) -> None:
        for name in samples:
            cols[name].append(block.get(name, np.full(n, _base(name))))

    for name, vals in samples.items():  # one-at-a-time sweeps
        add({name: vals}, vals.size)
    for entry in vehicle.tables.values():  # every table's breakpoint grid
        leaves = [i.name for i in entry.inputs if isinstance(i, Leaf) and i.name in samples]
        if not leaves or len(set(leaves)) != len(leaves):
            continue
        axes = [samples[n] for n in leaves]
        if math.prod(a.size for a in axes) > MAX_GRID:
            continue
        mesh = np.meshgrid(*axes, indexing="ij")
        add({n: m.ravel() for n, m in zip(leaves, mesh, strict=True)}, mesh[0].size)
    rng = np.random.default_rng(seed)
    add({n: rng.choice(v, RANDOM_STATES) for n, v in samples.items()}, RANDOM_STATES)
    out = {n: np.concatenate(c) for n, c in cols.items()}
    a = np.full(out["mach"].size, 300.0)
    a[-RANDOM_STATES:] = rng.uniform(280.0, 345.0, RANDOM_STATES)
    out["tas"] = out["mach"] * a
    return out


def _state_text(vehicle: Any, st: dict[str, Arr], k: int, used: Iterable[str]) -> str:
    parts = []
    for name in used:
        if name not in st:
            continue
        v = float(st[name][k])
        if name in ("alpha", "beta") or name.startswith("ctrl:"):
            parts.append(f"{name.removeprefix('ctrl:')}={v / _D:.4g} deg")
        else:
            parts.append(f"{name}={v:.4g}")
    return ", ".join(parts)


def check_finite(vehicle: Any, path: str | Path | None = None) -> None:
    """Raise :class:`InputError` naming the first function that is not finite.

    Parameters
    ----------
    vehicle
        A :class:`vairdata.aero.Vehicle`.
    path
        The vehicle's file (named in the message).
    """
    from vairdata.aero.vehicle import AeroState

    for tid, entry in vehicle.tables.items():
        if not np.all(np.isfinite(entry.grid.values)):
            raise InputError(f"table {tid!r} ({entry.source}) holds a non-finite value", path, tid)
        if entry.net is not None and not all(
            np.all(np.isfinite(w)) for w in (entry.net.W1, entry.net.b1, entry.net.w2, entry.net.b2)
        ):
            raise InputError(f"the surrogate of table {tid!r} has non-finite weights", path, tid)
    st = states(vehicle)
    controls = {n.removeprefix("ctrl:"): v for n, v in st.items() if n.startswith("ctrl:")}
    state = AeroState(st["alpha"], st["beta"], st["mach"], st["tas"], st["altitude"], st["p"], st["q"],
                      st["r"], controls=controls)  # fmt: skip
    try:
        with np.errstate(all="ignore"):
            c, g = vehicle.native_coefficients(state, representation="table")
        bad = ~(np.isfinite(c).all(axis=1) & np.isfinite(g).all(axis=(1, 2)))
        if not bad.any():
            return
    except (ValueError, IndexError, ZeroDivisionError, FloatingPointError, KeyError):
        c = None
    _name_the_culprit(vehicle, state, st, c, path)


def _name_the_culprit(vehicle: Any, state: Any, st: dict[str, Arr], c: Arr | None, path: Any) -> None:
    """Evaluate each named function alone and raise for the shallowest non-finite one."""
    from vairdata.aero.vehicle import _as_arrays

    variables = vehicle._variables(_as_arrays(state))
    n = st["alpha"].size
    if vehicle.uses_cl_squared and "clsq" not in variables:
        cl = np.zeros(n) if c is None else np.nan_to_num(c[:, 2])
        variables["clsq"] = (cl * cl, None)
    funcs = vehicle._eval_functions
    depth = check_graph(funcs, vehicle._table_inputs)
    tab = vehicle._table_eval("table")
    for name in sorted(funcs, key=lambda f: (depth[f], f)):
        ctx = Context(variables, funcs, vehicle._table_inputs, tab, n, True)
        used = sorted({x.name for x in walk(FuncRef(name), funcs) if isinstance(x, Leaf)} - {"qbar"})
        try:
            with np.errstate(all="ignore"):
                v, gr = evaluate(FuncRef(name), ctx)
        except (ValueError, IndexError, ZeroDivisionError, FloatingPointError, KeyError) as exc:
            raise InputError(f"function {name!r} cannot be evaluated over the flight envelope: {exc}",
                             path, name) from None
        ok = np.isfinite(v) & (np.ones(n, bool) if gr is None else np.isfinite(gr).all(axis=1))
        if not ok.all():
            k = int(np.flatnonzero(~ok)[0])
            what = "value" if not math.isfinite(float(v[k])) else "derivative"
            at = _state_text(vehicle, st, k, used)
            raise InputError(
                f"function {name!r} is not finite ({what} {float(v[k]) if what == 'value' else 'inf/nan'}"
                f"{' at ' + at if at else ''}; {int((~ok).sum())} of {n} states checked): "
                "a bad aerodynamic model", path, name)  # fmt: skip
    raise InputError("the force coefficients are not finite over the flight envelope", path, None)
