"""Monte Carlo engine pieces: seeds, dispersions, spectra, chi-square bounds, aggregation, tuning."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from click.testing import CliRunner

from vairdata.errors import InputError
from vairdata.montecarlo.aggregate import build_campaign, chi2_bounds
from vairdata.montecarlo.campaign import (
    CampaignSpec,
    completed_runs,
    execute_run,
    run_seeds,
    write_record,
)
from vairdata.montecarlo.dispersions import apply_dispersions, parse_dispersions
from vairdata.montecarlo.tuning import combine_psd, zero_frequency_psd

SYNTH = "vairdata.montecarlo.synthetic:run_one"


# ------------------------------------------------------------------------- seeds
def test_run_seeds_are_spawned_children_whatever_the_campaign_size() -> None:
    for n in (3, 10):
        children = np.random.SeedSequence(42).spawn(n)
        for i in range(3):
            disp, sim = run_seeds(42, i)
            ref_disp, ref_sim = children[i].spawn(2)
            assert np.array_equal(disp.generate_state(4), ref_disp.generate_state(4))
            assert sim == int(ref_sim.generate_state(1, np.uint32)[0])
    seeds = {run_seeds(42, i)[1] for i in range(50)}
    assert len(seeds) == 50


# ------------------------------------------------------------------- dispersions
def _draws(table: dict, key: str, nominal: dict, n: int = 2000) -> np.ndarray:
    disps = parse_dispersions(table)
    return np.array([apply_dispersions(nominal, disps, run_seeds(7, i)[0])[1][key] for i in range(n)])


def test_normal_and_uniform_draws_have_the_declared_distribution() -> None:
    nominal = {"a": {"b": 10.0}, "c": 3.0}
    x = _draws({"a.b": {"dist": "normal", "sigma": 2.0}}, "a.b", nominal)
    assert abs(x.mean() - 10.0) < 4 * 2.0 / math.sqrt(x.size)
    assert abs(x.std() / 2.0 - 1.0) < 0.06
    u = _draws({"c": {"dist": "uniform", "half_width": 0.5}}, "c", nominal)
    assert u.min() >= 2.5 and u.max() <= 3.5
    assert abs(u.std() - 1.0 / math.sqrt(12.0)) < 0.02
    clipped = _draws({"c": {"dist": "normal", "sigma": 5.0, "low": 2.0, "high": 4.0}}, "c", nominal, 300)
    assert clipped.min() >= 2.0 and clipped.max() <= 4.0


def test_choice_weights_and_independence_of_keys() -> None:
    nominal = {"s": "light", "x": 0.0, "y": 0.0}
    s = _draws({"s": {"dist": "choice", "values": ["light", "severe"], "weights": [3, 1]}}, "s", nominal)
    assert abs(np.mean(s == "severe") - 0.25) < 0.04
    one = parse_dispersions({"x": {"sigma": 1.0}})
    two = parse_dispersions({"x": {"sigma": 1.0}, "y": {"sigma": 1.0}})
    seed = run_seeds(3, 5)[0]
    assert apply_dispersions(nominal, one, seed)[1]["x"] == apply_dispersions(nominal, two, seed)[1]["x"]


@pytest.mark.parametrize(
    "table",
    [
        {"a": {"dist": "gamma", "sigma": 1.0}},
        {"a": {"dist": "normal"}},
        {"a": {"dist": "normal", "sigma": -1.0}},
        {"a": {"dist": "uniform", "low": 2.0, "high": 1.0}},
        {"a": {"dist": "normal", "sigma": 1.0, "spread": 2.0}},
        {"a": {"dist": "choice", "values": []}},
        {"a": 3.0},
    ],
)
def test_bad_dispersions_are_input_errors_naming_the_key(table: dict) -> None:
    with pytest.raises(InputError) as err:
        parse_dispersions(table, "mc.toml")
    assert err.value.field == "dispersions.a"


def test_a_dispersion_of_a_missing_key_is_refused_before_any_run() -> None:
    with pytest.raises(InputError) as err:
        CampaignSpec(scenario={"a": 1.0}, runs=2, dispersions={"b.c": {"sigma": 1.0}}, run_function=SYNTH)
    assert err.value.field == "dispersions.b.c"


# ------------------------------------------------------------------------- runs
def test_execute_run_is_deterministic_and_records_failures() -> None:
    scen = {"synthetic": {"n_steps": 300, "fail_runs": [1], "accel_tau": 0.05}}
    disp = {"synthetic.accel_tau": {"dist": "uniform", "low": 0.04, "high": 0.06}}
    a = execute_run(SYNTH, scen, disp, {}, 11, 0)
    b = execute_run(SYNTH, scen, disp, {}, 11, 0)
    assert a["status"] == "ok" and a["result"] == b["result"] and a["dispersion"] == b["dispersion"]
    assert a["seed"] == run_seeds(11, 0)[1]
    bad = execute_run(SYNTH, scen, disp, {}, 11, 1)
    assert bad["status"] == "failed" and "synthetic failure of run 1" in bad["error"]
    assert bad["seed"] == run_seeds(11, 1)[1] and "Traceback" in bad["traceback"]


def test_records_are_written_atomically_and_a_success_replaces_a_failure(tmp_path: Path) -> None:
    write_record(tmp_path, {"run": 3, "status": "failed", "error": "x", "seed": 1})
    write_record(tmp_path, {"run": 4, "status": "ok", "seed": 2, "result": {}})
    assert completed_runs(tmp_path) == ({4}, {3})
    write_record(tmp_path, {"run": 3, "status": "ok", "seed": 1, "result": {}})
    assert completed_runs(tmp_path) == ({3, 4}, set())
    assert not list((tmp_path / "runs").glob(".*tmp"))


# --------------------------------------------------------------------- spectra
def _gauss_markov(sigma: float, tau: float, dt: float, n: int, rng: np.random.Generator) -> np.ndarray:
    phi = math.exp(-dt / tau)
    x = np.empty(n)
    x[0] = sigma * rng.standard_normal()
    w = sigma * math.sqrt(1 - phi * phi) * rng.standard_normal(n)
    for k in range(1, n):
        x[k] = phi * x[k - 1] + w[k]
    return x


def test_zero_frequency_psd_of_gauss_markov_and_white_noise(rng: np.random.Generator) -> None:
    # Reference: S(0) = 2 sigma^2 tau for a first-order Gauss-Markov process; q for white
    # noise of intensity q sampled as its dt-average (variance q / dt).
    sigma, tau, dt = 0.3, 0.5, 0.01
    runs = [zero_frequency_psd(_gauss_markov(sigma, tau, dt, 20000, rng), dt).psd[0] for _ in range(8)]
    assert np.mean(runs) == pytest.approx(2 * sigma**2 * tau, rel=0.1)
    q = 0.04
    white = rng.standard_normal((50000, 2)) * math.sqrt(q / dt)
    spec = zero_frequency_psd(white, dt)
    assert spec.psd == pytest.approx([q, q], rel=0.05)
    assert spec.corr_time == pytest.approx([dt / 2, dt / 2], rel=0.1)


def test_chi2_bounds_cover_95_percent_of_simulated_averages(rng: np.random.Generator) -> None:
    dof, runs = 3, 20
    lo, hi = chi2_bounds(dof, runs)
    averages = rng.chisquare(dof, size=(20000, runs)).mean(axis=1)
    inside = np.mean((averages >= lo) & (averages <= hi))
    assert inside == pytest.approx(0.95, abs=0.01)
    assert np.mean(averages < lo) == pytest.approx(0.025, abs=0.005)


# ------------------------------------------------------------------ aggregation
def _record(i: int, rms: float, nees: list[float] | None = None) -> dict:
    res: dict = {"metrics": {"ekf": {"alpha": {"rms": rms, "max": 2 * rms}}}}
    if nees is not None:
        res["consistency"] = {"nees": {"dof": 3, "time": [15.0, 15.5, 16.0][: len(nees)], "values": nees}}
    res["accel_error"] = {
        "psd": [0.1 * (i + 1), 0.2, 0.3],
        "std": [1, 1, 1],
        "mean": [0, 0, 0],
        "corr_time": [0.1, 0.1, 0.1],
        "dt": 0.01,
        "n": 10,
    }
    return {"run": i, "status": "ok", "seed": 100 + i, "dispersion": {"k": 1.0 + i}, "result": res}


def test_build_campaign_statistics_failures_and_missing_runs() -> None:
    rms = [0.1, 0.4, 0.2, 0.3, 0.5]
    records: list = [_record(i, r, [3.0, 1.0, 6.0]) for i, r in enumerate(rms)]
    records.append(
        {"run": 5, "status": "failed", "seed": 7, "error": "RuntimeError: boom", "dispersion": {"k": 0.5}}
    )
    records.append(None)
    ds, summary = build_campaign(records, "t")
    assert summary["campaign"] == {"name": "t", "runs": 7, "completed": 5, "failed": 1, "missing": 1}
    s = summary["errors"]["ekf"]["alpha"]["rms"]
    assert s["median"] == pytest.approx(np.median(rms))
    assert s["p95"] == pytest.approx(np.percentile(rms, 95))
    assert summary["failures"] == [
        {"run": 5, "seed": 7, "error": "RuntimeError: boom", "dispersion": {"k": 0.5}}
    ]
    assert list(ds["status"].values) == [1, 1, 1, 1, 1, 0, -1]
    assert np.isnan(ds["error"].sel({"run": 5, "method": "ekf", "quantity": "alpha", "statistic": "rms"}))
    assert ds["dispersion"].sel(parameter="k").values[5] == 0.5
    c = summary["consistency"]["nees"]
    lo, hi = chi2_bounds(3, 5)
    assert c["mean"] == pytest.approx(10 / 3) and (c["lower"], c["upper"]) == pytest.approx((lo, hi))
    assert 1.0 < lo < 3.0 < hi < 6.0  # so the 1.0 column is below, the 6.0 column above
    assert c["inside"] and c["fraction_of_time_inside"] == pytest.approx(1 / 3)
    assert c["fraction_of_time_below"] == pytest.approx(1 / 3) == c["fraction_of_time_above"]
    assert summary["accel_model_error"]["psd_mean_m2_s3"][0] == pytest.approx(0.3)


# ----------------------------------------------------------------------- tuning
def test_combine_psd_statistics() -> None:
    per_run = np.array([[1.0, 2.0, 3.0], [3.0, 4.0, 5.0], [np.nan, 1.0, 1.0]])
    r = combine_psd(per_run)
    assert (
        r.runs == 2
        and r.psd_axes == pytest.approx([2.0, 3.0, 4.0])
        and r.accel_noise_psd == pytest.approx(3.0)
    )
    assert combine_psd(per_run, "median", "max").accel_noise_psd == pytest.approx(4.0)
    with pytest.raises(InputError):
        combine_psd(per_run, "mode")


def test_tune_command_writes_a_config_the_estimator_reads(tmp_path: Path) -> None:
    from vairdata.cli.main import cli

    camp = tmp_path / "mc"
    (camp / "runs").mkdir(parents=True)
    (camp / "campaign.json").write_text(json.dumps({"runs": 3, "definition": {}}))
    for i in range(3):
        write_record(camp, _record(i, 0.1))
    base = tmp_path / "base.toml"
    base.write_text("[estimation]\nsigma_v_meas = 0.05\n")
    out = tmp_path / "tuned.toml"
    res = CliRunner().invoke(cli, ["tune", str(camp), "--out", str(out), "--base-config", str(base)])
    assert res.exit_code == 0, res.output
    data = tomllib.loads(out.read_text())["estimation"]
    assert data["accel_noise_psd"] == pytest.approx(
        np.mean([np.mean([0.1 * (i + 1), 0.2, 0.3]) for i in range(3)])
    )
    assert data["sigma_v_meas"] == 0.05
    from vairdata.estimation.config import FilterConfig

    assert FilterConfig.from_toml(out).accel_noise_psd == pytest.approx(data["accel_noise_psd"])
    again = CliRunner().invoke(cli, ["tune", str(camp), "--out", str(out)])
    assert again.exit_code != 0  # no overwrite without --force


def test_tune_takes_the_aero_priors_from_the_campaign_dispersions(tmp_path: Path) -> None:
    from vairdata.cli.main import cli
    from vairdata.estimation.config import FilterConfig
    from vairdata.montecarlo.tuning import aero_prior_from_dispersions

    dispersions = {
        "vehicle.aero_scale.lift": {"dist": "normal", "sigma": 0.04},
        "vehicle.aero_scale.drag": {"dist": "uniform", "low": 0.9, "high": 1.1},
    }
    default = FilterConfig().sigma_aero_scale
    prior = aero_prior_from_dispersions(dispersions)
    assert prior is not None
    assert prior[0] == pytest.approx(0.2 / np.sqrt(12.0))  # uniform: width / sqrt(12)
    assert prior[1] == default[1]  # side force not dispersed: the estimator's default
    assert prior[2] == pytest.approx(0.04)
    assert aero_prior_from_dispersions({"launch.alt_m": {"dist": "normal", "sigma": 100.0}}) is None
    camp = tmp_path / "mc"
    (camp / "runs").mkdir(parents=True)
    (camp / "campaign.json").write_text(json.dumps({"runs": 3, "definition": {"dispersions": dispersions}}))
    for i in range(3):
        write_record(camp, _record(i, 0.1))
    out = tmp_path / "tuned.toml"
    res = CliRunner().invoke(cli, ["tune", str(camp), "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert FilterConfig.from_toml(out).sigma_aero_scale == pytest.approx(prior)


def test_campaign_nc_round_trips(tmp_path: Path) -> None:
    from vairdata.montecarlo.aggregate import aggregate_campaign

    (tmp_path / "campaign.json").write_text("{}")
    for i in range(3):
        write_record(tmp_path, _record(i, 0.1 * (i + 1), [3.0, 3.0]))
    summary = aggregate_campaign(tmp_path, 3, "x")
    with xr.open_dataset(tmp_path / "campaign.nc") as ds:
        assert ds["error_median"].sel(
            {"method": "ekf", "quantity": "alpha", "statistic": "rms"}
        ) == pytest.approx(0.2)
        assert ds["nees"].shape == (3, 2)
    assert json.loads((tmp_path / "summary.json").read_text())["campaign"] == summary["campaign"]
