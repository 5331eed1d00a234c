"""JSBSim XML import: geometry, mass, units, and clear errors for bad input."""

from __future__ import annotations

import re
from pathlib import Path

import jsbsim
import numpy as np
import pytest

from vairdata.aero import load_vehicle
from vairdata.errors import InputError

X15_XML = Path(jsbsim.get_default_root_dir()) / "aircraft" / "X15" / "X15.xml"

MINIMAL = """<?xml version="1.0"?>
<fdm_config name="mini">
  <metrics>
    <wingarea unit="M2"> 10 </wingarea>
    <wingspan unit="M"> 5 </wingspan>
    <chord unit="IN"> 80 </chord>
  </metrics>
  <mass_balance>
    <emptywt unit="KG"> 500 </emptywt>
    <pointmass name="pilot"><weight unit="LBS"> 200 </weight></pointmass>
  </mass_balance>
  <propulsion>
    <tank type="FUEL"><contents unit="LBS"> 100 </contents></tank>
  </propulsion>
  <aerodynamics>
    <axis name="LIFT">
      <function name="aero/coefficient/CL">
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          BODY
        </product>
      </function>
    </axis>
  </aerodynamics>
</fdm_config>
"""


def _write(tmp_path: Path, body: str, name: str = "mini.xml") -> Path:
    p = tmp_path / name
    p.write_text(MINIMAL.replace("BODY", body))
    return p


def test_x15_geometry_and_mass_in_si() -> None:
    v = load_vehicle("X15", use_bundled=False)
    ft = 0.3048
    assert v.reference_area_m2 == pytest.approx(200.0 * ft**2, rel=1e-12)
    assert v.span_m == pytest.approx(22.36 * ft, rel=1e-12)
    assert v.chord_m == pytest.approx(10.27 * ft, rel=1e-12)
    # empty weight 14560 lb (the active, uncommented element) + tank contents 0 + 6 + 0 lb
    assert v.mass_kg == pytest.approx((14560 + 6) * 0.45359237, rel=1e-12)
    assert v.control_names == ("delta_elevator", "delta_left_aileron", "delta_rudder")
    assert v.control_properties["delta_elevator"] == "fcs/elevator-pos-rad"
    assert v.force_frame == "wind"


def test_units_converted_at_import(tmp_path: Path) -> None:
    body = """<table>
            <independentVar>aero/alpha-deg</independentVar>
            <tableData> -10 -0.5
                         20  1.0 </tableData>
          </table>"""
    v = load_vehicle(_write(tmp_path, body))
    assert v.reference_area_m2 == pytest.approx(10.0)
    assert v.span_m == pytest.approx(5.0)
    assert v.chord_m == pytest.approx(80 * 0.0254)
    assert v.mass_kg == pytest.approx(500 + 300 * 0.45359237)
    (entry,) = v.tables.values()
    np.testing.assert_allclose(entry.grid.breakpoints[0], np.radians([-10.0, 20.0]))
    assert entry.input_names == ["alpha"]


@pytest.mark.parametrize(
    ("body", "pattern"),
    [
        ("<banana>1</banana>", r"line \d+: <banana>: element not supported"),
        ("<random/>", r"<random>: element not supported"),
        ("<quotient><value>1</value></quotient>", r"<quotient>: expects 2 arguments, found 1"),
        ("<value>abc</value>", r"<value>: expected a number"),
        ("<table><tableData>0 1</tableData></table>", r"<table>: table without <independentVar>"),
        (
            "<table><independentVar>velocities/mach</independentVar></table>",
            r"<table>: missing <tableData>",
        ),
        (
            "<table><independentVar>velocities/mach</independentVar><tableData>1 0\n0 1</tableData></table>",
            r"row breakpoints are not strictly increasing",
        ),
        ("<property>aero/qbar-psf</property>", r"not proportional to aero/qbar-psf \(power 2\)"),
        ("<sum><value>1</value><property>aero/qbar-psf</property></sum>", r"mixes terms"),
        ("<property>metrics/nonsense-ft</property>", r"not defined in <metrics>"),
    ],
)
def test_unsupported_or_malformed_elements_name_file_element_and_line(
    tmp_path: Path, body: str, pattern: str
) -> None:
    path = _write(tmp_path, body)
    with pytest.raises(InputError) as info:
        load_vehicle(path)
    msg = str(info.value)
    assert str(path) in msg
    assert re.search(pattern, msg), msg
    line = int(re.search(r"line (\d+)", msg).group(1))  # type: ignore[union-attr]
    assert 1 <= line <= len(path.read_text().splitlines())


def test_line_number_points_at_the_offending_element(tmp_path: Path) -> None:
    path = _write(tmp_path, "<value>1</value>\n          <banana/>")
    with pytest.raises(InputError, match="banana") as info:
        load_vehicle(path)
    line = int(re.search(r"line (\d+)", str(info.value)).group(1))  # type: ignore[union-attr]
    assert "<banana/>" in path.read_text().splitlines()[line - 1]


def test_malformed_xml(tmp_path: Path) -> None:
    p = tmp_path / "broken.xml"
    p.write_text("<fdm_config><metrics></fdm_config>")
    with pytest.raises(InputError, match=r"line 1: malformed XML"):
        load_vehicle(p)


def test_missing_aerodynamic_tables(tmp_path: Path) -> None:
    text = MINIMAL.replace(MINIMAL[MINIMAL.index("<aerodynamics>") : MINIMAL.index("</aerodynamics>")], "")
    p = tmp_path / "noaero.xml"
    p.write_text(text.replace("</aerodynamics>", ""))
    with pytest.raises(InputError, match="no <aerodynamics> element"):
        load_vehicle(p)
    p.write_text(MINIMAL.replace('<axis name="LIFT">', '<axis name="ROLL">').replace("BODY", "<v>1</v>"))
    with pytest.raises(InputError, match="no force axis with functions"):
        load_vehicle(p)


def test_unknown_vehicle_name() -> None:
    with pytest.raises(InputError, match="no such vehicle"):
        load_vehicle("NoSuchPlane")


def test_missing_metric(tmp_path: Path) -> None:
    p = tmp_path / "m.xml"
    p.write_text(MINIMAL.replace('<wingspan unit="M"> 5 </wingspan>', "").replace("BODY", "<v>1</v>"))
    with pytest.raises(InputError, match="missing <wingspan>"):
        load_vehicle(p)


def test_bad_unit(tmp_path: Path) -> None:
    p = tmp_path / "u.xml"
    p.write_text(MINIMAL.replace('unit="M2"', 'unit="ACRE"').replace("BODY", "<v>1</v>"))
    with pytest.raises(InputError, match="unit 'ACRE' not supported"):
        load_vehicle(p)


def test_other_inputs_get_documented_defaults(tmp_path: Path) -> None:
    body = "<property>gear/gear-pos-norm</property><property>fcs/flap-pos-deg</property>"
    v = load_vehicle(_write(tmp_path, body))
    assert v.other_inputs == {"fcs/flap-pos-deg": 0.0, "gear/gear-pos-norm": 0.0}
    assert v.control_names == ()


def test_reference_to_an_undefined_function_is_a_missing_table(tmp_path: Path) -> None:
    path = _write(tmp_path, "<property>aero/function/kCLge</property>")
    with pytest.raises(InputError, match=r"reads 'aero/function/kCLge', which no function defines"):
        load_vehicle(path)


def _axis_controls(xml: Path) -> dict[str, set[str]]:
    """The ``fcs/...`` properties each axis of a JSBSim file reads, by plain ElementTree
    (an independent reading: no function references followed, as the axes of these
    vehicles name their surfaces directly)."""
    import xml.etree.ElementTree as ET

    axes: dict[str, set[str]] = {}
    for axis in ET.parse(xml).getroot().iter("axis"):
        props = {(p.text or "").strip() for p in axis.iter("property")}
        axes[str(axis.get("name"))] = {p for p in props if p.startswith("fcs/")}
    return axes


def test_controls_only_the_moments_read_are_listed_apart() -> None:
    """The sgs126's aileron and rudder enter ROLL and YAW only (its XML): they are not
    among the force model's controls, but listed as moment controls (issue 25)."""
    xml = Path(jsbsim.get_default_root_dir()) / "aircraft" / "sgs126" / "sgs126.xml"
    axes = _axis_controls(xml)
    forces = set().union(*(axes[a] for a in ("DRAG", "SIDE", "LIFT")))
    moments = set().union(*(axes[a] for a in ("ROLL", "PITCH", "YAW")))
    assert "fcs/rudder-pos-rad" in moments - forces  # what the test relies on
    v = load_vehicle("sgs126")
    assert v.control_names == ("delta_elevator",)
    assert set(v.moment_controls) == {"delta_left_aileron", "delta_rudder"}
    assert not set(v.moment_controls) & set(v.control_names)
    assert load_vehicle("X15").moment_controls == ()  # its side force reads the aileron


def test_moment_controls_survive_an_adb_file(tmp_path: Path) -> None:
    from vairdata.aero.adb_file import read_adb, write_adb

    path = tmp_path / "sgs126.nc"
    write_adb(load_vehicle("sgs126"), path)
    assert read_adb(path).moment_controls == ("delta_left_aileron", "delta_rudder")


def test_a_log_without_a_moment_control_is_noted_not_refused(caplog: pytest.LogCaptureFixture) -> None:
    """The filter uses no moments: a log lacking a control only the moments read passes the
    check, with a note at -v (INFO); lacking the force model's control it is bad input."""
    import logging

    import xarray as xr

    from vairdata.io.flight_log import check_vehicle_columns

    v = load_vehicle("sgs126")
    n = 3
    ds = xr.Dataset({k: ("time", np.zeros(n)) for k in ("p", "q", "r", "delta_elevator")})
    with caplog.at_level(logging.INFO, logger="vairdata.io.flight_log"):
        check_vehicle_columns(ds, v, "f.nc")
    notes = [r.getMessage() for r in caplog.records]
    assert any("delta_rudder" in m and "moments" in m for m in notes), notes
    assert any("delta_left_aileron" in m for m in notes), notes
    with pytest.raises(InputError, match="delta_elevator"):
        check_vehicle_columns(ds.drop_vars("delta_elevator"), v, "f.nc")
