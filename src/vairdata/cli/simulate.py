"""``vairdata simulate``: fly a mission scenario on JSBSim and write its files."""

from __future__ import annotations

import logging
import time
from pathlib import Path

import click

from vairdata.errors import InputError

log = logging.getLogger(__name__)


@click.command("simulate")
@click.option(
    "--scenario",
    "scenario_name",
    required=True,
    metavar="NAME|FILE",
    help="Built-in scenario (dtft1, dtft2, f16-glide) or a scenario TOML file.",
)
@click.option(
    "--seed",
    type=click.IntRange(min=0),
    default=None,
    help="Seed of every random draw (default: the scenario's).",
)
@click.option(
    "--out",
    "out_dir",
    required=True,
    type=click.Path(file_okay=False, path_type=Path),
    help="Output directory (created if needed).",
)
@click.option("--force", is_flag=True, help="Replace existing output files.")
@click.option("--era5", is_flag=True, default=None, help="Also write the forecast as ERA5-style NetCDF.")
@click.pass_context
def simulate(
    ctx: click.Context, scenario_name: str, seed: int | None, out_dir: Path, force: bool, era5: bool | None
) -> None:
    """Simulate a mission: flight.nc, truth.nc, forecast.grib2 and the resolved scenario.

    \b
    Examples:
      vairdata simulate --scenario dtft1 --seed 1 --out run1
      vairdata simulate --scenario my_mission.toml --seed 7 --out run7 --force
    """
    from rich.console import Console

    from vairdata.cli import _checks
    from vairdata.cli._progress import Phases
    from vairdata.io.netcdf import check_output, output_group
    from vairdata.simulation.scenario import load_scenario
    from vairdata.simulation.simulate import simulate as run_simulation
    from vairdata.simulation.simulate import write_result

    start = time.perf_counter()
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError("is a file, not a folder", out_dir, "--out")
    for name in ("flight.nc", "truth.nc", "scenario.toml"):  # before the work; creates nothing
        check_output(out_dir / name, force)
    if _checks.is_path(scenario_name):
        _checks.input_file(scenario_name, "--scenario")
    quiet = bool(ctx.obj.get("quiet")) if ctx.obj else False
    scenario = load_scenario(scenario_name)
    # JSBSim's loop has no progress hook: a line per phase and a reminder every 5 s (on stderr)
    with Phases(Console(stderr=True, quiet=quiet)) as phases:
        phases.step(f"simulating {scenario.name} on JSBSim")
        result = run_simulation(scenario, seed)
        phases.step("writing the files")
        with output_group():  # every file or none (an interrupt, a full disk)
            paths = write_result(result, out_dir, force=force, era5=era5 or None)
    truth = result.truth
    if not quiet:
        click.echo(
            f"{scenario.name} seed {result.seed}: {float(truth['time'][-1]):.1f} s, "
            f"Mach max {float(truth['mach'].max()):.3f}, "
            f"altitude {float(truth['alt'][0]):.0f} -> {float(truth['alt'][-1]):.0f} m "
            f"({time.perf_counter() - start:.1f} s)"
        )
        for path in paths.values():
            click.echo(f"  {path}")
