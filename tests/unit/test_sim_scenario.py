"""Scenario files: defaults, validation (file and key named), overrides, round trip."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import pytest

from vairdata.errors import InputError
from vairdata.simulation.scenario import (
    SCHEMA,
    builtin_scenarios,
    load_scenario,
    parse_utc,
    scenario_from_dict,
)

MINIMAL = {"guidance": {"phases": [{"name": "only", "alpha_deg": 3.0}]}}


def test_builtins_load_and_differ() -> None:
    assert {"dtft1", "dtft2"} <= set(builtin_scenarios())
    one, two = load_scenario("dtft1"), load_scenario("dtft2")
    assert one.name == "dtft1" and two.name == "dtft2"
    assert one["launch.alt_m"] == pytest.approx(20200.0)
    assert two["launch.alt_m"] == pytest.approx(24000.0)
    assert len(two.phases) > len(one.phases)


def test_defaults_fill_every_key() -> None:
    sc = scenario_from_dict(MINIMAL)
    assert (
        sc["sensors.accelerometer.bias_sigma_m_s2"]
        == SCHEMA["sensors"]["accelerometer"]["bias_sigma_m_s2"].default
    )
    assert sc["weather.wind_error.sigma_east_m_s"] == pytest.approx(2.5)
    phase = sc.phases[0]
    assert phase["bank_deg"] == 0.0 and math.isinf(phase["duration_s"])


@pytest.mark.parametrize(
    ("data", "key"),
    [
        ({"sensors": {"vanes": {"dampign_ratio": 0.1}}}, "sensors.vanes.dampign_ratio"),
        ({"sensors": {"vanes": {"damping_ratio": -0.1}}}, "sensors.vanes.damping_ratio"),
        ({"launch": {"alt_m": "high"}}, "launch.alt_m"),
        ({"launch": {"time_utc": "2007-02-24T10:00:00"}}, "launch.time_utc"),
        ({"weather": {"turbulence": {"severity": "extreme"}}}, "weather.turbulence.severity"),
        ({"vehicle": {"name": "F16"}}, "vehicle.name"),
        ({"vehicle": {"name": "F450"}}, "vehicle.name"),  # bundled, but its aerodynamics not importable
        ({"vehicle": {"name": "../X15"}}, "vehicle.name"),
        ({"guidance": {"elevator_per_alpha": "probe"}}, "guidance.elevator_per_alpha"),
        ({"guidance": {"elevator_per_alpha": 9.0}}, "guidance.elevator_per_alpha"),
        ({"guidance": {"phases": [{"alpha_deg": [[1.0, 2.0], [0.5, 3.0]]}]}}, "guidance.phases[0].alpha_deg"),
        ({"guidance": {"phases": [{"alpha_deg": 2.0, "wobble": 1}]}}, "guidance.phases[0].wobble"),
        ({"stop": {"min_alt_m": 25000.0}}, "stop.min_alt_m"),
        ({"sensors": {"mach_probe": {"calibrated_max_mach": 0.1}}}, "sensors.mach_probe.calibrated_max_mach"),
        ({"launch": {"mach": True}}, "launch.mach"),
    ],
)
def test_bad_values_name_file_and_key(data: dict, key: str, tmp_path: Path) -> None:
    merged = {**MINIMAL, **data}
    if "guidance" in data:
        merged["guidance"] = data["guidance"]
    with pytest.raises(InputError) as info:
        scenario_from_dict(merged, "mission.toml")
    assert info.value.path == "mission.toml"
    assert info.value.field == key


def test_other_aircraft_and_the_trim_slope() -> None:
    sc = scenario_from_dict({**MINIMAL, "vehicle": {"name": "f16"}})
    assert sc["vehicle.name"] == "f16"
    assert sc["guidance.elevator_per_alpha"] == "auto"
    fixed = scenario_from_dict({**MINIMAL, "guidance": {**MINIMAL["guidance"], "elevator_per_alpha": -1}})
    assert fixed["guidance.elevator_per_alpha"] == -1.0
    assert load_scenario("f16-glide")["vehicle.name"] == "f16"


def test_phase_that_never_ends_is_rejected() -> None:
    data = {"guidance": {"phases": [{"alpha_deg": 2.0}, {"alpha_deg": 5.0}]}}
    with pytest.raises(InputError) as info:
        scenario_from_dict(data, "m.toml")
    assert info.value.field == "guidance.phases[0]"


def test_file_errors(tmp_path: Path) -> None:
    with pytest.raises(InputError) as info:
        load_scenario(tmp_path / "missing.toml")
    assert info.value.field == "scenario"
    bad = tmp_path / "bad.toml"
    bad.write_text("name = [unclosed\n")
    with pytest.raises(InputError) as info:
        load_scenario(bad)
    assert info.value.path == str(bad)
    typo = tmp_path / "typo.toml"
    typo.write_text("[launch]\nlatitude = 40.0\n[[guidance.phases]]\nalpha_deg = 2.0\n")
    with pytest.raises(InputError) as info:
        load_scenario(typo)
    assert (info.value.path, info.value.field) == (str(typo), "launch.latitude")


def test_toml_round_trip_and_overrides(tmp_path: Path) -> None:
    sc = load_scenario("dtft2")
    path = tmp_path / "resolved.toml"
    path.write_text(sc.to_toml())
    again = load_scenario(path)
    assert again.params == sc.params
    assert tomllib.loads(sc.to_toml())["name"] == "dtft2"
    changed = sc.with_overrides({"weather.wind_error.sigma_east_m_s": 4.0, "vehicle.aero_scale.lift": 1.1})
    assert changed["weather.wind_error.sigma_east_m_s"] == 4.0
    assert changed["vehicle.aero_scale.lift"] == pytest.approx(1.1)
    assert sc["vehicle.aero_scale.lift"] == 1.0
    with pytest.raises(InputError):
        sc.with_overrides({"weather.wind_eror.sigma_east_m_s": 4.0})
    with pytest.raises(InputError):
        sc.with_overrides({"sensors.gyro.bias_sigma_deg_h": -1.0})


def test_parse_utc() -> None:
    assert parse_utc("2010-04-11T08:00:00Z").hour == 8
    assert parse_utc("2010-04-11T08:00:00+00:00").minute == 0
    for bad in ("2010-04-11T08:00:00", "2010-04-11T08:00:00+02:00", "yesterday"):
        with pytest.raises(ValueError):
            parse_utc(bad)
