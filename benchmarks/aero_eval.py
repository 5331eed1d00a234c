"""Speed of the force coefficients and their derivatives (the EKF calls this at 100 Hz+).

Usage: .venv/bin/python benchmarks/aero_eval.py [VEHICLE]
Prints microseconds per call for N = 1 (one filter step) and N = 1000 (a batch).
"""

from __future__ import annotations

import sys
import time

import numpy as np

from vairdata.aero import AeroState, load_vehicle


def state(vehicle, n: int, rng: np.random.Generator) -> AeroState:
    return AeroState(
        alpha=rng.uniform(-0.05, 0.2, n),
        beta=rng.uniform(-0.05, 0.05, n),
        mach=rng.uniform(0.3, 2.0, n),
        tas=rng.uniform(100, 600, n),
        altitude=rng.uniform(3000, 20000, n),
        p=rng.uniform(-0.1, 0.1, n),
        q=rng.uniform(-0.1, 0.1, n),
        r=rng.uniform(-0.1, 0.1, n),
        controls={c: rng.uniform(-0.1, 0.1, n) for c in vehicle.control_names},
    )


def main() -> None:
    name = sys.argv[1] if len(sys.argv) > 1 else "X15"
    v = load_vehicle(name)
    if any(e.net is None for e in v.tables.values()):
        v.train_surrogates()
    rng = np.random.default_rng(0)
    print(f"{name}: {len(v.terms)} force terms, {len(v.tables)} tables")
    for n in (1, 1000):
        s = state(v, n, rng)
        for rep in ("surrogate", "spline", "table"):
            v.force_coefficients(s, rep)
            reps = 300 if n == 1 else 10
            best = []
            for _ in range(7):  # best of 7 batches: the machine is shared
                t0 = time.perf_counter()
                for _ in range(reps):
                    v.force_coefficients(s, rep)
                best.append((time.perf_counter() - t0) / reps)
            dt = min(best)
            print(f"  N={n:<5} {rep:<9} {dt * 1e6:9.1f} us/call  ({dt * 1e6 / n:8.2f} us/sample)")


if __name__ == "__main__":
    main()
