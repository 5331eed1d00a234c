"""``vairdata bench``: runs end to end and reports every figure (timings are not asserted)."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from vairdata.cli.main import cli

KEYS = ("ekf_speedup_vs_filterpy", "ekf_steps_per_s", "stream_p99_us", "help_s")


def test_bench_json_quick() -> None:
    result = CliRunner().invoke(cli, ["bench", "--json", "--quick", "--no-hour"])
    assert result.exit_code == 0, result.output
    res = json.loads(result.output)
    for key in KEYS:
        assert isinstance(res[key], float) and res[key] > 0, key
    # the FilterPy baseline runs exactly our model: agreement is a correctness check, not a timing
    assert res["filterpy_max_rel_error_x"] < 1e-9
    assert res["filterpy_max_rel_error_P"] < 1e-9
    assert res["machine"]["cpus"] >= 1


def test_bench_text_report() -> None:
    result = CliRunner().invoke(cli, ["bench", "--quick", "--no-hour"])
    assert result.exit_code == 0, result.output
    assert "ekf_steps_per_s" in result.output and "target" in result.output


@pytest.mark.slow
def test_bench_long_log_child_process() -> None:
    from vairdata.cli.bench import _child

    res = _child(1)
    assert res["samples"] == 6000
    assert 0 < res["peak_rss_gb"] < 1.5


@pytest.mark.slow
def test_bench_cold_and_warm_start() -> None:
    """``cold_start_s`` / ``warm_estimate_s``: two fresh processes on one new numba cache."""
    from vairdata.cli.bench import _start_figures

    res = _start_figures()
    assert res["cold_start_s"] > res["warm_estimate_s"] > 0
    assert res["cold_start_s_cpu"] > res["warm_estimate_s_cpu"] > 0
