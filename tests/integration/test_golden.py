"""The filter reproduces its frozen golden outputs (tests/golden/cases.py) to 1e-9 relative.

The golden file was written by the code of 21 Dec 2026 (three hand-written copies of the
filter) before they were replaced by one compiled implementation (issue 19): the toy-drop
cases and the frozen-axis cases came from the Python filter (the compiled kernel of then
skipped the force update where one accelerometer axis was withheld), the others from the
compiled kernel, equal to the Python filter to 1e-9. A deliberate numerical change
regenerates the file (``python tests/golden/cases.py --write``) and says so in its commit.
"""

from __future__ import annotations

import numpy as np
import pytest

from golden.cases import CASES, GOLDEN, compute

RTOL = 1e-9


@pytest.fixture(scope="module")
def golden() -> dict[str, np.ndarray]:
    with np.load(GOLDEN) as data:
        return {k: data[k] for k in data.files}


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_golden_case(case: tuple, golden: dict[str, np.ndarray]) -> None:
    got = compute(case)
    want = {k.split("/", 1)[1]: v for k, v in golden.items() if k.split("/", 1)[0] == case[0]}
    assert set(got) == set(want), f"variables differ: {sorted(set(got) ^ set(want))}"
    for name, ref in want.items():
        new = got[name]
        assert new.shape == ref.shape, name
        scale = RTOL * max(float(np.nanmax(np.abs(ref))), 1e-300)
        err = np.abs(new - ref)
        same_nan = np.isnan(new) == np.isnan(ref)
        assert same_nan.all(), f"{case[0]}/{name}: NaN pattern differs"
        worst = float(np.nanmax(np.where(np.isnan(ref), 0.0, err - RTOL * np.abs(ref))))
        assert worst <= scale, f"{case[0]}/{name}: {float(np.nanmax(err)):.3e} off (allowed {scale:.1e})"
