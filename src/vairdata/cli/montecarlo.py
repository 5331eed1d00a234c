"""``vairdata montecarlo`` (campaigns on dask.distributed) and ``vairdata tune``."""

from __future__ import annotations

import logging
import math
from pathlib import Path
from typing import Any

import click

from vairdata.errors import InputError

_METHODS = ("ekf", "smoother", "basic", "zero-wind")


def _quiet(ctx: click.Context) -> bool:
    return bool(ctx.obj.get("quiet")) if isinstance(ctx.obj, dict) else False


# Options and steps every campaign command shares (montecarlo, validate).
scheduler_option = click.option(
    "--scheduler",
    default=None,
    metavar="ADDRESS",
    help="Address of a running dask scheduler (tcp://host:port); default: a local cluster.",
)
workers_option = click.option(
    "--workers",
    type=click.IntRange(min=1),
    default=None,
    help="Worker processes of the local cluster (default: the number of CPUs).",
)
t_start_option = click.option(
    "--t-start",
    type=float,
    default=15.0,
    show_default=True,
    metavar="SECONDS",
    help="Statistics ignore the first SECONDS of each flight.",
)
retry_failed_option = click.option(
    "--retry-failed", is_flag=True, help="Run again the runs recorded as failed."
)


def check_campaign_inputs(
    scheduler: str | None, t_start: float, config_path: Path | None, out_dir: Path
) -> None:
    """The checks before a campaign writes anything (scheduler address, --t-start, --config,
    a writable output folder; creates nothing)."""
    from vairdata.cli import _checks
    from vairdata.io.netcdf import check_output

    _checks.scheduler_address(scheduler)
    _checks.finite_option(t_start, "--t-start")
    _checks.input_file(config_path, "--config")
    check_output(out_dir / "summary.json", force=True)


def run_campaign_quietly(
    ctx: click.Context, spec: Any, out_dir: Path, scheduler: str | None, workers: int | None,
    retry_failed: bool,
) -> Any:  # fmt: skip
    """:func:`vairdata.montecarlo.campaign.run_campaign` with dask's own INFO chatter (cluster
    start, connections) shown only with -vv, and the progress bar unless -q."""
    from vairdata.montecarlo.campaign import run_campaign

    verbose = int(ctx.obj.get("verbose", 0)) if isinstance(ctx.obj, dict) else 0
    if verbose < 2:
        import distributed  # noqa: F401  (creates its loggers, with their own levels)

        for name in list(logging.root.manager.loggerDict):
            if name == "distributed" or name.startswith("distributed."):
                logging.getLogger(name).setLevel(logging.WARNING)
    quiet = _quiet(ctx)
    return run_campaign(
        spec, out_dir, scheduler=scheduler, workers=workers, retry_failed=retry_failed, progress=not quiet
    )


def _fmt(value: Any, scale: float = 1.0) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return f"{float(value) * scale:.4g}"


def format_summary(summary: dict[str, Any]) -> str:
    """A short text table of a campaign summary (angles shown in degrees)."""
    camp = summary["campaign"]
    lines = [
        f"campaign {camp['name']}: {camp['completed']} of {camp['runs']} runs done, "
        f"{camp['failed']} failed, {camp['missing']} not run"
    ]
    errors = summary.get("errors") or {}
    if errors:
        lines.append(
            f"{'method':<10} {'quantity':<8} {'RMS median':>11} {'RMS p95':>9} {'max p95':>9}  units"
        )
        for method in sorted(errors):
            for q in sorted(errors[method]):
                s = errors[method][q]
                deg = q in ("alpha", "beta")
                scale = 180.0 / math.pi if deg else 1.0
                units = "deg" if deg else ("m/s" if q == "tas" else "-")
                rms, mx = s.get("rms", {}), s.get("max", {})
                lines.append(
                    f"{method:<10} {q:<8} {_fmt(rms.get('median'), scale):>11} "
                    f"{_fmt(rms.get('p95'), scale):>9} {_fmt(mx.get('p95'), scale):>9}  {units}"
                )
    for name, c in sorted((summary.get("consistency") or {}).items()):
        verdict = "inside" if c["inside"] else "OUTSIDE"
        lines.append(
            f"{name}: average {_fmt(c['mean'])} (dof {c['dof']}, "
            f"95 % bounds {_fmt(c['lower'])}..{_fmt(c['upper'])} for {c['runs']} runs): {verdict}; "
            f"{100 * c['fraction_of_time_inside']:.0f} % of times inside"
        )
    acc = summary.get("accel_model_error") or {}
    if acc.get("psd_mean_m2_s3"):
        lines.append(
            "acceleration-model error PSD (N, E, D), mean over runs: "
            + ", ".join(_fmt(v) for v in acc["psd_mean_m2_s3"])
            + " m^2/s^3"
        )
    for f in summary.get("failures", [])[:10]:
        lines.append(f"failed run {f['run']} (seed {f['seed']}): {f['error']}")
    if len(summary.get("failures", [])) > 10:
        lines.append(f"... and {len(summary['failures']) - 10} more failures (see summary.json)")
    return "\n".join(lines)


@click.command("montecarlo")
@click.option(
    "--scenario",
    "scenario",
    required=True,
    metavar="NAME|FILE",
    help=(
        "Built-in scenario (dtft1, dtft2, f16-glide) or a scenario TOML, optionally with a "
        "[dispersions] table."
    ),
)
@click.option("--runs", type=click.IntRange(min=1), required=True, help="Number of runs.")
@click.option(
    "--out",
    "out_dir",
    type=click.Path(path_type=Path, file_okay=False),
    required=True,
    help="Campaign directory (runs/, campaign.nc, summary.json); an existing one is resumed.",
)
@scheduler_option
@workers_option
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Campaign seed.")
@click.option(
    "--methods",
    default=",".join(_METHODS),
    show_default=True,
    help="Comma-separated estimation methods run on every flight.",
)
@click.option(
    "--config",
    "config_path",
    type=click.Path(path_type=Path, dir_okay=False),
    default=None,
    help="Filter config TOML (e.g. written by `vairdata tune`).",
)
@t_start_option
@click.option(
    "--ekf-backend",
    type=click.Choice(["python", "kernel"]),
    default="python",
    show_default=True,
    help="ekf method through the public estimator (python: turbulence fit, NIS series) or the "
    "compact forward pass (kernel: the same compiled filter with the configured turbulence curve, "
    "no NIS series, faster).",
)
@retry_failed_option
@click.option(
    "--run-function",
    default=None,
    hidden=True,
    help="module:function of another run function (testing, custom campaigns).",
)
@click.pass_context
def montecarlo(
    ctx: click.Context,
    scenario: str,
    runs: int,
    out_dir: Path,
    scheduler: str | None,
    workers: int | None,
    seed: int,
    methods: str,
    config_path: Path | None,
    t_start: float,
    ekf_backend: str,
    retry_failed: bool,
    run_function: str | None,
) -> None:
    """Run a Monte Carlo campaign: each run simulate -> estimate (every method) -> evaluate.

    Each run has its own seed (forecast-error realisation, turbulence, sensor biases and
    noise) and its own draw of the scenario's [dispersions] (aerodynamics of the truth
    aircraft, mass, initial conditions; defaults if the scenario declares none). Runs
    are mapped on dask.distributed; each run is saved in OUT/runs/ as it completes, so
    running the same command again resumes an interrupted campaign. Failed runs are
    recorded with their error and seed. Results: OUT/campaign.nc and OUT/summary.json
    (error statistics, median and 95th percentile; NEES/NIS against chi-square bounds).

    \b
    Examples:
      vairdata montecarlo --scenario dtft1 --runs 200 --workers 2 --out mc1
      vairdata montecarlo --scenario my.toml --runs 2000 --scheduler tcp://10.0.0.5:8786 --out mc2
    """
    from vairdata.cli import _checks
    from vairdata.montecarlo.campaign import DEFAULT_RUN_FUNCTION, CampaignSpec
    from vairdata.montecarlo.scenario_io import load_campaign_scenario

    check_campaign_inputs(scheduler, t_start, config_path, out_dir)  # before anything is written
    if _checks.is_path(scenario):
        _checks.input_file(scenario, "--scenario")
    chosen = [m.strip() for m in methods.split(",") if m.strip()]
    for m in chosen:
        if m not in _METHODS:
            raise InputError(f"unknown method {m!r} ({'|'.join(_METHODS)})", field="--methods")
    options: dict[str, Any] = {"methods": chosen, "t_start": t_start}
    if ekf_backend != "python":
        options["ekf_backend"] = ekf_backend
    if config_path is not None:
        options["config"] = _read_config(config_path)
    fn = run_function or DEFAULT_RUN_FUNCTION
    camp = load_campaign_scenario(scenario, validate=fn == DEFAULT_RUN_FUNCTION)
    spec = CampaignSpec(
        scenario=camp.scenario,
        runs=runs,
        seed=seed,
        dispersions=camp.dispersions,
        options=options,
        run_function=fn,
        name=camp.name,
        source=camp.source,
    )
    outcome = run_campaign_quietly(ctx, spec, out_dir, scheduler, workers, retry_failed)
    if not _quiet(ctx):
        click.echo(format_summary(outcome.summary))
        click.echo(
            f"{outcome.ran} runs done now, {outcome.skipped} already on disk, "
            f"in {outcome.wall_time_s:.1f} s; "
            f"results in {out_dir / 'campaign.nc'} and {out_dir / 'summary.json'}"
        )
    if outcome.summary["campaign"]["completed"] == 0:
        raise click.ClickException("every run failed (see summary.json)")


def _read_config(path: Path) -> dict[str, Any]:
    """A filter config TOML as a mapping (validated by the estimator's reader when present)."""
    import tomllib

    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError:
        raise InputError("no such file", path, "--config") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"not valid TOML: {exc}", path) from None
    data = dict(data.get("estimation", data))
    try:
        from vairdata.estimation.config import FilterConfig
    except ImportError:  # pragma: no cover
        return data
    return FilterConfig.from_mapping(data, path).to_dict()


@click.command("tune")
@click.argument("campaign_dir", metavar="CAMPAIGN_DIR", type=click.Path(path_type=Path, file_okay=False))
@click.option(
    "--out",
    "out_path",
    type=click.Path(path_type=Path, dir_okay=False),
    required=True,
    help="Filter config TOML to write (takes `vairdata estimate --config` / `montecarlo --config`).",
)
@click.option(
    "--base-config",
    type=click.Path(path_type=Path, dir_okay=False),
    default=None,
    help="Config whose other settings are kept (default: the estimator's defaults).",
)
@click.option(
    "--statistic",
    type=click.Choice(["mean", "median", "p95"]),
    default="mean",
    show_default=True,
    help="How the per-run intensities are combined over the runs.",
)
@click.option(
    "--combine",
    type=click.Choice(["mean", "max"]),
    default="mean",
    show_default=True,
    help="How the three axes are combined into the isotropic intensity.",
)
@click.option("--force", is_flag=True, help="Overwrite an existing config.")
@click.pass_context
def tune(
    ctx: click.Context,
    campaign_dir: Path,
    out_path: Path,
    base_config: Path | None,
    statistic: str,
    combine: str,
    force: bool,
) -> None:
    """Tune the process noise of the acceleration states from a campaign (paper Sec. IV.C).

    The intensity Q' of w_a,NED (Eq. 8) is the zero-frequency power spectral density of
    the campaign's acceleration-model error (aerodynamic uncertainty, surrogate error,
    gravity model, errors of angular rates, Euler angles and deflections), written as
    accel_noise_psd in a filter config.

    \b
    Examples:
      vairdata montecarlo --scenario dtft1 --runs 50 --out mc1
      vairdata tune mc1 --out tuned.toml
      vairdata montecarlo --scenario dtft1 --runs 50 --config tuned.toml --out mc1-tuned
    """
    from vairdata.cli import _checks
    from vairdata.io.netcdf import check_output
    from vairdata.montecarlo.tuning import tune_from_campaign, write_tuned_config

    check_output(out_path, force)
    _checks.input_file(base_config, "--base-config")
    result = tune_from_campaign(campaign_dir, statistic, combine)
    path = write_tuned_config(result, out_path, base_config, force=force, source=str(campaign_dir))
    if not _quiet(ctx):
        axes = ", ".join(f"{v:.4g}" for v in result.psd_axes)
        click.echo(
            f"accel_noise_psd = {result.accel_noise_psd:.4g} m^2/s^3 "
            f"({result.statistic} over {result.runs} runs; north, east, down: {axes}); written to {path}"
        )
        if result.sigma_aero_scale is not None:
            prior = ", ".join(f"{v:.3g}" for v in result.sigma_aero_scale)
            click.echo(f"sigma_aero_scale = ({prior}) (drag, side, lift: the campaign's aero dispersions)")
