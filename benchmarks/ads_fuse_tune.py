"""Offline tuning of the fused filter's ADS fault tests (issue 21) on saved innovations.

``ads_fuse_study.py --dump DIR`` with the tests disabled saves each fused run's ADS
innovations; until a test alarms, the run is the same whatever its thresholds, so this
script replays the compiled tests (:func:`vairdata.estimation.measurements.air_data_sensors.fuse`)
in Python for a grid of thresholds and prints false alarms and detection delays.

    PYTHONPATH=src .venv/bin/python benchmarks/ads_fuse_tune.py DIR
"""

from __future__ import annotations

import itertools
import json
import math
import sys
from pathlib import Path

import numpy as np
from scipy.stats import chi2

COLS = ("alpha_meas", "beta_meas", "pt_meas", "ps_meas")
TARGET = {"vane_stuck_alpha": 1.0, "vane_stuck_beta": 1.0, "pitot_blocked_drain_open": 2.0,
          "pitot_blocked_drain_closed": 2.0, "vane_bias_ramp": 3.0}  # fmt: skip
COLUMN = {"vane_stuck_alpha": "alpha_meas", "vane_stuck_beta": "beta_meas", "vane_bias_ramp": "alpha_meas",
          "pitot_blocked_drain_open": "pt_meas", "pitot_blocked_drain_closed": "pt_meas"}  # fmt: skip


def replay(
    t: np.ndarray, y: np.ndarray, s: np.ndarray, m: np.ndarray, motion: float | None, p: dict
) -> float | None:
    """Time of the first alarm (s since the first sample), as the compiled tests."""
    gate = chi2.isf(p["gate_p"], 1)
    dt = np.diff(t, prepend=t[0] - (t[1] - t[0]))
    used = False
    ftime = zsum = n = hit = tb = 0.0
    hist = 0
    gp = gn = 0.0
    stuck = 0
    ew = {"m": [0.0, 0.0], "p": [0.0, 0.0], "y": [0.0, 0.0]}
    mask = (1 << p["window"]) - 1
    vane = motion is not None
    for k in np.flatnonzero(np.isfinite(y)):
        d_t = dt[k]
        if vane:
            a = min(1.0, d_t / p["stuck_window"])
            for key, val in (("m", m[k]), ("p", m[k] - y[k]), ("y", y[k])):
                e = ew[key]
                if not used:
                    e[0] = val
                d = val - e[0]
                e[0] += a * d
                e[1] = (1 - a) * (e[1] + a * d * d)
        used = True
        ftime += d_t
        if ftime < p["warmup"]:
            continue
        z = y[k] / s[k]
        zsum += z
        n += 1
        hit += z * z > gate
        tb += d_t
        if tb < p["block"] - 1e-9:
            continue
        zb = zsum / n
        flag = 1 if hit >= 0.5 * n else 0
        hist = ((hist << 1) | flag) & mask
        gp = max(0.0, gp + zb - p["k"])
        gn = max(0.0, gn - zb - p["k"])
        zsum = n = hit = tb = 0.0
        is_stuck = False
        if vane:
            if ew["p"][1] > motion**2 and ew["m"][1] < p["ratio"] * ew["y"][1]:
                stuck += 1
            else:
                stuck = 0
            is_stuck = stuck >= p["stuck_persist"]
        if is_stuck or bin(hist).count("1") >= p["persist_n"] or max(gp, gn) > p["h"]:
            return float(t[k])
    return None


def _motion(c: str, p: dict) -> float | None:
    return {"alpha_meas": p["motion"], "beta_meas": p["motion"], "pt_meas": p["motion_pa"]}.get(c)


def evaluate(runs: list[dict], p: dict) -> dict:
    fa = 0
    res: dict[str, list] = {k: [] for k in TARGET}
    for r in runs:
        alarms = {}
        for c in COLS:
            if f"y_{c}" in r:
                ta = replay(r["time"], r[f"y_{c}"], r[f"s_{c}"], r[f"m_{c}"], _motion(c, p), p)
                if ta is not None:
                    alarms[c] = ta
        meta = r["meta"]
        if meta["kind"] == "healthy":
            fa += bool(alarms)
            continue
        kind = meta["kind"]
        col = COLUMN[kind]
        first = min(alarms, key=lambda c: alarms[c]) if alarms else None
        tf = alarms.get(col)
        delay = None if (tf is None or meta["ref"] is None) else tf - meta["ref"]
        early = tf is not None and tf < meta["start"]
        res[kind].append((delay, first == col if first else None, early, first))
    return {"false_alarms": fa, "faults": res}


def load(folder: str) -> list[dict]:
    runs = []
    for f in sorted(Path(folder).glob("*.npz")):
        d = np.load(f)
        r = {k: d[k] for k in d.files if k != "meta"}
        r["meta"] = json.loads(str(d["meta"]))
        r["name"] = f.stem
        runs.append(r)
    return runs


BASE = {"gate_p": 1e-4, "warmup": 3.0, "block": 0.2, "k": 1.0, "h": 6.0, "persist_n": 3, "window": 5,
        "stuck_window": 1.0, "ratio": 0.35, "motion": math.radians(0.1), "stuck_persist": 2,
        "motion_pa": 30.0}  # fmt: skip


def line(p: dict, ev: dict) -> str:
    out = [f"FA {ev['false_alarms']}"]
    for kind, rs in ev["faults"].items():
        d = [x[0] for x in rs if x[0] is not None]
        within = sum(1 for x in d if x <= TARGET[kind])
        right = sum(1 for x in rs if x[1])
        early = sum(1 for x in rs if x[2])
        out.append(f"{kind[:14]} {within}/{len(rs)} med {np.median(d) if d else float('nan'):.2f} "
                   f"right {right} early {early}")  # fmt: skip
    return " | ".join(out)


def main() -> None:
    runs = load(sys.argv[1])
    grid = json.loads(sys.argv[2]) if len(sys.argv) > 2 else {}
    keys = list(grid)
    for vals in itertools.product(*(grid[k] for k in keys)) if keys else [()]:
        p = {**BASE, **dict(zip(keys, vals, strict=True))}
        print({k: p[k] for k in keys}, line(p, evaluate(runs, p)), flush=True)


if __name__ == "__main__":
    main()
