"""Control surfaces of a JSBSim aircraft: their property forms and position limits.

Shared by the importer (:mod:`vairdata.aero.jsbsim_import`, which writes a surface's
``-pos-norm`` and ``-pos-deg`` forms as functions of its control) and the simulator
(:mod:`vairdata.simulation.jsbsim_flight`, which writes every form of the position it
commands), so that both use one convention:

* a surface ``X`` is read as ``fcs/X-pos-rad``, ``fcs/X-pos-deg``, ``fcs/X-pos-norm`` or
  ``fcs/mag-X-pos-rad`` (:func:`surface_form`);
* its limits come from the aircraft's own flight control (:func:`surface_limits`), else
  :data:`DEFAULT_LIMITS` by the axis its name serves (:func:`position_limits`);
* the norm form is zero-centred, ``pos / max`` above 0 and ``pos / -min`` below
  (:func:`norm_of_position`): +-1 at the limits, as an ``aerosurface_scale`` with a
  symmetric domain and range ``-1 .. 1`` maps it.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

#: Words of a surface's name and the axes (pitch, roll, yaw) it may serve; the first
#: word found in the name decides (``ruddervator`` before ``rudder``).
AXIS_WORDS: tuple[tuple[str, tuple[bool, bool, bool]], ...] = (
    ("elevon", (True, True, False)),
    ("taileron", (True, True, False)),
    ("dht", (True, True, False)),  # differential horizontal tail
    ("ruddervator", (True, False, True)),
    ("stabilator", (True, False, False)),
    ("canard", (True, False, False)),
    ("elevator", (True, False, False)),
    ("flaperon", (False, True, False)),
    ("aileron", (False, True, False)),
    ("rudder", (False, False, True)),
)
#: Names that are never a surface position (trim, commands, tabs).
NOT_A_SURFACE = ("trim", "cmd", "tab")
#: Limits (rad) of a surface whose flight_control gives none: 20 deg for pitch and roll
#: surfaces, 30 deg for rudders (the X15's aileron and rudder limits).
DEFAULT_LIMITS: dict[str, tuple[float, float]] = {
    "pitch": (-0.35, 0.35),
    "roll": (-0.35, 0.35),
    "yaw": (-0.52, 0.52),
    "none": (-0.35, 0.35),
}
#: Components a surface limit is searched through, upstream of the one writing the position.
PASS_THROUGH = frozenset({"lag_filter", "actuator", "lead_lag_filter", "second_order_filter"})


def surface_form(prop: str) -> tuple[str, str, str] | None:
    """``(base, form, rad property)`` of an ``fcs/`` position property, else None.

    ``fcs/X-pos-rad`` -> ``(X, rad, fcs/X-pos-rad)``; ``-pos-deg`` and ``-pos-norm`` the same
    base; ``fcs/mag-X-pos-rad`` -> ``(X, mag, ...)``; a plain ``fcs/X-rad`` (``flaperon-mix-rad``)
    -> ``(X, rad, fcs/X-rad)`` and its ``fcs/mag-X-rad``.
    """
    if not prop.startswith("fcs/"):
        return None
    rest = prop[len("fcs/") :]
    mag = rest.startswith("mag-")
    if mag:
        rest = rest[len("mag-") :]
    for suffix, form in (("-pos-rad", "rad"), ("-pos-deg", "deg"), ("-pos-norm", "norm")):
        if rest.endswith(suffix):
            base = rest[: -len(suffix)]
            if mag and form != "rad":
                return None
            return base, "mag" if mag else form, f"fcs/{base}-pos-rad"
    if rest.endswith("-rad"):
        base = rest[: -len("-rad")]
        return base, "mag" if mag else "rad", f"fcs/{base}-rad"
    return None


def component_property(el: ET.Element) -> str | None:
    name = el.get("name")
    if not name:
        return None
    if "/" in name:
        return name.strip()
    # JSBSim's FGPropertyManager::mkPropertyName(name, lowercase=true).
    out = name.strip().lower().replace(" ", "-")
    return "fcs/" + "".join(c for c in out if c.isalnum() or c in "-_.")


def system_roots(root: ET.Element, folder: Path) -> list[tuple[ET.Element, ET.Element]]:
    """``(<system> element in the aircraft file, its content)`` for every system, inline or
    from its file (the aircraft's ``Systems/`` folder, then JSBSim's ``systems/``)."""
    import jsbsim

    shared = Path(jsbsim.get_default_root_dir()) / "systems"
    out = []
    for system in root.findall("system"):
        ref = system.get("file")
        if not ref:
            out.append((system, system))
            continue
        for cand in (
            folder / "Systems" / f"{ref}.xml",
            folder / "Systems" / ref,
            folder / f"{ref}.xml",
            shared / f"{ref}.xml",
        ):
            # Only files inside the aircraft's folder or JSBSim's shared systems are read.
            if not (_inside(cand, folder) or _inside(cand, shared)) or not cand.is_file():
                continue
            content = _safe_parse(cand)
            if content is not None:
                out.append((system, content))
            break
    return out


def written_components(section: ET.Element) -> dict[str, ET.Element]:
    """Property -> the component writing it (by ``<output>`` or by name) in a section."""
    out: dict[str, ET.Element] = {}
    for channel in section.iter("channel"):
        for comp in channel:
            targets = [o.text.strip() for o in comp.findall("output") if o.text]
            own = component_property(comp)
            for target in [*targets, *([own] if own else [])]:
                out.setdefault(target, comp)
    return out


def flight_control_components(root: ET.Element, folder: Path) -> dict[str, ET.Element]:
    """Property written -> component, over the flight_control, autopilot and systems."""
    out: dict[str, ET.Element] = {}
    sections = [*root.findall("flight_control"), *root.findall("autopilot")]
    sections += [content for _el, content in system_roots(root, folder)]
    for section in sections:
        for prop, comp in written_components(section).items():
            out.setdefault(prop, comp)
    return out


def _min_max(el: ET.Element | None) -> tuple[float, float] | None:
    if el is None:
        return None
    lo_el, hi_el = el.find("min"), el.find("max")
    try:
        lo = float((lo_el.text or "").strip()) if lo_el is not None else math.nan
        hi = float((hi_el.text or "").strip()) if hi_el is not None else math.nan
    except ValueError:
        return None
    if not (math.isfinite(lo) and math.isfinite(hi)) or not (-1.6 <= lo <= 0.0 < hi <= 1.6):
        return None
    return lo, hi


def surface_limits(components: dict[str, ET.Element], prop: str) -> tuple[float, float] | None:
    """Position limits (rad) of ``prop`` from the aircraft's flight_control, or None.

    The component writing ``prop`` (by ``<output>`` or by name): its ``<clipto>``, or its
    ``<range>`` if it is an ``aerosurface_scale``, or the ``<traverse>`` positions of a
    ``kinematic``; through a filter or actuator without limits, the component feeding it.
    X15: the ``clipto`` of ``Elevator Positioning`` behind the elevator's lag filter.
    """
    for _depth in range(5):
        comp = components.get(prop)
        if comp is None:
            return None
        found = _min_max(comp.find("clipto"))
        if found is None and comp.tag == "aerosurface_scale":
            found = _min_max(comp.find("range"))
        if found is None and comp.tag == "kinematic":
            settings = [s.find("position") for s in comp.iter("setting")]
            try:
                pos = [float((p.text or "").strip()) for p in settings if p is not None]
            except ValueError:
                pos = []
            if len(pos) >= 2 and -1.6 <= min(pos) <= 0.0 < max(pos) <= 1.6:
                found = (min(pos), max(pos))
        if found is not None:
            return found
        inputs = [i.text.strip().lstrip("-") for i in comp.findall("input") if i.text]
        if comp.tag not in PASS_THROUGH or not inputs:
            return None
        prop = inputs[0]
    return None


def axes_of(base: str) -> tuple[bool, bool, bool]:
    if any(word in base for word in NOT_A_SURFACE):
        return (False, False, False)
    for word, axes in AXIS_WORDS:
        if word in base:
            return axes
    return (False, False, False)


def position_limits(
    components: dict[str, ET.Element], base: str, rad_prop: str | None = None
) -> tuple[float, float, bool]:
    """``(min, max, found)``: limits (rad) of surface ``base`` as the simulator flies it.

    From the aircraft's flight control (:func:`surface_limits` of ``rad_prop``, default
    ``fcs/<base>-pos-rad``; ``found`` True), else :data:`DEFAULT_LIMITS` of the first
    axis the name serves (``found`` False).
    """
    rad = rad_prop if rad_prop is not None else f"fcs/{base}-pos-rad"
    limits = surface_limits(components, rad)
    if limits is not None:
        return limits[0], limits[1], True
    axes = axes_of(base)
    axis = ("pitch", "roll", "yaw")[axes.index(True)] if any(axes) else "none"
    lo, hi = DEFAULT_LIMITS[axis]
    return lo, hi, False


def norm_of_position(pos: float, lo: float, hi: float) -> float:
    """The zero-centred norm form of a position: ``pos / hi`` above 0, ``pos / -lo`` below."""
    return pos / hi if pos >= 0.0 else pos / -lo


def _inside(path: Path, folder: Path) -> bool:
    """Whether ``path`` (symbolic links resolved) lies inside ``folder``."""
    try:
        path.resolve().relative_to(folder.resolve())
    except (ValueError, OSError):
        return False
    return True


def _safe_parse(path: Path) -> ET.Element | None:
    """The root of an XML file, or None if it is unreadable, malformed or declares an entity
    (refused before ElementTree could expand it: :func:`vairdata.aero.xmlsource.check_no_entities`)."""
    from vairdata.aero.xmlsource import check_no_entities, read_limited
    from vairdata.errors import InputError

    try:
        data = read_limited(path)
        check_no_entities(data, path)
        return ET.fromstring(data)
    except (InputError, ET.ParseError):
        return None


def aircraft_components(path: Path) -> dict[str, ET.Element]:
    """:func:`flight_control_components` of the aircraft file ``path`` ({} if unreadable)."""
    root = _safe_parse(path)
    if root is None:
        return {}
    return flight_control_components(root, path.parent)
