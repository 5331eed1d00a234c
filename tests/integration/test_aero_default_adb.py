"""Regenerating the shipped X15 ADB (scripts/build_default_adb.py) reproduces it."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from vairdata.aero import bundled_adb_path, load_vehicle
from vairdata.aero.tables import grid_points

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "build_default_adb.py"


@pytest.mark.slow
def test_regenerating_reproduces_the_shipped_adb(tmp_path: Path) -> None:
    shipped_path = bundled_adb_path("X15")
    if not shipped_path.is_file():
        pytest.skip("no shipped X15 ADB")
    spec = importlib.util.spec_from_file_location("build_default_adb", SCRIPT)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    fresh = load_vehicle(mod.build(tmp_path / "X15_adb.nc"))
    shipped = load_vehicle(shipped_path)
    assert set(fresh.tables) == set(shipped.tables)
    for tid, e in fresh.tables.items():
        s = shipped.tables[tid]
        np.testing.assert_array_equal(e.grid.values, s.grid.values)
        assert e.net is not None and s.net is not None
        assert e.net.neurons == s.net.neurons, tid
        # same network: same outputs on a fine grid (tolerance for BLAS rounding only)
        pts = grid_points([np.linspace(b[0], b[-1], 41) for b in e.grid.breakpoints])
        np.testing.assert_allclose(e.net(pts)[0], s.net(pts)[0], rtol=1e-7, atol=1e-9 * e.grid.value_range)
