"""vairdata.aero: the aerodynamic database (ADB) of a vehicle.

>>> from vairdata.aero import load_vehicle                    # doctest: +SKIP
>>> vehicle = load_vehicle("X15")  # JSBSim name, aircraft XML, or our ADB .nc
>>> coeffs = vehicle.force_coefficients(state, representation="surrogate")

See :mod:`vairdata.aero.vehicle` and docs/adb.md.
"""

from __future__ import annotations

from pathlib import Path

from vairdata.aero.vehicle import REPRESENTATIONS, AeroCoefficients, AeroState, Vehicle

__all__ = ["REPRESENTATIONS", "AeroCoefficients", "AeroState", "Vehicle", "bundled_adb_path", "load_vehicle"]

_DATA = Path(__file__).resolve().parent.parent / "data"


def bundled_adb_path(name: str) -> Path:
    """Where the shipped, pre-trained ADB of a bundled vehicle lives (may not exist)."""
    return _DATA / f"{name}_adb.nc"


def load_vehicle(name_or_path: str | Path, *, use_bundled: bool = True) -> Vehicle:
    """Load a vehicle.

    Parameters
    ----------
    name_or_path
        A JSBSim aircraft bundled with JSBSim (``"X15"``), a path to an aircraft XML,
        or a path to an ADB NetCDF file of ours (``.nc``).
    use_bundled
        For a bundled name with a shipped pre-trained ADB (``vairdata/data/<name>_adb.nc``,
        see ``scripts/build_default_adb.py``), read that instead of importing and training.

    Raises
    ------
    vairdata.errors.InputError
        Unknown vehicle, malformed or unsupported file (naming the file, element and line).
    """
    from vairdata.aero.vehicle import load_vehicle_path

    if use_bundled and isinstance(name_or_path, str) and not Path(name_or_path).suffix:
        shipped = bundled_adb_path(name_or_path)
        if shipped.is_file():
            return load_vehicle_path(shipped)
    return load_vehicle_path(name_or_path)
