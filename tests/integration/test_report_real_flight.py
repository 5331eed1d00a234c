"""The report of a flight with no truth: a CSV (or Parquet) log with measured vanes only."""

from __future__ import annotations

import json
from io import BytesIO
from pathlib import Path

import numpy as np
import pytest
from matplotlib.collections import PolyCollection
from matplotlib.image import imread

from vairdata.report import figures as figs
from vairdata.report import write_report
from vairdata.report.data import load_run
from vairdata.report.sample import write_sample_run


def no_truth_run(folder: Path, fmt: str = "csv") -> Path:
    """A run directory as a real flight gives it: estimates and the log as a table, no truth."""
    return write_sample_run(folder, duration=30.0, rate_hz=5.0, truth=False, flight_format=fmt)


@pytest.fixture(scope="module")
def report_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    run = no_truth_run(tmp_path_factory.mktemp("real") / "run")
    write_report(run)
    return run / "report"


def test_the_table_log_is_read_and_the_page_says_what_is_present(report_dir: Path) -> None:
    manifest = json.loads((report_dir / "report.json").read_text())
    figures = set(manifest["figures"])
    assert {"alpha.png", "atmosphere.png", "minus_alpha_meas.png", "minus_mach_meas.png"} <= figures
    assert "vane_oscillation.png" in figures  # needs the log: it was read from flight.csv
    assert not any(f.startswith("error_") for f in figures)  # no truth, no error figure
    html = (report_dir / "report.html").read_text(encoding="utf-8")
    assert "flight.csv" in html
    titles = [c for f, c in manifest["captions"].items() if f in ("alpha.png", "beta.png", "mach.png")]
    assert titles and all("no truth in the run" in c for c in titles)
    assert "against vane" in html and "against vane and truth" not in html


def test_no_figure_is_empty(report_dir: Path) -> None:
    manifest = json.loads((report_dir / "report.json").read_text())
    for name in manifest["figures"]:
        pixels = imread(BytesIO((report_dir / name).read_bytes()), format="png")[..., :3]
        inked = np.mean(np.any(pixels < 0.9, axis=-1))
        colored = np.mean(np.ptp(pixels, axis=-1) > 0.2)  # curves and bands, not only black axes
        assert inked > 0.02 and colored > 0.003, (name, inked, colored)


def test_every_estimate_panel_has_its_sigma_band(tmp_path: Path) -> None:
    run = load_run(no_truth_run(tmp_path / "run", fmt="parquet"))
    assert run.flight is not None and run.flight_file == "flight.parquet"
    for name in ("alpha", "beta", "mach", "tas"):
        fig = figs.fig_air_data(name, run.estimates, run.flight, run.truth, 0.01)
        assert fig is not None
        for ax in fig.axes:
            labels = [c.get_label() for c in ax.collections if isinstance(c, PolyCollection)]
            assert any("± 2σ" in label for label in labels), (name, labels)
    fig = figs.fig_atmosphere(run.flight, None, run.estimates)
    assert fig is not None and len(fig.axes) == 4
    qbar_panel = fig.axes[2]
    assert any(isinstance(c, PolyCollection) for c in qbar_panel.collections)  # from mach_std
    assert any("± 2σ" in line.get_label() for line in qbar_panel.lines)
    ekf = run.estimates["ekf"]
    sigma = figs.qbar_sigma_from_mach(ekf)
    assert sigma is not None
    # q = (gamma/2) p M^2: a relative Mach error e gives a relative q-bar error 2 e
    k = 50
    m, sm, q = (float(ekf[n].values[k]) for n in ("mach", "mach_std", "qbar"))
    assert sigma[k] == pytest.approx(q * ((1 + sm / m) ** 2 - 1), rel=0.05)


def test_the_difference_figure_keeps_the_table1_band_visible(tmp_path: Path) -> None:
    run = load_run(no_truth_run(tmp_path / "run"))
    bound = 0.5 * np.pi / 180
    fig = figs.fig_against_measurement("alpha", run.estimates, run.flight, bound, 15.0)
    assert fig is not None
    for ax in fig.axes:
        lo, hi = ax.get_ylim()
        band = 0.5  # deg
        assert 2 * band <= hi <= 8 * band + 1e-9 and lo == pytest.approx(-hi)
