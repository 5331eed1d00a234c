"""``vairdata forecast-error fit``: fit the forecast wind-error model (Eq. 1) to data."""

from __future__ import annotations

from pathlib import Path

import click

from vairdata.errors import InputError


@click.group("forecast-error")
def forecast_error() -> None:
    """Characterise the forecast's wind error (paper Sec. III.A, Eq. 1).

    \b
    Example:
      vairdata forecast-error fit --pairs pairs.txt --lat 39.9 --lon 9.7 --out err.json
    """


def _read_pairs_file(path: Path) -> list[tuple[str, str]]:
    pairs = []
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError as exc:
        raise InputError(f"cannot read: {exc}", path, "--pairs") from None
    for i, line in enumerate(lines, 1):
        text = line.split("#", 1)[0].strip()
        if not text:
            continue
        parts = text.replace(",", " ").split()
        if len(parts) != 2:
            raise InputError(f"line {i}: expected 'FORECAST ANALYSIS', got {line!r}", path, "--pairs")
        a, b = (p if Path(p).is_absolute() else str(path.parent / p) for p in parts)
        pairs.append((a, b))
    return pairs


@forecast_error.command("fit")
@click.option(
    "--pair",
    "pairs",
    nargs=2,
    multiple=True,
    metavar="FORECAST ANALYSIS",
    help="A forecast file and the analysis (or sounding) valid at the same time; repeatable.",
)
@click.option(
    "--pairs",
    "pairs_file",
    type=click.Path(path_type=Path, dir_okay=False),
    default=None,
    help="Text file with one 'FORECAST ANALYSIS' pair per line (relative paths from the file).",
)
@click.option(
    "--lat", "lats", type=float, multiple=True, help="Latitude of a column to sample (deg); repeatable."
)
@click.option(
    "--lon", "lons", type=float, multiple=True, help="Longitude of a column to sample (deg); repeatable."
)
@click.option(
    "--max-columns",
    type=click.IntRange(min=1),
    default=100,
    show_default=True,
    help="Without --lat/--lon: at most this many grid columns per file.",
)
@click.option("--alt-min", type=float, default=2000.0, show_default=True, help="Lowest altitude, m.")
@click.option("--alt-max", type=float, default=25000.0, show_default=True, help="Highest altitude, m.")
@click.option("--alt-step", type=float, default=250.0, show_default=True, help="Altitude step, m.")
@click.option(
    "--max-separation",
    type=float,
    default=15000.0,
    show_default=True,
    help="Largest altitude separation fitted, m.",
)
@click.option(
    "--out",
    "out_path",
    type=click.Path(path_type=Path, dir_okay=False),
    required=True,
    help="JSON file of the fit (sigma, H, the experimental autocorrelation).",
)
@click.option(
    "--figure",
    "figure_path",
    type=click.Path(path_type=Path, dir_okay=False),
    default=None,
    help="Figure of the fit (default: OUT with .png).",
)
@click.option("--force", is_flag=True, help="Overwrite existing outputs.")
@click.pass_context
def fit(
    ctx: click.Context,
    pairs: tuple[tuple[str, str], ...],
    pairs_file: Path | None,
    lats: tuple[float, ...],
    lons: tuple[float, ...],
    max_columns: int,
    alt_min: float,
    alt_max: float,
    alt_step: float,
    max_separation: float,
    out_path: Path,
    figure_path: Path | None,
    force: bool,
) -> None:
    """Fit sigma and H of Eq. 1, R(xi) = sigma^2 exp(-|xi|/H), east and north.

    Each pair gives the error analysis - forecast on a regular altitude grid, for every
    valid time the two files share and every sampled column; the experimental
    autocorrelation against the altitude separation is fitted by least squares.

    \b
    Examples:
      vairdata forecast-error fit --pair fc_2007022318.grib2 an_2007022412.grib2 --out err.json
      vairdata forecast-error fit --pairs pairs.txt --lat 39.9 --lon 9.7 --out err.json
    """
    import numpy as np

    from vairdata.cli import _checks
    from vairdata.io.netcdf import check_output
    from vairdata.montecarlo.forecast_error_fit import fit_profiles, plot_fit, profiles_from_pairs, write_fit

    all_pairs = list(pairs) + (_read_pairs_file(pairs_file) if pairs_file else [])
    if not all_pairs:
        raise InputError("give at least one --pair FORECAST ANALYSIS (or --pairs FILE)", field="--pair")
    if len(lats) != len(lons):
        raise InputError("give as many --lon as --lat", field="--lon")
    if not (alt_step > 0 and alt_max > alt_min):
        raise InputError("need --alt-step > 0 and --alt-max > --alt-min", field="--alt-step")
    figure = figure_path or out_path.with_suffix(".png")
    check_output(out_path, force)  # before the work; creates nothing
    check_output(figure, force)
    _checks.input_file(pairs_file, "--pairs")
    for a, b in all_pairs:
        _checks.input_file(a, "--pair")
        _checks.input_file(b, "--pair")
    alt = alt_min + alt_step * np.arange(int((alt_max - alt_min) // alt_step) + 1)
    de, dn, sources = profiles_from_pairs(
        all_pairs, alt, list(lats) if lats else None, list(lons) if lons else None, max_columns
    )
    result = fit_profiles(de, dn, alt_step, max_separation, sources)
    write_fit(result, out_path, force=force)
    plot_fit(result, figure)
    quiet = bool(ctx.obj.get("quiet")) if isinstance(ctx.obj, dict) else False
    if not quiet:
        click.echo(
            f"east:  sigma = {result.sigma_east:.3f} m/s, H = {result.scale_east_m:.0f} m\n"
            f"north: sigma = {result.sigma_north:.3f} m/s, H = {result.scale_north_m:.0f} m\n"
            f"from {result.profiles} profiles of {len(sources)} pairs; written to {out_path} and {figure}"
        )
