"""Import the aerodynamics of a JSBSim aircraft XML into an ADB.

What is read
------------
* ``<metrics>``: wing area, span, chord (and the tail areas/arms, incidence, which
  some functions read as ``metrics/...`` properties). Units become SI.
* ``<mass_balance>``: empty weight plus every ``<pointmass>`` weight, plus the
  ``<contents>`` of every ``<propulsion>/<tank>`` (the loaded condition JSBSim
  starts from). Inertias are not needed by the air-data filter and are not read.
* ``<aerodynamics>`` (or the file its ``file=`` attribute names): named pre-functions,
  the force axes (wind DRAG/SIDE/LIFT, body X/Y/Z, AXIAL/SIDE/NORMAL, any
  ``frame=``), ``<property value=...>`` declarations (defaults). The moment axes are
  parsed and checked (an unsupported element is still an error) but not stored:
  the virtual air-data filter only needs the forces (paper Eq. 12-14).

Every force term must be proportional to ``aero/qbar-psf`` (checked symbolically) so
that the coefficient ``C = F / (qbar S)`` is independent of qbar (Eq. 13).

Properties become variables in SI units: ``aero/alpha-deg`` is ``alpha`` times
180/pi, a table over ``aero/alpha-deg`` gets its breakpoints converted to radians,
``position/h-sl-ft`` becomes ``altitude`` in metres, and so on (``PROPERTY_LEAVES``).
Control deflections (``fcs/...-rad``) become contract controls (``delta_*``, named by
:func:`vairdata.aero.names.control_name_from_property`); ``fcs/mag-X-rad`` is the
absolute value of control X. The other forms of a surface's position are functions of
the same control when the aerodynamics also read its ``-pos-rad`` (or ``mag-``) form, or
when it serves pitch, roll or yaw (:func:`vairdata.aero.jsbsim_surfaces.axes_of`) and the
aircraft's flight control writes its ``-pos-rad``:
``fcs/X-pos-deg`` is ``delta_X`` in degrees, and ``fcs/X-pos-norm`` the zero-centred
``max(delta_X, 0) / max + min(delta_X, 0) / -min`` with the limits the simulator flies
the surface with (:func:`vairdata.aero.jsbsim_surfaces.position_limits`: the aircraft's
own flight control, else 20 deg pitch/roll, 30 deg yaw). Any other property (gear,
flaps, speedbrake, ground effect ...) is an *other input* with a documented default
(``OTHER_DEFAULTS``, else 0).
"""

from __future__ import annotations

import functools
import math
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from vairdata.aero.expr import (
    MAX_DEPTH,
    OPERATORS,
    Const,
    FuncRef,
    GraphError,
    Leaf,
    Node,
    Op,
    TableRef,
    check_graph,
    qbar_degree,
)
from vairdata.aero.jsbsim_surfaces import aircraft_components, axes_of, position_limits, surface_form
from vairdata.aero.names import control_name_from_property
from vairdata.aero.tables import GridTable
from vairdata.aero.xmlsource import XNode, parse_xml
from vairdata.constants import DEG_TO_RAD, FT_TO_M, LB_TO_KG, SLUG_TO_KG
from vairdata.errors import InputError

_RAD2DEG = 1.0 / DEG_TO_RAD
_INV_FT = 1.0 / FT_TO_M

# JSBSim property -> (variable, scale) with property value = scale * variable (SI).
PROPERTY_LEAVES: dict[str, tuple[str, float]] = {
    "aero/alpha-rad": ("alpha", 1.0),
    "aero/alpha-deg": ("alpha", _RAD2DEG),
    "aero/beta-rad": ("beta", 1.0),
    "aero/beta-deg": ("beta", _RAD2DEG),
    "velocities/mach": ("mach", 1.0),
    "velocities/vt-fps": ("tas", _INV_FT),
    "velocities/u-aero-fps": ("u_aero", _INV_FT),
    "velocities/v-aero-fps": ("v_aero", _INV_FT),
    "velocities/w-aero-fps": ("w_aero", _INV_FT),
    "aero/bi2vel": ("bi2vel", 1.0),
    "aero/ci2vel": ("ci2vel", 1.0),
    # Body rates; the rotation of the wind field (p-aero vs p) is neglected.
    "velocities/p-rad_sec": ("p", 1.0),
    "velocities/q-rad_sec": ("q", 1.0),
    "velocities/r-rad_sec": ("r", 1.0),
    "velocities/p-aero-rad_sec": ("p", 1.0),
    "velocities/q-aero-rad_sec": ("q", 1.0),
    "velocities/r-aero-rad_sec": ("r", 1.0),
    "position/h-sl-ft": ("altitude", _INV_FT),
    "position/h-sl-meters": ("altitude", 1.0),
    "aero/qbar-psf": ("qbar", 1.0),
    "aero/cl-squared": ("clsq", 1.0),
}

OTHER_DEFAULTS: dict[str, float] = {
    "gear/gear-pos-norm": 0.0,  # gear retracted
    "aero/h_b-mac-ft": 10.0,  # height over span: far out of ground effect
    "aero/h_b-cg-ft": 10.0,
    "aero/alphadot-rad_sec": 0.0,
    "aero/betadot-rad_sec": 0.0,
    "aero/stall-hyst-norm": 0.0,  # not stalled
}
"""Defaults of the other inputs (everything else not listed defaults to 0)."""

_METRIC_ELEMENTS = {
    "wingarea": ("metrics/Sw-sqft", "area"),
    "wingspan": ("metrics/bw-ft", "length"),
    "chord": ("metrics/cbarw-ft", "length"),
    "htailarea": ("metrics/Sh-sqft", "area"),
    "htailarm": ("metrics/lh-ft", "length"),
    "vtailarea": ("metrics/Sv-sqft", "area"),
    "vtailarm": ("metrics/lv-ft", "length"),
    "wing_incidence": ("metrics/iw-deg", "angle"),
}
_LENGTH_TO_FT = {"FT": 1.0, "M": _INV_FT, "IN": 1.0 / 12.0, "CM": 0.01 * _INV_FT, "MM": 0.001 * _INV_FT}
_AREA_TO_FT2 = {"FT2": 1.0, "M2": _INV_FT**2, "IN2": 1.0 / 144.0}
_ANGLE_TO_DEG = {"DEG": 1.0, "RAD": _RAD2DEG}
_MASS_TO_KG = {"LBS": LB_TO_KG, "KG": 1.0, "SLUG": SLUG_TO_KG}

_FORCE_AXES = {"DRAG": 0, "SIDE": 1, "LIFT": 2, "X": 0, "Y": 1, "Z": 2, "AXIAL": 0, "NORMAL": 2}
_MOMENT_AXES = {"ROLL", "PITCH", "YAW"}
_IGNORED_AERO = {"description", "documentation", "alphalimits", "hysteresis_limits", "aero_ref_pt_shift_x"}
_FUNCTION_SKIP = {"description", "documentation"}
_UNSUPPORTED_OPS = {
    "random": "a random number is not an aerodynamic model",
    "urandom": "a random number is not an aerodynamic model",
    "rotation_alpha_local": "rotation operators are not supported",
    "rotation_beta_local": "rotation operators are not supported",
    "rotation_gamma_local": "rotation operators are not supported",
    "rotation_bf_to_wf": "rotation operators are not supported",
    "rotation_wf_to_bf": "rotation operators are not supported",
}


def _number(el: XNode, text: str | None = None) -> float:
    s = (el.text if text is None else text).strip()
    try:
        return float(s)
    except ValueError as exc:
        raise el.error(f"expected a number, got {s!r}") from exc


def _with_unit(el: XNode, table: dict[str, float], default: str) -> float:
    unit = el.attrib.get("unit", default).upper()
    if unit not in table:
        raise el.error(f"unit {unit!r} not supported (use one of {', '.join(sorted(table))})")
    return _number(el) * table[unit]


def find_aircraft_xml(name_or_path: str | Path) -> Path:
    """The aircraft XML file: an existing path, or a JSBSim bundled aircraft name."""
    p = Path(name_or_path)
    if p.suffix.lower() == ".xml" or p.exists():
        if not p.is_file():
            what = "not a regular file (pipes, devices, folders are not read)" if p.exists() else "not found"
            raise InputError(f"aircraft file {what}", p, None)
        return p
    import jsbsim  # local import: only needed for bundled aircraft

    root = Path(jsbsim.get_default_root_dir()) / "aircraft"
    cand = root / str(name_or_path) / f"{name_or_path}.xml"
    if cand.is_file():
        return cand
    known = sorted(d.name for d in root.iterdir() if (d / f"{d.name}.xml").is_file()) if root.is_dir() else []
    data = Path(__file__).parent.parent / "data"
    shipped = sorted(f.name.removesuffix("_adb.nc") for f in data.glob("*_adb.nc"))
    raise InputError(
        f"no such vehicle: neither a file nor a JSBSim aircraft in {root}; known: "
        f"{', '.join(shipped) or 'none'} (pre-trained ADB shipped), and the JSBSim aircraft "
        f"{', '.join(known) or 'none'}",
        str(name_or_path),
        "vehicle",
    )


class _Importer:
    def __init__(self, path: Path) -> None:
        self.path = path
        self.root = parse_xml(path)
        if self.root.tag != "fdm_config":
            raise self.root.error("not a JSBSim aircraft file (root element must be <fdm_config>)")
        self.metrics_ft: dict[str, float] = {}
        self.functions: dict[str, Node] = {}
        self.function_el: dict[str, XNode] = {}
        self.tables: dict[str, tuple[tuple[Node, ...], GridTable, str, list[str]]] = {}
        self.controls: dict[str, str] = {}
        self.others: dict[str, float] = {}
        self.declared: dict[str, float] = {}
        self.defined_names: set[str] = set()
        self.defined_anywhere = {
            el.attrib["name"] for el in self.root.iter("function") if el.attrib.get("name")
        }
        self.aero_props: set[str] = set()
        self.limits: dict[str, tuple[float, float]] = {}
        self._components: dict[str, ET.Element] | None = None

    # --- metrics & mass -----------------------------------------------------------------
    def read_metrics(self) -> None:
        m = self.root.find("metrics")
        if m is None:
            raise self.root.error("no <metrics> element")
        for tag, (prop, kind) in _METRIC_ELEMENTS.items():
            el = m.find(tag)
            if el is None:
                continue
            if kind == "area":
                self.metrics_ft[prop] = _with_unit(el, _AREA_TO_FT2, "FT2")
            elif kind == "length":
                self.metrics_ft[prop] = _with_unit(el, _LENGTH_TO_FT, "FT")
            else:
                self.metrics_ft[prop] = _with_unit(el, _ANGLE_TO_DEG, "DEG")
        for req in ("metrics/Sw-sqft", "metrics/bw-ft", "metrics/cbarw-ft"):
            if req not in self.metrics_ft:
                tag = next(t for t, (p, _) in _METRIC_ELEMENTS.items() if p == req)
                raise m.error(f"missing <{tag}>")
            value = self.metrics_ft[req]
            if not (math.isfinite(value) and value > 0):  # found by fuzzing: a zero wing area divided
                tag = next(t for t, (p, _) in _METRIC_ELEMENTS.items() if p == req)
                el = m.find(tag)
                raise (el if el is not None else m).error("must be positive")
        if "metrics/iw-deg" in self.metrics_ft:
            self.metrics_ft["metrics/iw-rad"] = self.metrics_ft["metrics/iw-deg"] * DEG_TO_RAD

    def read_mass(self) -> tuple[float, str]:
        mb = self.root.find("mass_balance")
        if mb is None:
            raise self.root.error("no <mass_balance> element")
        empty = mb.find("emptywt")
        if empty is None:
            raise mb.error("missing <emptywt>")
        mass = _with_unit(empty, _MASS_TO_KG, "LBS")
        note = [f"empty {mass:.1f} kg"]
        pm_total = 0.0
        for pm in mb.findall("pointmass"):
            w = pm.find("weight")
            if w is not None:
                pm_total += _with_unit(w, _MASS_TO_KG, "LBS")
        tanks = 0.0
        prop = self.root.find("propulsion")
        if prop is not None:
            for tank in prop.findall("tank"):
                c = tank.find("contents")
                if c is not None:
                    tanks += _with_unit(c, _MASS_TO_KG, "LBS")
        note += [f"point masses {pm_total:.1f} kg", f"tank contents {tanks:.1f} kg"]
        return mass + pm_total + tanks, " + ".join(note)

    # --- aerodynamics -------------------------------------------------------------------
    def aero_element(self) -> XNode:
        aero = self.root.find("aerodynamics")
        if aero is None:
            raise self.root.error("no <aerodynamics> element")
        ref = aero.attrib.get("file")
        if ref:
            folder = self.path.parent
            cand = [folder / ref, folder / f"{ref}.xml"]
            inside = [c for c in cand if _inside(c, folder)]
            if not inside:
                raise aero.error(f"aerodynamics file {ref!r}: outside the aircraft's folder {str(folder)!r}")
            f = next((c for c in inside if c.exists()), None)
            try:
                if f is None:
                    raise InputError("missing", f, None)
                sub = parse_xml(f)
            except InputError as exc:
                if exc.reason.startswith("line "):
                    raise  # a readable file with an error inside: its own message, its line
                # Missing or unreadable: one message (it does not tell which files exist).
                raise aero.error(f"aerodynamics file {ref!r} not found or not readable") from None
            if sub.tag != "aerodynamics":
                raise sub.error("expected <aerodynamics> as the root element")
            return sub
        return aero

    def leaf(self, prop: str, el: XNode) -> Node:
        prop = prop.strip()
        if not prop:
            raise el.error("empty property name")
        if prop.startswith("-"):
            return Op("product", (Const(-1.0), self.leaf(prop[1:], el)))
        if prop in self.defined_names:
            return FuncRef(prop)
        if prop in PROPERTY_LEAVES:
            name, scale = PROPERTY_LEAVES[prop]
            return Leaf(name, scale)
        if prop in self.metrics_ft:
            return Const(self.metrics_ft[prop])
        if prop == "aero/qbar-area":
            return Op("product", (Leaf("qbar"), Const(self.metrics_ft["metrics/Sw-sqft"])))
        if prop in ("aero/mag-beta-rad", "aero/mag-beta-deg"):
            scale = 1.0 if prop.endswith("rad") else _RAD2DEG
            return Op("abs", (Leaf("beta", scale),))
        if prop == "aero/alpha-wing-rad":
            return Op("sum", (Leaf("alpha"), Const(self.metrics_ft.get("metrics/iw-rad", 0.0))))
        if prop.startswith("metrics/") and prop not in self.declared:
            raise el.error(f"metric property {prop!r} is not defined in <metrics>")
        form = surface_form(prop) if prop.startswith("fcs/") else None
        if form is not None and form[1] in ("deg", "norm") and self._is_control_surface(form[0], form[2]):
            base, kind, rad = form
            name = control_name_from_property(rad)
            self.controls.setdefault(name, rad)
            if kind == "deg":
                return Leaf(f"ctrl:{name}", _RAD2DEG)
            return self._norm_node(name, base, rad)
        if prop.startswith("fcs/") and prop.endswith("-rad"):
            base = prop
            mag = prop.startswith("fcs/mag-")
            if mag:
                base = "fcs/" + prop[len("fcs/mag-") :]
            name = control_name_from_property(base)
            self.controls.setdefault(name, base)
            node: Node = Leaf(f"ctrl:{name}")
            return Op("abs", (node,)) if mag else node
        if prop.startswith(("aero/function/", "aero/coefficient/")) and prop not in self.declared:
            if prop not in self.defined_anywhere:
                raise el.error(f"reads {prop!r}, which no function defines (a missing table or function?)")
        default = self.declared.get(prop, OTHER_DEFAULTS.get(prop, 0.0))
        self.others.setdefault(prop, default)
        return Leaf(f"other:{prop}")

    def _is_control_surface(self, base: str, rad: str) -> bool:
        """Whether the deg/norm forms of surface ``base`` are functions of its control.

        Yes when the aerodynamics also read its rad position (or its magnitude), or when
        it is a pitch, roll or yaw surface whose rad position the aircraft's flight control
        writes; never for a rad position the aircraft does not have (the paraglider's
        ``fcs/aileron-pos-norm``, written from the command: an other input).
        """
        mag = "fcs/mag-" + rad[len("fcs/") :]
        if rad in self.aero_props or mag in self.aero_props:
            return True
        return any(axes_of(base)) and rad in self._fcs_components()

    def _fcs_components(self) -> dict[str, ET.Element]:
        if self._components is None:
            self._components = aircraft_components(self.path)
        return self._components

    def _norm_node(self, name: str, base: str, rad: str) -> Node:
        """``fcs/<base>-pos-norm`` as a function of control ``name`` (rad): zero-centred,
        ``pos / max`` above 0, ``pos / -min`` below (the simulator's convention, same limits)."""
        lo, hi, _found = position_limits(self._fcs_components(), base, rad)
        self.limits[name] = (lo, hi)
        ctrl = Leaf(f"ctrl:{name}")
        above = Op("product", (Const(1.0 / hi), Op("max", (ctrl, Const(0.0)))))
        if lo == 0.0:  # the surface cannot go below 0: the norm form is 0 there
            return above
        below = Op("product", (Const(-1.0 / lo), Op("min", (ctrl, Const(0.0)))))
        return Op("sum", (above, below))

    def parse_function(self, el: XNode) -> Node:
        kids = [c for c in el.children if c.tag not in _FUNCTION_SKIP]
        if len(kids) != 1:
            raise el.error(f"a function must hold exactly one operation, found {len(kids)}")
        return self.parse_node(kids[0], el.attrib.get("name", "function"))

    def parse_node(self, el: XNode, owner: str, depth: int = 1) -> Node:
        if depth > MAX_DEPTH:
            raise el.error(f"function {owner!r}: operations nested deeper than {MAX_DEPTH} levels")
        tag = el.tag
        if tag in ("property", "p"):
            return self.leaf(el.text, el)
        if tag in ("value", "v"):
            return Const(_number(el))
        if tag in ("table", "t"):
            return self.parse_table(el, owner)
        if tag == "pi":
            return Const(math.pi)
        if tag in _UNSUPPORTED_OPS:
            raise el.error(f"element not supported: {_UNSUPPORTED_OPS[tag]}")
        op = "nq" if tag == "ne" else tag
        if op not in OPERATORS:
            raise el.error("element not supported by the vairdata importer")
        args = tuple(self.parse_node(c, owner, depth + 1) for c in el.children if c.tag not in _FUNCTION_SKIP)
        lo, hi = OPERATORS[op]
        if len(args) < lo or (hi is not None and len(args) > hi):
            want = f"{lo}" if lo == hi else f"at least {lo}" if hi is None else f"{lo} to {hi}"
            raise el.error(f"expects {want} arguments, found {len(args)}")
        if op == "interpolate1d" and len(args) % 2 == 0:
            raise el.error("expects an index and pairs of breakpoint/value")
        return Op(op, args)

    def _table_id(self, owner: str) -> str:
        base = re.sub(r"[^A-Za-z0-9_]", "_", owner.split("/")[-1]) or "table"
        tid, k = base, 1
        while tid in self.tables:
            k += 1
            tid = f"{base}_{k}"
        return tid

    def _numbers(self, el: XNode) -> list[list[float]]:
        rows = []
        for line in el.text.splitlines():
            s = line.strip()
            if not s:
                continue
            try:
                rows.append([float(t) for t in s.split()])
            except ValueError as exc:
                raise el.error(f"non-numeric table data {s!r}") from exc
        return rows

    def _grid2d(self, el: XNode) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        rows = self._numbers(el)
        if len(rows) < 2:
            raise el.error("a 2-D table needs a header line of column breakpoints and at least one row")
        cols = np.array(rows[0])
        rkeys, vals = [], []
        for r in rows[1:]:
            if len(r) != cols.size + 1:
                raise el.error(f"row {r[0]:g} has {len(r) - 1} values, expected {cols.size}")
            rkeys.append(r[0])
            vals.append(r[1:])
        return np.array(rkeys), cols, np.array(vals)

    @staticmethod
    def _check_increasing(el: XNode, bp: np.ndarray, what: str) -> None:
        if bp.size > 1 and np.any(np.diff(bp) <= 0):
            raise el.error(f"{what} breakpoints are not strictly increasing")

    def parse_table(self, el: XNode, owner: str) -> Node:
        ivars = el.findall("independentVar")
        if not ivars:
            raise el.error("table without <independentVar> (internal tables are not supported)")
        by_axis: dict[str, XNode] = {}
        for iv in ivars:
            axis = iv.attrib.get("lookup", "row")
            if axis not in ("row", "column", "table"):
                raise iv.error(f"unknown lookup axis {axis!r}")
            if axis in by_axis:
                raise iv.error(f"two independent variables for the {axis} axis")
            by_axis[axis] = iv
        dim = len(ivars)
        order = ["row", "column", "table"][:dim]
        if set(by_axis) != set(order):
            raise el.error("independent variables must be row[, column[, table]]")
        datas = el.findall("tableData")
        if not datas:
            raise el.error("missing <tableData>")
        if dim == 1:
            rows = self._numbers(datas[0])
            if not rows or any(len(r) != 2 for r in rows):
                raise datas[0].error("a 1-D table needs lines of 'breakpoint value'")
            arr = np.array(rows)
            bps = [arr[:, 0]]
            values = arr[:, 1]
        elif dim == 2:
            rk, ck, v = self._grid2d(datas[0])
            bps, values = [rk, ck], v
        else:
            if len(datas) < 1 or any("breakPoint" not in d.attrib for d in datas):
                raise el.error("a 3-D table needs <tableData breakPoint=...> elements")
            subs = [self._grid2d(d) for d in datas]
            keys = np.array([_number(d, d.attrib["breakPoint"]) for d in datas])
            self._check_increasing(el, keys, "table")
            # Resample every sub-table on the union of row and column breakpoints: bilinear
            # interpolation of a clamped bilinear interpolant on a refined grid is exact.
            rk = np.unique(np.concatenate([s[0] for s in subs]))
            ck = np.unique(np.concatenate([s[1] for s in subs]))
            mesh = [m.ravel() for m in np.meshgrid(rk, ck, indexing="ij")]
            layers = []
            for (r, c, v), d in zip(subs, datas, strict=True):
                self._check_increasing(d, r, "row")
                self._check_increasing(d, c, "column")
                layers.append(GridTable([r, c], v).linear(mesh)[0].reshape(rk.size, ck.size))
            bps, values = [rk, ck, keys], np.stack(layers, axis=-1)
        for k, bp in enumerate(bps):
            self._check_increasing(el, bp, order[k])
        inputs: list[Node] = []
        names: list[str] = []
        for k, axis in enumerate(order):
            node = self.leaf(by_axis[axis].text, by_axis[axis])
            if isinstance(node, Leaf) and node.scale != 1.0:
                bps[k] = bps[k] / node.scale  # breakpoints to SI (deg -> rad, ft -> m ...)
                node = Leaf(node.name)
            inputs.append(node)
            names.append(node.name.split(":")[-1] if isinstance(node, Leaf) else f"in{k}")
        tid = self._table_id(owner)
        grid = GridTable([np.asarray(b, dtype=float) for b in bps], np.asarray(values, dtype=float))
        self.tables[tid] = (tuple(inputs), grid, _portable_where(el.where), names)
        return TableRef(tid)

    def run(self) -> dict[str, object]:
        self.read_metrics()
        mass, mass_note = self.read_mass()
        aero = self.aero_element()
        # Pass 1: names of every function defined in <aerodynamics> and declared properties.
        for el in aero.iter("function"):
            name = el.attrib.get("name")
            if name:
                self.defined_names.add(name)
        for el in aero.iter():
            if el.tag in ("property", "p", "independentVar") and el.text.strip():
                self.aero_props.add(el.text.strip().lstrip("-"))
        for el in aero.findall("property"):
            val = el.attrib.get("value")
            self.declared[el.text.strip()] = float(val) if val is not None else 0.0
        force_frame: str | None = None
        terms: list[dict[str, object]] = []
        for child in aero.children:
            if child.tag in _IGNORED_AERO or child.tag == "property":
                continue
            if child.tag == "function":
                name = child.attrib.get("name")
                if not name:
                    raise child.error("a function outside an axis needs a name")
                self.functions[name] = self.parse_function(child)
                self.function_el[name] = child
                continue
            if child.tag != "axis":
                raise child.error("element not supported in <aerodynamics>")
            axis = child.attrib.get("name", "").upper()
            frame = child.attrib.get("frame", "").upper()
            if axis in _MOMENT_AXES:
                for fn in child.findall("function"):
                    expr = self.parse_function(fn)  # checked; kept only if a force term reads it
                    name = fn.attrib.get("name")
                    if name:
                        self.functions.setdefault(name, expr)
                        self.function_el.setdefault(name, fn)
                continue
            if axis not in _FORCE_AXES:
                raise child.error(f"unknown axis name {axis!r}")
            if axis in ("DRAG", "LIFT") or (axis in ("X", "Y", "Z") and frame == "WIND"):
                this = "wind"
            elif axis in ("AXIAL", "NORMAL"):
                this = "axial_normal"
            elif axis in ("X", "Y", "Z"):
                if frame not in ("", "BODY", "STABILITY"):
                    raise child.error(f"unknown axis frame {frame!r}")
                this = "stability" if frame == "STABILITY" else "body"
            else:  # SIDE: belongs to the wind or axial/normal system
                this = force_frame or "wind"
            if force_frame is None or (axis == "SIDE" and force_frame in ("wind", "axial_normal")):
                force_frame = force_frame or this
            elif this != force_frame and axis != "SIDE":
                raise child.error(f"mixed aerodynamic axis systems ({force_frame} and {this})")
            for fn in child.findall("function"):
                name = fn.attrib.get("name") or f"{axis.lower()}_{len(terms)}"
                expr = self.parse_function(fn)
                self.functions[name] = expr
                self.function_el[name] = fn
                terms.append({"name": name, "axis": _FORCE_AXES[axis], "source": _portable_where(fn.where)})
            for other in child.children:
                if other.tag not in ("function", *_FUNCTION_SKIP):
                    raise other.error("element not supported in a force <axis>")
        if not terms:
            raise aero.error("no force axis with functions: missing aerodynamic tables")
        try:  # cycles (self or mutual reference) and deep nesting, before any recursive walk
            check_graph(self.functions, {tid: t[0] for tid, t in self.tables.items()})
        except GraphError as exc:
            where = self.function_el.get(exc.function, aero)
            raise where.error(str(exc)) from None
        for t in terms:
            fn_el = self.function_el[str(t["name"])]
            try:
                deg = qbar_degree(FuncRef(str(t["name"])), self.functions, frozenset({"qbar"}))
            except ValueError as exc:
                raise fn_el.error(f"function {t['name']!r}: {exc}") from exc
            if deg != 1:
                raise fn_el.error(
                    f"function {t['name']!r} is not proportional to aero/qbar-psf (power {deg}); "
                    "a force coefficient needs exactly one qbar factor"
                )
        uses_clsq = any(
            isinstance(n, Leaf) and n.name == "clsq"
            for t in terms
            for n in _walk_all(FuncRef(str(t["name"])), self.functions)
        )
        if uses_clsq and force_frame != "wind":
            raise aero.error("aero/cl-squared is only supported with wind (DRAG/SIDE/LIFT) axes")
        if uses_clsq:
            lift_terms = [t for t in terms if t["axis"] == 2]
            for t in lift_terms:
                if any(
                    isinstance(n, Leaf) and n.name == "clsq"
                    for n in _walk_all(FuncRef(str(t["name"])), self.functions)
                ):
                    raise self.function_el[str(t["name"])].error("a LIFT term cannot use aero/cl-squared")
        # Keep only what the force terms reach (moment axes were parsed for checking only).
        reach = [n for t in terms for n in _walk_all(FuncRef(str(t["name"])), self.functions)]
        done: set[str] = set()
        while True:
            todo = {n.table for n in reach if isinstance(n, TableRef)} - done
            if not todo:
                break
            for tid in todo:
                done.add(tid)
                for inp in self.tables[tid][0]:
                    reach.extend(_walk_all(inp, self.functions))
        used_funcs = {n.name for n in reach if isinstance(n, FuncRef)}
        used_tables = done
        used_leaves = {n.name for n in reach if isinstance(n, Leaf)}
        functions = {k: v for k, v in self.functions.items() if k in used_funcs}
        tables = {k: v for k, v in self.tables.items() if k in used_tables}
        controls = {k: v for k, v in self.controls.items() if f"ctrl:{k}" in used_leaves}
        # controls only the moment axes read: not needed by the filter (it uses no moments)
        moment_controls = sorted(k for k in self.controls if k not in controls)
        others = {k: v for k, v in self.others.items() if f"other:{k}" in used_leaves}
        ft2 = FT_TO_M**2
        return {
            "name": self.path.stem,
            "reference_area_m2": self.metrics_ft["metrics/Sw-sqft"] * ft2,
            "span_m": self.metrics_ft["metrics/bw-ft"] * FT_TO_M,
            "chord_m": self.metrics_ft["metrics/cbarw-ft"] * FT_TO_M,
            "mass_kg": mass,
            "mass_note": mass_note,
            "force_frame": force_frame or "wind",
            "term_scale": 1.0 / self.metrics_ft["metrics/Sw-sqft"],
            "terms": terms,
            "functions": functions,
            "tables": tables,
            "controls": dict(sorted(controls.items())),
            "moment_controls": moment_controls,
            "others": dict(sorted(others.items())),
            "source": _source_name(self.path),
        }


def _inside(path: Path, folder: Path) -> bool:
    """Whether ``path`` (symbolic links resolved) lies inside ``folder``."""
    try:
        path.resolve().relative_to(folder.resolve())
    except (ValueError, OSError):
        return False
    return True


def _walk_all(node: Node, functions: dict[str, Node]) -> list[Node]:
    from vairdata.aero.expr import walk

    return walk(node, functions)


@functools.lru_cache(maxsize=1)
def _jsbsim_root() -> Path | None:
    """JSBSim's bundled data root (resolved), or None without JSBSim."""
    try:
        import jsbsim
    except ImportError:  # pragma: no cover
        return None
    return Path(jsbsim.get_default_root_dir()).resolve()


def _portable_where(where: str) -> str:
    """``file:line`` with a file inside JSBSim's bundled root written ``jsbsim:<relative>``.

    Keeps an ADB built on one machine free of that machine's absolute paths.
    """
    root = _jsbsim_root()
    file, sep, line = where.rpartition(":")
    if root is None or not sep:
        return where
    try:
        rel = Path(file).resolve().relative_to(root)
    except ValueError:
        return where
    return f"jsbsim:{rel.as_posix()}:{line}"


def _source_name(path: Path) -> str:
    """``jsbsim:<name>`` for an aircraft bundled with JSBSim, else the absolute path."""
    root = _jsbsim_root()
    rp = path.resolve()
    if root is not None and rp.parent.parent == root / "aircraft" and rp.parent.name == rp.stem:
        return f"jsbsim:{rp.stem}"
    return str(rp)


def import_jsbsim(name_or_path: str | Path) -> dict[str, object]:
    """Parse a JSBSim aircraft into the plain pieces of an ADB (see :class:`Vehicle`)."""
    path = find_aircraft_xml(name_or_path)
    return _Importer(path).run()
