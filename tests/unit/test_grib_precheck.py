"""The GRIB decoder pre-check (a child process, issue 22) runs once per file and process.

A file whose check passed is not checked again until it changes; a check started ahead
(``start_grib_check``) is the one the read waits for; a file that failed is never
remembered as checked.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import pytest
import xarray as xr
from test_forecast_analytic import AnalyticForecast

from vairdata.errors import InputError
from vairdata.io import forecast as fc
from vairdata.io import grib_check as gc


@pytest.fixture(scope="module")
def grid() -> xr.Dataset:
    return AnalyticForecast().grid().isel(valid_time=[0])


@pytest.fixture
def children(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """The paths the pre-check child was started for, in order (the real child still runs)."""
    started: list[str] = []
    real = gc._start_check_child

    def counting(path: Any) -> Any:
        started.append(Path(path).name)
        return real(path)

    monkeypatch.setattr(gc, "_start_check_child", counting)
    monkeypatch.setattr(gc, "_GRIB_CHECKED", set())
    monkeypatch.setattr(gc, "_GRIB_PENDING", {})
    return started


def test_checked_once_per_file_until_it_changes(
    tmp_path: Path, grid: xr.Dataset, children: list[str]
) -> None:
    path = tmp_path / "f.grib2"
    fc.write_grib(grid, path)
    first = fc.read_forecast_grid(path)
    again = fc.read_forecast_grid(path)
    assert children == ["f.grib2"]
    xr.testing.assert_identical(first, again)
    # the same bytes, but a new modification time: a different file as far as the check knows
    st = path.stat()
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000_000))
    fc.read_forecast_grid(path)
    assert children == ["f.grib2", "f.grib2"]


def test_check_started_ahead_is_the_one_used(tmp_path: Path, grid: xr.Dataset, children: list[str]) -> None:
    path = tmp_path / "g.grib2"
    fc.write_grib(grid, path)
    gc.start_grib_check(path)
    gc.start_grib_check(path)  # already under way: not started twice
    assert children == ["g.grib2"] and len(gc._GRIB_PENDING) == 1
    fc.read_forecast_grid(path)
    assert children == ["g.grib2"] and not gc._GRIB_PENDING
    gc.start_grib_check(path)  # already checked: nothing to do
    gc.start_grib_check(None)
    gc.start_grib_check(tmp_path / "missing.grib2")
    assert children == ["g.grib2"]


def test_a_failed_check_is_not_remembered(tmp_path: Path, grid: xr.Dataset, children: list[str]) -> None:
    good = tmp_path / "good.grib2"
    fc.write_grib(grid, good)
    bad = tmp_path / "bad.grib2"
    bad.write_bytes(good.read_bytes()[: good.stat().st_size // 2 + 100])
    gc.start_grib_check(bad)
    for _ in range(2):
        with pytest.raises(InputError) as info:
            fc.read_forecast_grid(bad)
        assert "bad.grib2" in str(info.value) and "\n" not in str(info.value)
    assert children == ["bad.grib2", "bad.grib2"] and not gc._GRIB_CHECKED
    # not a GRIB file: no child (the read reports what it is)
    text = tmp_path / "sounding.txt"
    text.write_text("not a forecast\n")
    gc.start_grib_check(text)
    assert children == ["bad.grib2", "bad.grib2"]


def test_the_childs_headers_are_the_reads_own(tmp_path: Path, children: list[str]) -> None:
    """The pre-check's child reads each message's header keys (full decode) for the read,
    which then does not scan them (headers only): the same keys (but the variable names,
    read for an error's inventory only), values and types, for every kind of GRIB file the
    read takes, and none (``None``) once the file was checked."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "forecast_fixtures", Path(__file__).parents[1] / "forecast_fixtures.py"
    )
    assert spec is not None and spec.loader is not None
    fx: Any = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(fx)
    files = fx.write_all(tmp_path)
    kinds = [name for name, p in files.items() if gc.sniff_format(Path(p).read_bytes()[:4096]) == "grib"]
    assert {"ensemble", "ensemble_grib1", "reduced_gg"} <= set(kinds)
    for name in kinds:
        got = gc.grib_check_messages(files[name])
        own = fc._grib_headers(files[name])
        assert got is not None and len(got) == len(own) > 0, name
        for a, b in zip(got, own, strict=True):
            assert list(a) == [k for k in b if k != "shortName"], name
            assert all(type(a[k]) is type(b[k]) and a[k] == b[k] for k in a), name
        assert fc.grib_inventory(got, files[name]) == fc.grib_inventory(own), name
        assert gc.grib_check_messages(files[name]) is None  # checked: the read scans itself


def test_an_inventory_without_names_never_raises(tmp_path: Path) -> None:
    """An error's inventory reads the variable names again; if that fails, it names the
    parameters and the original error is still the one raised."""
    headers = [{"paramId": 131, "typeOfLevel": "isobaricInhPa", "level": 500, "gridType": "regular_ll"}]
    text = fc.grib_inventory(headers, tmp_path / "gone.grib2")
    assert text == "paramId 131 on isobaricInhPa (1 level); grid regular_ll"
