"""``vairdata demo``: the whole job end to end, and its refusal to overwrite."""

from __future__ import annotations

import itertools
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest
import xarray as xr


def vairdata(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "vairdata.cli.main", *args],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=cwd,
    )


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, subprocess.CompletedProcess[str]]:
    out = tmp_path_factory.mktemp("demo") / "run"
    return out, vairdata("demo", "--out", str(out))


def test_demo_writes_every_output_and_prints_the_table(
    demo_run: tuple[Path, subprocess.CompletedProcess[str]],
) -> None:
    out, result = demo_run
    assert result.returncode == 0, result.stderr
    for method in ("zero-wind", "basic", "ekf", "smoother"):
        assert method in result.stdout
        with xr.open_dataset(out / f"estimate_{method}.nc", decode_times=False) as ds:
            assert ds.attrs["method"] == method
            assert {"alpha", "alpha_std", "mach", "tas", "wind_n_std", "pressure_altitude"} <= set(
                ds.variables
            )
    for name in ("flight.nc", "truth.nc", "forecast.grib2", "scenario.toml", "report/report.html"):
        assert (out / name).is_file(), name
    stats = json.loads((out / "evaluation.json").read_text())
    # The advanced VAD beats inertial-only air data by far on angle of attack (paper Fig. 6, 10).
    assert stats["ekf"]["alpha"]["rms"] < 0.5 * stats["zero-wind"]["alpha"]["rms"]
    assert not list(out.glob(".*.tmp"))


def _progress_times(stdout: str) -> list[float]:
    return [float(m) for m in re.findall(r"^\[\s*(\d+) s\]", stdout, flags=re.MULTILINE)]


def test_demo_says_what_it_does_at_least_every_5_s(
    demo_run: tuple[Path, subprocess.CompletedProcess[str]],
) -> None:
    _, result = demo_run
    times = _progress_times(result.stdout)
    for phase in ("simulating", "estimating: ekf", "writing the report"):
        assert phase in result.stdout
    assert len(times) >= 6
    # a line at least every 5 s (the reminder thread; 1 s of slack for the rounding)
    assert max(b - a for a, b in itertools.pairwise(times)) <= 6.0, result.stdout
    assert "UserWarning" not in result.stderr


@pytest.mark.slow
def test_a_second_demo_replaces_its_own_outputs(
    demo_run: tuple[Path, subprocess.CompletedProcess[str]],
) -> None:
    out, _ = demo_run
    assert (out / ".vairdata-demo").is_file()
    before = (out / "flight.nc").stat().st_mtime_ns
    again = vairdata("demo", "--out", str(out))
    assert again.returncode == 0, again.stderr
    assert "replacing its outputs" in again.stdout
    assert (out / "flight.nc").stat().st_mtime_ns > before
    assert not list(out.glob(".*.tmp"))


def test_demo_refuses_a_folder_it_did_not_write_and_writes_nothing(tmp_path: Path) -> None:
    out = tmp_path / "mine"
    out.mkdir()
    (out / "flight.nc").write_bytes(b"somebody else's flight")
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*")}
    again = vairdata("demo", "--out", str(out))
    assert again.returncode == 2
    assert "--force" in again.stderr and "Traceback" not in again.stderr
    assert len(again.stderr.strip().splitlines()) == 1
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*")} == before
    assert not (out / ".vairdata-demo").exists()


def test_demo_bad_option_is_exit_2(tmp_path: Path) -> None:
    result = vairdata("demo", "--out", str(tmp_path / "x"), "--scenario", "no-such-scenario")
    assert result.returncode == 2
    assert "no-such-scenario" in result.stderr
    assert not (tmp_path / "x" / "flight.nc").exists()
