"""``vairdata forecast info|sample``: output, and exit status 2 with one line on bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from ambiance import Atmosphere

from vairdata.cli.main import main
from vairdata.io.forecast import grid_from_profiles, write_era5_netcdf, write_grib

VENV_VAIRDATA = Path(sys.executable).with_name("vairdata")


@pytest.fixture(scope="module")
def grib(tmp_path_factory: pytest.TempPathFactory) -> Path:
    z = np.linspace(-500.0, 32000.0, 326)
    atm = Atmosphere(z)
    grid = grid_from_profiles(
        z,
        atm.temperature,
        np.full(z.size, 10.0),  # wind towards the east: from 270 deg
        np.zeros(z.size),
        valid_time=np.array(["2007-02-24T06:00", "2007-02-24T12:00"], dtype="datetime64[ns]"),
        latitude=np.arange(38.0, 43.5, 0.5),
        longitude=np.arange(7.0, 12.5, 0.5),
        pressure=atm.pressure,
    )
    path = tmp_path_factory.mktemp("fc") / "forecast.grib2"
    write_grib(grid, path)
    era5 = path.with_name("era5.nc")
    write_era5_netcdf(grid, era5)
    with xr.open_dataset(era5) as ds:  # an ERA5 file without temperature
        ds.drop_vars("t").load().to_netcdf(path.with_name("no_t.nc"))
    return path


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    try:
        main(argv)
        code = 0
    except SystemExit as exc:
        code = int(exc.code or 0)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_info(grib: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(["forecast", "info", str(grib)], capsys)
    assert code == 0
    assert "grib2" in out and "38 .. 43 deg" in out and "2007-02-24T06:00:00Z .. 2007-02-24T12:00:00Z" in out
    code, out, _ = run(["forecast", "info", str(grib), "--json"], capsys)
    data = json.loads(out)
    assert data["format"] == "grib2" and data["levels_hpa"][0] == 1000.0
    code, out, _ = run(["forecast", "info", "none"], capsys)
    assert code == 0 and "standard atmosphere" in out


def test_sample(grib: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(
        [
            "forecast",
            "sample",
            str(grib),
            "--lat",
            "40.5",
            "--lon",
            "9",
            "--alt",
            "0,10000,20000",
            "--time",
            "2007-02-24T10:00:00Z",
            "--json",
        ],
        capsys,
    )
    assert code == 0
    rows = json.loads(out)
    assert len(rows) == 3
    np.testing.assert_allclose([r["wind_e"] for r in rows], 10.0, atol=1e-4)
    np.testing.assert_allclose([r["wind_from_deg"] for r in rows], 270.0, atol=1e-3)
    p_ref = Atmosphere(np.array([0.0, 10000.0, 20000.0])).pressure
    np.testing.assert_allclose([r["pressure"] for r in rows], p_ref, rtol=5e-3)  # latitude 40.5 vs 41
    code, out, _ = run(
        ["forecast", "sample", str(grib), "--lat", "40.5", "--lon", "9", "--alt", "5000"], capsys
    )
    assert code == 0 and "2007-02-24T06:00:00Z" in out and "wind_n" in out


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--lat", "60", "--lon", "9", "--alt", "5000"], "latitude"),
        (["--lat", "40", "--lon", "90", "--alt", "5000"], "longitude"),
        (["--lat", "40", "--lon", "9", "--alt", "50000"], "above the highest level"),
        (["--lat", "40", "--lon", "9", "--alt", "5000", "--time", "2007-02-25T00:00"], "valid times"),
        (["--lat", "40", "--lon", "9", "--alt", "5000", "--time", "yesterday-ish"], "time"),
        (["--lat", "north", "--lon", "9", "--alt", "5000"], "lat"),
    ],
)
def test_sample_outside_exits_2(
    grib: Path, capsys: pytest.CaptureFixture[str], args: list[str], needle: str
) -> None:
    code, _out, err = run(["forecast", "sample", str(grib), *args], capsys)
    assert code == 2
    assert needle in err and len(err.strip().splitlines()) == 1


def test_bad_files_exit_2(grib: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    corrupted = tmp_path / "corrupted.grib2"
    corrupted.write_bytes(grib.read_bytes()[:5000])
    empty = tmp_path / "empty.grib2"
    empty.write_bytes(b"")
    cases = {
        str(grib.with_name("no_t.nc")): "'t'",
        str(corrupted): "corrupted",
        str(empty): "empty",
        str(tmp_path / "missing.grib2"): "no such",
    }
    for path, needle in cases.items():
        code, _, err = run(["forecast", "info", path], capsys)
        assert code == 2, (path, err)
        assert Path(path).name in err and needle in err and len(err.strip().splitlines()) == 1


def test_installed_command_exit_status(grib: Path, tmp_path: Path) -> None:
    """The real entry point, in a subprocess: status 2 and one line on stderr."""
    exe = str(VENV_VAIRDATA) if VENV_VAIRDATA.exists() else "vairdata"
    bad = tmp_path / "bad.grib2"
    bad.write_bytes(b"GRIB" + b"\x00" * 64)
    proc = subprocess.run([exe, "forecast", "info", str(bad)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "bad.grib2" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    proc = subprocess.run(
        [exe, "forecast", "sample", str(grib), "--lat", "40", "--lon", "9", "--alt", "1000"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0 and "2007-02-24T06:00:00Z" in proc.stdout
