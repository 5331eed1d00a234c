"""Regenerating the shipped X15 ADB (scripts/build_default_adb.py) reproduces it.

Bit equality of the weights is not a sound requirement: numpy's BLAS and SIMD kernels
(OpenBLAS per CPU, SVML tanh) round differently from machine to machine, and a
Levenberg-Marquardt fit of a 32-neuron network that stops on its evaluation budget
amplifies a 1e-16 difference into a different local minimum. What must be
reproducible is the surrogate's *values*: both networks approximate the same table's
(JSBSim-linear) interpolation, so, over dense random points inside each table,

* the regenerated network is as accurate as the shipped one (dense RMS and max error
  within 1.25 x the shipped ones + 0.5 % of the table's range), and
* the two agree pointwise to AGREE_MAX of the table's range and in RMS to AGREE_RMS.

AGREE_MAX = 12 % and AGREE_RMS = 1.5 %: twice the worst shipped fit (CLM, the transonic
lift pyramid: dense max 5.6 %, RMS 0.57 %, docs/adb.md), rounded up, i.e. two networks
each within its own documented accuracy of the table. Measured: bit-identical on the
building machine; a 1e-14 relative perturbation of the table values (the size of a
BLAS rounding difference) gives a different 32-neuron CLM network, 4.4 % of the range
from the shipped one at most (RMS 0.62 %) and as accurate (dense max 6.5 %, RMS
0.63 %); the 8-neuron tables (converged fits) move by at most 1.4e-4.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from vairdata.aero import bundled_adb_path, load_vehicle
from vairdata.aero.surrogate import dense_error

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "build_default_adb.py"
AGREE_MAX = 0.12
AGREE_RMS = 0.015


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
        for a, b in zip(e.grid.breakpoints, s.grid.breakpoints, strict=True):
            np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(e.grid.values, s.grid.values)
        assert e.net is not None and s.net is not None
        # as accurate as the shipped network, between the breakpoints too
        rms_f, max_f = dense_error(e.net, e.grid, seed=3)
        rms_s, max_s = dense_error(s.net, s.grid, seed=3)
        assert rms_f <= 1.25 * rms_s + 0.005, (tid, rms_f, rms_s)
        assert max_f <= 1.25 * max_s + 0.005, (tid, max_f, max_s)
        # and the same function, to the accuracy both networks have (module docstring)
        rng = np.random.default_rng(4)
        pts = [rng.uniform(b[0], b[-1], 20000) for b in e.grid.breakpoints]
        diff = (e.net(pts)[0] - s.net(pts)[0]) / e.grid.value_range
        assert float(np.max(np.abs(diff))) <= AGREE_MAX, tid
        assert float(np.sqrt(np.mean(diff**2))) <= AGREE_RMS, tid
