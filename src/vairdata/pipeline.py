"""The whole job in one call: simulate -> estimate (every method) -> evaluate -> report.

Used by ``vairdata demo``; also the shortest way to script a mission study::

    from vairdata.pipeline import run_mission
    result = run_mission("demo-run", scenario="dtft1", seed=1)
    print(result.stats["ekf"]["alpha"]["rms"])

Every output path is checked before the first file is written, so a refused run
(existing outputs without ``force``) leaves nothing behind.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

METHODS: tuple[str, ...] = ("zero-wind", "basic", "ekf", "smoother")
"""The estimators, in the order the paper introduces them (plus the smoother)."""


@dataclass
class MissionResult:
    """What :func:`run_mission` produced."""

    out_dir: Path
    files: dict[str, Path] = field(default_factory=dict)
    stats: dict[str, dict[str, Any]] = field(default_factory=dict)
    report: Path | None = None


def estimate_path(out_dir: Path, method: str) -> Path:
    """File name of a method's estimate in a run directory (``estimate_<method>.nc``)."""
    return out_dir / f"estimate_{method}.nc"


def run_mission(
    out_dir: str | Path,
    scenario: str | Path = "dtft1",
    seed: int | None = 1,
    methods: Sequence[str] = METHODS,
    force: bool = False,
    report: bool = True,
    on_step: Callable[[str], None] | None = None,
) -> MissionResult:
    """Simulate a mission, run the estimators, evaluate them and write the report.

    Parameters
    ----------
    out_dir
        Run directory (created): ``flight.nc``, ``truth.nc``, ``forecast.grib2``,
        ``scenario.toml``, ``estimate_<method>.nc``, ``evaluation.json``, ``report/``.
    scenario
        Built-in scenario name or scenario TOML file.
    seed
        Seed of every random draw (None: the scenario's).
    methods
        Estimators to run (``zero-wind``, ``basic``, ``ekf``, ``smoother``).
    force
        Replace existing outputs.
    report
        Also write the HTML report.
    on_step
        Called with a short description before each step (progress display).
    """
    from vairdata.aero import load_vehicle
    from vairdata.errors import InputError
    from vairdata.estimation import estimate, evaluate
    from vairdata.io.forecast import open_forecast
    from vairdata.io.netcdf import check_can_write, write_json_atomic, write_netcdf_atomic
    from vairdata.simulation.scenario import load_scenario
    from vairdata.simulation.simulate import simulate, write_result

    step = on_step or (lambda _text: None)
    out = Path(out_dir)
    unknown = [m for m in methods if m not in METHODS]
    if unknown:
        raise InputError(f"unknown method(s) {unknown}; expected some of {list(METHODS)}", field="method")
    # Refuse before writing anything.
    targets = [
        out / n for n in ("flight.nc", "truth.nc", "forecast.grib2", "scenario.toml", "evaluation.json")
    ]
    targets += [estimate_path(out, m) for m in methods]
    if report:
        targets.append(out / "report" / "report.html")
    for target in targets:
        if target.exists():
            check_can_write(target, force)

    result = MissionResult(out_dir=out)
    step(f"simulating {scenario} on JSBSim")
    scen = load_scenario(scenario)
    sim = simulate(scen, seed)
    result.files.update(write_result(sim, out, force=force))

    step("loading the forecast and the vehicle's aerodynamic database")
    forecast = open_forecast(result.files["forecast"])
    vehicle = load_vehicle(str(scen["vehicle.name"]))
    for method in methods:
        step(f"estimating: {method}")
        ds = estimate(sim.flight, forecast, vehicle, method=method)
        result.files[f"estimate_{method}"] = write_netcdf_atomic(ds, estimate_path(out, method), force=force)
        result.stats[method] = evaluate(ds, sim.truth)
    result.files["evaluation"] = write_json_atomic(result.stats, out / "evaluation.json", force=force)
    if report:
        from vairdata.report.build import write_report

        step("writing the report")
        result.report = write_report(out, force=force)
    return result
