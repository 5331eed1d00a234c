"""The report of a Monte Carlo campaign directory (``vairdata report CAMPAIGN_DIR``).

A campaign directory (``vairdata montecarlo --out DIR``) holds ``campaign.json`` (the
definition), ``runs/run_NNNNN[.failed].json`` (one record per run), ``campaign.nc`` and
``summary.json`` (:mod:`vairdata.montecarlo.aggregate`). The report shows

- the failed consistency checks in words (a box at the top; ``summary["warnings"]``);
- the error statistics over the runs (median and 95th percentile of each run's RMS);
- histograms of each run's RMS error and share of samples within 2 sigma, per method;
- the error against Mach number and altitude, pooled over the runs (binned RMS of the
  error beside the binned RMS of the estimate's own sigma), from the records' ``samples``;
- NEES and NIS against time: the average over the runs with its 95 % chi-square bounds;
- the tuning outcome: the acceleration-model error spectrum and the ``accel_noise_psd``
  that ``vairdata tune`` would write, against the one the campaign ran with;
- the failed runs with their seed and error.

Written as ``<dir>/report/report.html`` (self-contained) with each figure as PNG and
``report.json``, atomically, never over an existing report without ``force``.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr
from matplotlib.figure import Figure

from vairdata.constants import DEG_TO_RAD
from vairdata.errors import InputError, OutputExistsError
from vairdata.report import figures as figs
from vairdata.report.data import METHOD_ORDER
from vairdata.report.html import FigureEntry, Page, Section, render_page, table_html

QUANTITIES = ("alpha", "beta", "mach", "tas")
_UNIT = {"alpha": "deg", "beta": "deg", "mach": "-", "tas": "m/s"}
_FACTOR = {"alpha": 1.0 / DEG_TO_RAD, "beta": 1.0 / DEG_TO_RAD, "mach": 1.0, "tas": 1.0}
_LABEL = {"alpha": "angle of attack α", "beta": "sideslip β", "mach": "Mach number", "tas": "true airspeed"}
N_BINS = 12
"""Bins of the pooled error against Mach number and altitude."""
MIN_PER_BIN = 20
"""Fewest pooled samples for a bin to be drawn."""


def is_campaign_dir(path: str | os.PathLike[str]) -> bool:
    """Whether ``path`` is a campaign directory (``campaign.json``, or ``summary.json`` and ``runs/``)."""
    p = Path(path)
    return p.is_dir() and (
        (p / "campaign.json").is_file() or ((p / "summary.json").is_file() and (p / "runs").is_dir())
    )


@dataclass
class CampaignData:
    """What a campaign directory holds, as the report needs it."""

    folder: Path
    summary: dict[str, Any]
    definition: dict[str, Any]
    dataset: xr.Dataset | None
    records: list[dict[str, Any] | None] = field(default_factory=list)

    @property
    def name(self) -> str:
        return str(
            self.summary.get("campaign", {}).get("name") or self.definition.get("name") or self.folder.name
        )


def load_campaign(folder: str | os.PathLike[str]) -> CampaignData:
    """Read ``summary.json``, ``campaign.json``, ``campaign.nc`` and the run records.

    Raises
    ------
    InputError
        Not a campaign directory, or not aggregated yet (no ``summary.json``), or a file
        that cannot be read.
    """
    from vairdata.montecarlo.aggregate import load_records

    folder = Path(folder)
    summary_path = folder / "summary.json"
    if not summary_path.is_file():
        raise InputError(
            "campaign without summary.json (run `vairdata montecarlo` on it to aggregate)", folder
        )
    try:
        summary = json.loads(summary_path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise InputError(f"unreadable summary ({exc})", summary_path) from None
    manifest: dict[str, Any] = {}
    if (folder / "campaign.json").is_file():
        try:
            manifest = json.loads((folder / "campaign.json").read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise InputError(f"unreadable campaign definition ({exc})", folder / "campaign.json") from None
    dataset = None
    if (folder / "campaign.nc").is_file():
        try:
            with xr.open_dataset(folder / "campaign.nc") as ds:
                dataset = ds.load()
        except Exception as exc:  # netCDF4 raises many kinds
            raise InputError(
                f"cannot read as NetCDF ({type(exc).__name__}: {exc})", folder / "campaign.nc"
            ) from None
    runs = int(summary.get("campaign", {}).get("runs") or manifest.get("runs") or 0)
    records = load_records(folder, runs) if (folder / "runs").is_dir() else []
    return CampaignData(folder, summary, dict(manifest.get("definition") or {}), dataset, records)


# ---------------------------------------------------------------------------------------------- figures
def _error_cube(data: CampaignData) -> tuple[list[str], xr.DataArray] | None:
    ds = data.dataset
    if ds is None or "error" not in ds:
        return None
    ok = ds["status"].values == 1 if "status" in ds else np.ones(ds.sizes["run"], bool)
    cube = ds["error"].isel(run=np.flatnonzero(ok))
    methods: list[str] = [m for m in METHOD_ORDER if m in cube["method"].values]
    methods += [str(m) for m in cube["method"].values if str(m) not in methods]
    return methods, cube


def _per_run(cube: xr.DataArray, method: str, quantity: str, statistic: str) -> np.ndarray | None:
    if quantity not in cube["quantity"].values or statistic not in cube["statistic"].values:
        return None
    # a dict, not keywords: ``method`` is also .sel's own argument (inexact matching)
    where = {"method": method, "quantity": quantity, "statistic": statistic}
    values = np.asarray(cube.sel(where).values, float)
    values = values[np.isfinite(values)]
    return values if values.size else None


def fig_rms_histograms(data: CampaignData) -> Figure | None:
    """One panel per quantity: histograms (one per method) of each run's RMS error, log scale."""
    got = _error_cube(data)
    if got is None:
        return None
    methods, cube = got
    rows = [q for q in QUANTITIES if q in cube["quantity"].values]
    if not rows:
        return None
    fig, axes = figs._new_figure(len(rows), height=1.9, sharex=False)
    fig.subplots_adjust(hspace=0.6)
    for ax, q in zip(axes, rows, strict=True):
        series = {m: v * _FACTOR[q] for m in methods if (v := _per_run(cube, m, q, "rms")) is not None}
        positive = np.concatenate([v[v > 0] for v in series.values()]) if series else np.zeros(0)
        if positive.size == 0:
            continue
        lo, hi = float(positive.min()), float(positive.max())
        edges = np.geomspace(lo / 1.05, hi * 1.05, 30) if hi > lo else np.array([lo * 0.9, lo * 1.1])
        bins = edges.tolist()
        for m, v in series.items():
            ax.hist(
                v,
                bins=bins,
                histtype="step",
                lw=1.5,
                color=figs.method_color(m, methods),
                label=f"{m} (median {np.median(v):.3g})",
            )
        ax.set_xscale("log")
        ax.set_ylabel("runs")
        ax.set_title(f"RMS error of {_LABEL[q]} [{_UNIT[q]}]", fontsize="medium", loc="left")
        ax.tick_params(axis="x", labelbottom=True)
        figs._legend(ax)
    axes[-1].set_xlabel("RMS error of one run (log scale; units in each panel's title)")
    figs._suptitle(fig, f"Each run's RMS error, per method ({cube.sizes['run']} runs)")
    return fig


def fig_within_histograms(data: CampaignData) -> Figure | None:
    """One panel per quantity: histograms (one per method) of each run's share of samples within 2 sigma."""
    got = _error_cube(data)
    if got is None:
        return None
    methods, cube = got
    rows = [q for q in QUANTITIES if _any(cube, methods, q, "within_2sigma")]
    if not rows:
        return None
    fig, axes = figs._new_figure(len(rows), height=1.9)
    bins = np.linspace(0.0, 100.0, 41).tolist()
    for ax, q in zip(axes, rows, strict=True):
        for m in methods:
            v = _per_run(cube, m, q, "within_2sigma")
            if v is None:
                continue
            ax.hist(
                100 * v,
                bins=bins,
                histtype="step",
                lw=1.5,
                color=figs.method_color(m, methods),
                label=f"{m} (median {100 * np.median(v):.0f} %)",
            )
        ax.axvline(95.0, color="black", lw=0.9, ls="--", label="95 % (honest σ)")
        ax.set_ylabel("runs")
        ax.set_title(f"{_LABEL[q]}: share of samples within ± 2σ", fontsize="medium", loc="left")
        figs._legend(ax)
    axes[-1].set_xlabel("share of one run's samples whose error lies within ± 2σ [%]")
    figs._suptitle(fig, "Each run's 2σ coverage, per method")
    return fig


def _any(cube: xr.DataArray, methods: Sequence[str], q: str, stat: str) -> bool:
    return any(_per_run(cube, m, q, stat) is not None for m in methods)


def pooled_samples(records: Sequence[dict[str, Any] | None]) -> dict[str, dict[str, np.ndarray]]:
    """``{method: {"true_mach", "true_alt", quantity, quantity_std: array}}`` pooled over the good runs."""
    pooled: dict[str, dict[str, list[np.ndarray]]] = {}
    for rec in records:
        if not rec or rec.get("status") != "ok":
            continue
        samples = (rec.get("result") or {}).get("samples") or {}
        truth = samples.get("truth")
        if not truth:
            continue
        mach = np.asarray(truth["mach"], float)
        alt = np.asarray(truth["alt"], float)
        for method, errs in samples.items():
            if method == "truth" or not isinstance(errs, Mapping):
                continue
            slot = pooled.setdefault(str(method), {})
            slot.setdefault("true_mach", []).append(mach)
            slot.setdefault("true_alt", []).append(alt)
            for key in (*QUANTITIES, *(f"{q}_std" for q in QUANTITIES)):
                values = errs.get(key)
                arr = np.full(mach.shape, np.nan) if values is None else np.asarray(values, float)
                slot.setdefault(key, []).append(
                    arr if arr.shape == mach.shape else np.full(mach.shape, np.nan)
                )
    return {m: {k: np.concatenate(v) for k, v in d.items()} for m, d in pooled.items()}


def _binned_rms(x: np.ndarray, y: np.ndarray, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    centres = 0.5 * (edges[1:] + edges[:-1])
    out = np.full(centres.shape, np.nan)
    idx = np.digitize(x, edges) - 1
    for b in range(centres.size):
        sel = (idx == b) & np.isfinite(y)
        if sel.sum() >= MIN_PER_BIN:
            out[b] = float(np.sqrt(np.mean(y[sel] ** 2)))
    return centres, out


def fig_error_against(data: CampaignData, axis: str) -> Figure | None:
    """Pooled error against the true Mach number (``axis="mach"``) or altitude (``"alt"``), per quantity.

    In each bin: RMS of the error of every sample of every run (solid) and RMS of the
    estimate's own 1-sigma (dashed); with an honest sigma the two lines lie together.
    """
    pooled = pooled_samples(data.records)
    if not pooled:
        return None
    methods: list[str] = [m for m in METHOD_ORDER if m in pooled]
    methods += [m for m in pooled if m not in methods]
    key = f"true_{axis}"
    x_all = np.concatenate([pooled[m][key] for m in methods])
    x_all = x_all[np.isfinite(x_all)]
    if x_all.size == 0:
        return None
    scale, unit, label = (1.0, "-", "true Mach number") if axis == "mach" else (1e-3, "km", "true altitude")
    edges = np.linspace(float(x_all.min()), float(x_all.max()) + 1e-9, N_BINS + 1)
    rows = [q for q in QUANTITIES if any(np.isfinite(pooled[m].get(q, np.zeros(0))).any() for m in methods)]
    fig, axes = figs._new_figure(len(rows), height=1.9)
    for ax, q in zip(axes, rows, strict=True):
        for m in methods:
            d = pooled[m]
            if q not in d:
                continue
            color = figs.method_color(m, methods)
            centres, rms = _binned_rms(d[key], d[q] * _FACTOR[q], edges)
            ax.plot(centres * scale, rms, color=color, lw=1.4, marker="o", ms=3, label=f"{m} RMS error")
            std = d.get(f"{q}_std")
            if std is not None and np.isfinite(std).any():
                _, rms_std = _binned_rms(d[key], std * _FACTOR[q], edges)
                ax.plot(centres * scale, rms_std, color=color, lw=1.0, ls="--", label=f"{m} RMS σ")
        ax.set_yscale("log")
        _plain_log_labels(ax)
        ax.set_ylabel(f"RMS [{_UNIT[q]}]")
        ax.set_title(_LABEL[q], fontsize="medium", loc="left")
        figs._legend(ax)
    axes[-1].set_xlabel(f"{label} [{unit}]")
    n_runs = sum(
        1 for r in data.records if r and r.get("status") == "ok" and (r.get("result") or {}).get("samples")
    )
    figs._suptitle(fig, f"Error against {label}, pooled over {n_runs} runs")
    return fig


def _plain_log_labels(ax: Any) -> None:
    """Tick labels of a log axis as plain numbers (0.3, 1, 2), not powers of ten."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    ax.yaxis.set_major_locator(LogLocator(base=10.0, subs=(1.0, 2.0, 5.0)))
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
    ax.yaxis.set_minor_formatter(NullFormatter())


def fig_consistency_time(data: CampaignData) -> Figure | None:
    """NEES and NIS against time: average over the runs, its 95 % chi-square bounds and the expected value."""
    ds = data.dataset
    if ds is None:
        return None
    names = sorted(str(n) for n in (data.summary.get("consistency") or {}) if f"{n}_mean" in ds)
    if not names:
        return None
    fig, axes = figs._new_figure(len(names), height=1.9)
    for ax, name in zip(axes, names, strict=False):
        c = data.summary["consistency"][name]
        tdim = f"{name}_time"
        t = np.asarray(ds[tdim].values, float)
        mean = np.asarray(ds[f"{name}_mean"].values, float)
        lo = np.asarray(ds[f"{name}_lower"].values, float)
        hi = np.asarray(ds[f"{name}_upper"].values, float)
        ax.fill_between(t, lo, hi, color="grey", alpha=0.3, lw=0, label=f"95 % bounds, {c['runs']} runs")
        ax.axhline(float(c["dof"]), color="black", lw=0.8, label=f"expected {c['dof']}")
        verdict = "inside" if c.get("inside") else "OUTSIDE"
        ax.plot(t, mean, color="#1f77b4", lw=1.1, label=f"average over runs ({verdict})")
        positive = mean[np.isfinite(mean) & (mean > 0)]
        if positive.size:
            ax.set_yscale("log")
            _plain_log_labels(ax)
        kind = "NEES" if name.lower().startswith("nees") else "NIS"
        ax.set_ylabel(kind)
        ax.set_title(f"{name}: mean {float(c['mean']):.3g}, dof {c['dof']}", fontsize="medium", loc="left")
        figs._legend(ax)
    axes[-1].set_xlabel("time [s] since the start of each flight")
    figs._suptitle(fig, "NEES and NIS against time, averaged over the runs, with χ² bounds")
    return fig


# ---------------------------------------------------------------------------------------------- tables
def _fmt(value: Any, factor: float = 1.0, digits: int = 4) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return f"{float(value) * factor:.{digits}g}"


def _error_table(summary: dict[str, Any]) -> str:
    errors = summary.get("errors") or {}
    header = [
        [
            ("method", 1),
            ("quantity", 1),
            ("RMS median", 1),
            ("RMS p95", 1),
            ("max p95", 1),
            ("within 2σ median", 1),
            ("runs", 1),
        ]
    ]
    rows = []
    order = [m for m in ("zero-wind", "basic", "ekf", "smoother") if m in errors] + [
        m for m in sorted(errors) if m not in ("zero-wind", "basic", "ekf", "smoother")
    ]
    for m in order:
        for q in [q for q in QUANTITIES if q in errors[m]] + [
            q for q in sorted(errors[m]) if q not in QUANTITIES
        ]:
            s = errors[m][q]
            f = _FACTOR.get(q, 1.0)
            unit = _UNIT.get(q, "")
            within = (s.get("within_2sigma") or {}).get("median")
            rows.append(
                [
                    m,
                    f"{q} [{unit}]" if unit else q,
                    _fmt((s.get("rms") or {}).get("median"), f),
                    _fmt((s.get("rms") or {}).get("p95"), f),
                    _fmt((s.get("max") or {}).get("p95"), f),
                    "-" if within is None else f"{100 * float(within):.1f} %",
                    str((s.get("rms") or {}).get("runs", "-")),
                ]
            )
    return table_html(header, rows, left_columns=2)


def _consistency_table(summary: dict[str, Any]) -> str:
    header = [
        [
            ("series", 1),
            ("dof", 1),
            ("runs", 1),
            ("average", 1),
            ("95 % bounds", 1),
            ("verdict", 1),
            ("times inside", 1),
        ]
    ]
    rows = []
    for name, c in sorted((summary.get("consistency") or {}).items()):
        rows.append(
            [
                name,
                str(c["dof"]),
                str(c["runs"]),
                _fmt(c["mean"]),
                f"{_fmt(c['lower'])} to {_fmt(c['upper'])}",
                "inside" if c["inside"] else "OUTSIDE",
                f"{100 * float(c['fraction_of_time_inside']):.0f} %",
            ]
        )
    return table_html(header, rows)


def _tuning_html(data: CampaignData) -> str:
    acc = data.summary.get("accel_model_error") or {}
    if not acc.get("psd_mean_m2_s3"):
        return "<p>The runs recorded no acceleration-model error: nothing to tune from.</p>"
    header = [[("", 1), ("north", 1), ("east", 1), ("down", 1)]]
    rows = [
        ["PSD mean [m²/s³]", *(_fmt(v) for v in acc["psd_mean_m2_s3"])],
        ["PSD median [m²/s³]", *(_fmt(v) for v in acc["psd_median_m2_s3"])],
        ["PSD 95th percentile [m²/s³]", *(_fmt(v) for v in acc["psd_p95_m2_s3"])],
        ["RMS [m/s²]", *(_fmt(v) for v in acc["std_rms_m_s2"])],
        ["correlation time median [s]", *(_fmt(v) for v in acc["corr_time_median_s"])],
    ]
    parts = [table_html(header, rows)]
    used = (data.definition.get("options") or {}).get("config") or {}
    try:
        from vairdata.estimation.config import FilterConfig

        default_psd = float(FilterConfig().accel_noise_psd)
    except ImportError:  # pragma: no cover
        default_psd = math.nan
    ran_with = float(used.get("accel_noise_psd", default_psd))
    source = "the campaign's --config" if "accel_noise_psd" in used else "the estimator's default"
    try:
        from vairdata.montecarlo.tuning import tune_from_campaign

        tuned = tune_from_campaign(data.folder)
        ratio = tuned.accel_noise_psd / ran_with if ran_with > 0 else math.nan
        parts.append(
            f"<p>Tuning outcome: <code>vairdata tune {data.folder.name} --out tuned.toml</code> would write "
            f"<strong>accel_noise_psd = {tuned.accel_noise_psd:.4g} m²/s³</strong> ({tuned.statistic} over "
            f"{tuned.runs} runs, axes combined by their {tuned.combine}); the campaign ran with "
            f"{ran_with:.4g} m²/s³ ({source}), {ratio:.2g} times that. A ratio far from 1 says the "
            "filter's process noise of the acceleration states does not match this campaign's model error "
            "(paper Sec. IV.C).</p>"
        )
    except (InputError, ValueError, KeyError, TypeError) as exc:
        parts.append(f"<p>No tuning outcome: {exc}.</p>")
    others = {k: v for k, v in used.items() if k != "accel_noise_psd"}
    if others:
        parts.append(
            "<p>Other filter settings of the campaign: "
            + ", ".join(f"{k} = {v}" for k, v in sorted(others.items()))
            + ".</p>"
        )
    return "\n".join(parts)


def _failures_html(summary: dict[str, Any]) -> str:
    failures = summary.get("failures") or []
    if not failures:
        return "<p>No run failed.</p>"
    rows = [[str(f["run"]), str(f["seed"]), str(f.get("error", ""))[:300]] for f in failures]
    return table_html([[("run", 1), ("seed", 1), ("error", 1)]], rows, left_columns=1)


# ---------------------------------------------------------------------------------------------- page
def build_campaign_page(
    data: CampaignData, progress: Callable[[str], None] | None = None
) -> tuple[Page, list[FigureEntry], dict[str, Any]]:
    """The campaign's page, its figures and the manifest entries for ``report.json``."""
    from vairdata.montecarlo.aggregate import consistency_warnings
    from vairdata.report.build import _Builder

    builder = _Builder(progress)
    camp = data.summary.get("campaign", {})
    warnings = list(
        data.summary.get("warnings") or consistency_warnings(data.summary.get("consistency") or {})
    )
    checked = (
        f"{len(data.summary.get('consistency') or {})} consistency checks (average NEES/NIS over the runs "
        f"against its 95 % χ² bounds): {len(warnings)} failed."
    )
    sections: list[Section] = []

    errors = Section("Error statistics over the runs", anchor="errors")
    errors.html = (
        "<p>Per method and quantity: median and 95th percentile over the successful runs of each run's RMS "
        "error and maximum error (estimate minus truth, from vairdata.estimation.metrics.evaluate), and "
        "the median share of a run's samples within ± 2σ.</p>" + _error_table(data.summary)
    )
    builder.add(
        errors,
        "campaign_rms",
        "Each run's RMS error",
        fig_rms_histograms(data),
        "Histogram over the runs of each run's RMS error, one line per method, log scale; the legend "
        "gives the median. Angles in degrees, Mach dimensionless, TAS in m/s.",
    )
    builder.add(
        errors,
        "campaign_within_2sigma",
        "Each run's share within 2σ",
        fig_within_histograms(data),
        "Histogram over the runs of the share of a run's samples whose error lies within ± 2σ of the "
        "estimate's own σ; about 95 % (dashed) if the σ is honest, less if it is optimistic.",
    )
    sections.append(errors)

    pooled = Section("Error against Mach number and altitude", anchor="pooled")
    for axis, name in (("mach", "Mach number"), ("alt", "altitude")):
        builder.add(
            pooled,
            f"campaign_error_{axis}",
            f"Error against {name}, pooled over the runs",
            fig_error_against(data, axis),
            f"Every sample of every run (each 0.5 s after the statistics start), binned by the true "
            f"{name} ({N_BINS} bins, those with fewer than {MIN_PER_BIN} samples left out): RMS of the "
            "error (solid) and RMS of the estimate's own 1σ (dashed) per method. With an honest σ "
            "the two lines of a method lie together; a dashed line below the solid one is an "
            "optimistic σ.",
        )
    if not pooled.figures:
        pooled.intro = (
            "The run records carry no error samples (records written before the campaign report "
            "existed, or another run function): no pooled figures."
        )
    sections.append(pooled)

    consistency = Section("Filter consistency", anchor="consistency")
    consistency.html = (
        "<p>NEES (estimation error of α, β, TAS normalized by the published σ) and NIS (innovations "
        "normalized by their predicted covariance) are χ²-distributed with the given degrees of freedom "
        "when the filter is consistent; their average over N runs then lies within the 95 % bounds "
        "χ²(N·dof)/N (Bar-Shalom et al. 2001, Sec. 5.4).</p>"
        + (
            _consistency_table(data.summary)
            if data.summary.get("consistency")
            else "<p>No NEES/NIS series.</p>"
        )
    )
    builder.add(
        consistency,
        "campaign_consistency",
        "NEES and NIS against time",
        fig_consistency_time(data),
        "Average over the runs of each NEES/NIS series at each sampled time (line), the 95 % bounds "
        "for the number of runs with a value there (grey) and the expected value (black); log scale.",
    )
    sections.append(consistency)

    tuning = Section("Tuning", anchor="tuning")
    tuning.html = _tuning_html(data)
    sections.append(tuning)

    failed = Section(f"Failed runs ({len(data.summary.get('failures') or [])})", anchor="failures")
    failed.html = _failures_html(data.summary)
    sections.append(failed)

    try:
        from importlib import metadata

        version = metadata.version("vairdata")
    except Exception:  # pragma: no cover - not installed
        version = "unknown"
    options = data.definition.get("options") or {}
    timing = data.summary.get("timing") or {}
    meta = [
        ("campaign directory", str(data.folder)),
        ("scenario", str(data.name)),
        (
            "runs",
            f"{camp.get('completed', 0)} done, {camp.get('failed', 0)} failed, {camp.get('missing', 0)} not "
            f"run, of {camp.get('runs', 0)}",
        ),
        ("campaign seed", str(data.definition.get("seed", "-"))),
        ("methods", ", ".join(options.get("methods") or []) or "-"),
        ("wall time", "-" if timing.get("wall_time_s") is None else f"{float(timing['wall_time_s']):.0f} s"),
        ("written by", f"vairdata {version}"),
    ]
    page = Page(
        title=f"vairdata campaign report: {data.name}",
        meta=meta,
        notes=[],
        sections=sections,
        warnings=warnings,
        checked=checked,
    )
    return page, builder.entries, {"kind": "campaign", "warnings": warnings}


def write_campaign_report(
    folder: str | os.PathLike[str],
    out_dir: str | os.PathLike[str] | None = None,
    *,
    force: bool = False,
    progress: Callable[[str], None] | None = None,
) -> Path:
    """Write ``<folder>/report/report.html`` (or into ``out_dir``) for a campaign directory.

    Raises
    ------
    InputError
        Not an aggregated campaign directory, or unreadable files (exit status 2).
    OutputExistsError
        A report exists there and ``force`` is false.
    """
    from vairdata.report.build import MANIFEST_NAME, REPORT_NAME, write_report_files

    folder = Path(folder)
    out = Path(out_dir) if out_dir is not None else folder / "report"
    report_path, manifest_path = out / REPORT_NAME, out / MANIFEST_NAME
    if out.exists() and not out.is_dir():
        raise InputError("output exists and is not a directory", out)
    if not force:
        for path in (report_path, manifest_path):
            if path.exists():
                raise OutputExistsError("a report already exists (use --force to overwrite)", path)
    data = load_campaign(folder)
    page, entries, summary = build_campaign_page(data, progress)
    html = render_page(page)
    out.mkdir(parents=True, exist_ok=True)
    write_report_files(out, entries, summary, html)
    return report_path
