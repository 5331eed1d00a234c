"""The campaign report of real runs (JSBSim, the estimators): a mistuned filter is said in words."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow


def vairdata(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "vairdata.cli.main", *args], capture_output=True, text=True, timeout=1800
    )


def test_measurement_noise_x5_shows_the_consistency_warning(tmp_path: Path) -> None:
    from vairdata.estimation.config import FilterConfig

    default = FilterConfig()
    config = tmp_path / "mistuned.toml"
    config.write_text(
        "[estimation]\n"
        f"sigma_v_meas = {5 * default.sigma_v_meas}\n"
        f"sigma_f_meas = {5 * default.sigma_f_meas}\n"
    )
    out = tmp_path / "mc"
    run = vairdata(
        "montecarlo", "--scenario", "dtft1", "--runs", "3", "--workers", "1", "--methods", "ekf,basic",
        "--config", str(config), "--out", str(out),
    )  # fmt: skip
    assert run.returncode == 0, run.stderr[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["campaign"]["completed"] == 3
    nis = summary["consistency"]["nis_velocity"]
    assert nis["mean"] < nis["lower"]
    assert any(w.startswith("nis_velocity") and "too small" in w for w in summary["warnings"])
    report = vairdata("report", str(out))
    assert report.returncode == 0, report.stderr
    html = (out / "report" / "report.html").read_text(encoding="utf-8")
    assert "Failed consistency checks" in html and "nis_velocity: average NIS" in html
    manifest = json.loads((out / "report" / "report.json").read_text())
    assert {"campaign_error_mach.png", "campaign_error_alt.png", "campaign_consistency.png"} <= set(
        manifest["figures"]
    )


@pytest.mark.browser
def test_a_real_20_run_campaign_report_in_chromium(tmp_path: Path) -> None:
    import re
    import shutil

    candidates = ("/usr/bin/chromium", "chromium", "chromium-browser")
    chromium = next((p for p in candidates if shutil.which(p)), None)
    if chromium is None:
        pytest.skip("headless Chromium not installed (run scripts/install-chromium.sh)")
    out = tmp_path / "mc20"
    run = vairdata(
        "montecarlo", "--scenario", "dtft1", "--runs", "20", "--workers", "2", "--methods", "ekf,basic",
        "--out", str(out),
    )  # fmt: skip
    assert run.returncode == 0, run.stderr[-3000:]
    assert vairdata("report", str(out)).returncode == 0
    page = out / "report" / "report.html"
    dom = subprocess.run(
        [chromium, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
         f"--user-data-dir={tmp_path / 'profile'}", "--virtual-time-budget=10000", "--dump-dom",
         page.resolve().as_uri()],
        capture_output=True, text=True, timeout=180, check=True,
    ).stdout  # fmt: skip
    loaded = re.findall(r'data-loaded="(\w+)"', dom)
    assert loaded == ["yes"] * 5, loaded
    visible = re.sub(r"<(script|style)\b.*?</\1>", " ", dom, flags=re.S)
    text = re.sub(r"\s+", " ", re.sub(r"<[^>]+>", " ", visible))
    for title in ("Each run's RMS error", "Each run's share within 2σ", "Error against Mach number, pooled",
                  "Error against altitude, pooled", "NEES and NIS against time"):  # fmt: skip
        assert title in text
    assert "20 done" in text
