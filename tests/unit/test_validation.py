"""The validation campaign's matrix, seed sets, ADB-error draws and criteria checker (issue 20)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from vairdata.errors import InputError
from vairdata.montecarlo.validation import (
    SEED_SETS,
    check_criteria,
    draw_adb_errors,
    flight_matrix,
    flight_rows,
    flight_seeds,
    report_markdown,
    validation_options,
)


def _row(i: int, adb: str, **over: float) -> dict[str, Any]:
    """A flight that meets every criterion of issue 20 with some margin."""
    row: dict[str, Any] = {"run": i, "vehicle": "X15", "family": "drop", "adb": adb, "seed": i}
    for q, ekf, basic in (
        ("alpha", 0.1, 0.5),
        ("beta", 0.05, 0.6),
        ("mach", 0.003, 0.008),
        ("tas", 1.0, 2.5),
    ):
        row[f"ekf_{q}_rms"] = ekf
        row[f"basic_{q}_rms"] = basic
        row[f"ekf_{q}_in2s"] = 0.97
        row[f"ekf_{q}_ratio"] = 0.7
    row.update(over)
    return row


def _population(n: int = 100) -> list[dict[str, Any]]:
    return [_row(i, "errors" if i % 2 else "exact") for i in range(n)]


def _verdicts(rows: list[dict[str, Any]], failed: int = 0) -> dict[str, bool | None]:
    return {c.name: c.met for c in check_criteria(rows, failed)}


def _find(verdicts: dict[str, bool | None], *words: str) -> bool | None:
    names = [n for n in verdicts if all(w in n for w in words)]
    assert len(names) == 1, (words, names)
    return verdicts[names[0]]


def test_a_good_population_meets_every_measured_criterion() -> None:
    v = _verdicts(_population())
    measured = {k: m for k, m in v.items() if m is not None}
    assert all(measured.values()), [k for k, m in measured.items() if not m]
    # without a smoother its three criteria are not measured, not passed
    assert [k for k, m in v.items() if m is None] == [k for k in v if k.startswith("smoother")]
    assert len([k for k in v if k.startswith("smoother")]) == 3


def test_campaign_size_and_failed_runs() -> None:
    assert _find(_verdicts(_population(99)), "campaign") is False
    assert _find(_verdicts(_population(100)), "campaign") is True
    assert _find(_verdicts(_population(100), failed=1), "campaign") is False


def test_per_flight_share_against_basic_vad_at_95_percent() -> None:
    rows = _population()
    for i in range(5):  # 5 % of flights with an EKF TAS worse than the basic VAD: 95 % pass
        rows[i]["ekf_tas_rms"] = 3.0
    assert _find(_verdicts(rows), "Mach and TAS") is True
    rows[5]["ekf_mach_rms"] = 0.009  # a sixth flight, by its Mach: 94 %
    assert _find(_verdicts(rows), "Mach and TAS") is False
    # the flight-level conjunction: one flight failing by both counts once
    rows = _population()
    for i in range(5):
        rows[i]["ekf_tas_rms"], rows[i]["ekf_mach_rms"] = 3.0, 0.009
    assert _find(_verdicts(rows), "Mach and TAS") is True


def test_inside_two_sigma_and_sharpness_per_flight() -> None:
    rows = _population()
    for i in range(6):
        rows[i]["ekf_beta_in2s"] = 0.84  # 6 % of flights below 85 % in beta alone
    v = _verdicts(rows)
    assert _find(v, "inside 2 sigma") is False
    assert _find(v, "per flight: RMS error / RMS sigma") is True
    rows = _population()
    for i in range(6):
        rows[i]["ekf_mach_ratio"] = 0.24
    assert _find(_verdicts(rows), "per flight: RMS error / RMS sigma") is False
    # a missing (NaN) share counts as a failure, not as a pass
    rows = _population()
    for i in range(6):
        rows[i]["ekf_alpha_in2s"] = math.nan
    assert _find(_verdicts(rows), "inside 2 sigma") is False


def test_half_the_basic_vad_on_90_percent_of_flights_and_on_the_mean() -> None:
    rows = _population()
    for i in range(10):
        rows[i]["ekf_alpha_rms"] = 0.26  # more than half of 0.5 on 10 % of flights: still 90 %
    v = _verdicts(rows)
    assert _find(v, "per flight: alpha and beta") is True
    rows[10]["ekf_beta_rms"] = 0.31
    assert _find(_verdicts(rows), "per flight: alpha and beta") is False
    rows = _population()
    for r in rows:
        r["basic_beta_rms"] = 0.099  # mean EKF beta 0.05 > half of 0.099
    assert _find(_verdicts(rows), "mean over all flights: EKF beta") is False
    assert _find(_verdicts(rows), "mean over all flights: EKF alpha") is True


@pytest.mark.parametrize(
    ("adb", "q", "value", "limit"),
    [("exact", "alpha", 0.2, 0.2), ("exact", "mach", 0.005, 0.005), ("errors", "tas", 2.5, 2.5)],
)
def test_mean_limits_per_adb_half(adb: str, q: str, value: float, limit: float) -> None:
    rows = _population()
    for r in rows:
        if r["adb"] == adb:
            r[f"ekf_{q}_rms"] = value  # at the limit: met
            r[f"basic_{q}_rms"] = 10 * value
    assert _find(_verdicts(rows), f"{'exact ADB' if adb == 'exact' else 'ADB errors'}: EKF {q} ") is True
    rows[1 if adb == "errors" else 0][f"ekf_{q}_rms"] = value + 0.02 * limit * 50  # the mean goes over
    assert _find(_verdicts(rows), f"{'exact ADB' if adb == 'exact' else 'ADB errors'}: EKF {q} ") is False


def test_population_sharpness_reads_only_the_adb_error_half() -> None:
    rows = _population()
    for r in rows:
        if r["adb"] == "errors":
            r["ekf_alpha_ratio"] = 0.45
        else:
            r["ekf_alpha_ratio"] = 5.0  # the exact half must not lift the mean
    assert _find(_verdicts(rows), "ADB-error flights", "alpha") is False
    assert _find(_verdicts(rows), "ADB-error flights", "beta") is True


def test_smoother_against_ekf() -> None:
    rows = _population()
    for r in rows:
        for q in ("alpha", "beta", "mach"):
            r[f"smoother_{q}_rms"] = r[f"ekf_{q}_rms"] * 0.9
    rows[0]["smoother_mach_rms"] = 0.5  # one wild flight lifts the smoother's Mach mean
    v = _verdicts(rows)
    assert _find(v, "smoother alpha") is True and _find(v, "smoother mach") is False


def test_no_flights_are_not_a_pass() -> None:
    crit = check_criteria([])
    assert not any(c.met for c in crit)
    assert "NOT MET" in report_markdown([], crit, "empty")


def test_matrix_order_and_adb_halves() -> None:
    flights = flight_matrix(["X15", "f16"], ["drop", "glide"], 4)
    assert len(flights) == 16
    assert [f["vehicle"] for f in flights[:8]] == ["X15"] * 8
    assert [f["family"] for f in flights[:8]] == ["drop"] * 4 + ["glide"] * 4
    assert [f["adb"] for f in flights[:4]] == ["exact", "errors", "exact", "errors"]
    assert sum(f["adb"] == "errors" for f in flights) == 8


def test_seed_sets_are_disjoint_from_each_other_and_from_the_tuned_seeds() -> None:
    from vairdata.montecarlo.campaign import run_seeds

    tuning = set(flight_seeds("tuning", 1000))
    reporting = set(flight_seeds("reporting", 1000))
    assert len(tuning) == 1000 and len(reporting) == 1000
    assert not tuning & reporting
    # the built-in missions were tuned on small seeds, `vairdata montecarlo` defaults to campaign seed 0
    default_campaign = {run_seeds(0, i)[1] for i in range(1000)}
    for s in (tuning, reporting):
        assert not s & set(range(1000)) and not s & default_campaign
    assert SEED_SETS["tuning"] != SEED_SETS["reporting"]
    with pytest.raises(InputError):
        flight_seeds("mine", 3)


def test_adb_errors_follow_the_prior() -> None:
    sigma = (0.1, 0.1, 0.07)
    draws = np.array(
        [[d["drag"], d["side"], d["lift"]] for d in (draw_adb_errors(s, sigma) for s in range(4000))]
    )
    # 4000 draws: the sample std is within 5 % (about 4.5 standard errors) of sigma, the mean near 0
    np.testing.assert_allclose(draws.std(axis=0), sigma, rtol=0.05)
    assert np.all(np.abs(draws.mean(axis=0)) < 4 * np.asarray(sigma) / math.sqrt(4000))
    assert draw_adb_errors(7, sigma) == draw_adb_errors(7, sigma)  # deterministic


def test_bad_matrix_input() -> None:
    with pytest.raises(InputError, match="--vehicles"):
        validation_options(["NoSuchPlane"], ["drop"], 2)
    with pytest.raises(InputError, match="--families"):
        validation_options(["X15"], ["loop"], 2)
    with pytest.raises(InputError, match="--seeds"):
        validation_options(["X15"], ["drop"], 0)
    with pytest.raises(InputError, match="--max-time"):
        validation_options(["X15"], ["drop"], 2, t_start=15.0, max_time_s=10.0)


def test_flight_rows_read_a_record() -> None:
    rad = math.pi / 180
    metrics = {
        "ekf": {q: {"rms": v, "within_2sigma": 0.9, "sigma_rms": 2 * v} for q, v in
                (("alpha", 0.1 * rad), ("beta", 0.05 * rad), ("mach", 0.004), ("tas", 1.2))},
        "basic": {q: {"rms": v, "within_2sigma": 1.0, "sigma_rms": v} for q, v in
                  (("alpha", 0.5 * rad), ("beta", 0.6 * rad), ("mach", 0.008), ("tas", 2.4))},
    }  # fmt: skip
    rec = {
        "run": 3,
        "seed": 11,
        "status": "ok",
        "result": {"metrics": metrics, "flight": {"vehicle": "f16", "family": "glide", "adb": "exact"}},
    }
    (row,) = flight_rows([rec, None, {"run": 4, "status": "failed"}])
    assert row["vehicle"] == "f16" and row["run"] == 3
    assert row["ekf_alpha_rms"] == pytest.approx(0.1) and row["basic_beta_rms"] == pytest.approx(0.6)
    assert row["ekf_mach_ratio"] == pytest.approx(0.5) and row["ekf_tas_in2s"] == 0.9
    assert "basic_mach_in2s" not in row


def test_cli_bad_input_exits_2_and_writes_nothing(tmp_path: Any, capsys: Any) -> None:
    from vairdata.cli.main import main

    out = tmp_path / "val"
    with pytest.raises(SystemExit) as exc:
        main(["validate", "--seed-set", "reporting", "--vehicles", "X15,NoSuchPlane", "--out", str(out)])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--vehicles" in err[0]
    assert not out.exists()
    with pytest.raises(SystemExit) as exc:
        main(["validate", "--seed-set", "mine", "--out", str(out)])
    assert exc.value.code == 2 and not out.exists()
