"""Guidance schedules and phases; the truth aircraft (FCS removed, aerodynamics scaled)."""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from vairdata.constants import FT_TO_M
from vairdata.simulation.guidance import X15_SURFACES, FlightState, Guidance, Surface, schedule_value
from vairdata.simulation.jsbsim_flight import truth_aircraft_xml
from vairdata.simulation.scenario import load_scenario


def test_schedule_value() -> None:
    assert schedule_value(3.0, 100.0) == 3.0
    table = [[0.0, 1.0], [4.0, 9.0], [8.0, 1.0]]
    assert schedule_value(table, 2.0) == pytest.approx(5.0)
    assert schedule_value(table, 20.0) == pytest.approx(1.0)


def _state(t: float, mach: float, alt: float = 15000.0) -> FlightState:
    return FlightState(
        t=t, alt=alt, mach=mach, qbar=8000.0, alpha=0.0, beta=0.0, roll=0.0, pitch=0.0, p=0.0, q=0.0, r=0.0
    )


def test_phases_advance_on_their_conditions() -> None:
    cfg = load_scenario("dtft1")["guidance"]
    g = Guidance(cfg, 0.01)
    g.step(_state(0.0, 0.5))
    assert g.phase_index == 0
    g.step(_state(10.0, 0.95))
    assert g.phase_index == 1 and g.phase_log[-1] == (10.0, cfg["phases"][1]["name"])


def test_alpha_error_moves_the_elevator_nose_down() -> None:
    cfg = load_scenario("dtft1")["guidance"]
    g1, g2 = Guidance(cfg, 0.01), Guidance(cfg, 0.01)
    low = FlightState(t=0, alt=15000, mach=0.8, qbar=9000, alpha=0.0, beta=0, roll=0, pitch=0, p=0, q=0, r=0)
    high = FlightState(t=0, alt=15000, mach=0.8, qbar=9000, alpha=0.1, beta=0, roll=0, pitch=0, p=0, q=0, r=0)
    for _ in range(50):
        de_low = g1.step(low)["elevator"]
        de_high = g2.step(high)["elevator"]
    # X15: positive elevator (trailing edge down) pitches nose down (Cm_de < 0).
    assert de_high > de_low


def test_surfaces_mix_the_commands_with_their_signs() -> None:
    cfg = load_scenario("dtft1")["guidance"]
    elevon_l = Surface("elevon-left", "fcs/elevon-left-pos-rad", -0.4, 0.4, pitch=1.0, roll=1.0)
    elevon_r = Surface("elevon-right", "fcs/elevon-right-pos-rad", -0.4, 0.4, pitch=1.0, roll=-1.0)
    rudder = Surface("rudder", "fcs/rudder-pos-rad", -0.5, 0.5, yaw=-1.0)
    assert elevon_l.command(0.1, 0.02, 0.3) == pytest.approx(0.12)
    assert elevon_r.command(0.1, 0.02, 0.3) == pytest.approx(0.08)
    assert rudder.command(0.1, 0.02, 0.3) == pytest.approx(-0.3)
    g = Guidance(cfg, 0.01, controls=(elevon_l, elevon_r, rudder), elevator_per_alpha=-0.5)
    banked = FlightState(
        t=0, alt=9000, mach=0.8, qbar=20000, alpha=0.05, beta=0, roll=0.3, pitch=0, p=0, q=0, r=0.1
    )
    for _ in range(100):
        pos = g.step(banked)
    # Too much right bank: roll command negative, so the left elevon below the right one.
    assert pos["elevon-left"] < pos["elevon-right"]
    assert pos["rudder"] < 0.0  # positive yaw rate damped through a rudder of factor -1
    assert g.pitch_range == (-0.4, 0.4)


def test_surface_forms() -> None:
    s = Surface("elevator", "fcs/elevator-pos-rad", -0.3, 0.5, pitch=1.0)
    assert s.form_value("norm", 0.25) == pytest.approx(0.5)
    assert s.form_value("norm", -0.15) == pytest.approx(-0.5)
    assert s.form_value("mag", -0.2) == pytest.approx(0.2)
    assert s.form_value("deg", 0.1) == pytest.approx(math.degrees(0.1))


def test_auto_trim_slope_is_the_x15s_only_with_its_surfaces() -> None:
    cfg = load_scenario("dtft1")["guidance"]
    assert cfg["elevator_per_alpha"] == "auto"
    assert Guidance(cfg, 0.01).elevator_per_alpha == -0.75
    other = (Surface("stabilator", "fcs/stabilator-pos-rad", -0.4, 0.4, pitch=-1.0), *X15_SURFACES[1:])
    with pytest.raises(ValueError, match="auto"):
        Guidance(cfg, 0.01, controls=other)


def _lift_coefficient_force(xml: str, tmp: Path) -> tuple[float, float, Any]:
    import jsbsim

    os.environ.setdefault("JSBSIM_DEBUG", "0")
    root = Path(jsbsim.get_default_root_dir())
    (tmp / "X15").mkdir(parents=True, exist_ok=True)
    (tmp / "X15" / "X15.xml").write_text(xml)
    fdm = jsbsim.FGFDMExec(None)
    fdm.set_debug_level(0)
    fdm.set_aircraft_path(str(tmp))
    fdm.set_engine_path(str(root / "engine"))
    fdm.set_systems_path(str(root / "systems"))
    assert fdm.load_model("X15")
    fdm["ic/h-sl-ft"] = 15000.0 / FT_TO_M
    fdm["ic/mach"] = 0.8
    fdm["ic/alpha-deg"] = 4.0
    fdm.run_ic()
    return float(fdm["aero/coefficient/CLalpha"]), float(fdm["aero/coefficient/CDmin"]), fdm


def test_truth_aircraft_scales_forces_and_drops_the_fcs(tmp_path: Path) -> None:
    import jsbsim

    source = (Path(jsbsim.get_default_root_dir()) / "aircraft" / "X15" / "X15.xml").read_text()
    plain = truth_aircraft_xml(source, {}, 1.0)
    scaled = truth_aircraft_xml(source, {"lift": 1.2, "drag": 0.9}, 1.1)
    assert "<flight_control" not in plain and "<autopilot" not in plain
    cl0, cd0, fdm0 = _lift_coefficient_force(plain, tmp_path / "a")
    cl1, cd1, fdm1 = _lift_coefficient_force(scaled, tmp_path / "b")
    assert cl1 == pytest.approx(1.2 * cl0, rel=1e-9)
    assert cd1 == pytest.approx(0.9 * cd0, rel=1e-9)
    m0, m1 = fdm0["inertia/mass-slugs"], fdm1["inertia/mass-slugs"]
    assert m1 > m0 and math.isfinite(m1)
    # Without the FCS, a surface position written stays (nothing overwrites it).
    fdm0["fcs/elevator-pos-rad"] = 0.1
    fdm0.run()
    assert fdm0["fcs/elevator-pos-rad"] == pytest.approx(0.1)
    assert np.isfinite(fdm0["aero/alpha-rad"])


def test_scalar_rotation_matches_frames(rng: np.random.Generator) -> None:
    from vairdata.frames import C_ned_from_body
    from vairdata.simulation.jsbsim_flight import _ned_from_body

    for _ in range(20):
        roll, pitch, yaw = rng.uniform(-3.0, 3.0), rng.uniform(-1.5, 1.5), rng.uniform(0.0, 6.3)
        v = rng.normal(size=3)
        expected = C_ned_from_body(roll, pitch, yaw) @ v
        np.testing.assert_allclose(_ned_from_body(roll, pitch, yaw, *v), expected)
