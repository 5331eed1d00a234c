"""The JSBSim side of a simulated mission: truth aircraft, initial conditions, the loop.

The truth aircraft is a copy of a bundled JSBSim model (the X15 or any other aircraft
whose aerodynamics :mod:`vairdata.aero.jsbsim_import` accepts) written to a temporary
directory, with

- its ``<flight_control>`` and ``<autopilot>`` removed (our guidance writes the
  surface positions, :mod:`vairdata.simulation.guidance`); the surfaces are the ``fcs/``
  properties its aerodynamics read (:func:`find_surfaces`), classified by name into
  pitch, roll and yaw controls, limited by the aircraft's own ``clipto``/``range``
  (:func:`vairdata.aero.jsbsim_surfaces.surface_limits`) and signed by probing JSBSim's aerodynamic moments
  (:func:`probe_controls`), which also give the trim slope ``Cm_alpha / -Cm_de``;
- every aerodynamic function of an axis multiplied by the scenario's scale factor for
  that axis (``vehicle.aero_scale``: lift, drag, side, roll, pitch, yaw), so that the
  estimator's aerodynamic model (the unmodified X15) is wrong the way real ones are;
- its empty weight multiplied by ``vehicle.mass_scale``.

Each step: the wind for the next step is evaluated at the position predicted one
step ahead and written to ``atmosphere/wind-{north,east,down}-fps``; JSBSim
integrates; the state after the step is recorded with the wind it was computed with,
so that ``TAS_body = C_body_from_ned (V_NED - W)`` reproduces JSBSim's
``aero/alpha-rad``, ``aero/beta-rad``, ``velocities/vtrue-fps`` to rounding.

Specific force is ``forces/fb{x,y,z}-total-lbs / inertia/mass-slugs`` (the total
non-gravitational force: JSBSim's ``accelerations/N*`` lag one step).

Every engine is cut (``propulsion/cutoff_cmd``, ``propulsion/engine[i]/set-running = 0``),
the gear is up, and every other ``fcs/``/``gear/`` input of the aerodynamics (flaps,
speedbrake, spoilers ...) is held at the value the importer assumes when a flight log
lacks it (its ``<property value=...>`` declaration, else ``OTHER_DEFAULTS``, else 0), so
that the truth and the estimator's model agree on them.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import shutil
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

# Surface forms and limits are shared with the importer (one convention for both).
from vairdata.aero.jsbsim_surfaces import axes_of as _axes_of
from vairdata.aero.jsbsim_surfaces import flight_control_components as _components
from vairdata.aero.jsbsim_surfaces import position_limits
from vairdata.aero.jsbsim_surfaces import surface_form as _surface_form
from vairdata.aero.jsbsim_surfaces import system_roots as _system_roots
from vairdata.aero.jsbsim_surfaces import written_components as _written
from vairdata.aero.names import control_name_from_property
from vairdata.atmosphere.standard import standard_atmosphere
from vairdata.constants import FT_TO_M, G0, GAMMA_AIR, LBF_TO_N, PSF_TO_PA, R_AIR, RANKINE_TO_K, SLUG_TO_KG
from vairdata.errors import InputError, VairdataError
from vairdata.frames import C_body_from_ned, tas_body_from_air_data
from vairdata.simulation.guidance import X15_ELEVATOR_PER_ALPHA, FlightState, Guidance, Surface
from vairdata.simulation.weather import TrueWeather

FloatArray = NDArray[np.float64]

#: Scenario ``aero_scale`` keys and the JSBSim axis names they scale.
AXIS_NAMES: dict[str, tuple[str, ...]] = {
    "lift": ("LIFT",),
    "drag": ("DRAG",),
    "side": ("SIDE",),
    "roll": ("ROLL",),
    "pitch": ("PITCH",),
    "yaw": ("YAW",),
}

#: Gas constant JSBSim uses for dry air (``Rstar / Mair`` in its FGAtmosphere), J/kg/K:
#: 287.052 against the contract's 287.05. The truth temperature is therefore taken as
#: ``a^2 / (gamma R_AIR)`` from JSBSim's speed of sound ``atmosphere/a-fps``, so that
#: Eq. 17 with the contract's constants gives JSBSim's Mach exactly; it differs from
#: JSBSim's ``atmosphere/T-R`` by 7e-6 relative (0.002 K).
JSBSIM_R_AIR = 1716.557 * FT_TO_M**2 / RANKINE_TO_K

#: Properties recorded every step: (name in the raw truth, JSBSim property, scale to SI).
RECORD: tuple[tuple[str, str, float], ...] = (
    ("t", "simulation/sim-time-sec", 1.0),
    ("lat", "position/lat-geod-deg", 1.0),
    ("lon", "position/long-gc-deg", 1.0),
    ("alt", "position/h-sl-ft", FT_TO_M),
    ("v_n", "velocities/v-north-fps", FT_TO_M),
    ("v_e", "velocities/v-east-fps", FT_TO_M),
    ("v_d", "velocities/v-down-fps", FT_TO_M),
    ("roll", "attitude/phi-rad", 1.0),
    ("pitch", "attitude/theta-rad", 1.0),
    ("yaw", "attitude/psi-rad", 1.0),
    ("p", "velocities/p-rad_sec", 1.0),
    ("q", "velocities/q-rad_sec", 1.0),
    ("r", "velocities/r-rad_sec", 1.0),
    ("fx_lbs", "forces/fbx-total-lbs", LBF_TO_N),
    ("fy_lbs", "forces/fby-total-lbs", LBF_TO_N),
    ("fz_lbs", "forces/fbz-total-lbs", LBF_TO_N),
    ("mass", "inertia/mass-slugs", SLUG_TO_KG),
    ("alpha_jsbsim", "aero/alpha-rad", 1.0),
    ("beta_jsbsim", "aero/beta-rad", 1.0),
    ("mach_jsbsim", "velocities/mach", 1.0),
    ("tas_jsbsim", "velocities/vtrue-fps", FT_TO_M),
    ("temperature_jsbsim", "atmosphere/T-R", RANKINE_TO_K),
    ("speed_of_sound", "atmosphere/a-fps", FT_TO_M),
    ("pressure", "atmosphere/P-psf", PSF_TO_PA),
    ("qbar", "aero/qbar-psf", PSF_TO_PA),
    ("u_body", "velocities/u-fps", FT_TO_M),
    ("v_body", "velocities/v-fps", FT_TO_M),
    ("w_body", "velocities/w-fps", FT_TO_M),
)


@dataclass
class RawFlight:
    """Time histories of one JSBSim flight (SI, rad; lat/lon in deg)."""

    data: dict[str, FloatArray]
    phases: list[tuple[float, str]] = field(default_factory=list)
    control_properties: dict[str, str] = field(default_factory=dict)
    """Contract name -> property of every surface position recorded (``data['delta_*']``)."""
    logged_controls: tuple[str, ...] = ()
    """The controls the vehicle's imported ADB reads: the flight log's ``delta_*``."""
    elevator_per_alpha: float = math.nan
    """The trim slope the guidance used."""
    surfaces: tuple[Surface, ...] = ()
    """The surfaces the guidance drove, with their mixing factors and limits."""


def truth_aircraft_xml(
    source_xml: str,
    aero_scale: dict[str, float],
    mass_scale: float,
    folder: Path | None = None,
    drop_systems: tuple[int, ...] = (),
    pitch_moment_offset: float | list[list[float]] = 0.0,
) -> str:
    """The truth aircraft's XML: FCS removed, aerodynamics and mass scaled.

    Also removed: the ``<system>`` elements of index ``drop_systems`` (a flight control
    written as systems) and the ``<output>`` and ``<input>`` directives (files, sockets). An
    ``<aerodynamics file=...>`` (looked up in ``folder``) is written inline first.

    ``pitch_moment_offset`` (``vehicle.pitch_moment_offset``): a pitching-moment
    coefficient, a constant or ``[[Mach, dCm], ...]`` (linear in ``velocities/mach``, end
    values held), added to the PITCH axis as ``qbar S cbar dCm``: a pure moment about the
    aerodynamic reference point, standing in for a trim device the model lacks (a body
    flap, the CG's placement). The forces, i.e. what the accelerometers measure and the
    estimator's ADB models, are unchanged. 0 leaves the XML as it was.
    """
    root = ET.fromstring(source_xml)
    systems = root.findall("system")
    for index in drop_systems:
        root.remove(systems[index])
    for tag in ("flight_control", "autopilot", "output", "input"):
        for element in root.findall(tag):
            root.remove(element)
    aero = root.find("aerodynamics")
    if aero is not None and aero.get("file") and folder is not None:
        inline = _aero_element(root, folder)
        if inline is not None:
            index = list(root).index(aero)
            root.remove(aero)
            root.insert(index, inline)
            aero = inline
    if aero is not None:
        for key, axes in AXIS_NAMES.items():
            scale = float(aero_scale.get(key, 1.0))
            if scale == 1.0:
                continue
            for axis in aero.findall("axis"):
                if axis.get("name", "").upper() not in axes:
                    continue
                for function in axis.findall("function"):
                    children = [c for c in function if c.tag != "description"]
                    product = ET.Element("product")
                    value = ET.SubElement(product, "value")
                    value.text = repr(scale)
                    for child in children:
                        function.remove(child)
                        product.append(child)
                    function.append(product)
    if aero is not None and _has_offset(pitch_moment_offset):
        _add_pitch_moment(aero, pitch_moment_offset)
    if mass_scale != 1.0:
        empty = root.find("mass_balance/emptywt")
        if empty is not None and empty.text:
            empty.text = repr(float(empty.text) * mass_scale)
    return ET.tostring(root, encoding="unicode")


#: Name of the function :func:`truth_aircraft_xml` adds for ``vehicle.pitch_moment_offset``.
PITCH_OFFSET_FUNCTION = "aero/coefficient/vairdata-pitch-moment-offset"


def _has_offset(offset: float | list[list[float]]) -> bool:
    if isinstance(offset, list):
        return any(v != 0.0 for _m, v in offset)
    return float(offset) != 0.0


def _add_pitch_moment(aero: ET.Element, offset: float | list[list[float]]) -> None:
    """Append ``qbar S cbar dCm(Mach)`` to the PITCH axis (created if absent)."""
    axis = next((a for a in aero.findall("axis") if a.get("name", "").upper() == "PITCH"), None)
    if axis is None:
        axis = ET.SubElement(aero, "axis", {"name": "PITCH"})
    function = ET.SubElement(axis, "function", {"name": PITCH_OFFSET_FUNCTION})
    ET.SubElement(function, "description").text = "vairdata: trim moment (vehicle.pitch_moment_offset)"
    product = ET.SubElement(function, "product")
    for prop in ("aero/qbar-psf", "metrics/Sw-sqft", "metrics/cbarw-ft"):
        ET.SubElement(product, "property").text = prop
    if isinstance(offset, list) and len(offset) > 1:
        table = ET.SubElement(product, "table")
        ET.SubElement(table, "independentVar").text = "velocities/mach"
        rows = "\n".join(f"{m!r} {v!r}" for m, v in offset)
        ET.SubElement(table, "tableData").text = f"\n{rows}\n"
    else:
        value = offset[0][1] if isinstance(offset, list) else float(offset)
        ET.SubElement(product, "value").text = repr(float(value))


#: Surfaces whose rad, deg and mag forms JSBSim's FGFCS keeps consistent by itself
#: (its ``SetDePos`` and siblings); their ``-pos-norm`` form is separate storage.
FGFCS_SURFACES = frozenset(
    {"elevator", "left-aileron", "right-aileron", "rudder", "flap", "speedbrake", "spoiler"}
)
#: Known trim slopes (Cm_alpha / -Cm_de), used by ``elevator_per_alpha = "auto"`` instead of
#: the probe: the X15's from its tables, kept so that its missions stay as they were.
KNOWN_TRIM_SLOPES: dict[str, float] = {"X15": X15_ELEVATOR_PER_ALPHA}


@dataclass(frozen=True)
class AircraftModel:
    """What the simulator needs of a bundled JSBSim aircraft (see :func:`aircraft_model`)."""

    name: str
    folder: Path
    source_xml: str
    surfaces: tuple[Surface, ...]
    """Every ``fcs/`` position the aerodynamics read, with candidate axes (unsigned:
    factor 1.0 for each axis its name allows) and limits."""
    fixed: tuple[tuple[str, float], ...]
    """Other ``fcs/``/``gear/`` inputs of the aerodynamics and the value they are held at."""
    adb_controls: tuple[tuple[str, str], ...]
    """Contract name -> property of the controls the imported ADB reads (the flight log's)."""
    limits_found: tuple[str, ...] = ()
    """Keys of the surfaces whose limits came from the aircraft's own flight_control."""
    fcs_systems: tuple[int, ...] = ()
    """Indices (among the ``<system>`` elements) of the systems that write a surface
    position: the aircraft's flight control written as a system, removed like it."""


def jsbsim_aircraft_folder(name: str) -> Path:
    """The folder of a bundled JSBSim aircraft (``<root>/aircraft/NAME/NAME.xml``)."""
    import jsbsim

    root = Path(jsbsim.get_default_root_dir()) / "aircraft"
    if not name or "/" in name or "\\" in name or name.startswith("."):
        raise ValueError(f"not a bundled JSBSim aircraft name: {name!r}")
    folder = root / name
    if not (folder / f"{name}.xml").is_file():
        raise ValueError(f"no bundled JSBSim aircraft {name!r} (the names are the folders of {root})")
    return folder


def _aero_element(root: ET.Element, folder: Path) -> ET.Element | None:
    """The ``<aerodynamics>`` element, read from its ``file=`` if it has one."""
    aero = root.find("aerodynamics")
    if aero is None or not aero.get("file"):
        return aero
    ref = str(aero.get("file"))
    for cand in (folder / ref, folder / f"{ref}.xml"):
        if cand.is_file():
            return ET.parse(cand).getroot()
    return None


def _aero_properties(aero: ET.Element) -> set[str]:
    """Every property the aerodynamics read (``<property>``, ``<p>``, ``<independentVar>``)."""
    props = set()
    for el in aero.iter():
        if el.tag in ("property", "p", "independentVar") and el.text and el.text.strip():
            props.add(el.text.strip().lstrip("-"))
    return props


@functools.lru_cache(maxsize=32)
def aircraft_model(name: str) -> AircraftModel:
    """Surfaces, held inputs and ADB controls of a bundled JSBSim aircraft.

    Raises
    ------
    ValueError
        Not a bundled aircraft, or its aerodynamics are not accepted by the importer
        (one line: the importer's message).
    """
    from vairdata.aero.jsbsim_import import OTHER_DEFAULTS, import_jsbsim

    folder = jsbsim_aircraft_folder(name)
    try:
        parts = import_jsbsim(name)
    except InputError as exc:
        first = str(exc.reason).splitlines()[0] if str(exc.reason) else "not importable"
        where = Path(str(exc.path)).name if exc.path else ""
        raise ValueError(
            f"the aerodynamics of JSBSim aircraft {name!r} are not accepted by the importer "
            f"({where}{': ' if where else ''}{first})"
        ) from None
    source = (folder / f"{name}.xml").read_text(encoding="utf-8", errors="replace")
    root = ET.fromstring(source)
    aero = _aero_element(root, folder)
    props = _aero_properties(aero) if aero is not None else set()
    declared = {}
    if aero is not None:
        for el in aero.findall("property"):
            if el.text and el.get("value") is not None:
                try:
                    declared[el.text.strip()] = float(str(el.get("value")))
                except ValueError:
                    pass
    components = _components(root, folder)
    bases: dict[str, dict[str, str]] = {}
    for prop in sorted(props):
        form = _surface_form(prop)
        if form is None:
            continue
        base, kind, rad = form
        bases.setdefault(base, {"rad": rad})
        if kind != "rad":
            bases[base][kind] = prop
    surfaces = []
    found = []
    for base, forms in sorted(bases.items()):
        axes = _axes_of(base)
        rad = forms["rad"]
        lo, hi, from_fcs = position_limits(components, base, rad)
        if from_fcs:
            found.append(base)
        limits = (lo, hi)
        written = []
        for kind in ("deg", "mag", "norm"):
            if kind in forms and (kind == "norm" or base not in FGFCS_SURFACES):
                written.append((kind, forms[kind]))
        surfaces.append(
            Surface(
                base,
                rad,
                limits[0],
                limits[1],
                pitch=1.0 if axes[0] else 0.0,
                roll=1.0 if axes[1] else 0.0,
                yaw=1.0 if axes[2] else 0.0,
                forms=tuple(written),
            )
        )
    written_props = {s.prop for s in surfaces} | {p for s in surfaces for _k, p in s.forms}
    systems = root.findall("system")
    fcs_systems = tuple(
        sorted(
            {
                systems.index(el)
                for el, content in _system_roots(root, folder)
                if written_props & set(_written(content))
            }
        )
    )
    fixed = []
    for prop in sorted(props):
        if not prop.startswith(("fcs/", "gear/")) or _surface_form(prop) is not None:
            continue
        fixed.append((prop, declared.get(prop, OTHER_DEFAULTS.get(prop, 0.0))))
    controls = parts["controls"]
    assert isinstance(controls, dict)
    return AircraftModel(
        name=name,
        folder=folder,
        source_xml=source,
        surfaces=tuple(surfaces),
        fixed=tuple(fixed),
        adb_controls=tuple(sorted((str(k), str(v)) for k, v in controls.items())),
        limits_found=tuple(found),
        fcs_systems=fcs_systems,
    )


@dataclass(frozen=True)
class ControlProbe:
    """What probing the truth aircraft's moments found (see :func:`probe_controls`)."""

    surfaces: tuple[Surface, ...]
    """The surfaces with signed mixing factors (0 where the surface gives no moment)."""
    elevator_per_alpha: float
    """``Cm_alpha / -Cm_de`` of the pitch command, rad/rad."""
    derivatives: dict[str, tuple[float, float, float]]
    """Surface key -> (dL, dM, dN) / d(position), lbf ft per rad; ``alpha`` -> per rad of alpha."""


#: A surface serves an axis when its moment derivative on that axis exceeds this fraction
#: of the largest among the surfaces allowed on the axis.
PROBE_THRESHOLD = 0.02
#: Largest trim slope accepted from the probe (|rad of pitch command per rad of alpha|).
MAX_TRIM_SLOPE = 3.0


def _set_surface(fdm: Any, surface: Surface, pos: float) -> None:
    fdm[surface.prop] = pos
    for kind, prop in surface.forms:
        fdm[prop] = surface.form_value(kind, pos)


def _hold_inputs(fdm: Any, model: AircraftModel) -> None:
    """Gear up, engines' throttles and every other aerodynamic input at its held value."""
    fdm["gear/gear-cmd-norm"] = 0.0
    fdm["gear/gear-pos-norm"] = 0.0
    for prop, value in model.fixed:
        fdm[prop] = value
    for surface in model.surfaces:
        _set_surface(fdm, surface, 0.0)


def _cut_engines(fdm: Any) -> None:
    """Every engine off: ``propulsion/cutoff_cmd`` and ``engine[i]/set-running = 0``.

    (``propulsion/set-running`` takes an engine index and starts it: not used.)
    """
    fdm["propulsion/cutoff_cmd"] = 1
    for i in range(fdm.get_propulsion().get_num_engines()):
        fdm[f"propulsion/engine[{i}]/set-running"] = 0


def _moments(fdm: Any) -> tuple[float, float, float]:
    return (
        float(fdm["moments/l-aero-lbsft"]),
        float(fdm["moments/m-aero-lbsft"]),
        float(fdm["moments/n-aero-lbsft"]),
    )


def _standard_temperature(alt: float) -> float:
    """US 1976 temperature (K) at geometric ``alt``: ``ambiance`` up to 80 km, above it (a
    reentry) JSBSim's own table, which holds 186.946 K above 84852 m geopotential."""
    if alt <= 80000.0:
        return float(standard_atmosphere(alt).temperature)
    from vairdata.simulation.weather import jsbsim_standard_temperature

    return jsbsim_standard_temperature(alt)


def probe_controls(fdm: Any, model: AircraftModel, scenario: Any) -> ControlProbe:
    """Sign the surfaces and find the trim slope from JSBSim's own aerodynamic moments.

    On a fresh truth aircraft (not the one that flies), at the release altitude, Mach and
    angle of attack in still air, wings level, engines cut: ``run_ic()`` with every
    surface at 0, then each surface at ``+-h`` (central differences, ``h`` half its
    smaller limit), then alpha at ``+-1 deg``; ``moments/{l,m,n}-aero-lbsft`` each time
    (aerodynamic moments about the CG). The command convention is the X15's: a positive
    pitch command pitches nose down (factor ``-sign(dM)``), a positive roll command rolls
    right (``+sign(dL)``), a positive yaw command yaws left (``-sign(dN)``). The trim
    slope is ``dM/dalpha / -(sum_i pitch_i dM/ddelta_i)``.
    """
    launch = scenario["launch"]
    alt = launch["alt_m"]
    alpha0 = math.radians(launch["alpha_deg"])
    a0 = math.sqrt(GAMMA_AIR * JSBSIM_R_AIR * _standard_temperature(alt))
    tas = launch["mach"] * a0

    def run(alpha: float) -> tuple[float, float, float]:
        u, v, w = tas_body_from_air_data(tas, alpha, 0.0)
        fdm["ic/lat-geod-deg"] = launch["lat_deg"]
        fdm["ic/long-gc-deg"] = launch["lon_deg"]
        fdm["ic/h-sl-ft"] = alt / FT_TO_M
        fdm["ic/phi-rad"] = 0.0
        fdm["ic/theta-rad"] = alpha0
        fdm["ic/psi-true-rad"] = math.radians(launch["heading_deg"])
        fdm["ic/u-fps"] = u / FT_TO_M
        fdm["ic/v-fps"] = v / FT_TO_M
        fdm["ic/w-fps"] = w / FT_TO_M
        if not fdm.run_ic():
            raise VairdataError("JSBSim failed to initialise the control probe")
        return _moments(fdm)

    _hold_inputs(fdm, model)
    run(alpha0)
    _cut_engines(fdm)
    derivatives: dict[str, tuple[float, float, float]] = {}
    for s in model.surfaces:
        if not (s.pitch or s.roll or s.yaw):
            continue
        h = 0.5 * (min(s.hi, -s.lo) if s.lo < 0.0 else s.hi)
        lo_pos = -h if s.lo < 0.0 else 0.0
        _set_surface(fdm, s, h)
        m_hi = run(alpha0)
        _set_surface(fdm, s, lo_pos)
        m_lo = run(alpha0)
        _set_surface(fdm, s, 0.0)
        derivatives[s.key] = _slope(m_hi, m_lo, h - lo_pos)
    step = math.radians(1.0)
    derivatives["alpha"] = _slope(run(alpha0 + step), run(alpha0 - step), 2.0 * step)
    # Axis index and the sign that makes a positive command act the X15's way.
    axes = (("roll", 0, 1.0), ("pitch", 1, -1.0), ("yaw", 2, -1.0))
    # Floor: a moment derivative below 1e-5 qbar S cbar per rad is no control.
    floor = 1e-5 * float(fdm["aero/qbar-psf"] * fdm["metrics/Sw-sqft"] * fdm["metrics/cbarw-ft"])
    factors: dict[str, dict[str, float]] = {s.key: {} for s in model.surfaces}
    for name, k, sign in axes:
        allowed = {s.key for s in model.surfaces if getattr(s, name) != 0.0 and s.key in derivatives}
        largest = max([floor, *(abs(derivatives[key][k]) for key in allowed)])
        for s in model.surfaces:
            d = derivatives[s.key][k] if s.key in allowed else 0.0
            big = abs(d) > PROBE_THRESHOLD * largest
            factors[s.key][name] = math.copysign(1.0, sign * d) if big else 0.0
    signed = [
        dataclasses.replace(s, pitch=f["pitch"], roll=f["roll"], yaw=f["yaw"])
        for s, f in ((s, factors[s.key]) for s in model.surfaces)
    ]
    cm_de = sum(s.pitch * derivatives[s.key][1] for s in signed if s.pitch != 0.0)
    slope = derivatives["alpha"][1] / -cm_de if cm_de != 0.0 else 0.0
    slope = min(max(slope, -MAX_TRIM_SLOPE), MAX_TRIM_SLOPE)
    return ControlProbe(surfaces=tuple(signed), elevator_per_alpha=slope, derivatives=derivatives)


def _slope(
    high: tuple[float, float, float], low: tuple[float, float, float], span: float
) -> tuple[float, float, float]:
    return ((high[0] - low[0]) / span, (high[1] - low[1]) / span, (high[2] - low[2]) / span)


def _ned_from_body(
    roll: float, pitch: float, yaw: float, x: float, y: float, z: float
) -> tuple[float, float, float]:
    """``C_ned_from_body @ (x, y, z)`` in scalar arithmetic (Eq. 10; per-step use)."""
    cf, sf = math.cos(roll), math.sin(roll)
    ct, st = math.cos(pitch), math.sin(pitch)
    cp, sp = math.cos(yaw), math.sin(yaw)
    return (
        ct * cp * x + (-sp * cf + cp * st * sf) * y + (sp * sf + cp * st * cf) * z,
        sp * ct * x + (cp * cf + sp * st * sf) * y + (-cp * sf + sp * st * cf) * z,
        -st * x + ct * sf * y + ct * cf * z,
    )


def _scenario_get(scenario: Any, key: str, default: Any) -> Any:
    """``scenario[key]``, or ``default`` for a scenario-like mapping without the key."""
    try:
        return scenario[key]
    except (KeyError, TypeError):
        return default


def _make_fdm(scenario: Any, rate_hz: float, model: AircraftModel) -> Any:
    import jsbsim

    os.environ.setdefault("JSBSIM_DEBUG", "0")  # the banner is printed in the constructor
    root = Path(jsbsim.get_default_root_dir())
    name = model.name
    xml = truth_aircraft_xml(
        model.source_xml,
        scenario["vehicle.aero_scale"],
        scenario["vehicle.mass_scale"],
        model.folder,
        model.fcs_systems,
        _scenario_get(scenario, "vehicle.pitch_moment_offset", 0.0),
    )
    tmp = Path(tempfile.mkdtemp(prefix="vairdata-aircraft-"))
    try:
        (tmp / name).mkdir()
        (tmp / name / f"{name}.xml").write_text(xml, encoding="utf-8")
        for entry in model.folder.iterdir():  # the aircraft's systems, engines ... as they are
            if entry.name != f"{name}.xml":
                os.symlink(entry, tmp / name / entry.name)
        fdm = jsbsim.FGFDMExec(None)
        fdm.set_debug_level(0)
        fdm.set_aircraft_path(str(tmp))
        fdm.set_engine_path(str(root / "engine"))
        fdm.set_systems_path(str(root / "systems"))
        if not fdm.load_model(name):
            raise RuntimeError(f"JSBSim could not load the truth aircraft {name}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    fdm.set_dt(1.0 / rate_hz)
    return fdm


def flight_controls(scenario: Any) -> tuple[AircraftModel, ControlProbe, float]:
    """The aircraft, its probed surfaces, and the trim slope the guidance uses.

    The slope is the scenario's ``guidance.elevator_per_alpha`` if a number; for
    ``"auto"`` the aircraft's known one (``KNOWN_TRIM_SLOPES``: the X15's -0.75) or the
    probed one. Raises :class:`~vairdata.errors.InputError` (``vehicle.name``) for an
    aircraft the importer refuses or without a pitch control, or without a roll control
    when a phase banks.
    """
    name = scenario["vehicle.name"]
    source = getattr(scenario, "source", None)
    try:
        model = aircraft_model(name)
    except ValueError as exc:
        raise InputError(str(exc), source, "vehicle.name") from None
    probe = probe_controls(_make_fdm(scenario, scenario["simulation.rate_hz"], model), model, scenario)
    if not any(s.pitch for s in probe.surfaces):
        raise InputError(
            f"JSBSim aircraft {name!r}: no pitch control (elevator, stabilator ...) among the fcs/ "
            "positions its aerodynamics read",
            source,
            "vehicle.name",
        )
    banks = any(
        (isinstance(ph["bank_deg"], int | float) and ph["bank_deg"] != 0.0)
        or (isinstance(ph["bank_deg"], list) and any(v != 0.0 for _t, v in ph["bank_deg"]))
        for ph in scenario["guidance.phases"]
    )
    if banks and not any(s.roll for s in probe.surfaces):
        raise InputError(
            f"JSBSim aircraft {name!r}: no roll control (aileron, flaperon ...) among the fcs/ "
            "positions its aerodynamics read, and a phase banks",
            source,
            "vehicle.name",
        )
    slope_cfg = scenario["guidance.elevator_per_alpha"]
    if isinstance(slope_cfg, str):
        slope = KNOWN_TRIM_SLOPES.get(name, probe.elevator_per_alpha)
    else:
        slope = float(slope_cfg)
    return model, probe, slope


def fly(scenario: Any, weather: TrueWeather, launch_time: datetime) -> RawFlight:
    """Fly the scenario in JSBSim through the true weather; return the raw truth."""
    rate = scenario["simulation.rate_hz"]
    dt = 1.0 / rate
    model, probe, slope = flight_controls(scenario)
    fdm = _make_fdm(scenario, rate, model)
    pm = fdm.get_property_manager()
    launch = scenario["launch"]

    fdm["atmosphere/delta-T"] = weather.delta_t_k / RANKINE_TO_K
    fdm["atmosphere/P-sl-psf"] = weather.sea_level_pressure_pa / PSF_TO_PA
    fdm["atmosphere/turb-type"] = 0

    lat, lon, alt = launch["lat_deg"], launch["lon_deg"], launch["alt_m"]
    w_e, w_n = weather.sampler.wind(0.0, lat, lon, alt)
    d_e, d_n = weather.wind_error(alt)
    wind = np.array([w_n + d_n, w_e + d_e, 0.0])
    fdm["atmosphere/wind-north-fps"] = wind[0] / FT_TO_M
    fdm["atmosphere/wind-east-fps"] = wind[1] / FT_TO_M
    fdm["atmosphere/wind-down-fps"] = wind[2] / FT_TO_M
    # Initial condition. JSBSim's ic/mach and ic/alpha-deg interact with a non-zero wind
    # in ways that move the attitude; instead the ground-relative body velocity is
    # given (ic/u-fps, v-fps, w-fps, which keep the attitude), and the wind last
    # (run_ic() replaces the atmosphere's wind by the IC's; ic/vw-north-fps and
    # ic/vw-east-fps are read-only: magnitude and the direction it blows towards).
    roll0, pitch0, yaw0 = (math.radians(launch[k]) for k in ("roll_deg", "pitch_deg", "heading_deg"))
    t_std = _standard_temperature(alt)
    a0 = math.sqrt(GAMMA_AIR * JSBSIM_R_AIR * (t_std + weather.delta_t_k))
    tas_body0 = tas_body_from_air_data(
        launch["mach"] * a0, math.radians(launch["alpha_deg"]), math.radians(launch["beta_deg"])
    )
    v_body0 = tas_body0 + C_body_from_ned(roll0, pitch0, yaw0) @ wind
    fdm["ic/lat-geod-deg"] = lat
    fdm["ic/long-gc-deg"] = lon
    fdm["ic/h-sl-ft"] = alt / FT_TO_M
    fdm["ic/phi-rad"] = roll0
    fdm["ic/theta-rad"] = pitch0
    fdm["ic/psi-true-rad"] = yaw0
    fdm["ic/u-fps"] = v_body0[0] / FT_TO_M
    fdm["ic/v-fps"] = v_body0[1] / FT_TO_M
    fdm["ic/w-fps"] = v_body0[2] / FT_TO_M
    fdm["ic/vw-mag-fps"] = math.hypot(wind[0], wind[1]) / FT_TO_M
    fdm["ic/vw-dir-deg"] = math.degrees(math.atan2(wind[1], wind[0]))
    _hold_inputs(fdm, model)
    if not fdm.run_ic():
        raise RuntimeError("JSBSim failed to initialise the flight")
    _cut_engines(fdm)

    driven = [s for s in probe.surfaces if s.pitch or s.roll or s.yaw]
    recorded = {control_name_from_property(s.prop): s.prop for s in model.surfaces}
    recorded.update(dict(model.adb_controls))
    record = [*RECORD, *((name, prop, 1.0) for name, prop in sorted(recorded.items()))]
    nodes = [(key, pm.get_node(prop, False), scale) for key, prop, scale in record]
    surface_nodes = {
        s.key: (s, pm.get_node(s.prop, False), [(kind, pm.get_node(p, False)) for kind, p in s.forms])
        for s in driven
    }
    wind_nodes = [pm.get_node(f"atmosphere/wind-{d}-fps", False) for d in ("north", "east", "down")]
    # A forecast file's truth: JSBSim's temperature and pressure are set each step (one step
    # ahead, like the wind) so that at the vehicle they are the file's (TrueWeather.atmosphere_at)
    follows_file = weather.follows_file
    delta_t_node = pm.get_node("atmosphere/delta-T", False)
    p_sl_node = pm.get_node("atmosphere/P-sl-psf", False)

    guidance = Guidance(scenario["guidance"], dt, controls=tuple(driven), elevator_per_alpha=slope)
    max_steps = round(scenario["stop.max_time_s"] * rate)
    min_alt = scenario["stop.min_alt_m"]
    min_mach = scenario["stop.min_mach"]
    out_lists: dict[str, list[float]] = {key: [] for key, _node, _scale in nodes}
    winds = np.empty((max_steps + 1, 3))
    fc_wind = np.empty((max_steps + 1, 2))
    err_wind = np.empty((max_steps + 1, 2))
    turb_ned = np.empty((max_steps + 1, 3))
    distance = np.empty(max_steps + 1)
    air_distance = 0.0

    fc_wind[0] = (w_n, w_e)
    err_wind[0] = (d_n, d_e)
    turb_ned[0] = 0.0
    winds[0] = wind
    n = 0
    deg_per_m_lat = 180.0 / (math.pi * 6371000.0)
    for k in range(max_steps + 1):
        values = {key: node.get_double_value() * scale for key, node, scale in nodes}
        for key, value in values.items():
            out_lists[key].append(value)
        distance[k] = air_distance
        n = k + 1
        if not (math.isfinite(values["alt"]) and math.isfinite(values["tas_jsbsim"])):
            raise VairdataError(
                f"the JSBSim flight diverged at t = {values['t']:.2f} s (check the guidance phases)"
            )
        if (
            k == max_steps
            or values["alt"] <= min_alt
            or (guidance.in_last_phase and values["mach_jsbsim"] <= min_mach)
        ):
            break
        # Guidance and control for the next step.
        state = FlightState(
            t=values["t"],
            alt=values["alt"],
            mach=values["mach_jsbsim"],
            qbar=values["qbar"],
            alpha=values["alpha_jsbsim"],
            beta=values["beta_jsbsim"],
            roll=values["roll"],
            pitch=values["pitch"],
            p=values["p"],
            q=values["q"],
            r=values["r"],
            gamma=math.atan2(-values["v_d"], math.hypot(values["v_n"], values["v_e"])),
            load_factor=-values["fz_lbs"] / values["mass"] / G0,
        )
        surfaces = guidance.step(state)
        for key, (surface, node, forms) in surface_nodes.items():
            pos = surfaces[key]
            node.set_double_value(pos)
            for kind, form_node in forms:
                form_node.set_double_value(surface.form_value(kind, pos))
        # Wind for the next step, at the position predicted one step ahead.
        tas = values["tas_jsbsim"]
        air_distance += tas * dt
        alt_next = values["alt"] - values["v_d"] * dt
        lat_next = values["lat"] + values["v_n"] * dt * deg_per_m_lat
        lon_next = values["lon"] + values["v_e"] * dt * deg_per_m_lat / max(
            math.cos(math.radians(values["lat"])), 1e-6
        )
        hours = (values["t"] + dt) / 3600.0
        w_e, w_n = weather.sampler.wind(hours, lat_next, lon_next, alt_next)
        d_e, d_n = weather.wind_error(alt_next)
        sigma = weather.turbulence_sigma_at(alt_next)
        du, dv, dw = (sigma * x for x in weather.turbulence_at(air_distance))
        # Delta is added to the body TAS (Eq. 16): the air moves by -C_ned_from_body Delta.
        w_turb = _ned_from_body(values["roll"], values["pitch"], values["yaw"], -du, -dv, -dw)
        wind_next = (w_n + d_n + w_turb[0], w_e + d_e + w_turb[1], w_turb[2])
        for node, value in zip(wind_nodes, wind_next, strict=True):
            node.set_double_value(value / FT_TO_M)
        if follows_file:
            delta_t, p_sl = weather.atmosphere_at(hours, lat_next, lon_next, alt_next)
            delta_t_node.set_double_value(delta_t / RANKINE_TO_K)
            p_sl_node.set_double_value(p_sl / PSF_TO_PA)
        fc_wind[k + 1] = (w_n, w_e)
        err_wind[k + 1] = (d_n, d_e)
        turb_ned[k + 1] = w_turb
        winds[k + 1] = wind_next
        fdm.run()

    data = {key: np.array(values_list) for key, values_list in out_lists.items()}
    data["wind_n"], data["wind_e"], data["wind_d"] = (
        winds[:n, 0].copy(),
        winds[:n, 1].copy(),
        winds[:n, 2].copy(),
    )
    data["wind_forecast_n"], data["wind_forecast_e"] = fc_wind[:n, 0].copy(), fc_wind[:n, 1].copy()
    data["wind_error_n"], data["wind_error_e"] = err_wind[:n, 0].copy(), err_wind[:n, 1].copy()
    data["turbulence_ned"] = turb_ned[:n].copy()
    data["air_distance"] = distance[:n].copy()
    # The temperature whose sqrt(gamma R_AIR T) is JSBSim's speed of sound (see JSBSIM_R_AIR).
    data["temperature"] = data["speed_of_sound"] ** 2 / (GAMMA_AIR * R_AIR)
    data["f_x"] = data.pop("fx_lbs") / data["mass"]
    data["f_y"] = data.pop("fy_lbs") / data["mass"]
    data["f_z"] = data.pop("fz_lbs") / data["mass"]
    return RawFlight(
        data=data,
        phases=list(guidance.phase_log),
        control_properties=dict(sorted(recorded.items())),
        logged_controls=tuple(name for name, _prop in model.adb_controls),
        elevator_per_alpha=slope,
        surfaces=tuple(driven),
    )
