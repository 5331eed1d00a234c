"""``vairdata adb build`` and ``vairdata adb check``: aerodynamic databases."""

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
