"""``vairdata report DIR``: an HTML report with figures from a run or a campaign directory."""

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

    DIR is a run directory: estimate_<method>.nc (one or more of zero-wind, basic, ekf,
    smoother) and, optionally, the flight log (flight.nc, or flight.csv / flight.parquet
    with time in seconds since the estimates' origin) and truth.nc; figures that need a
    missing file are skipped and the report says so. Or DIR is a Monte Carlo campaign
    (vairdata montecarlo --out DIR): histograms of each run's errors, error against Mach
    and altitude, NEES and NIS with their bounds, the tuning outcome and the failed runs.
    Failed consistency checks are listed in words at the top of either page.

    \b
    Examples:
      vairdata report run1
      vairdata report run1 --out run1-report --force
      vairdata report mc1
    """
    from rich.console import Console
    from rich.progress import BarColumn, Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    from vairdata.report import write_report
    from vairdata.report.campaign import is_campaign_dir, write_campaign_report

    quiet = bool(ctx.obj.get("quiet")) if isinstance(ctx.obj, dict) else False
    console = Console(stderr=True, quiet=quiet)
    campaign = is_campaign_dir(run_dir)
    with Progress(
        SpinnerColumn(),
        TextColumn("[progress.description]{task.description}"),
        BarColumn(),
        TextColumn("{task.completed} figures"),
        TimeElapsedColumn(),
        console=console,
        transient=True,
        disable=quiet or not console.is_terminal,
    ) as bar:
        task = bar.add_task("campaign report" if campaign else "report", total=None)

        def progress(title: str) -> None:
            bar.update(task, advance=1, description=title[:60])
            if not console.is_terminal and not quiet:
                console.print(f"  figure: {title}", highlight=False, markup=False)

        if campaign:
            path = write_campaign_report(run_dir, out_dir, force=force, progress=progress)
        else:
            path = write_report(run_dir, out_dir, force=force, t_start=t_start, progress=progress)
    if not quiet:
        click.echo(f"report written: {path}")
        from vairdata.report.build import failed_checks

        for text in failed_checks(path):
            click.echo(f"  failed consistency check: {text}")
