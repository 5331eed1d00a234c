"""``vairdata estimate``: air data from a flight log, a forecast and a vehicle model."""

from __future__ import annotations

import logging
import os
from pathlib import Path

import click

log = logging.getLogger(__name__)


@click.command("estimate")
@click.argument("flight", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--forecast", "forecast_path", type=str, default=None,
              help="Forecast file (GRIB1/2, ERA5 NetCDF, sounding); 'none' or omitted: standard atmosphere, "
              "zero wind.")
@click.option("--vehicle", required=True, help="JSBSim aircraft name, aircraft XML, or vairdata ADB (.nc).")
@click.option("--method", type=click.Choice(["ekf", "smoother", "basic", "zero-wind"]), default="ekf",
              show_default=True, help="Estimator.")
@click.option("--out", "out_path", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help="Output NetCDF (contract 'Estimate').")
@click.option("--config", "config_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Filter settings (TOML; see docs/estimation.md).")
@click.option("--member", default=None,
              help="Ensemble GRIB: member number, 'mean' (default) or 'spread' (the mean, and the members' "
              "spread along the flight as the wind-error RMS).")
@click.option("--t0", default=None, help="UTC origin of the time column of a CSV/Parquet log (ISO 8601).")
@click.option("--force", is_flag=True, help="Replace an existing output file.")
def estimate(
    flight: Path,
    forecast_path: str | None,
    vehicle: str,
    method: str,
    out_path: Path,
    config_path: Path | None,
    t0: str | None,
    force: bool,
    member: str | None = None,
) -> None:
    """Estimate alpha, beta, Mach, TAS (with 1-sigma) and the other air data of FLIGHT.

    \b
    Example:
      vairdata estimate run1/flight.nc --forecast run1/forecast.grib2 \\
          --vehicle X15 --method ekf --out run1/ekf.nc
    """
    from vairdata.aero import load_vehicle
    from vairdata.cli import _checks
    from vairdata.estimation.api import estimate as run_estimate
    from vairdata.estimation.config import FilterConfig
    from vairdata.io.flight_log import check_vehicle_columns, read_flight_log
    from vairdata.io.forecast import open_forecast
    from vairdata.io.netcdf import check_output, write_netcdf_atomic

    check_output(out_path, force)  # fail before the work, not after; creates nothing
    _refuse_overwriting_an_input(out_path, flight, forecast_path, config_path, vehicle)
    _checks.input_file(flight)
    _checks.input_file(forecast_path, "--forecast")
    _checks.input_file(config_path, "--config")
    _checks.input_file(vehicle, "--vehicle")
    _checks.iso_t0(t0, flight)
    config = FilterConfig.from_toml(config_path) if config_path is not None else FilterConfig()
    log_ds = read_flight_log(flight, t0=t0)
    log_ds.attrs.setdefault("source_path", str(flight))
    # only the flight's region and time window are read (a global file stays in bounds)
    member_arg = int(member) if member is not None and member.lstrip("-").isdigit() else member
    field = open_forecast(None if forecast_path in (None, "none", "") else forecast_path, crop_to=log_ds,
                          member=member_arg)
    veh = load_vehicle(vehicle)
    check_vehicle_columns(log_ds, veh, flight)  # p, q, r only where the vehicle's model reads them
    ds = run_estimate(log_ds, field, veh, method=method, config=config)
    ds.attrs["source_flight"] = str(flight)
    ds.attrs["source_forecast"] = str(forecast_path or "none")
    ds.attrs["vehicle"] = str(vehicle)
    write_netcdf_atomic(ds, out_path, force=force)
    n_flag = int((ds["quality"].values != 0).sum()) if "quality" in ds else 0
    click.echo(f"{method}: {ds.sizes['time']} samples -> {out_path} ({n_flag} flagged in 'quality')")


def _refuse_overwriting_an_input(out_path: Path, *inputs: object) -> None:
    """An input is never overwritten, not even with ``--force`` (docs/reliability.md)."""
    from vairdata.errors import InputError

    if not out_path.exists():
        return
    for source in inputs:
        if source is None or not Path(str(source)).exists():
            continue
        if os.path.samefile(str(source), out_path):
            raise InputError("is an input of this command and is never overwritten; choose another --out",
                             out_path, "--out")
