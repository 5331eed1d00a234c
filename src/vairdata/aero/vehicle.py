"""The vehicle: reference geometry, mass and aerodynamic database (ADB) with evaluation.

Force coefficients (paper Eq. 13, 24-28)::

    F_body = qbar * S * c_body,     qbar = gamma/2 p M^2

``c_body`` is the sum of the ADB terms of each force axis, turned into body axes
(x forward, y right, z down). For JSBSim's wind axes the terms give (D, Y, L)
coefficients and ``c_body = T_body_from_wind(alpha, beta) @ (-C_D, C_Y, -C_L)``;
for stability axes ``T_body_from_stab(alpha)`` (Eq. 11). The derivatives with
respect to alpha, beta, Mach and TAS are analytic: the chain rule through every
term (Eq. 26-28) plus the derivative of the axis rotation.

Representations of the tables: ``"table"`` (exact, clamped multilinear as JSBSim),
``"surrogate"`` (tanh networks, Eq. 25) and ``"spline"`` (tensor cubic splines).
"""

from __future__ import annotations

import json
import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from vairdata.aero.expr import GRAD_NAMES, Context, FuncRef, Leaf, Node, evaluate, from_json, simplify, walk
from vairdata.aero.surrogate import FitReport, SurrogateBank, TanhNet, train
from vairdata.aero.tables import GridTable

log = logging.getLogger(__name__)

Arr = np.ndarray
Representation = Literal["surrogate", "spline", "table"]
REPRESENTATIONS: tuple[str, ...] = ("surrogate", "spline", "table")
FORCE_FRAMES = ("wind", "body", "stability", "axial_normal")
_NG = len(GRAD_NAMES)


@dataclass
class AeroState:
    """Aerodynamic state, all arrays of shape (N,), SI units and radians.

    ``controls`` maps contract control names (``delta_elevator`` ...) to deflections
    in rad; a control the vehicle uses but that is missing is taken as 0.
    ``others`` optionally maps JSBSim property names of the vehicle's other inputs
    (``Vehicle.other_inputs``) to values in the property's own units.
    """

    alpha: Arr
    beta: Arr
    mach: Arr
    tas: Arr
    altitude: Arr
    p: Arr
    q: Arr
    r: Arr
    controls: dict[str, Arr] = field(default_factory=dict)
    others: dict[str, Arr] | None = None


@dataclass
class AeroCoefficients:
    """Body-axis force coefficients and their analytic derivatives, each (N, 3)."""

    c_body: Arr
    d_alpha: Arr
    d_beta: Arr
    d_mach: Arr
    d_tas: Arr
    c_native: Arr  # the coefficients of the native axes (e.g. C_D, C_Y, C_L), (N, 3)
    c_stability: Arr | None = None  # stability axes (Eq. 11, 13): c_body = M_s2b(alpha) c_stability
    #: The part of the drag coefficient C_D read through ``aero/cl-squared`` (induced drag,
    #: N,) and its derivatives in (alpha, beta, Mach, TAS), (N, 4); None without such terms.
    c_induced: Arr | None = None
    d_induced: Arr | None = None


@dataclass
class TableEntry:
    """One lookup table of the ADB with its representations."""

    inputs: tuple[Node, ...]
    grid: GridTable
    source: str
    input_names: list[str]
    net: TanhNet | None = None
    fit: FitReport | None = None


class Vehicle:
    """A vehicle with its ADB. Build with :func:`vairdata.aero.load_vehicle`.

    Attributes
    ----------
    name, reference_area_m2, span_m, chord_m, mass_kg
        Reference geometry (SI) and mass (empty + point masses + tank contents for
        a JSBSim import; see ``mass_note``).
    control_names
        Contract names (``delta_*``) of the control deflections the forces use.
    control_properties
        Contract control name -> JSBSim ``fcs/`` property.
    moment_controls
        Contract names of controls that only the vehicle's moments read (the filter uses
        no moments, so a log may lack them).
    other_inputs
        Other JSBSim properties the forces read -> default value used when absent.
    """

    def __init__(
        self,
        *,
        name: str,
        reference_area_m2: float,
        span_m: float,
        chord_m: float,
        mass_kg: float,
        force_frame: str,
        term_scale: float,
        terms: list[dict[str, Any]],
        functions: dict[str, Node],
        tables: dict[str, TableEntry],
        controls: dict[str, str],
        others: dict[str, float],
        source: str = "",
        mass_note: str = "",
        moment_controls: Sequence[str] = (),
    ) -> None:
        if force_frame not in FORCE_FRAMES:
            raise ValueError(f"force_frame must be one of {FORCE_FRAMES}")
        self.name = name
        self.reference_area_m2 = float(reference_area_m2)
        self.span_m = float(span_m)
        self.chord_m = float(chord_m)
        self.mass_kg = float(mass_kg)
        self.force_frame = force_frame
        self.term_scale = float(term_scale)
        self.terms = terms
        self.functions = functions
        self.tables = tables
        self.control_properties = dict(controls)
        self.control_names: tuple[str, ...] = tuple(controls)
        self.moment_controls: tuple[str, ...] = tuple(str(c) for c in moment_controls if c not in controls)
        self.other_inputs = dict(others)
        self.source = source
        self.mass_note = mass_note
        #: The post-flight corrections of the ADB and their covariance
        #: (:class:`vairdata.aero.calibration.AdbCalibration`), ``None`` for an uncalibrated ADB.
        self.calibration: Any = None
        # Evaluation copy of the functions: qbar = 1 (coefficients), constants folded.
        self._eval_functions = {k: simplify(v, frozenset({"qbar"})) for k, v in functions.items()}
        self._refs = {str(t["name"]): FuncRef(str(t["name"])) for t in terms}
        self._table_inputs = {k: t.inputs for k, t in tables.items()}
        self._bank: tuple[SurrogateBank, list[str]] | None = None
        self._axis_terms = [[str(t["name"]) for t in terms if int(t["axis"]) == a] for a in range(3)]
        used: set[str] = set()
        for expr in [*functions.values(), *(i for t in tables.values() for i in t.inputs)]:
            used |= {n.name for n in walk(expr) if isinstance(n, Leaf)}
        self._used = frozenset(used)
        self._uses_clsq = any(
            isinstance(n, Leaf) and n.name == "clsq" for t in terms for n in _walk(str(t["name"]), functions)
        )
        #: DRAG-axis terms that read aero/cl-squared (the induced drag; wind axes only).
        self._induced_terms = frozenset(
            str(t["name"])
            for t in terms
            if int(t["axis"]) == 0
            and any(isinstance(n, Leaf) and n.name == "clsq" for n in _walk(str(t["name"]), functions))
        )

    @property
    def induced_drag_terms(self) -> frozenset[str]:
        """Names of the DRAG terms that read ``aero/cl-squared`` (the induced drag)."""
        return self._induced_terms

    @property
    def uses_cl_squared(self) -> bool:
        """Whether a force term reads ``aero/cl-squared`` (the square of the total C_L)."""
        return self._uses_clsq

    # ------------------------------------------------------------------ evaluation
    def _variables(self, s: AeroState) -> dict[str, tuple[Arr, Arr | None]]:
        alpha = np.asarray(s.alpha, dtype=float)
        n = alpha.shape[0]
        beta = np.asarray(s.beta, dtype=float)
        mach = np.asarray(s.mach, dtype=float)
        tas = np.asarray(s.tas, dtype=float)

        def unit(k: int) -> Arr:
            g = np.zeros((n, _NG))
            g[:, k] = 1.0
            return g

        used = self._used
        out: dict[str, tuple[Arr, Arr | None]] = {
            "alpha": (alpha, unit(0)),
            "beta": (beta, unit(1)),
            "mach": (mach, unit(2)),
            "tas": (tas, unit(3)),
            "qbar": (np.ones(n), None),
        }
        for name in ("altitude", "p", "q", "r"):
            if name in used:
                out[name] = (np.asarray(getattr(s, name), dtype=float), None)
        if "bi2vel" in used or "ci2vel" in used:
            safe_v = np.where(tas != 0.0, tas, np.inf)
            for name, length in (("bi2vel", self.span_m), ("ci2vel", self.chord_m)):
                val = length / (2.0 * safe_v)  # JSBSim: b / (2 V), c / (2 V)
                g = np.zeros((n, _NG))
                g[:, 3] = -val / safe_v
                out[name] = (val, g)
        if used & {"u_aero", "v_aero", "w_aero"}:
            ca, sa, cb, sb = np.cos(alpha), np.sin(alpha), np.cos(beta), np.sin(beta)
            zero = np.zeros(n)

            def g_uvw(d_a: Arr, d_b: Arr, d_v: Arr) -> Arr:
                g = np.zeros((n, _NG))
                g[:, 0], g[:, 1], g[:, 3] = d_a, d_b, d_v
                return g

            out["u_aero"] = (tas * ca * cb, g_uvw(-tas * sa * cb, -tas * ca * sb, ca * cb))
            out["v_aero"] = (tas * sb, g_uvw(zero, tas * cb, sb))
            out["w_aero"] = (tas * sa * cb, g_uvw(tas * ca * cb, -tas * sa * sb, sa * cb))
        for name in self.control_names:
            v = s.controls.get(name)
            if isinstance(v, np.ndarray) and v.shape == (n,):
                out[f"ctrl:{name}"] = (v, None)
                continue
            out[f"ctrl:{name}"] = (
                np.zeros(n) if v is None else np.broadcast_to(np.asarray(v, float), (n,)),
                None,
            )
        others = s.others or {}
        if "aero/cl-squared" in others:
            # JSBSim's own (one-frame-lagged) value, e.g. to reproduce a JSBSim run exactly;
            # without it the self-consistent C_L^2 of this state is used.
            out["clsq"] = (np.broadcast_to(np.asarray(others["aero/cl-squared"], float), (n,)), None)
        for prop, default in self.other_inputs.items():
            v = others.get(prop)
            out[f"other:{prop}"] = (
                np.full(n, default) if v is None else np.broadcast_to(np.asarray(v, float), (n,)),
                None,
            )
        return out

    def _table_eval(self, representation: str, cache: dict[str, tuple[Arr, list[Arr]]] | None = None) -> Any:
        tables = self.tables
        if representation == "table":
            return lambda tid, xs: tables[tid].grid.linear(xs)
        if representation == "spline":
            return lambda tid, xs: tables[tid].grid.spline(xs)
        if representation == "surrogate":
            missing = [k for k, t in tables.items() if t.net is None]
            if missing:
                self.train_surrogates()
            cache = cache or {}

            def run(tid: str, xs: list[Arr]) -> tuple[Arr, list[Arr]]:
                if tid in cache:
                    return cache[tid]
                net = tables[tid].net
                assert net is not None
                return net(xs)

            return run
        raise ValueError(f"representation must be one of {REPRESENTATIONS}, not {representation!r}")

    def _fill_bank_cache(
        self, variables: dict[str, tuple[Arr, Arr | None]], cache: dict[str, tuple[Arr, list[Arr]]]
    ) -> None:
        """Evaluate every surrogate with plain-variable inputs in one stacked call."""
        if self._bank is None:
            if any(t.net is None for t in self.tables.values()):
                self.train_surrogates()
            simple = {
                tid: t
                for tid, t in self.tables.items()
                if t.net is not None and all(isinstance(i, Leaf) and i.scale == 1.0 for i in t.inputs)
            }
            nets = {tid: t.net for tid, t in simple.items() if t.net is not None}
            cols = [t.inputs[k].name for t in simple.values() for k in range(len(t.inputs))]  # type: ignore[attr-defined]
            self._bank = (SurrogateBank(nets), cols)
        bank, cols = self._bank
        if not bank.tables:
            return
        x = np.stack([variables[c][0] for c in cols], axis=1)
        values, part = bank(x)
        m = 0
        for t, tid in enumerate(bank.tables):
            k = len(self.tables[tid].inputs)
            cache[tid] = (values[:, t], [part[:, m + j] for j in range(k)])
            m += k

    def native_coefficients(
        self, state: AeroState, representation: str = "surrogate", with_grad: bool = True
    ) -> tuple[Arr, Arr]:
        """Coefficients on the native axes (N, 3) and their gradients (N, 3, 4)."""
        c, g, _, _ = self._native(state, representation, with_grad)
        return c, g

    def _native(
        self, state: AeroState, representation: str, with_grad: bool = True
    ) -> tuple[Arr, Arr, Arr, Arr]:
        """Native coefficients, gradients, and the induced-drag part (N,) with its gradient (N, 4)."""
        variables = self._variables(_as_arrays(state))
        n = variables["alpha"][0].shape[0]
        cache: dict[str, tuple[Arr, list[Arr]]] = {}  # local: evaluation stays thread-safe
        if representation == "surrogate":
            self._fill_bank_cache(variables, cache)
        ctx = Context(
            variables,
            self._eval_functions,
            self._table_inputs,
            self._table_eval(representation, cache),
            n,
            with_grad,
        )
        c = np.zeros((n, 3))
        g = np.zeros((n, 3, _NG))
        c_ind = np.zeros(n)
        g_ind = np.zeros((n, _NG))
        order = (2, 0, 1)  # LIFT first: aero/cl-squared needs the total lift coefficient
        for axis in order:
            for name in self._axis_terms[axis]:
                v, gr = evaluate(self._refs[name], ctx)
                c[:, axis] += v
                if gr is not None:
                    g[:, axis, :] += gr
                if name in self._induced_terms:
                    c_ind += v
                    if gr is not None:
                        g_ind += gr
            if axis == 2 and self._uses_clsq and "clsq" not in variables:
                cl = c[:, 2] * self.term_scale
                # LIFT terms never read aero/cl-squared (checked at import), so the memo stays valid.
                variables["clsq"] = (cl * cl, 2.0 * cl[:, None] * g[:, 2, :] * self.term_scale)
        ts = self.term_scale
        return c * ts, g * ts, c_ind * ts, g_ind * ts

    def force_coefficients(self, state: AeroState, representation: str = "surrogate") -> AeroCoefficients:
        """Body-axis force coefficients and analytic derivatives (Eq. 13, 26-28)."""
        state = _as_arrays(state)
        out = self._force_coefficients(state, representation)
        alpha = state.alpha
        ca, sa = np.cos(alpha), np.sin(alpha)
        x, y, z = out.c_body[:, 0], out.c_body[:, 1], out.c_body[:, 2]
        out.c_stability = np.stack([ca * x + sa * z, y, -sa * x + ca * z], axis=1)  # M_s2b^T c_body
        return out

    def _force_coefficients(self, state: AeroState, representation: str) -> AeroCoefficients:
        c, g, c_ind, g_ind = self._native(state, representation)
        induced = (c_ind, g_ind) if self._induced_terms else (None, None)
        out = self._rotate(c, g, state)
        out.c_induced, out.d_induced = induced
        return out

    def _rotate(self, c: Arr, g: Arr, state: AeroState) -> AeroCoefficients:
        alpha, beta = state.alpha, state.beta
        frame = self.force_frame
        if frame == "body":
            return AeroCoefficients(c, g[:, :, 0], g[:, :, 1], g[:, :, 2], g[:, :, 3], c)
        sign = np.array([-1.0, 1.0, -1.0])
        w = c * sign
        gw = g * sign[None, :, None]
        if frame == "axial_normal":
            return AeroCoefficients(w, gw[:, :, 0], gw[:, :, 1], gw[:, :, 2], gw[:, :, 3], c)
        if frame == "stability":
            beta = np.zeros_like(alpha)
        trig = (np.cos(alpha), np.sin(alpha), np.cos(beta), np.sin(beta))
        # rotate the coefficients and their four gradient columns at once: (N, 3, 5)
        stacked = np.concatenate([w[:, :, None], gw], axis=2)
        rot, dcb_da, dcb_db = _rotate_body_from_wind(trig, stacked, derivatives=True)
        assert dcb_da is not None and dcb_db is not None
        cb = rot[:, :, 0]
        d = [rot[:, :, 1 + k] for k in range(_NG)]
        d_alpha = d[0] + dcb_da[:, :, 0]
        d_beta = d[1] + (0.0 if frame == "stability" else dcb_db[:, :, 0])
        return AeroCoefficients(cb, d_alpha, d_beta, d[2], d[3], c)

    def force_body_newton(self, state: AeroState, qbar: Arr, representation: str = "surrogate") -> Arr:
        """Aerodynamic force in body axes, N (N, 3): qbar * S * c_body (Eq. 13)."""
        c = self.force_coefficients(state, representation).c_body
        return np.asarray(qbar, dtype=float)[:, None] * self.reference_area_m2 * c

    # ------------------------------------------------------------------ surrogates
    def train_surrogates(self, neurons: int = 8, target: float = 0.01, only_missing: bool = True) -> None:
        """Train (deterministically) a tanh surrogate for every table (see ``surrogate.train``)."""
        for tid, entry in self.tables.items():
            if only_missing and entry.net is not None:
                continue
            entry.net, entry.fit = train(entry.grid, key=f"{self.name}/{tid}", neurons=neurons, target=target)
            self._bank = None
            if entry.fit.grew:
                log.info("table %s needed %d neurons", tid, entry.fit.neurons)

    def surrogate_report(self) -> list[dict[str, Any]]:
        """Per-table surrogate errors (fractions of each table's range), worst first."""
        rows: list[dict[str, Any]] = []
        for tid, e in self.tables.items():
            if e.fit is None:
                continue
            rows.append(
                {
                    "table": tid,
                    "inputs": e.input_names,
                    "shape": list(e.grid.values.shape),
                    "neurons": e.fit.neurons,
                    "grew": e.fit.grew,
                    "rms_breakpoints": e.fit.rms_breakpoints,
                    "rms_midpoints": e.fit.rms_midpoints,
                    "max_breakpoints": e.fit.max_breakpoints,
                    "max_midpoints": e.fit.max_midpoints,
                    "source": e.source,
                }
            )
        rows.sort(key=lambda r: -max(float(r["rms_breakpoints"]), float(r["rms_midpoints"])))
        return rows

    def to_parts(self) -> dict[str, Any]:
        """Plain description (used by the NetCDF writer)."""
        return {
            "name": self.name,
            "reference_area_m2": self.reference_area_m2,
            "span_m": self.span_m,
            "chord_m": self.chord_m,
            "mass_kg": self.mass_kg,
            "force_frame": self.force_frame,
            "term_scale": self.term_scale,
            "terms": self.terms,
            "functions": {k: v.to_json() for k, v in self.functions.items()},
            "controls": self.control_properties,
            "moment_controls": list(self.moment_controls),
            "others": self.other_inputs,
            "source": self.source,
            "mass_note": self.mass_note,
        }


def _walk(name: str, functions: Mapping[str, Node]) -> list[Node]:
    from vairdata.aero.expr import FuncRef, walk

    return walk(FuncRef(name), functions)


_STATE_FIELDS = ("alpha", "beta", "mach", "tas", "altitude", "p", "q", "r")


def _as_arrays(s: AeroState) -> AeroState:
    """The state with every field a 1-D float array of one common length (scalars broadcast)."""
    fields = [getattr(s, f) for f in _STATE_FIELDS]
    extra = [*s.controls.values(), *(s.others or {}).values()]
    first = fields[0]
    if isinstance(first, np.ndarray) and first.ndim == 1:
        shape = first.shape
        if all(isinstance(f, np.ndarray) and f.shape == shape for f in [*fields, *extra]):
            return s  # the common case (the filter): nothing to do

    def arr(v: Any) -> Arr:
        return np.atleast_1d(np.asarray(v, dtype=float))

    n = max(arr(f).shape[0] for f in [*fields, *extra])
    try:
        arrs = [np.broadcast_to(arr(f), (n,)) for f in fields]
        controls = {k: np.broadcast_to(arr(v), (n,)) for k, v in s.controls.items()}
        others = None if s.others is None else {k: np.broadcast_to(arr(v), (n,)) for k, v in s.others.items()}
    except ValueError as exc:
        raise ValueError(f"AeroState fields must be scalars or arrays of one length: {exc}") from exc
    a = dict(zip(_STATE_FIELDS, arrs, strict=True))
    return AeroState(**a, controls=controls, others=others)


def _rotate_body_from_wind(
    trig: tuple[Arr, Arr, Arr, Arr], w: Arr, derivatives: bool = False
) -> tuple[Arr, Arr | None, Arr | None]:
    """``T_body_from_wind @ w`` for w (N, 3[, K]), and (optionally) its alpha and beta derivatives.

    T_body_from_wind is JSBSim's ``Tw2b``: [[ca cb, -ca sb, -sa], [sb, cb, 0], [sa cb, -sa sb, ca]]
    (the stability-to-body rotation of Eq. 11 after the sideslip rotation).
    """
    ca, sa, cb, sb = (t[:, None] for t in trig) if w.ndim == 3 else trig
    x, y, z = w[:, 0], w[:, 1], w[:, 2]
    h = cb * x - sb * y  # component along the stability x axis
    out = np.stack([ca * h - sa * z, sb * x + cb * y, sa * h + ca * z], axis=1)
    if not derivatives:
        return out, None, None
    d_a = np.stack([-sa * h - ca * z, np.zeros_like(x), ca * h - sa * z], axis=1)
    dh = -sb * x - cb * y
    d_b = np.stack([ca * dh, cb * x - sb * y, sa * dh], axis=1)
    return out, d_a, d_b


def vehicle_from_parts(parts: Mapping[str, Any], tables: dict[str, TableEntry]) -> Vehicle:
    """Build a :class:`Vehicle` from the importer's or the reader's plain pieces."""
    functions = {k: (v if isinstance(v, Node) else from_json(v)) for k, v in dict(parts["functions"]).items()}
    moment_controls = parts.get("moment_controls", ())
    if not isinstance(moment_controls, (list, tuple)) or not all(isinstance(c, str) for c in moment_controls):
        raise TypeError("moment_controls must be a list of control names")
    return Vehicle(
        name=str(parts["name"]),
        reference_area_m2=float(parts["reference_area_m2"]),
        span_m=float(parts["span_m"]),
        chord_m=float(parts["chord_m"]),
        mass_kg=float(parts["mass_kg"]),
        force_frame=str(parts["force_frame"]),
        term_scale=float(parts["term_scale"]),
        terms=[dict(t) for t in parts["terms"]],
        functions=functions,
        tables=tables,
        controls=dict(parts["controls"]),
        others={k: float(v) for k, v in dict(parts["others"]).items()},
        source=str(parts.get("source", "")),
        mass_note=str(parts.get("mass_note", "")),
        moment_controls=moment_controls,
    )


def dumps(obj: Any) -> str:
    """Compact JSON for NetCDF attributes."""
    return json.dumps(obj, separators=(",", ":"), sort_keys=False)


def load_vehicle_path(name_or_path: str | Path) -> Vehicle:
    """Load a vehicle: our ADB NetCDF, a JSBSim aircraft XML, or a bundled JSBSim name."""
    from vairdata.aero.validate import check_finite

    p = Path(name_or_path)
    if p.suffix.lower() in (".nc", ".nc4", ".netcdf"):
        from vairdata.aero.adb_file import read_adb

        return read_adb(p)  # checked by check_finite there
    from vairdata.aero.jsbsim_import import find_aircraft_xml, import_jsbsim

    parts = import_jsbsim(name_or_path)
    raw_tables = parts.pop("tables")
    assert isinstance(raw_tables, dict)
    tables = {
        tid: TableEntry(inputs=inp, grid=grid, source=src, input_names=names)
        for tid, (inp, grid, src, names) in raw_tables.items()
    }
    vehicle = vehicle_from_parts(parts, tables)
    check_finite(vehicle, find_aircraft_xml(name_or_path))
    return vehicle
