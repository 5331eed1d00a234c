"""docs/own-flight.md runs as written: every command of its ``sh`` blocks, in order.

Also the units checks at the edge on the CLI: a rate column in deg/s is exit 2 with one
line; a log without the columns the vehicle does not use is accepted.
"""

from __future__ import annotations

import json
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "own-flight.md"


def doc_commands() -> list[str]:
    """The command lines of the page's ``sh`` blocks (continuation lines joined)."""
    blocks = re.findall(r"```sh\n(.*?)```", DOC.read_text(encoding="utf-8"), flags=re.DOTALL)
    commands = []
    for block in blocks:
        for line in block.replace("\\\n", " ").splitlines():
            if line.strip() and not line.lstrip().startswith("#"):
                commands.append(line.strip())
    return commands


def run(command: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    args = shlex.split(command)
    if args[0] == "vairdata":
        args = [sys.executable, "-m", "vairdata.cli.main", *args[1:]]
    elif args[:2] == ["python", "scripts/make_example_flight.py"]:
        args = [sys.executable, str(ROOT / "scripts" / "make_example_flight.py"), *args[2:]]
    else:
        raise AssertionError(f"docs/own-flight.md runs something the test does not know: {command}")
    return subprocess.run(args, cwd=cwd, capture_output=True, text=True, timeout=600, check=False)


def has_forecast_request() -> bool:
    from vairdata.cli.forecast import forecast

    return "request" in getattr(forecast, "commands", {})


@pytest.fixture(scope="module")
def walkthrough(tmp_path_factory: pytest.TempPathFactory) -> Path:
    cwd = tmp_path_factory.mktemp("own-flight")
    commands = doc_commands()
    assert len(commands) >= 5
    for command in commands:
        if " forecast request " in f" {command} " and not has_forecast_request():
            continue  # the command of the real-forecasts issue, in another branch until merged
        result = run(command, cwd)
        assert result.returncode == 0, (command, result.stderr[-2000:])
        assert "Traceback" not in result.stderr and "UserWarning" not in result.stderr, command
    return cwd / "my-flight"


@pytest.mark.slow
def test_the_walkthrough_runs_and_writes_the_report(walkthrough: Path) -> None:
    assert (walkthrough / "flight.csv").is_file()
    header = (walkthrough / "flight.csv").read_text(encoding="utf-8").splitlines()[0].split(",")
    assert "p" not in header and "alpha_meas" in header
    manifest = json.loads((walkthrough / "report" / "report.json").read_text(encoding="utf-8"))
    assert {"alpha.png", "minus_alpha_meas.png", "atmosphere.png"} <= set(manifest["figures"])
    assert manifest["against_truth"] == {} and set(manifest["against_measurement"]) == {"basic", "ekf"}
    # the EKF beats the basic VAD against the vanes (paper Figs. 6, 10)
    ekf = manifest["against_measurement"]["ekf"]["alpha"]["rms"]
    basic = manifest["against_measurement"]["basic"]["alpha"]["rms"]
    assert ekf < basic


@pytest.mark.slow
def test_rates_in_deg_per_s_exit_2_with_one_line(walkthrough: Path, tmp_path: Path) -> None:
    frame = pd.read_csv(walkthrough / "flight.csv", nrows=400)
    frame["q"] = 30.0  # deg/s written into the rad/s column
    bad = tmp_path / "deg.csv"
    frame.to_csv(bad, index=False)
    out = tmp_path / "est.nc"
    t0 = "2007-02-24T10:00:00Z"
    result = run(f"vairdata estimate {bad} --t0 {t0} --vehicle X15 --method basic --out {out}", tmp_path)
    assert result.returncode == 2
    lines = [ln for ln in result.stderr.splitlines() if ln.startswith("vairdata:")]
    assert len(lines) == 1 and "'q'" in lines[0] and "deg/s" in lines[0] and str(bad) in lines[0]
    assert not out.exists()


def test_a_log_without_rates_is_accepted_and_the_no_forecast_warning_said_once(tmp_path: Path) -> None:
    import xarray as xr

    from vairdata.report.sample import write_sample_run

    write_sample_run(tmp_path, methods=(), truth=False, duration=20.0, rate_hz=5.0)
    with xr.open_dataset(tmp_path / "flight.nc", decode_times=False) as ds:
        log = ds.load().drop_vars(["p", "q", "r"])
    log.to_netcdf(tmp_path / "norates.nc")
    out = tmp_path / "est.nc"
    result = run(
        f"vairdata estimate {tmp_path / 'norates.nc'} --vehicle X15 --method zero-wind --out {out}", tmp_path
    )
    assert result.returncode == 0, result.stderr
    assert out.is_file()
    assert result.stderr.count("no forecast") == 1 and "UserWarning" not in result.stderr
