"""The scenario keys the shuttle-entry mission added: ``guidance.phases[i].alpha_vs_mach``,
``vehicle.pitch_moment_offset`` and the wider ``stop.min_mach``; their validation (one line
naming file and key, exit 2, nothing written), the Mach schedule in the guidance, and the
pitch moment in the truth aircraft's XML (a moment, never a force)."""

from __future__ import annotations

import itertools
import math
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import pytest

from vairdata.cli.main import main
from vairdata.errors import InputError
from vairdata.simulation.guidance import FlightState, Guidance, mach_schedule_value
from vairdata.simulation.jsbsim_flight import PITCH_OFFSET_FUNCTION, truth_aircraft_xml
from vairdata.simulation.scenario import load_scenario, scenario_from_dict

TABLE = [[2.0, 5.0], [4.0, 6.0], [9.0, 7.0]]
BASE: dict[str, Any] = {"guidance": {"phases": [{"name": "only", "alpha_vs_mach": TABLE}]}}


AVM = "guidance.phases[0].alpha_vs_mach"
PMO = "vehicle.pitch_moment_offset"


def _avm(value: Any) -> dict[str, Any]:
    return {"guidance": {"phases": [{"alpha_vs_mach": value}]}}


@pytest.mark.parametrize(
    ("data", "key", "message"),
    [
        (_avm([[2.0, 5.0], [1.0, 6.0]]), AVM, "increasing"),
        (_avm([[2.0, 40.0]]), AVM, "within"),
        (_avm([[2.0, 5.0, 1.0]]), AVM, "[Mach, value]"),
        (_avm(5.0), AVM, "list"),
        (_avm([[-1.0, 5.0]]), AVM, ">= 0"),
        (_avm([[2.0, True]]), AVM, "[Mach"),
        ({"vehicle": {"pitch_moment_offset": 2.0}}, PMO, "within"),
        ({"vehicle": {"pitch_moment_offset": []}}, PMO, "empty"),
        ({"vehicle": {"pitch_moment_offset": "trim"}}, PMO, "number or a list"),
        ({"vehicle": {"pitch_moment_offset": [[3.0, 0.1], [3.0, 0.2]]}}, PMO, "increasing"),
        ({"vehicle": {"pitch_moment_offset": [[3.0, math.nan]]}}, PMO, "within"),
        ({"stop": {"min_mach": 11.0}}, "stop.min_mach", "within"),
    ],
)
def test_bad_values_name_the_key(data: dict[str, Any], key: str, message: str) -> None:
    merged = {**BASE, **data}
    with pytest.raises(InputError) as info:
        scenario_from_dict(merged, "mission.toml")
    assert (info.value.path, info.value.field) == ("mission.toml", key)
    assert message in str(info.value.reason)


def test_good_values_resolve_as_floats() -> None:
    sc = scenario_from_dict(
        {**BASE, "vehicle": {"pitch_moment_offset": [[2, 0.1], [9, 0.13]]}, "stop": {"min_mach": 2.0}}
    )
    assert sc["vehicle.pitch_moment_offset"] == [[2.0, 0.1], [9.0, 0.13]]
    assert all(isinstance(x, float) for pair in sc["vehicle.pitch_moment_offset"] for x in pair)
    assert sc.phases[0]["alpha_vs_mach"] == TABLE
    assert sc["stop.min_mach"] == 2.0
    plain = scenario_from_dict({"guidance": {"phases": [{"alpha_deg": 3.0}]}})
    assert plain.phases[0]["alpha_vs_mach"] == [] and plain["vehicle.pitch_moment_offset"] == 0.0


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ("[[guidance.phases]]\nalpha_vs_mach = [[3.0, 5.0], [2.0, 6.0]]\n", AVM),
        ("[vehicle]\npitch_moment_offset = [[2.0, 5.0]]\n[[guidance.phases]]\nalpha_deg = 3.0\n", PMO),
        ('[stop]\nmin_mach = -1.0\n[[guidance.phases]]\nalpha_deg = 3.0\n', "stop.min_mach"),
    ],
)  # fmt: skip
def test_the_cli_refuses_them_in_one_line_exit_2(
    text: str, key: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "mission.toml"
    path.write_text('name = "x"\n' + text)
    out = tmp_path / "run"
    capsys.readouterr()
    with pytest.raises(SystemExit) as stop:
        main(["simulate", "--scenario", str(path), "--seed", "1", "--out", str(out)])
    err = capsys.readouterr().err
    assert stop.value.code == 2, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and str(path) in lines[0] and f"'{key}'" in lines[0], err
    assert "Traceback" not in err
    assert not out.exists()


def test_mach_schedule_interpolates_and_holds_its_ends() -> None:
    assert mach_schedule_value(TABLE, 3.0) == pytest.approx(5.5)
    assert mach_schedule_value(TABLE, 6.5) == pytest.approx(6.5)
    assert mach_schedule_value(TABLE, 1.0) == 5.0 and mach_schedule_value(TABLE, 12.0) == 7.0


def _state(mach: float) -> FlightState:
    return FlightState(t=0.0, alt=40e3, mach=mach, qbar=5000.0, alpha=0.1, beta=0.0, roll=0.0,
                       pitch=0.0, p=0.0, q=0.0, r=0.0)  # fmt: skip


def test_guidance_follows_the_flown_mach() -> None:
    cfg = scenario_from_dict({**BASE, "guidance": {**BASE["guidance"], "alpha_rate_limit_deg_s": 1000.0}})
    guidance = Guidance(cfg["guidance"], 0.01, elevator_per_alpha=0.0)
    guidance.step(_state(3.0))
    assert guidance.alpha_cmd == pytest.approx(math.radians(5.5))
    guidance.step(_state(9.5))
    assert guidance.alpha_cmd == pytest.approx(math.radians(7.0))
    # without the key the phase's alpha_deg holds at every Mach
    plain = scenario_from_dict(
        {"guidance": {"phases": [{"alpha_deg": 3.0}], "alpha_rate_limit_deg_s": 1000.0}}
    )
    other = Guidance(plain["guidance"], 0.01, elevator_per_alpha=0.0)
    other.step(_state(3.0))
    other.step(_state(9.5))
    assert other.alpha_cmd == pytest.approx(math.radians(3.0))


def _shuttle_xml() -> str:
    import jsbsim

    return (Path(jsbsim.get_default_root_dir()) / "aircraft" / "Shuttle" / "Shuttle.xml").read_text()


def test_pitch_moment_offset_is_a_pitch_function_only() -> None:
    source = _shuttle_xml()
    plain = truth_aircraft_xml(source, {}, 1.0)
    assert truth_aircraft_xml(source, {}, 1.0, pitch_moment_offset=0.0) == plain
    assert truth_aircraft_xml(source, {}, 1.0, pitch_moment_offset=[[2.0, 0.0], [9.0, 0.0]]) == plain
    table = truth_aircraft_xml(source, {}, 1.0, pitch_moment_offset=[[2.0, 0.098], [9.0, 0.136]])
    const = truth_aircraft_xml(source, {}, 1.0, pitch_moment_offset=0.1)
    for xml, kind in ((table, "table"), (const, "value")):
        aero = ET.fromstring(xml).find("aerodynamics")
        assert aero is not None
        added = [(axis.get("name"), f) for axis in aero.findall("axis") for f in axis.findall("function")
                 if f.get("name") == PITCH_OFFSET_FUNCTION]  # fmt: skip
        assert len(added) == 1 and added[0][0] == "PITCH"
        product = added[0][1].find("product")
        assert product is not None
        props = [p.text for p in product.findall("property")]
        assert props == ["aero/qbar-psf", "metrics/Sw-sqft", "metrics/cbarw-ft"]
        assert product.find(kind) is not None
        # the force axes are the source's, term for term
        src_aero = ET.fromstring(source).find("aerodynamics")
        assert src_aero is not None
        for name in ("DRAG", "SIDE", "LIFT"):
            got = [ET.tostring(f) for a in aero.findall("axis") if a.get("name") == name for f in a]
            want = [ET.tostring(f) for a in src_aero.findall("axis") if a.get("name") == name for f in a]
            assert got == want, name
    values = ET.fromstring(table).find(f".//function[@name='{PITCH_OFFSET_FUNCTION}']//tableData")
    assert values is not None and values.text is not None
    rows = [[float(x) for x in line.split()] for line in values.text.strip().splitlines()]
    assert rows == [[2.0, 0.098], [9.0, 0.136]]


def test_shuttle_entry_scenario_resolves_and_round_trips(tmp_path: Path) -> None:
    sc = load_scenario("shuttle-entry")
    assert sc["vehicle.name"] == "Shuttle" and sc["stop.min_mach"] == 2.0
    assert sc["launch.mach"] <= 9.0  # the Shuttle's drag and lift tables end at Mach 9
    assert all(ph["alpha_vs_mach"] for ph in sc.phases)
    banks = [ph["bank_deg"] for ph in sc.phases if ph["bank_deg"] != 0.0]
    assert sum(1 for a, b in itertools.pairwise(banks) if a * b < 0) >= 4  # bank reversals
    path = tmp_path / "resolved.toml"
    path.write_text(sc.to_toml())
    assert load_scenario(path).params == sc.params
    assert tomllib.loads(sc.to_toml())["vehicle"]["pitch_moment_offset"] == sc["vehicle.pitch_moment_offset"]
