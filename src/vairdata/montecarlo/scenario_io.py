"""Read a campaign's scenario: the simulation scenario plus its ``[dispersions]`` table.

A campaign scenario is a simulation scenario file (built-in name or TOML path, see
:mod:`vairdata.simulation.scenario`) that may carry a ``[dispersions]`` table
(:mod:`vairdata.montecarlo.dispersions`). The table is taken out before the rest is
validated by the simulation's schema; a scenario without one gets
:data:`~vairdata.montecarlo.dispersions.DEFAULT_DISPERSIONS`.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from vairdata.errors import InputError
from vairdata.montecarlo.dispersions import DEFAULT_DISPERSIONS


@dataclass(frozen=True)
class CampaignScenario:
    """A campaign's nominal scenario and dispersions.

    Attributes
    ----------
    name
        Scenario name.
    scenario
        Nominal parameters (resolved with the simulation's defaults when ``validated``).
    dispersions
        The ``[dispersions]`` table.
    source
        File or ``scenario:<name>``.
    """

    name: str
    scenario: dict[str, Any]
    dispersions: dict[str, Any]
    source: str


def _builtin_names() -> list[str]:
    folder = resources.files("vairdata") / "data" / "scenarios"
    try:
        return sorted(p.name[: -len(".toml")] for p in folder.iterdir() if p.name.endswith(".toml"))
    except (FileNotFoundError, NotADirectoryError):
        return []


def read_scenario_table(name_or_path: str | Path) -> tuple[dict[str, Any], str]:
    """The raw TOML mapping of a built-in scenario or a file, and its source label."""
    text_name = str(name_or_path)
    path = Path(text_name)
    if not path.exists() and path.suffix != ".toml" and text_name in _builtin_names():
        resource = resources.files("vairdata") / "data" / "scenarios" / f"{text_name}.toml"
        text, source = resource.read_text(encoding="utf-8"), f"scenario:{text_name}"
    elif path.is_file():
        try:
            text, source = path.read_text(encoding="utf-8"), str(path)
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(f"cannot read: {exc}", path, "scenario") from None
    else:
        known = ", ".join(_builtin_names()) or "none"
        raise InputError(f"no such scenario file or built-in name (built-in: {known})", text_name, "scenario")
    try:
        return tomllib.loads(text), source
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"not valid TOML: {exc}", source, "scenario") from None


def load_campaign_scenario(name_or_path: str | Path, validate: bool = True) -> CampaignScenario:
    """Read a campaign scenario.

    Parameters
    ----------
    name_or_path
        Built-in scenario name (``dtft1``) or TOML file.
    validate
        Validate and resolve the scenario with the simulation's schema (for the real
        run function); ``False`` passes the table through as read (for other run
        functions, which read their own keys).
    """
    data, source = read_scenario_table(name_or_path)
    dispersions = data.pop("dispersions", None)
    if dispersions is None:
        dispersions = dict(DEFAULT_DISPERSIONS) if validate else {}
    if not isinstance(dispersions, dict):
        raise InputError("must be a table", source, "dispersions")
    if validate:
        from vairdata.simulation.scenario import scenario_from_dict

        scenario = scenario_from_dict(data, source).to_dict()
        name = str(scenario.get("name", Path(source).stem))
    else:
        scenario = data
        name = str(data.get("name", Path(source).stem.replace("scenario:", "")))
    return CampaignScenario(name=name, scenario=scenario, dispersions=dict(dispersions), source=source)
