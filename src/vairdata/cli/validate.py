"""``vairdata validate``: the validation campaign (vehicles x trajectory families x seeds)."""

from __future__ import annotations

from pathlib import Path

import click

from vairdata.cli.montecarlo import (
    check_campaign_inputs,
    retry_failed_option,
    run_campaign_quietly,
    scheduler_option,
    t_start_option,
    workers_option,
)
from vairdata.errors import InputError


def _names(text: str, option: str) -> list[str]:
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise InputError("needs at least one name", field=option)
    if len(set(names)) != len(names):
        raise InputError("names a value twice", field=option)
    return names


@click.command("validate")
@click.option(
    "--seed-set",
    type=click.Choice(["tuning", "reporting"]),
    required=True,
    help="Which seeds to fly: tuning (for studies that adjust the filter) or reporting (the "
    "published table; never tune on it).",
)
@click.option(
    "--out",
    "out_dir",
    type=click.Path(path_type=Path, file_okay=False),
    required=True,
    help="Campaign directory (runs/, summary.json, validation.md, validation.json); an existing "
    "one is resumed.",
)
@click.option(
    "--vehicles",
    default=None,
    metavar="NAMES",
    help="Comma-separated JSBSim aircraft (default: X15,x24b,f16,T38,F4N,global5000,A4).",
)
@click.option(
    "--families",
    default="drop,drop-manoeuvre,glide",
    show_default=True,
    metavar="NAMES",
    help="Trajectory families: drop (dtft1-like), drop-manoeuvre (dtft2-like), glide (f16-glide).",
)
@click.option(
    "--seeds",
    type=int,
    default=6,
    show_default=True,
    help="Flights per vehicle and family; even replicates with an exact ADB, odd ones with ADB "
    "errors drawn from the filter's prior.",
)
@click.option("--smoother", is_flag=True, help="Also run the smoother (and check it against the EKF).")
@click.option(
    "--config",
    "config_path",
    type=click.Path(path_type=Path, dir_okay=False),
    default=None,
    help="Filter config TOML (its sigma_aero_scale is also the prior the ADB errors are drawn from).",
)
@t_start_option
@click.option(
    "--max-time",
    type=float,
    default=None,
    metavar="SECONDS",
    help="Cut every flight at SECONDS (quick checks; the published table flies the whole families).",
)
@workers_option
@scheduler_option
@retry_failed_option
@click.pass_context
def validate(
    ctx: click.Context,
    seed_set: str,
    out_dir: Path,
    vehicles: str | None,
    families: str,
    seeds: int,
    smoother: bool,
    config_path: Path | None,
    t_start: float,
    max_time: float | None,
    workers: int | None,
    scheduler: str | None,
    retry_failed: bool,
) -> None:
    """Fly the estimator on a matrix of vehicles, trajectory families and seeds; check issue 20.

    Every flight (a run of a `vairdata montecarlo` campaign on dask.distributed, saved in
    OUT/runs/ as it completes, so the same command resumes) is simulated on JSBSim with its
    own weather, sensor errors and release heading, and half of them with the truth's drag,
    side force and lift off by errors drawn from the filter's prior. After --t-start the
    EKF and the basic VAD are compared (RMS of alpha, beta, Mach, TAS; share inside 2 sigma;
    RMS error / RMS sigma). OUT/validation.md and OUT/validation.json hold one table per
    vehicle and family and the verdict on each criterion, printed as met / NOT MET with the
    measured value. The exit status is 0 whatever the verdict (2 on bad input).

    \b
    Examples:
      vairdata validate --seed-set reporting --workers 2 --out val-report
      vairdata validate --seed-set tuning --vehicles X15,f16 --seeds 2 --out val-tune
    """
    from vairdata.cli.montecarlo import _read_config
    from vairdata.montecarlo.aggregate import load_records
    from vairdata.montecarlo.validation import (
        DEFAULT_VEHICLES,
        validation_options,
        validation_spec,
        write_report,
    )

    check_campaign_inputs(scheduler, t_start, config_path, out_dir)  # before anything is written
    quiet = bool(ctx.obj.get("quiet")) if isinstance(ctx.obj, dict) else False
    veh = _names(vehicles, "--vehicles") if vehicles is not None else list(DEFAULT_VEHICLES)
    fams = _names(families, "--families")
    config = _read_config(config_path) if config_path is not None else {}
    options = validation_options(
        veh, fams, seeds, smoother=smoother, config=config, t_start=t_start, max_time_s=max_time
    )
    spec = validation_spec(seed_set, options)
    outcome = run_campaign_quietly(ctx, spec, out_dir, scheduler, workers, retry_failed)
    records = load_records(out_dir, spec.runs)
    title = f"Validation campaign ({seed_set} seeds, {spec.runs} flights)"
    rows, criteria = write_report(out_dir, records, title)
    if not rows:
        raise click.ClickException(f"every flight failed (see {out_dir / 'summary.json'})")
    if not quiet:
        for c in criteria:
            click.echo(c.line())
        times = [float(r["elapsed_s"]) for r in rows if r.get("elapsed_s") is not None]
        per = f", {sum(times) / len(times):.1f} s per flight on a worker" if times else ""
        click.echo(
            f"{outcome.ran} flights flown now, {outcome.skipped} already on disk, in "
            f"{outcome.wall_time_s:.0f} s{per}; tables in {out_dir / 'validation.md'} and "
            f"{out_dir / 'validation.json'}"
        )
