"""`vairdata validate` end to end on three short flights (slow: JSBSim and the filter per flight)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow


def test_three_short_flights(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from vairdata.cli.main import main
    from vairdata.montecarlo.campaign import execute_run, read_record
    from vairdata.montecarlo.validation import validation_options, validation_spec

    out = tmp_path / "val"
    args = ["validate", "--seed-set", "tuning", "--vehicles", "X15", "--families", "drop", "--seeds", "3",
            "--max-time", "25", "--smoother", "--workers", "1", "--out", str(out)]  # fmt: skip
    main(args)  # exit status 0 whatever the verdict: no SystemExit
    printed = capsys.readouterr().out
    assert "[NOT MET] campaign of at least 100 flights: 3 flights ran" in printed
    doc = json.loads((out / "validation.json").read_text())
    (cell,) = doc["cells"]
    flights = cell["flights"]
    assert [f["adb"] for f in flights] == ["exact", "errors", "exact"]
    assert flights[0]["adb_error"] == {"drag": 0.0, "side": 0.0, "lift": 0.0}
    assert all(abs(v) > 0 for v in flights[1]["adb_error"].values())
    assert len({f["seed"] for f in flights}) == 3 and len({f["heading_deg"] for f in flights}) == 3
    for f in flights:
        for key in (
            "ekf_mach_rms",
            "basic_tas_rms",
            "smoother_alpha_rms",
            "ekf_beta_in2s",
            "ekf_alpha_ratio",
        ):
            assert math.isfinite(f[key]), key
        assert f["phases"] == 2 and f["phases_entered"] == 1  # cut at 25 s: before the pull-up
    met = {c["name"]: c["met"] for c in doc["criteria"]}
    assert all(v is not None for k, v in met.items() if k.startswith("smoother"))
    assert "### X15, drop" in (out / "validation.md").read_text()
    # the truth flew the drawn ADB errors: the run's scenario carries them
    run1 = read_record(out / "runs" / "run_00001.json")
    assert run1["result"]["flight"]["adb_error"] == flights[1]["adb_error"]
    # a second call resumes: nothing flown again, same verdicts
    main(args)
    assert "0 flights flown now, 3 already on disk" in capsys.readouterr().out
    assert json.loads((out / "validation.json").read_text())["criteria"] == doc["criteria"]
    # a flight is a pure function of (matrix, seed set, index), as on the worker
    opts = validation_options(["X15"], ["drop"], 3, smoother=True, max_time_s=25.0)
    spec = validation_spec("tuning", opts)
    again = execute_run(spec.run_function, spec.scenario, {}, spec.options, spec.seed, 1)
    assert again["result"] == run1["result"]
