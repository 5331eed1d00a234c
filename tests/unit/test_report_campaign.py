"""The campaign report and the consistency checks in words (run and campaign)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from click.testing import CliRunner

from vairdata.errors import InputError
from vairdata.montecarlo.aggregate import chi2_bounds, consistency_warnings
from vairdata.report.campaign import load_campaign, pooled_samples, write_campaign_report
from vairdata.report.consistency import COVERAGE_MIN, coverage_checks, nis_checks
from vairdata.report.sample import write_sample_campaign


@pytest.fixture(scope="module")
def campaigns(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("campaigns")
    good = write_sample_campaign(root / "good", runs=6, failed_runs=(2,))
    bad = write_sample_campaign(root / "bad", runs=6, noise_scale=5.0, failed_runs=())
    return good, bad


def test_a_consistent_campaign_has_no_warning_and_lists_its_failed_run(campaigns: tuple[Path, Path]) -> None:
    good, _ = campaigns
    summary = json.loads((good / "summary.json").read_text())
    assert summary["warnings"] == []
    assert all(c["inside"] for c in summary["consistency"].values())
    path = write_campaign_report(good)
    html = path.read_text(encoding="utf-8")
    assert 'id="consistency-passed"' in html and 'id="consistency-warnings"' not in html
    assert "synthetic failure of run 2" in html and "Failed runs (1)" in html
    manifest = json.loads((good / "report" / "report.json").read_text())
    assert set(manifest["figures"]) == {
        "campaign_rms.png", "campaign_within_2sigma.png", "campaign_error_mach.png",
        "campaign_error_alt.png", "campaign_consistency.png",
    }  # fmt: skip
    assert "accel_noise_psd" in html  # the tuning outcome
    with pytest.raises(Exception, match="--force"):
        write_campaign_report(good)


def test_a_mistuned_campaign_says_so_in_words(campaigns: tuple[Path, Path]) -> None:
    _, bad = campaigns
    summary = json.loads((bad / "summary.json").read_text())
    # measurement noise x5: the innovation covariance x25, NIS / 25
    nis = summary["consistency"]["nis_velocity"]
    assert nis["mean"] == pytest.approx(3.0 / 25.0, rel=0.1)
    assert any("nis_velocity" in w and "too small" in w for w in summary["warnings"])
    assert not any(w.startswith("nees") for w in summary["warnings"])  # the NEES is left as it is
    html = write_campaign_report(bad, force=True).read_text(encoding="utf-8")
    assert 'id="consistency-warnings"' in html and "Failed consistency checks (2)" in html
    assert "measurement or process noise is set too large" in html


def test_consistency_warnings_from_the_bounds() -> None:
    lo, hi = chi2_bounds(3, 10)
    inside = {"dof": 3, "runs": 10, "mean": 3.0, "lower": lo, "upper": hi, "inside": True}
    high = {**inside, "mean": 2 * hi, "inside": False}
    low = {**inside, "mean": 0.5 * lo, "inside": False}
    words = consistency_warnings({"nees_ekf": high, "nis_force": low, "nis_velocity": inside})
    assert len(words) == 2
    assert words[0].startswith("nees_ekf") and "too large" in words[0] and "optimistic" in words[0]
    assert words[1].startswith("nis_force") and "too small" in words[1] and "pessimistic" in words[1]


def test_pooled_samples_keep_each_sample_with_its_mach_number(campaigns: tuple[Path, Path]) -> None:
    good, _ = campaigns
    data = load_campaign(good)
    pooled = pooled_samples(data.records)
    ok = [r for r in data.records if r and r["status"] == "ok"]
    n = sum(len(r["result"]["samples"]["truth"]["mach"]) for r in ok)
    assert set(pooled) == {"zero-wind", "basic", "ekf", "smoother"}
    for d in pooled.values():
        assert d["true_mach"].shape == d["alpha"].shape == d["alpha_std"].shape == (n,)
    first = ok[0]["result"]["samples"]
    np.testing.assert_array_equal(pooled["ekf"]["mach"][: len(first["ekf"]["mach"])], first["ekf"]["mach"])


def test_report_command_on_a_campaign_and_its_bad_input(campaigns: tuple[Path, Path], tmp_path: Path) -> None:
    from vairdata.cli.main import cli

    good, _ = campaigns
    out = tmp_path / "camp-report"
    result = CliRunner().invoke(cli, ["report", str(good), "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert (out / "report.html").is_file() and (out / "campaign_consistency.png").is_file()
    assert "failed consistency check" not in result.output
    _, bad = campaigns
    said = CliRunner().invoke(cli, ["report", str(bad), "--out", str(tmp_path / "bad-report")])
    assert said.exit_code == 0 and said.output.count("failed consistency check: nis_") == 2, said.output
    half = tmp_path / "half"
    (half / "runs").mkdir(parents=True)
    (half / "campaign.json").write_text(json.dumps({"runs": 2, "definition": {}}))
    with pytest.raises(InputError, match=r"summary\.json"):
        write_campaign_report(half)


def test_run_checks_pass_a_consistent_nis_and_fail_a_scaled_one() -> None:
    rng = np.random.default_rng(5)
    t = np.arange(2000) * 0.1
    ds = xr.Dataset(
        {"nis_velocity": ("time", rng.chisquare(3, t.size), {"dof": 3})}, coords={"time": t}
    )
    checks, _ = nis_checks({"ekf": ds}, 15.0)
    assert [c.passed for c in checks] == [True]
    small = ds.assign(nis_velocity=ds["nis_velocity"] / 25.0)
    checks, _ = nis_checks({"ekf": small, "smoother": small}, 15.0)
    assert len(checks) == 1, "the smoother's copy of the EKF's NIS is checked once"
    assert not checks[0].passed and "too small" in checks[0].text and "25" in checks[0].text
    cover = coverage_checks({"ekf": {"alpha": 0.95, "beta": COVERAGE_MIN - 0.05, "mach": float("nan")}})
    assert [(c.series, c.passed) for c in cover] == [("alpha", True), ("beta", False)]
    assert "optimistic" in cover[1].text
