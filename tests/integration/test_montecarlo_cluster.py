"""A campaign on a real dask cluster on loopback: run, kill midway, resume, compare; tune.

The scheduler and two single-threaded workers are separate processes (``dask scheduler``,
``dask worker``); the campaign is the ``vairdata montecarlo`` command in its own process
with ``--scheduler``. The run function is the cheap linear-Gaussian stand-in
(:mod:`vairdata.montecarlo.synthetic`), so the test does not depend on the simulator
and the estimator, and its statistics have known answers.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from vairdata.montecarlo.campaign import completed_runs

BIN = Path(sys.executable).parent
SIGMA, TAU = 0.3, 0.05
RUNS = 16
SCENARIO = f"""
name = "synthetic-test"

[synthetic]
n_steps = 1500
accel_sigma = [{SIGMA}, {SIGMA}, {SIGMA}]
accel_tau = {TAU}
sigma_v_meas = 0.1
sleep_s = 0.4
fail_runs = [5]

[dispersions]
"synthetic.sigma_v_meas" = {{ dist = "uniform", low = 0.05, high = 0.15 }}
"""


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env.update(
        OMP_NUM_THREADS="1",
        PYTHONUNBUFFERED="1",
        # a task whose worker dies is not retried on another worker: it fails at once
        DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES="0",
        # one task at a time per worker: no other run is queued on a worker that dies
        DASK_DISTRIBUTED__SCHEDULER__WORKER_SATURATION="1.0",
    )
    return env


@pytest.fixture(scope="module")
def scheduler(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """A dask scheduler and two workers on 127.0.0.1, each its own process."""
    folder = tmp_path_factory.mktemp("dask")
    sched_file = folder / "scheduler.json"
    procs = [
        subprocess.Popen(
            [str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
             "--scheduler-file", str(sched_file)],
            env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        )
    ]  # fmt: skip
    try:
        deadline = time.monotonic() + 30
        while not sched_file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        for _ in range(2):
            procs.append(
                subprocess.Popen(
                    [str(BIN / "dask"), "worker", address, "--nthreads", "1", "--no-dashboard",
                     "--host", "127.0.0.1", "--memory-limit", "0"],
                    env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                )
            )  # fmt: skip
        from distributed import Client

        with Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=30)
        yield address
    finally:
        for p in reversed(procs):
            p.send_signal(signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()


def _command(scenario: Path, out: Path, address: str, runs: int = RUNS) -> list[str]:
    return [
        str(BIN / "vairdata"), "montecarlo", "--scenario", str(scenario), "--runs", str(runs),
        "--seed", "2024", "--scheduler", address, "--out", str(out), "--t-start", "1",
        "--run-function", "vairdata.montecarlo.synthetic:run_one",
    ]  # fmt: skip


def _run(command: list[str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(command, env=_env(), capture_output=True, text=True, timeout=120)


def _summary_without_timing(out: Path) -> dict:
    data = json.loads((out / "summary.json").read_text())
    data.pop("timing")
    return data


def test_campaign_killed_midway_resumes_to_the_uninterrupted_result(scheduler: str, tmp_path: Path) -> None:
    scenario = tmp_path / "synthetic.toml"
    scenario.write_text(SCENARIO)

    # uninterrupted
    full = tmp_path / "full"
    res = subprocess.run(
        _command(scenario, full, scheduler), env=_env(), capture_output=True, text=True, timeout=120
    )
    assert res.returncode == 0, res.stderr

    # killed midway (SIGKILL: no chance to clean up), then resumed
    part = tmp_path / "part"
    proc = subprocess.Popen(
        _command(scenario, part, scheduler), env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline:
        ok, bad = completed_runs(part)
        if len(ok | bad) >= 4:
            break
        time.sleep(0.02)
    proc.kill()
    proc.wait(timeout=10)
    ok, bad = completed_runs(part)
    assert 4 <= len(ok | bad) < RUNS, "the campaign was not interrupted midway"
    assert not (part / "summary.json").exists()
    before = {p.name: p.stat().st_mtime_ns for p in (part / "runs").glob("run_*.json")}

    res = subprocess.run(
        _command(scenario, part, scheduler), env=_env(), capture_output=True, text=True, timeout=120
    )
    assert res.returncode == 0, res.stderr
    after = {p.name: p.stat().st_mtime_ns for p in (part / "runs").glob("run_*.json")}
    assert all(after[name] == t for name, t in before.items()), "completed runs were run again"
    assert f"{RUNS - len(before)} runs done now, {len(before)} already on disk" in res.stdout

    assert _summary_without_timing(part) == _summary_without_timing(full)
    with xr.open_dataset(full / "campaign.nc") as a, xr.open_dataset(part / "campaign.nc") as b:
        xr.testing.assert_identical(a.load(), b.load())

    summary = _summary_without_timing(full)
    assert summary["campaign"] == {"name": "synthetic-test", "runs": RUNS, "completed": RUNS - 1, "failed": 1,
                                   "missing": 0}  # fmt: skip
    (failure,) = summary["failures"]
    assert failure["run"] == 5 and "synthetic failure of run 5" in failure["error"]
    record = json.loads((full / "runs" / "run_00005.failed.json").read_text())
    assert record["seed"] == failure["seed"] and "Traceback" in record["traceback"]
    # both workers took part
    workers = {json.loads(p.read_text()).get("worker") for p in (full / "runs").glob("run_*.json")}
    assert len(workers) == 2 and None not in workers

    # The stand-in filter is given the exact intensity 2 sigma^2 tau: NIS consistent.
    nis = summary["consistency"]["nis"]
    assert nis["inside"], nis

    # A different campaign in the same directory is refused (exit 2), not mixed in.
    other = tmp_path / "other.toml"
    other.write_text(SCENARIO.replace("n_steps = 1500", "n_steps = 1400"))
    res = subprocess.run(
        _command(other, full, scheduler), env=_env(), capture_output=True, text=True, timeout=60
    )
    assert res.returncode == 2 and "different campaign" in res.stderr


def test_tune_recovers_the_intensity_and_brings_nees_inside(scheduler: str, tmp_path: Path) -> None:
    from vairdata.montecarlo.campaign import CampaignSpec, run_campaign
    from vairdata.montecarlo.scenario_io import load_campaign_scenario
    from vairdata.montecarlo.tuning import tune_from_campaign

    scenario = tmp_path / "synthetic.toml"
    scenario.write_text(SCENARIO.replace("sleep_s = 0.4", "sleep_s = 0.0").replace("fail_runs = [5]", ""))
    camp = load_campaign_scenario(scenario, validate=False)

    def campaign(out: str, accel_noise_psd: float) -> dict:
        spec = CampaignSpec(
            scenario=camp.scenario, runs=12, seed=1, dispersions=camp.dispersions,
            options={"t_start": 1.0, "config": {"accel_noise_psd": accel_noise_psd}},
            run_function="vairdata.montecarlo.synthetic:run_one", name=camp.name,
        )  # fmt: skip
        return run_campaign(spec, tmp_path / out, scheduler=scheduler).summary["consistency"]["nees"]

    before = campaign("mc0", 0.0002)
    assert not before["inside"] and before["mean"] > before["upper"]  # too little process noise

    tuned = tune_from_campaign(tmp_path / "mc0")
    assert tuned.accel_noise_psd == pytest.approx(
        2 * SIGMA**2 * TAU, rel=0.1
    )  # S(0) of the Gauss-Markov error

    after = campaign("mc1", tuned.accel_noise_psd)
    assert after["inside"], after
    assert np.isfinite(after["mean"])


def test_a_run_that_kills_its_worker_is_recorded_as_failed(scheduler: str, tmp_path: Path) -> None:
    from distributed import Client

    from vairdata.montecarlo.campaign import CampaignSpec, run_campaign

    spec = CampaignSpec(
        scenario={"synthetic": {"n_steps": 200, "crash_runs": [1]}},
        runs=3,
        seed=3,
        options={"t_start": 0.5},
        run_function="vairdata.montecarlo.synthetic:run_one",
    )
    out = run_campaign(spec, tmp_path / "mc", scheduler=scheduler)  # allowed-failures = 0 (fixture)
    # Run 1 kills its worker. With allowed-failures = 0 a run that happened to be handed to
    # the same worker at that moment fails with it; each failure is recorded, none dropped.
    assert 1 in out.failed
    failures = {f["run"]: f for f in out.summary["failures"]}
    assert set(failures) == set(out.failed)
    assert all("KilledWorker" in f["error"] and f["seed"] > 0 for f in failures.values())
    assert out.summary["campaign"]["completed"] == 3 - len(out.failed)
    with Client(scheduler, timeout="30s") as client:  # the nanny restarts the worker
        client.wait_for_workers(2, timeout=30)


def test_a_run_function_the_workers_cannot_import_is_bad_input(
    scheduler: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from vairdata.errors import InputError
    from vairdata.montecarlo.campaign import CampaignSpec, run_campaign

    (tmp_path / "only_here.py").write_text("def run(scenario, index, seed, options):\n    return {}\n")
    monkeypatch.syspath_prepend(str(tmp_path))  # importable by this process, not by the workers
    spec = CampaignSpec(scenario={}, runs=2, run_function="only_here:run")
    with pytest.raises(InputError, match="cannot run the campaign"):
        run_campaign(spec, tmp_path / "mc", scheduler=scheduler)
