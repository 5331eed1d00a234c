"""``vairdata demo``: the whole job on the bundled default, no files needed."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

DEMO_MARKER = ".vairdata-demo"
"""File that marks a directory as the demo's own: a later demo there replaces its outputs."""

QUANTITY_LABELS = (("alpha", "alpha (deg)"), ("beta", "beta (deg)"), ("mach", "Mach"), ("tas", "TAS (m/s)"))


def accuracy_table(stats: dict[str, dict[str, Any]]) -> Any:
    """A rich table of RMS error (and share within 2 sigma) per method and quantity."""
    import math

    from rich.table import Table

    table = Table(title="Air-data error after the first 15 s: RMS (share of samples within 2 sigma)")
    table.add_column("method")
    for _, label in QUANTITY_LABELS:
        table.add_column(label, justify="right")
    for method, result in stats.items():
        cells = []
        for name, _ in QUANTITY_LABELS:
            entry = result[name]
            scale = 57.29577951308232 if name in ("alpha", "beta") else 1.0
            within = entry.get("within_2sigma", float("nan"))
            share = "" if within is None or math.isnan(within) else f" ({100 * within:.0f} %)"
            cells.append(f"{entry['rms'] * scale:.4g}{share}")
        table.add_row(method, *cells)
    return table


@click.command("demo")
@click.option(
    "--out",
    "out_dir",
    default="vairdata-demo",
    show_default=True,
    type=click.Path(file_okay=False, path_type=Path),
    help="Run directory for every file the demo writes.",
)
@click.option("--seed", default=1, show_default=True, type=click.IntRange(min=0), help="Seed of the mission.")
@click.option("--scenario", default="dtft1", show_default=True, metavar="NAME|FILE", help="Scenario to fly.")
@click.option(
    "--force",
    is_flag=True,
    help="Replace the outputs of an earlier run in DIR even if the demo did not write them.",
)
@click.pass_context
def demo(ctx: click.Context, out_dir: Path, seed: int, scenario: str, force: bool) -> None:
    """Simulate a DTFT1-like drop on JSBSim, estimate its air data four ways, report.

    Writes flight.nc, truth.nc, forecast.grib2, scenario.toml, estimate_<method>.nc for
    zero-wind, basic VAD, EKF (advanced VAD) and smoother, evaluation.json and
    report/report.html into DIR, then prints the accuracy table. DIR belongs to the demo
    (it leaves a .vairdata-demo mark there): running the demo again replaces its own
    earlier outputs and says so; other files named like its outputs need --force.

    \b
    Examples:
      vairdata demo
      vairdata demo --out demo-run --seed 3
      vairdata demo --scenario dtft2 --out dtft2-run
    """
    from rich.console import Console

    from vairdata.cli._progress import Phases
    from vairdata.pipeline import run_mission

    quiet = bool(ctx.obj.get("quiet")) if ctx.obj else False
    console = Console(quiet=quiet, width=max(110, Console().width))
    marker = out_dir / DEMO_MARKER
    replacing = marker.is_file()
    with Phases(console) as phases:
        if replacing:
            phases.note(
                f"{out_dir} holds an earlier demo: replacing its outputs (the folder belongs to the demo)"
            )
        claimed = replacing

        def on_step(text: str) -> None:
            nonlocal claimed
            if not claimed:  # run_mission has checked its outputs: the folder is the demo's now
                out_dir.mkdir(parents=True, exist_ok=True)
                marker.write_text("written by `vairdata demo`: a new demo here replaces the files it wrote\n")
                claimed = True
            phases.step(text)

        result = run_mission(out_dir, scenario=scenario, seed=seed, force=force or replacing, on_step=on_step)
        elapsed = phases.elapsed()
    console.print(accuracy_table(result.stats))
    console.print(f"Report: {result.report}")
    if result.report is not None:
        from vairdata.report.build import failed_checks

        failed = failed_checks(result.report)
        if failed:
            console.print(
                f"{len(failed)} failed consistency checks (the box at the top of the report says them):"
            )
            for text in failed:
                console.print(f"  - {text}", highlight=False, markup=False)
    console.print(
        f"Files in {result.out_dir} ({elapsed:.0f} s)"
        + (", replacing the earlier demo's" if replacing else "")
    )
