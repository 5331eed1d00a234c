"""``vairdata estimate``: air data from a flight log, a forecast and a vehicle model."""

from __future__ import annotations

import logging
import os
from pathlib import Path
from typing import Any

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
@click.option("--assume", "assume", multiple=True, metavar="NAME=VALUE",
              help="A control the vehicle's force model reads and the log lacks, held at VALUE rad "
                   "(e.g. --assume delta_left_aileron=0); repeatable.")
@click.option("--upper-atmosphere", "upper", is_flag=True,
              help="Continue the forecast above its top into NRLMSIS 2.1 and a zero-mean wind "
                   "climatology, with their growing sigmas and a density-error state (a reentry; "
                   "docs/upper_atmosphere.md).")
@click.option("--space-weather", "space_weather", default="150,150,4", show_default=True,
              metavar="F107,F107A,AP", help="NRLMSIS indices with --upper-atmosphere (never looked up).")
@click.option("--air-data", "air_data", type=click.Choice(["off", "monitor", "fuse"]), default="off",
              show_default=True,
              help="off: the pure VAD. monitor: the pure VAD, then each air-data-system column of the log "
              "(alpha_meas, beta_meas, pt_meas, ps_meas) checked against it: ads_quality and "
              "ads_fault_time_<column>. fuse: the ADS fused in the filter while healthy, a faulty "
              "sensor excluded (method ekf; docs/air_data_system.md).")
@click.option("--vane-arm", "vane_arm", type=float, default=None,
              help="With --air-data monitor or fuse: distance of the vanes ahead of the CG, m (default 0, or "
              "the settings' ads_vane_arm_m with fuse).")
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
    assume: tuple[str, ...] = (),
    upper: bool = False,
    space_weather: str = "150,150,4",
    air_data: str = "off",
    vane_arm: float | None = None,
) -> None:
    """Estimate alpha, beta, Mach, TAS (with 1-sigma) and the other air data of FLIGHT.

    \b
    Example:
      vairdata estimate run1/flight.nc --forecast run1/forecast.grib2 \\
          --vehicle X15 --method ekf --out run1/ekf.nc
    """
    from vairdata.io.grib_check import start_grib_check

    # the GRIB decoder pre-check (a child process, issue 22) runs while the libraries are
    # imported and the log is read; the read waits for its verdict
    start_grib_check(None if forecast_path in (None, "none", "") else forecast_path)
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
    if upper:
        field = _upper_atmosphere(field, space_weather)
        if not _sets(config_path, "density_error"):  # a reentry: carry the density error
            config = config.replace(density_error=True)
    veh = load_vehicle(vehicle)
    if not _sets(config_path, "sigma_aero_scale"):  # a calibrated ADB's covariance is the aero prior
        config = config.with_adb_prior(veh)
    log_ds = _assumed_controls(log_ds, assume, veh, flight)
    # p, q, r where the vehicle's model reads them; the force model's controls for the filters
    check_vehicle_columns(log_ds, veh, flight, controls=method in ("ekf", "smoother"))
    if air_data in ("monitor", "fuse"):
        _check_ads_columns(log_ds, flight, 0.0 if vane_arm is None else vane_arm, air_data)
    if air_data == "fuse":
        if method != "ekf":
            from vairdata.errors import InputError

            raise InputError(f"--air-data fuse needs --method ekf, got {method!r}", None, "--air-data")
        arm = config.ads_vane_arm_m if vane_arm is None else vane_arm
        config = config.replace(ads_fuse=True, ads_vane_arm_m=arm)
    ds = run_estimate(log_ds, field, veh, method=method, config=config)
    if air_data == "monitor":
        from vairdata.estimation.ads_monitor import MonitorConfig, add_monitor

        ds = add_monitor(log_ds, ds, MonitorConfig(vane_arm_m=0.0 if vane_arm is None else vane_arm))
    ds.attrs["source_flight"] = str(flight)
    ds.attrs["source_forecast"] = str(forecast_path or "none")
    ds.attrs["vehicle"] = str(vehicle)
    write_netcdf_atomic(ds, out_path, force=force)
    n_flag = int((ds["quality"].values != 0).sum()) if "quality" in ds else 0
    click.echo(f"{method}: {ds.sizes['time']} samples -> {out_path} ({n_flag} flagged in 'quality')")


def _sets(config_path: Path | None, key: str) -> bool:
    """Whether the ``--config`` file sets ``key`` itself (already read and checked)."""
    if config_path is None:
        return False
    import tomllib

    with open(config_path, "rb") as fh:
        data = tomllib.load(fh)
    table = data.get("estimation", data)
    return isinstance(table, dict) and key in table


def _upper_atmosphere(field: Any, text: str) -> Any:
    """``field`` continued by NRLMSIS with the ``--space-weather F107,F107A,AP`` indices."""
    from vairdata.atmosphere.upper import SpaceWeather, UpperAtmosphereField
    from vairdata.errors import InputError

    parts = text.split(",")
    try:
        values = [float(x) for x in parts]
    except ValueError:
        values = []
    if len(values) != 3:
        raise InputError(f"needs F107,F107A,AP (three numbers), got {text!r}", field="--space-weather")
    try:
        sw = SpaceWeather(f107=values[0], f107a=values[1], ap=values[2])
    except InputError as exc:
        raise InputError(exc.reason, field="--space-weather") from None
    return UpperAtmosphereField(field, sw)


def _assumed_controls(log_ds: Any, assume: tuple[str, ...], vehicle: Any, flight: Path) -> Any:
    """The log with a constant column (rad) for each ``--assume NAME=VALUE``."""
    import math

    import numpy as np

    from vairdata.errors import InputError

    known = tuple(getattr(vehicle, "control_names", ()))
    for item in assume:
        name, sep, text = item.partition("=")
        name = name.strip()
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not sep or not math.isfinite(value):
            raise InputError(f"needs NAME=VALUE with a finite value in rad, got {item!r}", field="--assume")
        if name not in known:
            raise InputError(
                f"{name!r} is not a control of the vehicle's force model (its controls: "
                f"{', '.join(known) or 'none'})", field="--assume",
            )  # fmt: skip
        if name in log_ds.variables:
            raise InputError(f"the log has the column {name!r}: nothing to assume", flight, "--assume")
        n = log_ds.sizes["time"]
        log_ds = log_ds.assign({name: (("time",), np.full(n, value), {"units": "rad",
                                "comment": "assumed (--assume), not measured"})})
    return log_ds


def _check_ads_columns(log_ds: Any, flight: Path, vane_arm: float, mode: str = "monitor") -> None:
    from vairdata.errors import InputError
    from vairdata.io.variables import ADS_COLUMNS

    if not any(c in log_ds for c in ADS_COLUMNS):
        raise InputError(f"--air-data {mode} needs at least one of {', '.join(ADS_COLUMNS)}", flight,
                         "alpha_meas")  # fmt: skip
    if mode == "fuse" and vane_arm < 0:
        raise InputError(f"must be >= 0 with --air-data fuse, got {vane_arm:g}", None, "--vane-arm")
    if not (abs(vane_arm) <= 100.0):
        raise InputError(f"must be within [-100, 100] m, got {vane_arm:g}", None, "--vane-arm")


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
