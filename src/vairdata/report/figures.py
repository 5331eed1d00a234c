"""The report's figures: matplotlib (Agg canvas), one function per figure.

Every function takes xarray Datasets whose ``time`` is float seconds on one origin (as
:func:`vairdata.report.data.load_run` gives them) and returns a
:class:`matplotlib.figure.Figure`, or ``None`` when the inputs hold nothing to draw. No
physics here: the figures show what the files hold. Data are SI and radians; angles are
converted to degrees only for display. Figures are built on
:class:`~matplotlib.backends.backend_agg.FigureCanvasAgg` directly (no pyplot, no global
state), so rendering works headless and in threads.

The figures follow the paper's Figs. 6-16: air data of each method against the vanes and
probe with the declared accuracies of Table 1 (Figs. 6, 8-11, 13-16), the vane's
oscillation at low airspeed (Fig. 7) and the lateral load factor (Fig. 12), plus what an
analyst looks at next: errors against truth with the 2-sigma envelope, wind, innovations,
normalized innovation squared (NIS) and quality flags.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from vairdata.constants import DEG_TO_RAD, G0
from vairdata.report.data import series_on
from vairdata.report.stats import MEASURED_NAME

ROW_HEIGHT_IN = 2.2
WIDTH_IN = 12.0
LEGEND_IN = 2.7
"""Width (in) right of the axes kept for the legends, so that no legend covers the data."""
MAX_INNOVATION_ROWS = 8

_METHOD_COLORS = {"zero-wind": "#7f7f7f", "basic": "#ff7f0e", "ekf": "#1f77b4", "smoother": "#2ca02c"}
_OTHER_COLORS = ("#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22")
TRUTH_STYLE: dict[str, Any] = {"color": "black", "linestyle": "--", "linewidth": 1.1, "zorder": 5}
MEASURED_COLOR = "#d62728"
FORECAST_COLOR = "#9467bd"

PREFERRED_REFERENCE = ("smoother", "ekf", "basic", "zero-wind")
"""Order in which an estimate stands in for the truth when there is none."""


@dataclass(frozen=True)
class Quantity:
    """How a quantity is shown: factor from SI, display unit and label."""

    factor: float
    unit: str
    label: str

    @property
    def suffix(self) -> str:
        """`` <unit>`` to follow a number, empty for a dimensionless quantity (``-``)."""
        return "" if self.unit in ("", "-") else f" {self.unit}"


QUANTITIES: dict[str, Quantity] = {
    "alpha": Quantity(1.0 / DEG_TO_RAD, "deg", "angle of attack α"),
    "beta": Quantity(1.0 / DEG_TO_RAD, "deg", "sideslip β"),
    "mach": Quantity(1.0, "-", "Mach number"),
    "tas": Quantity(1.0, "m/s", "true airspeed"),
    "wind_n": Quantity(1.0, "m/s", "wind north"),
    "wind_e": Quantity(1.0, "m/s", "wind east"),
    "wind_d": Quantity(1.0, "m/s", "wind down"),
    "alt": Quantity(1e-3, "km", "altitude"),
    "qbar": Quantity(1e-3, "kPa", "dynamic pressure"),
}


def quantity(name: str) -> Quantity:
    """Display convention of ``name`` (unknown names are shown as they are)."""
    return QUANTITIES.get(name, Quantity(1.0, "", name))


def method_color(label: str, order: Sequence[str] = ()) -> str:
    """A fixed colour per method: zero-wind grey, basic orange, EKF blue, smoother green."""
    if label in _METHOD_COLORS:
        return _METHOD_COLORS[label]
    others = [m for m in order if m not in _METHOD_COLORS]
    index = others.index(label) if label in others else abs(hash(label))
    return _OTHER_COLORS[index % len(_OTHER_COLORS)]


def _new_figure(
    rows: int, *, height: float = ROW_HEIGHT_IN, sharex: bool = True
) -> tuple[Figure, list[Axes]]:
    total = 0.9 + height * rows
    fig = Figure(figsize=(WIDTH_IN, total))
    FigureCanvasAgg(fig)
    # fixed margins (in inches) rather than constrained layout: half the rendering time
    fig.subplots_adjust(
        left=0.8 / WIDTH_IN,
        right=1.0 - LEGEND_IN / WIDTH_IN,
        top=1.0 - 0.62 / total,
        bottom=0.5 / total,
        hspace=0.35 * ROW_HEIGHT_IN / height,
    )
    axes = fig.subplots(rows, 1, sharex=sharex, squeeze=False)[:, 0]
    for ax in axes:
        ax.grid(True, linewidth=0.4, alpha=0.6)
    return fig, list(axes)


def _suptitle(fig: Figure, text: str) -> None:
    fig.suptitle(text, y=1.0 - 0.12 / fig.get_figheight(), va="top")


def _time(ds: xr.Dataset) -> np.ndarray:
    return np.asarray(ds["time"].values, dtype=np.float64)


def _values(ds: xr.Dataset, name: str) -> np.ndarray:
    return np.asarray(ds[name].values, dtype=np.float64)


def _time_label(ds: xr.Dataset | None) -> str:
    origin = None if ds is None else ds.attrs.get("time_origin")
    return f"time [s] since {origin}" if origin else "time [s]"


def _ylabel(name: str, prefix: str = "") -> str:
    q = quantity(name)
    unit = f" [{q.unit}]" if q.unit else ""
    return f"{prefix}{q.label}{unit}"


def _legend(ax: Axes) -> None:
    """The legend of ``ax`` to the right of the axes (off the data)."""
    handles, _ = ax.get_legend_handles_labels()
    if handles:
        ax.legend(
            fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, framealpha=0.9
        )


def _sigma_band(ax: Axes, t: np.ndarray, value: np.ndarray, std: np.ndarray | None, color: str) -> bool:
    """Shade ``value +/- 2 std`` (already in display units); whether a band was drawn."""
    if std is None or not np.any(np.isfinite(std)):
        return False
    ax.fill_between(t, value - 2.0 * std, value + 2.0 * std, color=color, alpha=0.22, lw=0)
    return True


def _limits_of_curves(ax: Axes, curves: Sequence[np.ndarray], margin: float = 0.15) -> None:
    """Vertical limits from the curves themselves (0.5-99.5 percentiles), not from wide early bands."""
    values = np.concatenate([np.asarray(c, dtype=np.float64).ravel() for c in curves])
    values = values[np.isfinite(values)]
    if values.size == 0:
        return
    lo, hi = (float(v) for v in np.percentile(values, [0.5, 99.5]))
    span = max(hi - lo, 1e-9 * max(abs(lo), abs(hi), 1.0))
    ax.set_ylim(lo - margin * span, hi + margin * span)


def air_data_title(label: str, has_meas: bool, has_truth: bool, what: str = "measurement") -> str:
    """``"<label>: estimates [with ± 2σ] against <what> and truth"``, naming only what is drawn."""
    against = [w for w, present in ((what, has_meas), ("truth", has_truth)) if present]
    tail = f" against {' and '.join(against)}" if against else " (no measurement, no truth)"
    return f"{label}: estimates with ± 2σ{tail}"


def _first(*datasets: xr.Dataset | None) -> xr.Dataset | None:
    return next((ds for ds in datasets if ds is not None), None)


def _symmetric_limit(series: Sequence[np.ndarray], keep: Sequence[np.ndarray] | None = None) -> float | None:
    """Half-range that shows the bulk of the curves (99th percentile, 30 % margin)."""
    parts = []
    for i, values in enumerate(series):
        v = np.abs(np.asarray(values, dtype=np.float64))
        if keep is not None:
            v = v[keep[i]]
        v = v[np.isfinite(v)]
        if v.size:
            parts.append(float(np.percentile(v, 99.0)))
    if not parts or max(parts) <= 0.0:
        return None
    return 1.3 * max(parts)


def reference_estimate(estimates: Mapping[str, xr.Dataset], name: str) -> tuple[str, xr.Dataset] | None:
    """The estimate that stands in for the truth when there is none (smoother, EKF, basic, ...)."""
    for label in (*PREFERRED_REFERENCE, *estimates):
        if label in estimates and name in estimates[label].variables:
            return label, estimates[label]
    return None


def fig_overview(
    flight: xr.Dataset | None, truth: xr.Dataset | None, estimates: Mapping[str, xr.Dataset]
) -> Figure | None:
    """Altitude, Mach number and true airspeed against time (flight log, truth, each estimate).

    The altitude panel shows the flight log's ``alt`` and each estimate's
    ``pressure_altitude`` (the standard-atmosphere altitude of the estimated pressure).
    """
    rows: list[str] = []
    if (flight is not None and "alt" in flight) or any("pressure_altitude" in e for e in estimates.values()):
        rows.append("alt")
    for name in ("mach", "tas"):
        if (truth is not None and name in truth) or any(name in e for e in estimates.values()):
            rows.append(name)
    if not rows:
        return None
    fig, axes = _new_figure(len(rows))
    order = list(estimates)
    for ax, name in zip(axes, rows, strict=True):
        q = quantity(name)
        if name == "alt":
            if flight is not None and "alt" in flight:
                ax.plot(
                    _time(flight),
                    _values(flight, "alt") * q.factor,
                    color="black",
                    lw=1.3,
                    label="flight log alt (H_meas)",
                )
            for label, est in estimates.items():
                if "pressure_altitude" in est:
                    ax.plot(
                        _time(est),
                        _values(est, "pressure_altitude") * q.factor,
                        lw=0.9,
                        alpha=0.85,
                        color=method_color(label, order),
                        label=f"{label} pressure altitude",
                    )
        else:
            if flight is not None and MEASURED_NAME[name] in flight:
                ax.plot(
                    _time(flight),
                    _values(flight, MEASURED_NAME[name]) * q.factor,
                    lw=0.6,
                    color=MEASURED_COLOR,
                    alpha=0.7,
                    label="measured",
                )
            for label, est in estimates.items():
                if name in est:
                    t_e, v_e = _time(est), _values(est, name) * q.factor
                    std = series_on(est, f"{name}_std", t_e)
                    color = method_color(label, order)
                    if std is not None:
                        ax.fill_between(
                            t_e,
                            v_e - 2 * std * q.factor,
                            v_e + 2 * std * q.factor,
                            color=color,
                            alpha=0.18,
                            lw=0,
                        )
                    ax.plot(t_e, v_e, lw=0.9, color=color, label=label + (" ± 2σ" if std is not None else ""))
            if truth is not None and name in truth:
                ax.plot(_time(truth), _values(truth, name) * q.factor, label="truth", **TRUTH_STYLE)
        ax.set_ylabel(_ylabel(name))
        _legend(ax)
    axes[-1].set_xlabel(_time_label(_first(flight, truth, *estimates.values())))
    _suptitle(fig, "Flight overview")
    return fig


def fig_air_data(
    name: str,
    estimates: Mapping[str, xr.Dataset],
    flight: xr.Dataset | None = None,
    truth: xr.Dataset | None = None,
    bound: float | None = None,
) -> Figure | None:
    """One air-data quantity of each method against the measurement (+/- bound) and the truth.

    Parameters
    ----------
    name
        ``alpha``, ``beta``, ``mach`` or ``tas``.
    estimates
        Method label -> estimate; one panel per estimate holding ``name``.
    flight
        Flight log; its ``<name>_meas`` is drawn with a band of +/- ``bound`` (Table 1).
    truth
        Truth, drawn dashed.
    bound
        Declared accuracy of the measurement, SI/radians, or ``None``.
    """
    labels = [label for label, est in estimates.items() if name in est]
    if not labels:
        return None
    q = quantity(name)
    meas_name = MEASURED_NAME.get(name, f"{name}_meas")
    has_meas = flight is not None and meas_name in flight
    fig, axes = _new_figure(len(labels))
    for ax, label in zip(axes, labels, strict=True):
        est = estimates[label]
        if has_meas:
            assert flight is not None
            t_m, meas = _time(flight), _values(flight, meas_name) * q.factor
            if bound is not None:
                ax.fill_between(
                    t_m,
                    meas - bound * q.factor,
                    meas + bound * q.factor,
                    color=MEASURED_COLOR,
                    alpha=0.15,
                    lw=0,
                    label=f"measured ± {bound * q.factor:g}{q.suffix} (Table 1)",
                )
            ax.plot(t_m, meas, color=MEASURED_COLOR, lw=0.7, alpha=0.8, label="measured")
        t_e, v_e = _time(est), _values(est, name) * q.factor
        color = method_color(label, list(estimates))
        std = series_on(est, f"{name}_std", t_e)
        if std is not None:
            ax.fill_between(
                t_e,
                v_e - 2 * std * q.factor,
                v_e + 2 * std * q.factor,
                color=color,
                alpha=0.3,
                lw=0,
                label=f"{label} ± 2σ (its own)",
                zorder=3,
            )
        ax.plot(t_e, v_e, color=color, lw=1.1, label=f"{label} estimate", zorder=4)
        curves = [v_e]
        if has_meas:
            assert flight is not None
            curves.append(_values(flight, meas_name) * q.factor)
        if truth is not None and name in truth:
            ax.plot(_time(truth), _values(truth, name) * q.factor, label="truth", **TRUTH_STYLE)
            curves.append(_values(truth, name) * q.factor)
        _limits_of_curves(ax, curves)
        ax.set_ylabel(_ylabel(name))
        ax.set_title(label, fontsize="medium", loc="left")
        _legend(ax)
    axes[-1].set_xlabel(_time_label(_first(*estimates.values())))
    what = "vane" if name in ("alpha", "beta") else "probe"
    _suptitle(
        fig,
        air_data_title(
            f"{q.label[0].upper()}{q.label[1:]}", has_meas, truth is not None and name in truth, what
        ),
    )
    return fig


def fig_against_measurement(
    name: str,
    estimates: Mapping[str, xr.Dataset],
    flight: xr.Dataset | None,
    bound: float | None,
    t_from: float | None = None,
) -> Figure | None:
    """Estimate minus vane (or probe) of each method, with the Table 1 accuracy band.

    Where there is no truth this is the figure that judges the estimate: the difference
    should stay within the measurement's declared accuracy (paper Table 1) where the
    measurement is good. The vertical scale keeps the band visible (at least +/- 2 bound,
    at most +/- 8 bound; larger differences leave the frame).
    """
    meas_name = MEASURED_NAME.get(name, f"{name}_meas")
    if flight is None or meas_name not in flight:
        return None
    labels = [label for label, est in estimates.items() if name in est]
    if not labels:
        return None
    q = quantity(name)
    what = "vane" if name in ("alpha", "beta") else "probe"
    fig, axes = _new_figure(len(labels))
    for ax, label in zip(axes, labels, strict=True):
        est = estimates[label]
        t = _time(est)
        meas = series_on(flight, meas_name, t)
        assert meas is not None
        diff = (_values(est, name) - meas) * q.factor
        color = method_color(label, list(estimates))
        if bound is not None:
            b = bound * q.factor
            ax.axhspan(-b, b, color="#bbbbbb", alpha=0.45, lw=0, label=f"± {b:g}{q.suffix} (Table 1)")
        ax.plot(t, diff, color=color, lw=0.8, label=f"{label} − {what}")
        ax.axhline(0.0, color="black", lw=0.6)
        keep = t >= t_from if t_from is not None else np.ones(t.shape, dtype=bool)
        if t_from is not None and t[0] < t_from < t[-1]:
            ax.axvline(t_from, color="black", lw=0.8, ls=":", label="statistics from here")
        limit = _symmetric_limit([diff], [keep])
        if bound is not None:
            b = bound * q.factor
            limit = float(np.clip(limit if limit is not None else 2 * b, 2 * b, 8 * b))
        if limit is not None:
            ax.set_ylim(-limit, limit)
        ax.set_ylabel(f"estimate − {what} [{q.unit}]" if q.unit and q.unit != "-" else f"estimate − {what}")
        ax.set_title(label, fontsize="medium", loc="left")
        _legend(ax)
    axes[-1].set_xlabel(_time_label(flight))
    band = "with the Table 1 accuracy" if bound is not None else "(Table 1 declares no accuracy)"
    _suptitle(fig, f"{q.label[0].upper()}{q.label[1:]}: estimate minus {what} {band}")
    return fig


ATMOSPHERE: tuple[tuple[str, str, float, str], ...] = (
    ("temperature", "static temperature T", 1.0, "K"),
    ("pressure", "static pressure p", 1e-2, "hPa"),
    ("qbar", "dynamic pressure q̄", 1e-3, "kPa"),
    ("pressure_altitude", "pressure altitude", 1e-3, "km"),
)
"""Panels of :func:`fig_atmosphere`: variable, label, factor from SI, display unit."""


def qbar_sigma_from_mach(est: xr.Dataset) -> np.ndarray | None:
    """1-sigma of q-bar from the Mach number's: ``qbar = (gamma / 2) p M^2`` gives ``2 qbar sigma_M / M``.

    The static pressure's own error is left out (the estimate publishes none); ``None``
    without ``qbar``, ``mach`` and ``mach_std``.
    """
    if not all(n in est for n in ("qbar", "mach", "mach_std")):
        return None
    mach = _values(est, "mach")
    with np.errstate(invalid="ignore", divide="ignore"):
        sigma = 2.0 * _values(est, "qbar") * _values(est, "mach_std") / np.where(mach > 0, mach, np.nan)
    return np.asarray(sigma, dtype=np.float64)


def fig_atmosphere(
    flight: xr.Dataset | None, truth: xr.Dataset | None, estimates: Mapping[str, xr.Dataset]
) -> Figure | None:
    """Static temperature, static pressure, dynamic pressure and pressure altitude of each estimate.

    With ``<name>_std`` in an estimate its +/- 2 sigma band is shaded (where the estimator
    publishes none, the caption says so); the truth is dashed where it has the variable;
    the pressure-altitude panel also shows the flight log's altitude (GNSS/INS, geometric).
    """
    rows = [row for row in ATMOSPHERE if any(row[0] in e for e in estimates.values())]
    if not rows:
        return None
    fig, axes = _new_figure(len(rows))
    order = list(estimates)
    for ax, (name, label, factor, unit) in zip(axes, rows, strict=True):
        for method, est in estimates.items():
            if name not in est:
                continue
            t, v = _time(est), _values(est, name) * factor
            color = method_color(method, order)
            std = series_on(est, f"{name}_std", t)
            if std is None and name == "qbar":
                std = qbar_sigma_from_mach(est)
            drawn = _sigma_band(ax, t, v, None if std is None else std * factor, color)
            ax.plot(t, v, color=color, lw=0.9, label=method + (" ± 2σ" if drawn else ""))
        if name == "pressure_altitude" and flight is not None and "alt" in flight:
            ax.plot(
                _time(flight),
                _values(flight, "alt") * factor,
                color="black",
                lw=0.9,
                ls=":",
                label="flight log alt (geometric)",
            )
        truth_name = "alt" if name == "pressure_altitude" else name
        if truth is not None and name != "pressure_altitude" and truth_name in truth:
            ax.plot(_time(truth), _values(truth, truth_name) * factor, label="truth", **TRUTH_STYLE)
        ax.set_ylabel(f"{label} [{unit}]")
        _legend(ax)
    axes[-1].set_xlabel(_time_label(_first(flight, truth, *estimates.values())))
    _suptitle(fig, "Atmosphere along the flight: T, p, q̄ and pressure altitude")
    return fig


def fig_error(
    name: str, estimates: Mapping[str, xr.Dataset], truth: xr.Dataset | None, t_from: float | None = None
) -> Figure | None:
    """Estimation error (estimate minus truth) of each method with its 2-sigma envelope.

    The envelope is +/- 2 ``<name>_std`` of the estimate itself; a dotted line marks
    ``t_from``, the start of the statistics window. The vertical scale shows the bulk of
    the curves after ``t_from`` (early transients may leave the frame).
    """
    if truth is None or name not in truth:
        return None
    labels = [label for label, est in estimates.items() if name in est]
    if not labels:
        return None
    q = quantity(name)
    fig, axes = _new_figure(len(labels))
    for ax, label in zip(axes, labels, strict=True):
        est = estimates[label]
        t = _time(est)
        true = series_on(truth, name, t)
        assert true is not None
        err = (_values(est, name) - true) * q.factor
        std = series_on(est, f"{name}_std", t)
        color = method_color(label, list(estimates))
        curves = [err]
        ax.plot(t, err, color=color, lw=0.9, label=f"{label} error")
        if std is not None:
            band = 2.0 * std * q.factor
            ax.fill_between(t, -band, band, color=color, alpha=0.15, lw=0)
            ax.plot(t, band, color="black", lw=0.8, ls="--", label="± 2σ (estimate's own)")
            ax.plot(t, -band, color="black", lw=0.8, ls="--")
            curves.append(band)
        ax.axhline(0.0, color="black", lw=0.6)
        keep = t >= t_from if t_from is not None else np.ones(t.shape, dtype=bool)
        if t_from is not None and t[0] < t_from < t[-1]:
            ax.axvline(t_from, color="black", lw=0.8, ls=":", label="statistics from here")
        limit = _symmetric_limit(curves, [keep] * len(curves))
        if limit is not None:
            ax.set_ylim(-limit, limit)
        ax.set_ylabel(f"error [{q.unit}]" if q.unit else "error")
        ax.set_title(label, fontsize="medium", loc="left")
        _legend(ax)
    axes[-1].set_xlabel(_time_label(truth))
    _suptitle(fig, f"Error in {q.label} against truth, with the 2σ envelope")
    return fig


def wind_title(has_forecast: bool, has_truth: bool) -> str:
    """``"Wind: estimated[, forecast][ and true]"``, naming only what is drawn."""
    parts = ["estimated", *(["forecast"] if has_forecast else []), *(["true"] if has_truth else [])]
    return "Wind: " + (", ".join(parts[:-1]) + " and " + parts[-1] if len(parts) > 1 else parts[0])


def fig_wind(estimates: Mapping[str, xr.Dataset], truth: xr.Dataset | None) -> Figure | None:
    """Estimated, forecast and true wind, north and east components.

    Each estimate's ``wind_n``/``wind_e`` with its 2-sigma band; the forecast wind at the
    vehicle (``forecast_wind_n``/``forecast_wind_e``) when an estimate carries it. Without
    it, the basic method's wind is labelled as the forecast: basic VAD takes the forecast
    wind as it is (paper Sec. II).
    """
    components = ("wind_n", "wind_e")
    have_est = any(c in est for est in estimates.values() for c in components)
    have_truth = truth is not None and any(c in truth for c in components)
    if not (have_est or have_truth):
        return None
    fig, axes = _new_figure(2, height=2.6)
    order = list(estimates)
    has_forecast = any(f"forecast_{c}" in est for est in estimates.values() for c in components)
    for ax, comp in zip(axes, components, strict=True):
        forecast_drawn = False
        for label, est in estimates.items():
            if comp not in est:
                continue
            t, w = _time(est), _values(est, comp)
            color = method_color(label, order)
            std = series_on(est, f"{comp}_std", t)
            if std is not None and label != "zero-wind":
                ax.fill_between(t, w - 2 * std, w + 2 * std, color=color, alpha=0.12, lw=0)
            name = f"{label} (= forecast)" if label == "basic" and not has_forecast else label
            ax.plot(t, w, color=color, lw=1.0, label=name + (" ± 2σ" if std is not None else ""))
            if not forecast_drawn and f"forecast_{comp}" in est:
                ax.plot(
                    t,
                    _values(est, f"forecast_{comp}"),
                    color=FORECAST_COLOR,
                    lw=1.4,
                    ls=":",
                    label="forecast at the vehicle",
                )
                forecast_drawn = True
        if truth is not None and comp in truth:
            ax.plot(_time(truth), _values(truth, comp), label="truth", **TRUTH_STYLE)
        ax.set_ylabel(_ylabel(comp))
        _legend(ax)
    axes[-1].set_xlabel(_time_label(_first(truth, *estimates.values())))
    _suptitle(fig, wind_title(has_forecast, have_truth) + " (towards which the air moves)")
    return fig


def fig_vane_oscillation(
    flight: xr.Dataset | None,
    truth: xr.Dataset | None,
    estimates: Mapping[str, xr.Dataset],
    window: float = 20.0,
) -> tuple[Figure, str] | None:
    """The vanes at low airspeed (paper Fig. 7): measured alpha and beta in the first ``window`` s.

    Drawn against the truth, or, without truth, against the best estimate (smoother, EKF,
    basic); a last panel shows the airspeed, to see why the vanes ring.

    Returns
    -------
    (Figure, str) or None
        The figure and the label of the reference drawn ("truth" or a method).
    """
    if flight is None:
        return None
    names = [n for n in ("alpha", "beta") if MEASURED_NAME[n] in flight]
    if not names:
        return None
    t_f = _time(flight)
    t_end = t_f[0] + window
    fig, axes = _new_figure(len(names) + 1)
    reference_label = "truth"
    for ax, name in zip(axes, names, strict=False):
        q = quantity(name)
        sel = t_f <= t_end
        ax.plot(
            t_f[sel],
            _values(flight, MEASURED_NAME[name])[sel] * q.factor,
            color=MEASURED_COLOR,
            lw=1.0,
            label="measured (vane)",
        )
        if truth is not None and name in truth:
            t = _time(truth)
            sel_t = t <= t_end
            ax.plot(t[sel_t], _values(truth, name)[sel_t] * q.factor, label="truth", **TRUTH_STYLE)
        else:
            ref = reference_estimate(estimates, name)
            if ref is not None:
                reference_label, est = ref
                t = _time(est)
                sel_t = t <= t_end
                ax.plot(
                    t[sel_t],
                    _values(est, name)[sel_t] * q.factor,
                    lw=1.1,
                    color=method_color(reference_label),
                    label=f"{reference_label} estimate",
                )
        ax.set_ylabel(_ylabel(name))
        _legend(ax)
    ax = axes[-1]
    speed_sources: list[tuple[str, xr.Dataset | None, str, dict[str, Any]]] = [
        ("measured", flight, "tas_meas", {"color": MEASURED_COLOR, "lw": 1.0}),
    ]
    ref_tas = reference_estimate(estimates, "tas")
    if ref_tas is not None:
        style: dict[str, Any] = {"color": method_color(ref_tas[0], list(estimates)), "lw": 1.1}
        speed_sources.append((f"{ref_tas[0]} estimate", ref_tas[1], "tas", style))
    speed_sources.append(("truth", truth, "tas", TRUTH_STYLE))
    for label, ds, var, style in speed_sources:
        if ds is not None and var in ds:
            t = _time(ds)
            sel_t = t <= t_end
            ax.plot(t[sel_t], _values(ds, var)[sel_t], label=label, **style)
    ax.set_ylabel(_ylabel("tas"))
    _legend(ax)
    ax.set_xlim(t_f[0], t_end)
    axes[-1].set_xlabel(_time_label(flight))
    _suptitle(fig, f"Vanes at low airspeed: the first {window:g} s")
    return fig, reference_label


def fig_lateral_load_factor(
    flight: xr.Dataset | None, truth: xr.Dataset | None, estimates: Mapping[str, xr.Dataset]
) -> Figure | None:
    """Lateral load factor n_y = f_y / g0 (paper Fig. 12), above the sideslip it goes with.

    ``g0`` is standard gravity: a load factor is specific force in units of g0.
    """
    if flight is None or "f_y" not in flight:
        return None
    have_beta = (
        (truth is not None and "beta" in truth)
        or "beta_meas" in flight
        or any("beta" in e for e in estimates.values())
    )
    fig, axes = _new_figure(2 if have_beta else 1)
    axes[0].plot(_time(flight), _values(flight, "f_y") / G0, color="black", lw=0.8, label="n_y = f_y / g0")
    axes[0].axhline(0.0, color="grey", lw=0.6)
    axes[0].set_ylabel("lateral load factor [g]")
    _legend(axes[0])
    if have_beta:
        ax = axes[1]
        q = quantity("beta")
        if "beta_meas" in flight:
            ax.plot(
                _time(flight),
                _values(flight, "beta_meas") * q.factor,
                color=MEASURED_COLOR,
                lw=0.6,
                alpha=0.7,
                label="measured",
            )
        for label, est in estimates.items():
            if "beta" in est:
                ax.plot(
                    _time(est),
                    _values(est, "beta") * q.factor,
                    lw=0.9,
                    color=method_color(label, list(estimates)),
                    label=label,
                )
        if truth is not None and "beta" in truth:
            ax.plot(_time(truth), _values(truth, "beta") * q.factor, label="truth", **TRUTH_STYLE)
        ax.set_ylabel(_ylabel("beta"))
        _legend(ax)
    axes[-1].set_xlabel(_time_label(flight))
    _suptitle(fig, "Lateral load factor and sideslip")
    return fig


def _column_units(units: str, n: int) -> list[str]:
    """Units of each of ``n`` columns from a ``units`` attribute, ``"m/s; m/s^2"`` style allowed.

    One unit applies to every column; k units separated by ``;`` with k dividing n apply to
    consecutive equal blocks (``"m/s; m/s^2"`` over v_n v_e v_d f_x f_y f_z).
    """
    parts = [p.strip() for p in units.split(";")] if units else [""]
    if len(parts) == 1:
        return parts * n
    if n % len(parts) == 0:
        return [u for u in parts for _ in range(n // len(parts))]
    return [units] * n


def innovation_series(estimate: xr.Dataset) -> list[tuple[str, np.ndarray, np.ndarray | None, str]]:
    """Innovation time series of an estimate: (label, values, 1-sigma or None, units).

    Innovations are the data variables whose name contains ``innov`` (not ``*_std``); a
    two-dimensional one (time, k) gives one series per k, labelled by the coordinate of its
    second dimension. Their ``<name>_std`` companion, when present, is the predicted
    1-sigma (square root of the diagonal of S).
    """
    out: list[tuple[str, np.ndarray, np.ndarray | None, str]] = []
    for name in sorted(map(str, estimate.data_vars)):
        if "innov" not in name.lower() or name.endswith("_std"):
            continue
        var = estimate[name]
        if not var.dims or var.dims[0] != "time" or var.ndim > 2:
            continue
        std_var = estimate[f"{name}_std"] if f"{name}_std" in estimate else None
        units = str(var.attrs.get("units", ""))
        if var.ndim == 1:
            std = None if std_var is None or std_var.shape != var.shape else np.asarray(std_var.values, float)
            out.append((name, np.asarray(var.values, float), std, units))
            continue
        other = var.dims[1]
        keys = estimate[other].values if other in estimate.coords else np.arange(var.shape[1])
        col_units = _column_units(units, var.shape[1])
        for k, key in enumerate(keys):
            std = None
            if std_var is not None and std_var.shape == var.shape:
                std = np.asarray(std_var.values[:, k], float)
            out.append((f"{name}[{key}]", np.asarray(var.values[:, k], float), std, col_units[k]))
    return out


def fig_innovations(estimate: xr.Dataset, label: str) -> Figure | None:
    """Innovations (measurement minus prediction) of one estimate, with +/- 2 predicted sigma.

    At most ``MAX_INNOVATION_ROWS`` panels; radians are shown in degrees.
    """
    series = innovation_series(estimate)[:MAX_INNOVATION_ROWS]
    if not series:
        return None
    t = _time(estimate)
    fig, axes = _new_figure(len(series), height=1.5)
    color = method_color(label)
    for ax, (name, values, std, units) in zip(axes, series, strict=True):
        factor, unit = (1.0 / DEG_TO_RAD, "deg") if units == "rad" else (1.0, units)
        if units == "rad/s":
            factor, unit = 1.0 / DEG_TO_RAD, "deg/s"
        sparse = np.mean(np.isfinite(values)) < 0.5
        if std is not None:
            ax.fill_between(
                t, -2 * std * factor, 2 * std * factor, color=color, alpha=0.2, lw=0, label="± 2σ predicted"
            )
        ax.plot(
            t,
            values * factor,
            color=color,
            lw=0.7,
            marker="." if sparse else None,
            ms=2,
            ls="none" if sparse else "-",
            label=name,
        )
        ax.axhline(0.0, color="black", lw=0.5)
        ax.set_ylabel(f"[{unit}]" if unit else "")
        _legend(ax)
    axes[-1].set_xlabel(_time_label(estimate))
    _suptitle(fig, f"Innovations of the {label} estimate")
    return fig


def nis_variables(estimate: xr.Dataset) -> list[str]:
    """NIS series of an estimate: ``nis`` and ``nis_<group>`` variables along ``time``."""
    return [
        str(name)
        for name in estimate.data_vars
        if (str(name) == "nis" or str(name).startswith("nis_"))
        and not str(name).endswith("_std")
        and estimate[name].dims == ("time",)
    ]


def nis_dof(estimate: xr.Dataset, name: str = "nis") -> int | None:
    """Degrees of freedom of a NIS series.

    From its attribute ``dof`` (or ``degrees_of_freedom``, ``n_measurements``,
    ``measurement_dimension``) when given; otherwise the number of innovation series
    shared equally among the NIS series (6 innovations and ``nis_velocity``,
    ``nis_force`` give 3 each); ``None`` when that does not divide.
    """
    attrs = estimate[name].attrs
    for key in ("dof", "degrees_of_freedom", "n_measurements", "measurement_dimension"):
        if key in attrs:
            try:
                value = int(np.asarray(attrs[key]).ravel()[0])
            except (TypeError, ValueError):
                continue
            if value > 0:
                return value
    n = len(innovation_series(estimate))
    groups = max(1, len(nis_variables(estimate)))
    return n // groups if n > 0 and n % groups == 0 else None


def nis_bounds(dof: int, probability: float = 0.95) -> tuple[float, float]:
    """Two-sided chi-square interval holding ``probability`` of single NIS values."""
    from scipy.stats import chi2

    tail = 0.5 * (1.0 - probability)
    return float(chi2.ppf(tail, dof)), float(chi2.ppf(1.0 - tail, dof))


def fig_nis(estimates: Mapping[str, xr.Dataset]) -> Figure | None:
    """Normalized innovation squared of each estimate and NIS series, with its 95 % chi-square band.

    One panel per (estimate, series: ``nis`` or ``nis_<group>``); log scale; the line is a
    1-s running mean (centred), the dots the single values.
    """
    panels = [(label, name) for label, est in estimates.items() for name in nis_variables(est)]
    if not panels:
        return None
    fig, axes = _new_figure(len(panels), height=1.9)
    for ax, (label, name) in zip(axes, panels, strict=True):
        est = estimates[label]
        t, nis = _time(est), _values(est, name)
        color = method_color(label, list(estimates))
        positive = np.where(nis > 0, nis, np.nan)
        ax.plot(t, positive, ls="none", marker=".", ms=1.5, color=color, alpha=0.35, label=name)
        if t.size > 2:
            dt = float(np.median(np.diff(t)))
            width = max(1, round(1.0 / dt)) if dt > 0 else 1
            finite = np.isfinite(nis)
            kernel = np.ones(width)
            num = np.convolve(np.where(finite, nis, 0.0), kernel, mode="same")
            den = np.convolve(finite.astype(float), kernel, mode="same")
            with np.errstate(invalid="ignore", divide="ignore"):
                mean = np.where(den > 0, num / den, np.nan)
            ax.plot(t, np.where(mean > 0, mean, np.nan), color=color, lw=1.1, label="1-s running mean")
        dof = nis_dof(est, name)
        if dof is not None:
            lo, hi = nis_bounds(dof)
            ax.axhline(dof, color="black", lw=0.8, label=f"expected mean {dof}")
            ax.axhspan(lo, hi, color="grey", alpha=0.15, lw=0, label=f"95 % χ²({dof}) interval")
        if np.any(positive > 0):
            ax.set_yscale("log")
        ax.set_ylabel("NIS")
        ax.set_title(f"{label}: {name}", fontsize="medium", loc="left")
        _legend(ax)
    axes[-1].set_xlabel(_time_label(_first(*estimates.values())))
    _suptitle(fig, "Normalized innovation squared (filter consistency)")
    return fig


def quality_bits(values: np.ndarray) -> list[int]:
    """The powers of two set anywhere in integer flags ``values`` (NaN and negatives ignored)."""
    finite = values[np.isfinite(values)]
    flags = finite[(finite >= 0) & (finite == np.round(finite))].astype(np.int64)
    combined = int(np.bitwise_or.reduce(flags)) if flags.size else 0
    return [1 << b for b in range(combined.bit_length()) if combined & (1 << b)]


def fig_quality(estimates: Mapping[str, xr.Dataset]) -> Figure | None:
    """Quality bit flags of each estimate against time: one row per bit, shaded where set.

    ``None`` when no estimate has ``quality`` or no flag is set anywhere (the caller says so).
    """
    labels = [
        label for label, est in estimates.items() if "quality" in est and est["quality"].dims == ("time",)
    ]
    if not any(quality_bits(_values(estimates[label], "quality")) for label in labels):
        return None
    fig, axes = _new_figure(len(labels), height=1.3)
    for ax, label in zip(axes, labels, strict=True):
        est = estimates[label]
        t, q = _time(est), _values(est, "quality")
        color = method_color(label, list(estimates))
        bits = quality_bits(q)
        flags = np.where(np.isfinite(q), q, 0).astype(np.int64)
        for i, bit in enumerate(bits):
            ax.fill_between(
                t, i - 0.4, i + 0.4, where=(flags & bit) != 0, step="post", color=color, alpha=0.8, lw=0
            )
        if bits:
            ax.set_yticks(range(len(bits)), [f"bit {b}" for b in bits])
        else:
            ax.set_yticks([])
            ax.text(0.5, 0.5, "no flag set", transform=ax.transAxes, ha="center", va="center", color="grey")
        ax.set_ylim(-0.6, max(len(bits), 1) - 0.4)
        ax.set_xlim(t[0], t[-1])
        share = float(np.mean(flags != 0)) if flags.size else 0.0
        ax.set_title(f"{label}: {100 * share:.1f} % of samples flagged", fontsize="medium", loc="left")
    axes[-1].set_xlabel(_time_label(_first(*estimates.values())))
    _suptitle(fig, "Quality flags (shaded where set)")
    return fig


def quality_meanings(estimates: Mapping[str, xr.Dataset]) -> dict[str, str]:
    """Method -> what its quality bits mean (``long_name`` or CF ``flag_meanings``), where given."""
    out = {}
    for label, est in estimates.items():
        if "quality" in est:
            attrs = est["quality"].attrs
            meaning = attrs.get("long_name") or attrs.get("flag_meanings")
            if meaning:
                out[label] = str(meaning)
    return out
