"""The report on what the real estimators write (a small synthetic drop, no JSBSim).

Guards the seam between ``vairdata.estimation`` and the report: the estimate files of
each method as ``estimate()`` makes them and ``write_netcdf_atomic`` writes them.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import synthetic
from vairdata.report import figures as figs
from vairdata.report import load_run, write_report

api = pytest.importorskip("vairdata.estimation.api", reason="vairdata.estimation.api absent")
netcdf = pytest.importorskip("vairdata.io.netcdf", reason="vairdata.io.netcdf absent")


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("estimators")
    aero = synthetic.ToyAero()
    flight, truth = synthetic.simulate_drop(aero, np.random.default_rng(3), duration=20.0, dt=0.1)
    netcdf.write_netcdf_atomic(flight, path / "flight.nc")
    netcdf.write_netcdf_atomic(truth, path / "truth.nc")
    for method in ("zero-wind", "basic", "ekf", "smoother"):
        est = api.estimate(flight, synthetic.SyntheticForecast(), synthetic.toy_vehicle(aero), method)
        netcdf.write_netcdf_atomic(est, path / f"estimate_{method}.nc")
    return path


def test_reads_the_estimators_files(run_dir: Path) -> None:
    run = load_run(run_dir)
    assert list(run.estimates) == ["zero-wind", "basic", "ekf", "smoother"]
    assert run.notes == []
    ekf = run.estimates["ekf"]
    nis = figs.nis_variables(ekf)
    assert nis, "the EKF estimate carries NIS series"
    for name in nis:
        assert figs.nis_dof(ekf, name) is not None, name
    assert figs.innovation_series(ekf)


def test_report_on_the_estimators_files(run_dir: Path) -> None:
    html_path = write_report(run_dir, run_dir / "out", t_start=5.0)
    manifest = json.loads((html_path.parent / "report.json").read_text())
    for name in (
        "overview.png",
        "alpha.png",
        "error_alpha.png",
        "wind.png",
        "nis.png",
        "innovations_ekf.png",
    ):
        assert name in manifest["figures"], name
    stats = manifest["against_truth"]
    assert set(stats) == {"zero-wind", "basic", "ekf", "smoother"}
    for method in stats:
        for q in ("alpha", "beta", "mach", "tas"):
            assert stats[method][q]["n"] > 0 and np.isfinite(stats[method][q]["rms"]), (method, q)
    html = html_path.read_text(encoding="utf-8")
    assert "Computed by vairdata.estimation.metrics.evaluate" in html
