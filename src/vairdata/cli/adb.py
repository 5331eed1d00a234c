"""``vairdata adb build``, ``check`` and ``calibrate``: aerodynamic databases."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import click


@click.group("adb")
def adb() -> None:
    """Build and check aerodynamic databases (ADB NetCDF files).

    \b
    Examples:
      vairdata adb build --vehicle X15 --out x15_adb.nc
      vairdata adb build --vehicle path/to/aircraft.xml --out my_adb.nc --neurons 12
      vairdata adb check x15_adb.nc --json
      vairdata adb calibrate run1/flight.nc --forecast run1/forecast.grib2 --vehicle X15 --out cal.nc
    """


@adb.command("build")
@click.option(
    "--vehicle", "vehicle_name", required=True, help="JSBSim aircraft name, aircraft XML, or ADB .nc."
)
@click.option(
    "--out", "out", required=True, type=click.Path(dir_okay=False, path_type=Path), help="Output .nc."
)
@click.option(
    "--neurons", default=8, show_default=True, type=click.IntRange(1, 256), help="Hidden tanh neurons."
)
@click.option(
    "--target",
    default=0.01,
    show_default=True,
    type=click.FloatRange(0.0, 1.0, min_open=True),
    help="Target RMS surrogate error as a fraction of each table's range (neurons grow to reach it).",
)
@click.option("--force", is_flag=True, help="Overwrite an existing output file.")
def build(vehicle_name: str, out: Path, neurons: int, target: float, force: bool) -> None:
    """Import a vehicle, train the tanh surrogates of its tables and write the ADB.

    \b
    Examples:
      vairdata adb build --vehicle X15 --out x15_adb.nc
      vairdata adb build --vehicle path/to/my_aircraft.xml --neurons 12 --out my_adb.nc --force
    """
    from vairdata.aero import load_vehicle
    from vairdata.aero.adb_file import write_adb
    from vairdata.cli import _checks
    from vairdata.io.netcdf import check_output

    check_output(out, force)  # before the work; creates nothing
    _checks.input_file(vehicle_name, "--vehicle")
    t0 = time.perf_counter()
    vehicle = load_vehicle(vehicle_name, use_bundled=False)
    vehicle.train_surrogates(neurons=neurons, target=target, only_missing=False)
    write_adb(vehicle, out, force=force)
    rows = vehicle.surrogate_report()
    click.echo(
        f"{out}: {vehicle.name}, {len(vehicle.terms)} force terms, {len(rows)} tables, "
        f"trained in {time.perf_counter() - t0:.1f} s"
    )
    for r in rows[:5]:
        click.echo(_row_text(r))


def _row_text(r: dict[str, Any]) -> str:
    grew = f" (grew from the requested count to {r['neurons']})" if r["grew"] else ""
    return (
        f"  {r['table']:<24} {'x'.join(map(str, r['shape'])):>9}  {r['neurons']:>3} neurons  "
        f"RMS {100 * r['rms_breakpoints']:.2f} % at breakpoints, {100 * r['rms_midpoints']:.2f} % at "
        f"midpoints (max {100 * max(r['max_breakpoints'], r['max_midpoints']):.2f} %)"
        + (
            f"; random points RMS {100 * r['rms_random']:.2f} %, max {100 * r['max_random']:.2f} %"
            if "rms_random" in r
            else ""
        )
        + grew
    )


@adb.command("check")
@click.argument("adb_file", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="Print the result as JSON.")
@click.option(
    "--states", default=200, show_default=True, type=click.IntRange(0), help="JSBSim comparison states."
)
@click.option(
    "--target", default=0.01, show_default=True, type=float, help="Surrogate RMS target (fraction)."
)
def check(adb_file: Path, as_json: bool, states: int, target: float) -> None:
    """Per-table surrogate error, the worst tables, and agreement with JSBSim when the source is JSBSim.

    \b
    Examples:
      vairdata adb check x15_adb.nc
      vairdata adb check x15_adb.nc --json --states 500
    """
    from vairdata.aero.adb_file import read_adb
    from vairdata.aero.jsbsim_check import compare_with_jsbsim, jsbsim_source
    from vairdata.aero.surrogate import dense_error, evaluate_fit

    vehicle = read_adb(adb_file)
    rows: list[dict[str, Any]] = []
    for tid, e in vehicle.tables.items():
        if e.net is None:
            continue
        fit = evaluate_fit(e.net, e.grid, grew=bool(e.fit and e.fit.grew))  # recomputed, not trusted
        rms_dense, max_dense = dense_error(e.net, e.grid)
        rows.append(
            {
                "table": tid,
                "inputs": e.input_names,
                "shape": list(e.grid.values.shape),
                "neurons": fit.neurons,
                "grew": fit.grew,
                "rms_breakpoints": fit.rms_breakpoints,
                "rms_midpoints": fit.rms_midpoints,
                "max_breakpoints": fit.max_breakpoints,
                "max_midpoints": fit.max_midpoints,
                "rms_random": rms_dense,
                "max_random": max_dense,
            }
        )
    rows.sort(key=lambda r: -max(r["rms_breakpoints"], r["rms_midpoints"]))
    worst = max((max(r["rms_breakpoints"], r["rms_midpoints"]) for r in rows), default=0.0)
    result: dict[str, Any] = {
        "file": str(adb_file),
        "vehicle": vehicle.name,
        "source": vehicle.source,
        "tables": len(vehicle.tables),
        "tables_without_surrogate": sorted(k for k, e in vehicle.tables.items() if e.net is None),
        "surrogate": rows,
        "worst_rms": worst,
        "target": target,
        "within_target": worst <= target,
    }
    src = jsbsim_source(vehicle)
    if src is not None and states > 0:
        root, name = src
        reps = ("table", "spline") + (("surrogate",) if not result["tables_without_surrogate"] else ())
        result["jsbsim"] = compare_with_jsbsim(vehicle, name, n=states, representations=reps, root_dir=root)
    if as_json:
        click.echo(json.dumps(result, indent=2))
        return
    click.echo(f"{adb_file}: {vehicle.name} ({vehicle.source}), {len(vehicle.tables)} tables")
    click.echo(
        f"surrogate worst RMS {100 * worst:.2f} % of range (target {100 * target:.2f} %); worst tables:"
    )
    for r in rows[:5]:
        click.echo(_row_text(r))
    if "jsbsim" in result:
        j = result["jsbsim"]
        click.echo(
            f"agreement with JSBSim forces at {j['states']} random states "
            "(|dF|/|F|, and |dc| = |dF|/(qbar S) in coefficient units):"
        )
        for rep in ("table", "spline", "surrogate"):
            if rep in j:
                r = j[rep]
                click.echo(
                    f"  {rep:<9} |dF|/|F| max {r['max_rel_error']:.3g} RMS {r['rms_rel_error']:.3g};  "
                    f"|dc| max {r['max_coefficient_error']:.3g} RMS {r['rms_coefficient_error']:.3g}"
                )


@adb.command("calibrate")
@click.argument("flights", nargs=-1, required=True, type=click.Path(dir_okay=False, path_type=Path))
@click.option("--forecast", "forecasts", multiple=True, required=True,
              help="Forecast file of the flights (one for all, or one per flight in their order; 'none': "
              "standard atmosphere, zero wind). Repeatable.")  # fmt: skip
@click.option(
    "--vehicle",
    "vehicle_name",
    required=True,
    help="The ADB to correct: JSBSim aircraft name, aircraft XML or ADB .nc (calibrated too).",
)
@click.option(
    "--out",
    "out",
    required=True,
    type=click.Path(dir_okay=False, path_type=Path),
    help="Calibrated ADB (.nc) to write.",
)
@click.option("--air-data", "air_data", type=click.Choice(["fuse", "off"]), default="fuse", show_default=True,
              help="fuse: the air-data system of every log that has one (alpha_meas, beta_meas, pt_meas, "
              "ps_meas) fused while healthy; off: the pure VAD on every flight.")  # fmt: skip
@click.option(
    "--vane-arm",
    "vane_arm",
    type=float,
    default=None,
    help="Distance of the vanes ahead of the CG, m (default: the settings' ads_vane_arm_m).",
)
@click.option(
    "--config",
    "config_path",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Filter settings (TOML; docs/estimation.md).",
)
@click.option("--t0", default=None, help="UTC origin of the time column of CSV/Parquet logs (ISO 8601).")
@click.option("--json", "as_json", is_flag=True, help="Print the result as JSON.")
@click.option("--force", is_flag=True, help="Replace an existing output file (never an input).")
def calibrate(
    flights: tuple[Path, ...], forecasts: tuple[str, ...], vehicle_name: str, out: Path, air_data: str,
    vane_arm: float | None, config_path: Path | None, t0: str | None, as_json: bool, force: bool,
) -> None:  # fmt: skip
    """Identify the ADB's drag, side-force and lift corrections from FLIGHT logs.

    Each flight is estimated with the aero-error states estimated (and its air-data system
    fused, where it has one); the flights' end-of-flight estimates are combined (the ADB
    error shared, the wind errors independent) into scale factors and their covariance,
    written as an ADB that --vehicle accepts and whose covariance becomes the filter's
    prior (docs/adb_calibration.md).

    \b
    Examples:
      vairdata adb calibrate run1/flight.nc --forecast run1/forecast.grib2 --vehicle X15 \\
          --vane-arm 8 --out x15_calibrated.nc
      vairdata adb calibrate r1/flight.nc r2/flight.nc r3/flight.nc --forecast r1/fc.grib2 \\
          --forecast r2/fc.grib2 --forecast r3/fc.grib2 --vehicle X15 --air-data off --out cal.nc
    """
    from vairdata.adb_calibration import calibrate as run_calibration
    from vairdata.adb_calibration import has_ads, summary_lines
    from vairdata.aero import load_vehicle
    from vairdata.aero.adb_file import write_adb
    from vairdata.cli import _checks
    from vairdata.cli.estimate import _check_ads_columns, _refuse_overwriting_an_input
    from vairdata.errors import InputError
    from vairdata.estimation.config import FilterConfig
    from vairdata.io.flight_log import check_vehicle_columns, read_flight_log
    from vairdata.io.forecast import open_forecast
    from vairdata.io.netcdf import check_output

    check_output(out, force)  # before the work; creates nothing
    real_forecasts = [f for f in forecasts if f not in ("none", "")]
    _refuse_overwriting_an_input(out, *flights, *real_forecasts, config_path, vehicle_name)
    if len(forecasts) not in (1, len(flights)):
        raise InputError(f"{len(forecasts)} forecasts for {len(flights)} flights: give one for all or one "
                         "per flight", None, "--forecast")  # fmt: skip
    for f in flights:
        _checks.input_file(f)
    for fc in real_forecasts:
        _checks.input_file(fc, "--forecast")
    _checks.input_file(config_path, "--config")
    _checks.input_file(vehicle_name, "--vehicle")
    _checks.iso_t0(t0, flights[0])
    if vane_arm is not None:
        _checks.finite_option(vane_arm, "--vane-arm")
    config = FilterConfig.from_toml(config_path) if config_path is not None else FilterConfig()
    explicit = _explicit_keys(config_path)
    if vane_arm is not None:
        config = config.replace(ads_vane_arm_m=vane_arm)
    vehicle = load_vehicle(vehicle_name)
    runs = []
    per_flight = list(forecasts) if len(forecasts) == len(flights) else [forecasts[0]] * len(flights)
    for path, fc in zip(flights, per_flight, strict=True):  # every input read and checked before any filter
        log_ds = read_flight_log(path, t0=t0)
        log_ds.attrs.setdefault("source_path", str(path))
        check_vehicle_columns(log_ds, vehicle, path, controls=True)
        if air_data == "fuse" and has_ads(log_ds):
            _check_ads_columns(log_ds, path, config.ads_vane_arm_m, "fuse")
        field = open_forecast(None if fc in ("none", "") else fc, crop_to=log_ds)
        runs.append((str(path), log_ds, field))
    t_start = time.perf_counter()
    new_vehicle, cal, corrections = run_calibration(runs, vehicle, config, air_data, explicit)
    write_adb(new_vehicle, out, force=force)
    if as_json:
        click.echo(json.dumps({
            "out": str(out), "vehicle": new_vehicle.name, "axes": ["drag", "side", "lift"],
            "scale": [float(v) for v in cal.scale], "sigma": [float(v) for v in cal.sigma],
            "covariance": [[float(v) for v in row] for row in cal.covariance],
            "flights": [c.to_json() for c in corrections], "consistency": cal.consistency,
        }, indent=2))  # fmt: skip
        return
    took = time.perf_counter() - t_start
    click.echo(f"{out}: {new_vehicle.name} calibrated from {len(corrections)} flight(s) in {took:.1f} s "
               "(ADB errors at the end of flight, 1-sigma):")  # fmt: skip
    for line in summary_lines(corrections, cal):
        click.echo(line)
    for axis, c in cal.consistency.items():
        if c["p"] < 0.01:
            click.echo(f"  warning: the flights disagree on the {axis} more than their 1-sigma allow "
                       f"(chi2 {c['chi2']:.1f} on {c['dof']:.0f} dof, p = {c['p']:.2g}): is the ADB error "
                       "shared (one configuration)?", err=True)  # fmt: skip


def _explicit_keys(config_path: Path | None) -> set[str]:
    """The settings the ``--config`` file names itself (already read and checked)."""
    if config_path is None:
        return set()
    import tomllib

    with open(config_path, "rb") as fh:
        data = tomllib.load(fh)
    table = data.get("estimation", data)
    return set(table) if isinstance(table, dict) else set()
