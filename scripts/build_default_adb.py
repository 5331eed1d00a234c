"""Build the shipped, pre-trained ADB of the default vehicle (X15).

Usage::

    .venv/bin/python scripts/build_default_adb.py [--out src/vairdata/data/X15_adb.nc]

The result is deterministic (seeded initial weights, Levenberg-Marquardt training);
``tests/integration/test_aero_default_adb.py`` checks that regenerating it reproduces
the shipped file. Shipping it keeps ``vairdata demo`` well under its time budget.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from vairdata.aero import bundled_adb_path, load_vehicle
from vairdata.aero.adb_file import write_adb

DEFAULT_VEHICLE = "X15"


def build(out: Path, vehicle: str = DEFAULT_VEHICLE, neurons: int = 8, target: float = 0.01) -> Path:
    """Import ``vehicle`` from JSBSim, train its surrogates, write ``out`` (overwriting)."""
    v = load_vehicle(vehicle, use_bundled=False)
    v.train_surrogates(neurons=neurons, target=target, only_missing=False)
    return write_adb(v, out, force=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=bundled_adb_path(DEFAULT_VEHICLE))
    args = ap.parse_args()
    t0 = time.perf_counter()
    path = build(args.out)
    print(f"wrote {path} in {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
