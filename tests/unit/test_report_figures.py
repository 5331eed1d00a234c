"""The report's figure functions (vairdata.report.figures): what they draw, and in which units."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from vairdata.constants import G0
from vairdata.report import figures as figs
from vairdata.report.data import RunData, load_run
from vairdata.report.sample import write_sample_run


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> RunData:
    path = tmp_path_factory.mktemp("run")
    write_sample_run(path, duration=30.0, rate_hz=5.0)
    return load_run(path)


def _line(fig: Figure, label: str, axis: int = 0) -> Line2D:
    for line in fig.axes[axis].get_lines():
        if line.get_label() == label:
            return line
    raise AssertionError(f"no line {label!r} in axis {axis}: {[x.get_label() for x in fig.axes[axis].lines]}")


def _y(line: Line2D) -> np.ndarray:
    return np.asarray(line.get_ydata(), dtype=np.float64)


def test_air_data_in_degrees_one_panel_per_method(run: RunData) -> None:
    fig = figs.fig_air_data("alpha", run.estimates, run.flight, run.truth, np.deg2rad(0.5))
    assert fig is not None
    assert len(fig.axes) == 4
    ekf = run.estimates["ekf"]
    line = _line(fig, "ekf estimate", 2)
    np.testing.assert_allclose(line.get_ydata(), np.degrees(ekf["alpha"].values))
    assert run.truth is not None
    np.testing.assert_allclose(_y(_line(fig, "truth", 2)), np.degrees(run.truth["alpha"].values))
    assert run.flight is not None
    np.testing.assert_allclose(_y(_line(fig, "measured", 0)), np.degrees(run.flight["alpha_meas"].values))
    # the Table 1 band is +/- 0.5 deg around the measurement
    band = fig.axes[0].collections[0]
    assert "0.5 deg" in str(band.get_label())
    vertices = band.get_paths()[0].vertices
    meas_deg = np.degrees(run.flight["alpha_meas"].values)
    assert vertices[:, 1].max() == pytest.approx(meas_deg.max() + 0.5)
    assert vertices[:, 1].min() == pytest.approx(meas_deg.min() - 0.5)


def test_mach_is_not_converted(run: RunData) -> None:
    fig = figs.fig_air_data("mach", run.estimates, run.flight, run.truth, 0.01)
    assert fig is not None
    np.testing.assert_allclose(_y(_line(fig, "basic estimate", 1)), run.estimates["basic"]["mach"].values)


def test_error_is_estimate_minus_truth_with_2sigma(run: RunData) -> None:
    fig = figs.fig_error("beta", run.estimates, run.truth, t_from=15.0)
    assert fig is not None and run.truth is not None
    est = run.estimates["smoother"]
    expected = np.degrees(est["beta"].values - run.truth["beta"].values)
    np.testing.assert_allclose(_y(_line(fig, "smoother error", 3)), expected)
    np.testing.assert_allclose(
        _line(fig, "± 2σ (estimate's own)", 3).get_ydata(), 2.0 * np.degrees(est["beta_std"].values)
    )
    assert figs.fig_error("beta", run.estimates, None) is None


def test_wind_draws_forecast_only_when_present(run: RunData) -> None:
    fig = figs.fig_wind(run.estimates, run.truth)
    assert fig is not None
    labels = [line.get_label() for line in fig.axes[0].get_lines()]
    assert "forecast at the vehicle" in labels and "truth" in labels
    without = {
        k: v.drop_vars(["forecast_wind_n", "forecast_wind_e"], errors="ignore")
        for k, v in run.estimates.items()
    }
    fig = figs.fig_wind(without, None)
    assert fig is not None
    labels = [line.get_label() for line in fig.axes[0].get_lines()]
    assert "forecast at the vehicle" not in labels and "truth" not in labels


def test_vane_oscillation_window_and_reference(run: RunData) -> None:
    result = figs.fig_vane_oscillation(run.flight, run.truth, run.estimates, window=20.0)
    assert result is not None
    fig, reference = result
    assert reference == "truth"
    t = _line(fig, "measured (vane)", 0).get_xdata()
    assert np.max(t) <= 20.0 and np.min(t) == 0.0
    fig, reference = figs.fig_vane_oscillation(run.flight, None, run.estimates) or (None, "")
    assert reference == "smoother"
    assert figs.fig_vane_oscillation(None, run.truth, run.estimates) is None


def test_lateral_load_factor_is_fy_over_g0(run: RunData) -> None:
    fig = figs.fig_lateral_load_factor(run.flight, run.truth, run.estimates)
    assert fig is not None and run.flight is not None
    np.testing.assert_allclose(_y(_line(fig, "n_y = f_y / g0", 0)), run.flight["f_y"].values / G0)
    assert figs.fig_lateral_load_factor(None, run.truth, run.estimates) is None


def test_innovations_and_nis(run: RunData) -> None:
    series = figs.innovation_series(run.estimates["ekf"])
    assert [s[0] for s in series] == ["innovation[f_x]", "innovation[f_y]", "innovation[f_z]"]
    assert all(s[2] is not None for s in series)
    assert figs.fig_innovations(run.estimates["ekf"], "ekf") is not None
    assert figs.fig_innovations(run.estimates["basic"], "basic") is None
    assert figs.nis_variables(run.estimates["ekf"]) == ["nis"]
    assert figs.nis_dof(run.estimates["ekf"]) == 3  # from the attribute
    fig = figs.fig_nis(run.estimates)
    assert fig is not None and len(fig.axes) == 3  # ekf nis, smoother nis_velocity and nis_force


def test_estimation_layout_two_nis_groups_mixed_units(run: RunData) -> None:
    smoother = run.estimates["smoother"]
    series = figs.innovation_series(smoother)
    assert [s[3] for s in series] == ["m/s"] * 3 + ["m/s^2"] * 3
    assert sorted(figs.nis_variables(smoother)) == ["nis_force", "nis_velocity"]
    # no dof attribute: six innovations shared by two NIS series
    assert figs.nis_dof(smoother, "nis_velocity") == 3
    assert figs._column_units("m/s; m/s^2", 6) == ["m/s"] * 3 + ["m/s^2"] * 3
    assert figs._column_units("rad", 2) == ["rad", "rad"]
    assert figs._column_units("a; b", 3) == ["a; b"] * 3


def test_quality_bits(run: RunData) -> None:
    assert figs.quality_bits(np.array([0.0, 4.0, 5.0, np.nan, 16.0])) == [1, 4, 16]
    assert figs.quality_bits(np.zeros(3)) == []
    fig = figs.fig_quality(run.estimates)
    assert fig is not None
    assert len(fig.axes) == 2  # ekf and smoother carry quality
    assert [t.get_text() for t in fig.axes[0].get_yticklabels()] == ["bit 1", "bit 4"]
    assert "low TAS" in figs.quality_meanings(run.estimates)["ekf"]
    quiet = {k: v.assign(quality=v["quality"] * 0) for k, v in run.estimates.items() if "quality" in v}
    assert figs.fig_quality(quiet) is None  # nothing flagged: no figure


def test_nis_bounds_are_chi_square_quantiles() -> None:
    # independent reference: the chi-square(2) CDF is 1 - exp(-x/2)
    lo, hi = figs.nis_bounds(2, 0.95)
    assert 1 - np.exp(-lo / 2) == pytest.approx(0.025)
    assert 1 - np.exp(-hi / 2) == pytest.approx(0.975)


def test_figures_without_inputs_are_none() -> None:
    t = np.arange(5.0)
    est = {"ekf": xr.Dataset({"tas": ("time", np.full(5, 100.0))}, coords={"time": t})}
    assert figs.fig_air_data("alpha", est) is None
    assert figs.fig_wind(est, None) is None
    assert figs.fig_nis(est) is None
    assert figs.fig_quality(est) is None
    fig = figs.fig_overview(None, None, est)
    assert fig is not None and len(fig.axes) == 1


def test_figure_renders_headless(run: RunData, tmp_path: Path) -> None:
    fig = figs.fig_overview(run.flight, run.truth, run.estimates)
    assert fig is not None
    out = tmp_path / "overview.png"
    fig.savefig(out, format="png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
