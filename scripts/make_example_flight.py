"""Write an example flight log as a real flight gives it: a CSV, measured vanes, no truth.

Usage::

    python scripts/make_example_flight.py --out my-flight [--seed 1] [--force]

Writes ``my-flight/flight.csv`` (time in seconds since the UTC origin it prints, every
other column in the data contract's units, see docs/own-flight.md) and
``my-flight/forecast.grib2``, the forecast that matches the flight (standing in for the
file one downloads with the request of ``vairdata forecast request``). The flight is
vairdata's DTFT1-like drop of the X-15 on JSBSim (scenario ``dtft1``), with its sensor
errors; the truth is not written. The columns ``p``, ``q``, ``r`` are left out: the X-15's
aerodynamic model does not read the angular rates, so ``vairdata estimate`` does without
them. Deterministic for a given seed.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

LEFT_OUT = ("p", "q", "r")
"""Columns not written: the X-15 model does not use them."""


def make(out: Path, seed: int = 1, force: bool = False) -> tuple[Path, str]:
    """Write ``out/flight.csv`` and ``out/forecast.grib2``; return the CSV and its UTC origin."""
    from vairdata.simulation.simulate import simulate, write_result

    csv, grib = out / "flight.csv", out / "forecast.grib2"
    for path in (csv, grib):
        if path.exists() and not force:
            raise SystemExit(f"{path} exists; use --force to replace it")
    sim = simulate("dtft1", seed)
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        files = write_result(sim, tmp)
        shutil.copyfile(files["forecast"], grib)
    flight = sim.flight.drop_vars([n for n in LEFT_OUT if n in sim.flight])
    frame = flight.reset_coords(drop=True).to_dataframe().reset_index()
    frame.to_csv(csv, index=False, float_format="%.10g")
    return csv, str(sim.flight.attrs["time_origin"])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("my-flight"), help="folder to write (created)")
    parser.add_argument("--seed", type=int, default=1, help="seed of the simulated flight")
    parser.add_argument("--force", action="store_true", help="replace existing files")
    args = parser.parse_args(argv)
    csv, origin = make(args.out, args.seed, args.force)
    print(f"{csv}: time in s since {origin} (give it as --t0); forecast: {args.out / 'forecast.grib2'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
