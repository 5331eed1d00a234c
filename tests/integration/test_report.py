"""``write_report`` and ``vairdata report`` end to end on synthetic run directories."""

from __future__ import annotations

import base64
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from vairdata.cli.main import main
from vairdata.errors import InputError, OutputExistsError
from vairdata.report import write_report
from vairdata.report.sample import write_sample_run

IMG_SRC = re.compile(r'<img src="([^"]*)"[^>]*data-file="([^"]+)"')


@pytest.fixture(scope="module")
def full_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    run_dir = tmp_path_factory.mktemp("full")
    write_sample_run(run_dir, duration=40.0, rate_hz=5.0)
    return run_dir, write_report(run_dir)


def test_report_files_and_self_contained_html(full_run: tuple[Path, Path]) -> None:
    run_dir, html_path = full_run
    assert html_path == run_dir / "report" / "report.html"
    html = html_path.read_text(encoding="utf-8")
    # no external resource of any kind
    assert "http://" not in html and "https://" not in html and "//" not in re.sub(r"data:[^\"]*", "", html)
    assert "<link" not in html and 'src="data:image/png;base64,' in html
    images = IMG_SRC.findall(html)
    manifest = json.loads((html_path.parent / "report.json").read_text())
    assert [name for _, name in images] == manifest["figures"]
    for src, name in images:
        png = base64.b64decode(src.removeprefix("data:image/png;base64,"), validate=True)
        assert png[:8] == b"\x89PNG\r\n\x1a\n"
        assert (html_path.parent / name).read_bytes() == png  # the PNG files are the embedded figures
    assert html.count("<figcaption>") == len(images)
    for expected in (
        "overview.png",
        "alpha.png",
        "beta.png",
        "mach.png",
        "error_alpha.png",
        "wind.png",
        "vane_oscillation.png",
        "lateral_load_factor.png",
        "innovations_ekf.png",
        "nis.png",
    ):
        assert expected in manifest["figures"]


def test_statistics_table_matches_the_files(full_run: tuple[Path, Path]) -> None:
    run_dir, html_path = full_run
    manifest = json.loads((html_path.parent / "report.json").read_text())
    stats = manifest["against_truth"]
    assert set(stats) == {"zero-wind", "basic", "ekf", "smoother"}
    # independent recomputation from the files, after the first 15 s
    with (
        xr.open_dataset(run_dir / "estimate_ekf.nc", decode_times=False) as est,
        xr.open_dataset(run_dir / "truth.nc", decode_times=False) as truth,
    ):
        keep = est["time"].values >= 15.0
        err = (est["alpha"].values - truth["alpha"].values)[keep]
        within = np.mean(np.abs(err) <= 2 * est["alpha_std"].values[keep])
    assert stats["ekf"]["alpha"]["rms"] == pytest.approx(np.sqrt(np.mean(err**2)))
    assert stats["ekf"]["alpha"]["max"] == pytest.approx(np.max(np.abs(err)))
    assert stats["ekf"]["alpha"]["within_2sigma"] == pytest.approx(within)
    # shown in degrees in the table
    html = html_path.read_text(encoding="utf-8")
    assert f"{np.degrees(np.sqrt(np.mean(err**2))):.3f}" in html
    assert "α [deg]" in html and "within Table 1" in html
    assert manifest["t_from"] == pytest.approx(15.0)


def test_never_overwrites_without_force(full_run: tuple[Path, Path]) -> None:
    run_dir, html_path = full_run
    before = html_path.read_bytes()
    with pytest.raises(OutputExistsError, match="--force"):
        write_report(run_dir)
    assert html_path.read_bytes() == before


def test_force_rewrites_the_same_bytes(tmp_path: Path) -> None:
    run_dir = write_sample_run(tmp_path / "run", duration=20.0, rate_hz=2.0, methods=("basic", "ekf"))
    html_path = write_report(run_dir)
    before = html_path.read_bytes()
    html_path.write_text("old")
    with pytest.raises(OutputExistsError):
        write_report(run_dir)
    assert write_report(run_dir, force=True) == html_path
    assert html_path.read_bytes() == before  # deterministic: same inputs, same bytes


def test_force_removes_figures_the_new_report_lacks(tmp_path: Path) -> None:
    run_dir = write_sample_run(tmp_path / "run", duration=20.0, rate_hz=2.0, methods=("ekf",))
    out = tmp_path / "out"
    write_report(run_dir, out)
    assert (out / "error_alpha.png").exists()
    (run_dir / "truth.nc").unlink()
    write_report(run_dir, out, force=True)
    assert not (out / "error_alpha.png").exists()  # listed by the old report.json, not made again
    assert (out / "alpha.png").exists()


def test_no_truth_skips_truth_figures_and_says_so(tmp_path: Path) -> None:
    run_dir = write_sample_run(tmp_path, duration=20.0, rate_hz=2.0, truth=False, methods=("basic", "ekf"))
    html_path = write_report(run_dir)
    html = html_path.read_text(encoding="utf-8")
    manifest = json.loads((html_path.parent / "report.json").read_text())
    assert not any(name.startswith("error_") for name in manifest["figures"])
    assert "No truth.nc in the run directory" in html
    assert "no error statistics" in html
    assert manifest["against_truth"] == {}
    assert "ekf estimate (no truth in the run)" in html  # vane figure falls back to the best estimate


def test_only_an_estimate(tmp_path: Path) -> None:
    run_dir = write_sample_run(
        tmp_path, duration=20.0, rate_hz=2.0, truth=False, flight=False, methods=("ekf",)
    )
    html_path = write_report(run_dir)
    manifest = json.loads((html_path.parent / "report.json").read_text())
    assert "alpha.png" in manifest["figures"] and "vane_oscillation.png" not in manifest["figures"]
    assert "No flight.nc" in html_path.read_text(encoding="utf-8")


def test_input_errors(tmp_path: Path) -> None:
    with pytest.raises(InputError):
        write_report(tmp_path / "missing")
    write_sample_run(tmp_path / "empty", duration=5.0, methods=())
    with pytest.raises(InputError, match="no estimate"):
        write_report(tmp_path / "empty")
    assert not (tmp_path / "empty" / "report").exists()


def _run_cli(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    try:
        main(args)
        code = 0
    except SystemExit as exc:
        code = int(exc.code or 0)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_cli_exit_codes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = _run_cli(["report", str(tmp_path / "missing")], capsys)
    assert code == 2 and "no such run directory" in err and len(err.strip().splitlines()) == 1
    write_sample_run(tmp_path / "empty", duration=5.0, methods=())
    code, _, err = _run_cli(["report", str(tmp_path / "empty")], capsys)
    assert code == 2 and "no estimate" in err and "Traceback" not in err
    run_dir = write_sample_run(tmp_path / "run", duration=10.0, rate_hz=2.0, methods=("ekf",))
    out = tmp_path / "out"
    code, stdout, _ = _run_cli(["report", str(run_dir), "--out", str(out)], capsys)
    assert code == 0 and str(out / "report.html") in stdout
    code, _, err = _run_cli(["report", str(run_dir), "--out", str(out)], capsys)
    assert code == 2 and "--force" in err
    code, stdout, _ = _run_cli(["-q", "report", str(run_dir), "--out", str(out), "--force"], capsys)
    assert code == 0 and stdout == ""
    code, _, err = _run_cli(["report", str(run_dir), "--out", str(out), "--force", "--t-start", "-1"], capsys)
    assert code == 2 and "t_start" in err


def test_cli_help_as_a_subprocess() -> None:
    exe = Path(sys.executable).with_name("vairdata")
    command = [str(exe)] if exe.exists() else [sys.executable, "-m", "vairdata.cli.main"]
    result = subprocess.run([*command, "report", "--help"], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0
    assert "--force" in result.stdout and "Examples" in result.stdout


def test_long_records_are_thinned_for_drawing_only(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from vairdata.report import build

    run_dir = write_sample_run(tmp_path, duration=20.0, rate_hz=5.0, methods=("ekf",))  # 101 samples
    monkeypatch.setattr(build, "MAX_PLOT_SAMPLES", 40)
    thinned, stride = build.decimate(xr.open_dataset(run_dir / "truth.nc", decode_times=False))
    assert stride == 3 and thinned.sizes["time"] == 34
    html_path = write_report(run_dir, t_start=0.0)
    html = html_path.read_text(encoding="utf-8")
    assert "one sample in 3" in html
    manifest = json.loads((html_path.parent / "report.json").read_text())
    assert manifest["against_truth"]["ekf"]["alpha"]["n"] == 101  # statistics on every sample
