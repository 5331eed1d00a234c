"""``vairdata report DIR``: an HTML report with figures from a run directory."""

from __future__ import annotations

from pathlib import Path

import click


@click.command("report")
@click.argument("run_dir", metavar="DIR", type=click.Path(path_type=Path, file_okay=True, dir_okay=True))
@click.option(
    "--out",
    "out_dir",
    type=click.Path(path_type=Path, file_okay=False),
    default=None,
    help="Output directory (default DIR/report).",
)
@click.option("--force", is_flag=True, help="Overwrite an existing report.")
@click.option(
    "--t-start",
    type=float,
    default=15.0,
    show_default=True,
    help="Statistics ignore the first SECONDS of the flight.",
    metavar="SECONDS",
)
@click.pass_context
def report(ctx: click.Context, run_dir: Path, out_dir: Path | None, force: bool, t_start: float) -> None:
    """Write DIR/report/report.html (self-contained) and the figures as PNG.

    DIR holds estimate_<method>.nc (one or more of zero-wind, basic, ekf, smoother) and,
    optionally, flight.nc and truth.nc; figures that need a missing file are skipped and
    the report says so.

    \b
    Examples:
      vairdata report run1
      vairdata report run1 --out run1-report --force
    """
    from vairdata.report import write_report

    path = write_report(run_dir, out_dir, force=force, t_start=t_start)
    quiet = bool(ctx.obj.get("quiet")) if isinstance(ctx.obj, dict) else False
    if not quiet:
        click.echo(f"report written: {path}")
