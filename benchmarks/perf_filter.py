"""Filter performance figures (the same as ``vairdata bench``), written to a JSON file.

Usage::

    .venv/bin/python benchmarks/perf_filter.py [--quick] [--no-hour] [--out perf.json]

Run it on an otherwise idle machine: the rates use the process CPU time, but the
streaming latency percentiles and the start-up figures are wall clock. (The batch
figures of the lockstep lanes went with them on 22 Dec 2026, issue 19.)
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from vairdata.cli.bench import _report, measure


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--no-hour", action="store_true")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    res = measure(quick=args.quick, hour=not args.no_hour)
    print(_report(res))
    if args.out is not None:
        args.out.write_text(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
