"""The validation campaign: the estimator on flights it was never tuned on (issue 20).

A validation campaign is a Monte Carlo campaign (:mod:`vairdata.montecarlo.campaign`, on
dask.distributed, resumable) whose runs form a matrix

* **vehicles**: bundled JSBSim aircraft (:data:`DEFAULT_VEHICLES`);
* **families** of trajectories (:data:`FAMILIES`): ``drop`` (the dtft1-like straight drop:
  constant alpha through Mach 1, pull-up), ``drop-manoeuvre`` (dtft2-like: Mach 1.2-1.3,
  alpha sweep 1.5 -> 10.5 -> 1.5 deg, two turns at +-35 deg bank) and ``glide`` (the
  f16-glide: subsonic, 11 km, Mach 0.9, turns at +-30 deg, alpha sweep);
* **replicates**: ``seeds`` flights per vehicle and family, each with its own weather
  (forecast-error profile, turbulence), sensor errors and release heading (uniform over
  0-360 deg, so the forecast's wind blows from every side of the track). Replicate ``r``
  flies an **exact ADB** for even ``r`` and **ADB errors** for odd ``r``: the truth's drag,
  side-force and lift scales are ``1 + k`` with ``k`` drawn from the filter's own prior,
  ``N(0, FilterConfig.sigma_aero_scale)`` (drag, side, lift).

Run ``i`` is cell ``i // seeds`` (vehicles outer, families inner) and replicate
``i % seeds``. Its simulation seed is the engine's (``run_seeds(campaign_seed, i)``), with the
campaign seed taken from the **seed set** (:data:`SEED_SETS`): ``tuning`` for any study that
adjusts the filter, ``reporting`` for the published table. The two sets' simulation seeds
are disjoint from each other and from seeds 0-999 (the built-in missions' seeds, tuned on)
(``tests/unit/test_validation.py``).

Each run records, after ``t_start`` (15 s): the RMS error of alpha, beta, Mach and TAS of
the EKF and the basic VAD (and of the smoother when asked), the share of samples inside
2 sigma and RMS error / RMS sigma of the filters, and what the flight flew
(:func:`vairdata.montecarlo.runner.trajectory_summary`). :func:`flight_rows` reads them,
:func:`check_criteria` checks the "Done means" of issue 20, :func:`write_report` writes
``validation.json`` and ``validation.md``.
"""

from __future__ import annotations

import json
import math
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from vairdata.errors import InputError

#: Trajectory families: name -> built-in scenario used as the template.
FAMILIES: dict[str, str] = {"drop": "dtft1", "drop-manoeuvre": "dtft2", "glide": "f16-glide"}

#: Vehicles flown by default: JSBSim aircraft that fly every guidance phase of every family
#: (docs/validation.md, "Vehicles").
DEFAULT_VEHICLES: tuple[str, ...] = ("X15", "x24b", "f16", "T38", "F4N", "global5000", "A4")

#: Campaign seed of each seed set. ``tuning``: for studies that adjust the filter;
#: ``reporting``: for the published table only. Never tune on ``reporting``.
SEED_SETS: dict[str, int] = {"tuning": 2026_1220, "reporting": 2026_1221}

RUN_FUNCTION = "vairdata.montecarlo.validation:run_flight"
QUANTITIES = ("alpha", "beta", "mach", "tas")
FILTER_QUANTITIES = ("alpha", "beta", "mach")  # inside-2-sigma and sharpness criteria
RAD2DEG = 180.0 / math.pi


def flight_matrix(vehicles: Sequence[str], families: Sequence[str], seeds: int) -> list[dict[str, Any]]:
    """The flights of a campaign, in run order: ``{vehicle, family, replicate, adb}``."""
    out = []
    for v in vehicles:
        for f in families:
            for r in range(seeds):
                out.append({"vehicle": v, "family": f, "replicate": r, "adb": "errors" if r % 2 else "exact"})
    return out


def flight_seeds(seed_set: str, runs: int) -> list[int]:
    """Simulation seeds of runs ``0 .. runs-1`` of a seed set."""
    from vairdata.montecarlo.campaign import run_seeds

    if seed_set not in SEED_SETS:
        raise InputError(f"unknown seed set {seed_set!r} ({'|'.join(SEED_SETS)})", field="--seed-set")
    return [run_seeds(SEED_SETS[seed_set], i)[1] for i in range(runs)]


def draw_adb_errors(seed: int, sigma: Sequence[float]) -> dict[str, float]:
    """ADB errors of one flight: ``{drag, side, lift}`` relative errors ``k ~ N(0, sigma)``."""
    rng = np.random.default_rng([int(seed), zlib.crc32(b"validation-adb")])
    k = rng.standard_normal(3) * np.asarray(sigma, float)
    return {"drag": float(k[0]), "side": float(k[1]), "lift": float(k[2])}


def draw_heading(seed: int) -> float:
    """Release heading of one flight, deg, uniform over [0, 360)."""
    rng = np.random.default_rng([int(seed), zlib.crc32(b"validation-heading")])
    return float(rng.uniform(0.0, 360.0))


def validation_options(
    vehicles: Sequence[str],
    families: Sequence[str],
    seeds: int,
    *,
    smoother: bool = False,
    config: Mapping[str, Any] | None = None,
    t_start: float = 15.0,
    max_time_s: float | None = None,
) -> dict[str, Any]:
    """The campaign's options (handed to every run): the matrix and the estimator settings."""
    from vairdata.simulation.jsbsim_flight import aircraft_model

    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        raise InputError(f"must be an integer >= 1, got {seeds!r}", field="--seeds")
    if not vehicles:
        raise InputError("needs at least one vehicle", field="--vehicles")
    if not families:
        raise InputError("needs at least one family", field="--families")
    for v in vehicles:
        try:
            aircraft_model(v)
        except ValueError as exc:
            raise InputError(str(exc), field="--vehicles") from None
    for f in families:
        if f not in FAMILIES:
            raise InputError(f"unknown family {f!r} ({'|'.join(FAMILIES)})", field="--families")
    if not (math.isfinite(t_start) and t_start >= 0):
        raise InputError(f"must be >= 0, got {t_start!r}", field="--t-start")
    if max_time_s is not None and not (math.isfinite(max_time_s) and max_time_s > t_start):
        raise InputError(f"must be > --t-start ({t_start:g} s), got {max_time_s!r}", field="--max-time")
    methods = ["ekf", "basic"] + (["smoother"] if smoother else [])
    return {
        "flights": flight_matrix(list(vehicles), list(families), seeds),
        "methods": methods,
        "config": dict(config or {}),
        "t_start": float(t_start),
        "max_time_s": None if max_time_s is None else float(max_time_s),
    }


def validation_spec(seed_set: str, options: Mapping[str, Any]) -> Any:
    """The :class:`~vairdata.montecarlo.campaign.CampaignSpec` of a validation campaign."""
    from vairdata.montecarlo.campaign import CampaignSpec
    from vairdata.montecarlo.scenario_io import load_campaign_scenario

    if seed_set not in SEED_SETS:
        raise InputError(f"unknown seed set {seed_set!r} ({'|'.join(SEED_SETS)})", field="--seed-set")
    families = sorted({f["family"] for f in options["flights"]})
    templates = {f: load_campaign_scenario(FAMILIES[f]).scenario for f in families}
    return CampaignSpec(
        scenario={"families": templates},
        runs=len(options["flights"]),
        seed=SEED_SETS[seed_set],
        dispersions={},
        options=dict(options),
        run_function=RUN_FUNCTION,
        name=f"validation-{seed_set}",
        source=f"validation:{seed_set}",
    )


def flight_scenario(
    templates: Mapping[str, Any], flight: Mapping[str, Any], seed: int, options: Mapping[str, Any]
) -> tuple[dict[str, Any], dict[str, Any]]:
    """The scenario of one flight and what was drawn for it (heading, ADB errors)."""
    import copy

    from vairdata.estimation.config import FilterConfig

    scen = copy.deepcopy(dict(templates[flight["family"]]))
    scen["vehicle"]["name"] = flight["vehicle"]
    heading = draw_heading(seed)
    scen["launch"]["heading_deg"] = heading
    if options.get("max_time_s") is not None:
        scen["stop"]["max_time_s"] = float(options["max_time_s"])
    errors = {"drag": 0.0, "side": 0.0, "lift": 0.0}
    if flight["adb"] == "errors":
        sigma = FilterConfig.from_mapping(dict(options.get("config") or {})).sigma_aero_scale
        errors = draw_adb_errors(seed, sigma)
    for axis, k in errors.items():
        scen["vehicle"]["aero_scale"][axis] = 1.0 + k
    return scen, {"heading_deg": heading, "adb_error": errors}


def run_flight(
    scenario: dict[str, Any], run_index: int, seed: int, options: dict[str, Any]
) -> dict[str, Any]:
    """The run function of a validation campaign (see the module docstring)."""
    from vairdata.montecarlo.runner import run_one

    flight = dict(options["flights"][run_index])
    scen, drawn = flight_scenario(scenario["families"], flight, seed, options)
    result = run_one(
        scen,
        run_index,
        seed,
        {
            "methods": list(options["methods"]),
            "config": dict(options.get("config") or {}),
            "t_start": float(options.get("t_start", 15.0)),
            "accel_error": False,
            "trajectory_summary": True,
        },
    )
    result["flight"] = {**flight, **drawn, "seed": seed}
    return result


# --------------------------------------------------------------------------- results


def flight_rows(records: Sequence[Mapping[str, Any] | None]) -> list[dict[str, Any]]:
    """One row per successful flight: its matrix cell and the figures the criteria read.

    Angles in degrees. Keys: ``run vehicle family adb seed``, ``{method}_{q}_rms`` for
    ``ekf``, ``basic`` (and ``smoother``) and ``q`` in alpha, beta, mach, tas; for the
    filters ``{method}_{q}_in2s`` (share inside 2 sigma) and ``{method}_{q}_ratio`` (RMS
    error / RMS sigma); ``phases_entered``, ``phases``, ``mach_max``, ``bank_max_deg``.
    """
    rows = []
    for rec in records:
        if not rec or rec.get("status") != "ok":
            continue
        res = rec["result"]
        fl = res.get("flight", {})
        row: dict[str, Any] = {
            "run": int(rec["run"]),
            "vehicle": fl.get("vehicle"),
            "family": fl.get("family"),
            "adb": fl.get("adb"),
            "seed": int(rec.get("seed", -1)),
            "heading_deg": fl.get("heading_deg"),
            "adb_error": fl.get("adb_error"),
            "elapsed_s": rec.get("elapsed_s"),
        }
        for method, stats in (res.get("metrics") or {}).items():
            for q in QUANTITIES:
                s = stats.get(q) or {}
                scale = RAD2DEG if q in ("alpha", "beta") else 1.0
                row[f"{method}_{q}_rms"] = _f(s.get("rms")) * scale
                if method != "basic":
                    row[f"{method}_{q}_in2s"] = _f(s.get("within_2sigma"))
                    sig = _f(s.get("sigma_rms"))
                    row[f"{method}_{q}_ratio"] = _f(s.get("rms")) / sig if sig > 0 else math.nan
        traj = res.get("trajectory") or {}
        for k in ("phases_entered", "phases", "mach_max", "bank_max_deg", "alpha_max_deg"):
            row[k] = traj.get(k)
        rows.append(row)
    return rows


def _f(v: Any) -> float:
    return float(v) if isinstance(v, int | float) and not isinstance(v, bool) and v is not None else math.nan


@dataclass(frozen=True)
class Criterion:
    """One "Done means" criterion: its text, the measured value and the verdict.

    ``met`` is ``None`` when the campaign cannot tell (no flight of that kind, or the
    quantity was not measured).
    """

    name: str
    measured: str
    met: bool | None

    def line(self) -> str:
        verdict = {True: "met", False: "NOT MET", None: "not measured"}[self.met]
        return f"[{verdict}] {self.name}: {self.measured}"


def _share(flags: Sequence[bool]) -> float:
    return float(np.mean(flags)) if len(flags) else math.nan


def _mean(rows: Sequence[Mapping[str, Any]], key: str) -> float:
    vals = [_g(r, key) for r in rows if math.isfinite(_g(r, key))]
    return float(np.mean(vals)) if vals else math.nan


def _per_flight(
    name: str, rows: Sequence[Mapping[str, Any]], need: float, test: Any, detail: str = ""
) -> Criterion:
    flags = [bool(test(r)) for r in rows]
    share = _share(flags)
    if not rows:
        return Criterion(name, "no flight", None)
    failing = [r for r, ok in zip(rows, flags, strict=True) if not ok]
    text = f"{100 * share:.1f} % of {len(rows)} flights (need >= {100 * need:.0f} %)"
    if detail:
        text += f"; {detail}"
    if failing:
        cells = sorted({f"{r['vehicle']}/{r['family']}" for r in failing})
        text += f"; failing in {', '.join(cells[:6])}" + (" ..." if len(cells) > 6 else "")
    return Criterion(name, text, share >= need)


def _g(row: Mapping[str, Any], key: str) -> float:
    """A row's value, NaN where missing."""
    v = row.get(key)
    return float(v) if isinstance(v, int | float) and not isinstance(v, bool) else math.nan


def _ge(a: Any, b: Any) -> bool:
    return bool(math.isfinite(a) and math.isfinite(b) and a >= b)


def _le(a: Any, b: Any) -> bool:
    return bool(math.isfinite(a) and math.isfinite(b) and a <= b)


#: The thresholds of issue 20's "Done means" (angles in degrees).
MEAN_LIMITS: dict[str, dict[str, float]] = {
    "exact": {"alpha": 0.2, "beta": 0.2, "mach": 0.005, "tas": 1.5},
    "errors": {"alpha": 0.3, "beta": 0.3, "mach": 0.008, "tas": 2.5},
}
MIN_FLIGHTS = 100


def check_criteria(rows: Sequence[Mapping[str, Any]], failed: int = 0) -> list[Criterion]:
    """Check the criteria of issue 20 that a validation campaign measures.

    Parameters
    ----------
    rows
        :func:`flight_rows` of the campaign.
    failed
        Number of runs that failed (counted against the campaign's size).

    Returns
    -------
    list of Criterion
        In the order of the issue: campaign size; per flight (>= 95 %: Mach and TAS at
        most the basic VAD's, >= 85 % inside 2 sigma for alpha, beta and Mach, RMS error /
        RMS sigma >= 0.25; >= 90 %: alpha and beta at most half the basic VAD's); means
        over flights (exact ADB; ADB errors; alpha and beta at most half the basic VAD's;
        sharpness >= 0.5 over the ADB-error half); the smoother against the EKF.
    """
    rows = list(rows)
    out: list[Criterion] = []
    n = len(rows)
    out.append(
        Criterion(
            f"campaign of at least {MIN_FLIGHTS} flights",
            f"{n} flights ran" + (f", {failed} failed" if failed else ""),
            n >= MIN_FLIGHTS and failed == 0,
        )
    )
    q3 = FILTER_QUANTITIES
    mach_ok = [_le(r.get("ekf_mach_rms", math.nan), r.get("basic_mach_rms", math.nan)) for r in rows]
    tas_ok = [_le(r.get("ekf_tas_rms", math.nan), r.get("basic_tas_rms", math.nan)) for r in rows]
    out.append(
        _per_flight(
            "per flight: EKF Mach and TAS RMS at most the basic VAD's",
            rows,
            0.95,
            lambda r: (
                _le(_g(r, "ekf_mach_rms"), _g(r, "basic_mach_rms"))
                and _le(_g(r, "ekf_tas_rms"), _g(r, "basic_tas_rms"))
            ),
            f"Mach alone {100 * _share(mach_ok):.1f} %, TAS alone {100 * _share(tas_ok):.1f} %",
        )
    )
    worst_in = {q: min((_g(r, f"ekf_{q}_in2s") for r in rows), default=math.nan) for q in q3}
    out.append(
        _per_flight(
            "per flight: >= 85 % of samples inside 2 sigma (alpha, beta, Mach)",
            rows,
            0.95,
            lambda r: all(_ge(_g(r, f"ekf_{q}_in2s"), 0.85) for q in q3),
            "lowest " + ", ".join(f"{q} {100 * v:.0f} %" for q, v in worst_in.items()),
        )
    )
    worst_ratio = {q: min((_g(r, f"ekf_{q}_ratio") for r in rows), default=math.nan) for q in q3}
    out.append(
        _per_flight(
            "per flight: RMS error / RMS sigma >= 0.25 (alpha, beta, Mach)",
            rows,
            0.95,
            lambda r: all(_ge(_g(r, f"ekf_{q}_ratio"), 0.25) for q in q3),
            "lowest " + ", ".join(f"{q} {v:.2f}" for q, v in worst_ratio.items()),
        )
    )
    out.append(
        _per_flight(
            "per flight: alpha and beta RMS at most half the basic VAD's",
            rows,
            0.90,
            lambda r: all(
                _le(_g(r, f"ekf_{q}_rms"), 0.5 * _g(r, f"basic_{q}_rms")) for q in ("alpha", "beta")
            ),
        )
    )
    units = {"alpha": " deg", "beta": " deg", "mach": "", "tas": " m/s"}
    for adb, label in (("exact", "exact ADB"), ("errors", "ADB errors")):
        sub = [r for r in rows if r.get("adb") == adb]
        limits = MEAN_LIMITS[adb]
        if not sub:
            out.append(Criterion(f"means, {label}", "no flight", None))
            continue
        for q, lim in limits.items():
            m = _mean(sub, f"ekf_{q}_rms")
            out.append(
                Criterion(
                    f"mean over {len(sub)} flights, {label}: EKF {q} RMS <= {lim:g}{units[q]}",
                    f"{m:.4g}{units[q]} (basic VAD {_mean(sub, f'basic_{q}_rms'):.4g})",
                    _le(m, lim),
                )
            )
    for q in ("alpha", "beta"):
        e, b = _mean(rows, f"ekf_{q}_rms"), _mean(rows, f"basic_{q}_rms")
        out.append(
            Criterion(
                f"mean over all flights: EKF {q} RMS at most half the basic VAD's",
                f"{e:.4g} deg against {b:.4g} deg (ratio {e / b:.2f})" if b > 0 else "no basic VAD",
                _le(e, 0.5 * b),
            )
        )
    sub = [r for r in rows if r.get("adb") == "errors"]
    for q in q3:
        m = _mean(sub, f"ekf_{q}_ratio")
        out.append(
            Criterion(
                f"mean over the ADB-error flights ({len(sub)}): {q} RMS error / RMS sigma >= 0.5",
                f"{m:.3f}" if sub else "no flight",
                _ge(m, 0.5) if sub else None,
            )
        )
    has_smoother = any("smoother_alpha_rms" in r for r in rows)
    for q in q3:
        if not has_smoother:
            out.append(
                Criterion(f"smoother {q} mean at most the EKF's", "smoother not run (--smoother)", None)
            )
            continue
        s, e = _mean(rows, f"smoother_{q}_rms"), _mean(rows, f"ekf_{q}_rms")
        scale = "" if q == "mach" else " deg"
        out.append(
            Criterion(
                f"smoother {q} mean RMS at most the EKF's",
                f"{s:.4g}{scale} against {e:.4g}{scale}",
                _le(s, e),
            )
        )
    return out


# --------------------------------------------------------------------------- tables


def _fmt(v: Any, digits: int = 2) -> str:
    if v is None or not isinstance(v, int | float) or not math.isfinite(v):
        return "-"
    return f"{v:.{digits}f}"


def _pct(v: Any) -> str:
    if v is None or not isinstance(v, int | float) or not math.isfinite(v):
        return "-"
    return f"{100 * v:.0f}"


def _bold_if(text: str, cond: bool) -> str:
    return f"**{text}**" if cond else text


def cell_table(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """Markdown table of the flights of one vehicle and family (one line per flight)."""
    head = (
        "| run | seed | ADB (drag, side, lift %) | phases | alpha deg (basic) | beta deg (basic) "
        "| Mach (basic) | TAS m/s (basic) | inside 2 sigma a/b/M % | err/sigma a/b/M |"
    )
    lines = [head, "|" + "---|" * 10]
    for r in rows:
        k = r.get("adb_error") or {}
        adb = (
            "exact"
            if r.get("adb") == "exact"
            else ", ".join(f"{100 * float(k.get(a, 0)):+.0f}" for a in ("drag", "side", "lift"))
        )
        worse_m = _g(r, "basic_mach_rms") < _g(r, "ekf_mach_rms")
        worse_v = _g(r, "basic_tas_rms") < _g(r, "ekf_tas_rms")
        lines.append(
            f"| {r['run']} | {r['seed']} | {adb} | {r.get('phases_entered')}/{r.get('phases')} "
            f"| {_fmt(r['ekf_alpha_rms'])} ({_fmt(r['basic_alpha_rms'])}) "
            f"| {_fmt(r['ekf_beta_rms'])} ({_fmt(r['basic_beta_rms'])}) "
            f"| {_bold_if(_fmt(r['ekf_mach_rms'], 4), worse_m)} ({_fmt(r['basic_mach_rms'], 4)}) "
            f"| {_bold_if(_fmt(r['ekf_tas_rms']), worse_v)} ({_fmt(r['basic_tas_rms'])}) "
            f"| {'/'.join(_pct(r.get(f'ekf_{q}_in2s')) for q in FILTER_QUANTITIES)} "
            f"| {'/'.join(_fmt(r.get(f'ekf_{q}_ratio')) for q in FILTER_QUANTITIES)} |"
        )
    return lines


def summary_table(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """Markdown table with one line per vehicle and family: means over its flights."""
    lines = [
        "| vehicle | family | flights | alpha deg (basic) | beta deg (basic) | Mach (basic) "
        "| TAS m/s (basic) | Mach, TAS <= basic | lowest inside 2 sigma a/b/M % | mean err/sigma a/b/M |",
        "|" + "---|" * 10,
    ]
    for (veh, fam), sub in _cells(rows).items():
        le = sum(
            1
            for r in sub
            if _le(_g(r, "ekf_mach_rms"), _g(r, "basic_mach_rms"))
            and _le(_g(r, "ekf_tas_rms"), _g(r, "basic_tas_rms"))
        )
        low = "/".join(_pct(min(float(_g(r, f"ekf_{q}_in2s")) for r in sub)) for q in FILTER_QUANTITIES)
        lines.append(
            f"| {veh} | {fam} | {len(sub)} "
            f"| {_fmt(_mean(sub, 'ekf_alpha_rms'))} ({_fmt(_mean(sub, 'basic_alpha_rms'))}) "
            f"| {_fmt(_mean(sub, 'ekf_beta_rms'))} ({_fmt(_mean(sub, 'basic_beta_rms'))}) "
            f"| {_fmt(_mean(sub, 'ekf_mach_rms'), 4)} ({_fmt(_mean(sub, 'basic_mach_rms'), 4)}) "
            f"| {_fmt(_mean(sub, 'ekf_tas_rms'))} ({_fmt(_mean(sub, 'basic_tas_rms'))}) "
            f"| {le}/{len(sub)} | {low} "
            f"| {'/'.join(_fmt(_mean(sub, f'ekf_{q}_ratio')) for q in FILTER_QUANTITIES)} |"
        )
    return lines


def _cells(rows: Sequence[Mapping[str, Any]]) -> dict[tuple[str, str], list[Mapping[str, Any]]]:
    cells: dict[tuple[str, str], list[Mapping[str, Any]]] = {}
    for r in rows:
        cells.setdefault((str(r["vehicle"]), str(r["family"])), []).append(r)
    return cells


def report_markdown(rows: Sequence[Mapping[str, Any]], criteria: Sequence[Criterion], title: str) -> str:
    """The whole report: criteria, the summary table, then one table per vehicle and family."""
    lines = [f"# {title}", "", "EKF against the basic VAD, RMS after t_start; means over flights.", ""]
    lines += ['## Criteria (issue 20, "Done means")', ""]
    lines += [f"- {c.line()}" for c in criteria]
    lines += ["", "## Per vehicle and family", "", *summary_table(rows)]
    for (veh, fam), sub in _cells(rows).items():
        lines += ["", f"### {veh}, {fam}", "", *cell_table(sub)]
    lines.append("")
    return "\n".join(lines)


def write_report(
    out_dir: str | Path, records: Sequence[Mapping[str, Any] | None], title: str
) -> tuple[list[dict[str, Any]], list[Criterion]]:
    """Write ``validation.json`` and ``validation.md`` into ``out_dir``; return rows and criteria."""
    from vairdata.io.netcdf import write_bytes_atomic
    from vairdata.montecarlo.campaign import _jsonable

    rows = flight_rows(records)
    failed = sum(1 for r in records if r and r.get("status") != "ok")
    criteria = check_criteria(rows, failed)
    out = Path(out_dir)
    doc = {
        "title": title,
        "criteria": [{"name": c.name, "measured": c.measured, "met": c.met} for c in criteria],
        "cells": [{"vehicle": v, "family": f, "flights": list(sub)} for (v, f), sub in _cells(rows).items()],
        "failed_runs": [
            {"run": r.get("run"), "error": r.get("error")} for r in records if r and r.get("status") != "ok"
        ],
    }
    text = json.dumps(_jsonable(doc), indent=1, sort_keys=True, allow_nan=False)
    write_bytes_atomic(text.encode("utf-8"), out / "validation.json", force=True)
    write_bytes_atomic(
        report_markdown(rows, criteria, title).encode("utf-8"), out / "validation.md", force=True
    )
    return rows, criteria
