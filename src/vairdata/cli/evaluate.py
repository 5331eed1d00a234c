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


def _on_the_estimate_clock(
    est: Any, truth: Any, estimate_path: Path, truth_path: Path, t_start: float
) -> Any:
    """The truth with its time counted from the estimate's origin; refuse axes that do not overlap.

    The two files may have different origins (``time`` units ``seconds since ...``): they are
    compared in absolute time, so another flight's truth is refused instead of compared.
    """
    import numpy as np

    from vairdata.errors import InputError
    from vairdata.io.netcdf import absolute_time, iso_utc, time_origin

    a_est, a_true = absolute_time(est), absolute_time(truth)
    if a_est.size == 0 or a_true.size == 0:
        raise InputError("no samples", estimate_path if a_est.size == 0 else truth_path, "time")
    if a_est[-1] < a_true[0] or a_est[0] > a_true[-1]:
        raise InputError(
            f"the time axes do not overlap: estimate {iso_utc(a_est[0])} to {iso_utc(a_est[-1])}, "
            f"truth {iso_utc(a_true[0])} to {iso_utc(a_true[-1])} (another flight's truth?)",
            truth_path, "time",
        )  # fmt: skip
    t_est = np.asarray(est["time"].values, dtype=float)
    if not t_est[-1] >= t_est[0] + t_start:
        raise InputError(
            f"no estimate sample after --t-start {t_start:g} s "
            f"(the estimate lasts {t_est[-1] - t_est[0]:.1f} s)",
            estimate_path, "--t-start",
        )  # fmt: skip
    shift = (time_origin(truth) - time_origin(est)).total_seconds()
    if shift == 0.0:
        return truth
    out = truth.copy()
    out["time"] = ("time", np.asarray(truth["time"].values, dtype=float) + shift, truth["time"].attrs)
    out.attrs["time_origin"] = est.attrs["time_origin"]
    return out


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
    from vairdata.cli import _checks
    from vairdata.errors import InputError
    from vairdata.estimation.metrics import evaluate as run_evaluate
    from vairdata.estimation.metrics import format_table
    from vairdata.io.netcdf import open_time_series

    _checks.finite_option(t_start, "--t-start")
    _checks.input_file(estimate_path)
    _checks.input_file(truth_path, "--truth")
    est = open_time_series(estimate_path)
    truth = open_time_series(truth_path)
    truth = _on_the_estimate_clock(est, truth, estimate_path, truth_path, t_start)
    try:
        result = run_evaluate(est, truth, t_start=t_start)
    except InputError as exc:
        path = truth_path if "truth" in exc.reason else estimate_path
        raise InputError(exc.reason, path, exc.field) from None
    if as_json:
        click.echo(json.dumps(_json_safe(result), indent=2))
    else:
        click.echo(format_table(result))
