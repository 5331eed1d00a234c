"""How often can an honest estimator be at most the basic VAD's error on a single flight?

Issue 20 asks the EKF's Mach and TAS RMS to be at most the basic VAD's on 95 % of flights.
The basic VAD's TAS error is the forecast's along-track wind error (a Gauss-Markov process in
altitude, Eq. 1-2) plus turbulence; the EKF improves on it by a factor ``r`` (posterior over
prior 1-sigma). On one flight both errors are single realisations, so even an optimal,
honest estimator loses to the basic VAD on some flights: often where the flight spans few
correlation lengths of the wind error (a glide at constant altitude spans less than one)
and where ``r`` is near 1.

Part 1 (idealised): a unit Gauss-Markov error along ``n`` correlation lengths, 200 steps, a
causal Kalman filter with measurements whose noise makes its steady posterior 1-sigma ``r``;
the share of flights whose RMS error is at most the prior's (the basic VAD's).

Part 2 (campaign): from a ``benchmarks/drag_drift_study.py --json`` file, per trajectory family
the observed share of flights at most the basic VAD's in TAS against the idealised share for
each flight's own stated ``r`` (RMS TAS sigma of the EKF over the basic VAD's) and its
altitude span over the wind error's correlation length; and, for the consider lift, the
flights whose alpha is more than half the basic VAD's against the size of their lift error.

Run::

    python benchmarks/drag_drift_study.py --seeds 4 --config base= --json /tmp/base.json
    python benchmarks/basic_comparison_floor.py --study /tmp/base.json [--variant base]
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

STEPS = 200


def _noise_for(r: float, phi: float) -> float:
    """Measurement variance giving a steady posterior variance ``r^2`` (unit prior)."""
    q = 1.0 - phi**2
    lo, hi = 1e-10, 1e10
    for _ in range(200):
        R = math.sqrt(lo * hi)
        P = 1.0
        for _ in range(400):
            Pm = phi**2 * P + q
            P = Pm * R / (Pm + R)
        lo, hi = (R, hi) if P < r * r else (lo, R)
    return math.sqrt(lo * hi)


def win_share(r: float, n_corr: float, flights: int, rng: np.random.Generator) -> float:
    """Share of flights whose filtered RMS error is at most the prior's (part 1)."""
    n_corr = max(n_corr, 1e-3)
    phi = math.exp(-n_corr / STEPS)
    q = 1.0 - phi**2
    R = _noise_for(min(max(r, 0.02), 0.999), phi)
    w = np.empty((flights, STEPS))
    w[:, 0] = rng.standard_normal(flights)
    for k in range(1, STEPS):
        w[:, k] = phi * w[:, k - 1] + math.sqrt(q) * rng.standard_normal(flights)
    y = w + math.sqrt(R) * rng.standard_normal((flights, STEPS))
    x = np.zeros(flights)
    P = 1.0
    err = np.empty_like(w)
    for k in range(STEPS):
        x, P = phi * x, phi**2 * P + q
        K = P / (P + R)
        x = x + K * (y[:, k] - x)
        P *= 1.0 - K
        err[:, k] = w[:, k] - x
    return float(np.mean(np.sqrt(np.mean(err**2, 1)) <= np.sqrt(np.mean(w**2, 1))))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--study", type=Path, default=None, help="drag_drift_study.py --json output")
    ap.add_argument("--variant", default="base")
    ap.add_argument("--wind-scale-m", type=float, default=3000.0, help="the wind error's correlation length")
    ap.add_argument("--flights", type=int, default=2000, help="idealised flights per cell")
    args = ap.parse_args()
    rng = np.random.default_rng(20261222)
    rs = (0.3, 0.5, 0.65, 0.8, 0.9)
    print("Part 1: share of flights with RMS error <= the prior's, optimal filter, posterior/prior sigma r")
    print("n_corr " + " ".join(f"r={r:<5}" for r in rs))
    for n in (0.3, 1.0, 3.0, 5.0, 10.0):
        print(f"{n:6.1f} " + " ".join(f"{win_share(r, n, args.flights, rng):7.3f}" for r in rs))
    if args.study is None:
        return
    rows: list[dict[str, Any]] = json.loads(args.study.read_text())
    v = args.variant
    print(f"\nPart 2: {args.study} ({len(rows)} flights), variant {v!r}, TAS at most the basic VAD's")
    print("family          flights  observed  idealised  mean r  mean n_corr")
    fams: dict[str, list[tuple[bool, float]]] = {}
    for row in rows:
        b, e = row["basic"], row[v]
        r = e["sigma_tas"] / b["sigma_tas"]
        n = row["alt_span_m"] / args.wind_scale_m
        fams.setdefault(row["flight"]["family"], []).append((e["tas"] <= b["tas"], r, n))  # type: ignore[arg-type]
    total_obs, total_ideal = 0.0, 0.0
    for fam, items in fams.items():
        obs = float(np.mean([i[0] for i in items]))
        ideal = float(np.mean([win_share(i[1], i[2], 400, rng) for i in items]))
        total_obs += obs * len(items)
        total_ideal += ideal * len(items)
        r_mean = float(np.mean([i[1] for i in items]))
        n_mean = float(np.mean([i[2] for i in items]))
        print(f"{fam:15s} {len(items):7d}  {obs:8.1%}  {ideal:9.1%}  {r_mean:6.2f}  {n_mean:11.1f}")
    print(f"{'all':15s} {len(rows):7d}  {total_obs / len(rows):8.1%}  {total_ideal / len(rows):9.1%}")
    print("\nADB-error flights: alpha more than half the basic VAD's, by the size of the lift error")
    err = [row for row in rows if row["flight"]["adb"] == "errors"]
    for lo, hi in ((0.0, 0.035), (0.035, 0.07), (0.07, 1.0)):
        sel = [row for row in err if lo <= abs(row["adb_error"]["lift"]) < hi]
        fail = [row for row in sel if row[v]["alpha"] > 0.5 * row["basic"]["alpha"]]
        print(f"|lift error| {lo:.3f}-{hi:.3f}: {len(fail)} of {len(sel)} flights")
    exact = [row for row in rows if row["flight"]["adb"] == "exact"]
    fail = [row for row in exact if row[v]["alpha"] > 0.5 * row["basic"]["alpha"]]
    print(f"exact ADB: {len(fail)} of {len(exact)} flights")


if __name__ == "__main__":
    main()
