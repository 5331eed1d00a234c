"""``vairdata evaluate``: error statistics of an estimate against the truth."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import click


def _json_safe(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


@click.command("evaluate")
@click.argument("estimate_path", metavar="ESTIMATE", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--truth", "truth_path", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help="Truth NetCDF (from 'vairdata simulate').")
@click.option("--t-start", default=15.0, show_default=True, type=float,
              help="Ignore the first seconds of the log.")
@click.option("--json", "as_json", is_flag=True, help="Print JSON (SI units, angles in rad).")
def evaluate(estimate_path: Path, truth_path: Path, t_start: float, as_json: bool) -> None:
    """RMS and max error, and the share of samples within 2 sigma, for alpha, beta, Mach and TAS.

    \b
    Example:
      vairdata evaluate run1/ekf.nc --truth run1/truth.nc --json
    """
    from vairdata.errors import InputError
    from vairdata.estimation.metrics import evaluate as run_evaluate
    from vairdata.estimation.metrics import format_table
    from vairdata.io.netcdf import open_time_series

    est = open_time_series(estimate_path)
    truth = open_time_series(truth_path)
    try:
        result = run_evaluate(est, truth, t_start=t_start)
    except InputError as exc:
        path = truth_path if "truth" in exc.reason else estimate_path
        raise InputError(exc.reason, path, exc.field) from None
    if as_json:
        click.echo(json.dumps(_json_safe(result), indent=2))
    else:
        click.echo(format_table(result))
