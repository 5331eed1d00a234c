"""A tiny real campaign: JSBSim simulation -> estimation -> evaluation on a local cluster.

Slow (each run simulates and filters a flight): run with ``pytest -m slow``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

pytestmark = pytest.mark.slow


def test_tiny_dtft1_campaign_on_two_workers(tmp_path: Path) -> None:
    from vairdata.montecarlo.campaign import CampaignSpec, execute_run, run_campaign
    from vairdata.montecarlo.scenario_io import load_campaign_scenario
    from vairdata.montecarlo.tuning import tune_from_campaign

    camp = load_campaign_scenario("dtft1")
    scenario = camp.scenario
    scenario["stop"]["max_time_s"] = 30.0  # a short flight keeps the test affordable
    spec = CampaignSpec(
        scenario=scenario,
        runs=3,
        seed=7,
        dispersions=camp.dispersions,
        options={"methods": ["ekf", "basic", "zero-wind"], "t_start": 15.0},
        name="dtft1-short",
        source=camp.source,
    )
    out = run_campaign(spec, tmp_path / "mc", workers=2)
    assert out.ran == 3 and out.failed == [], out.summary["failures"]
    summary = json.loads((tmp_path / "mc" / "summary.json").read_text())
    errors = summary["errors"]
    assert set(errors) == {"ekf", "basic", "zero-wind"}
    for method in errors:
        for q in ("alpha", "beta", "mach", "tas"):
            assert math.isfinite(errors[method][q]["rms"]["median"])
    # A run on a worker is the same pure function of (scenario, index, seed) as here.
    record = json.loads((tmp_path / "mc" / "runs" / "run_00001.json").read_text())
    again = execute_run(spec.run_function, scenario, camp.dispersions, dict(spec.options), 7, 1)
    assert again["seed"] == record["seed"] and again["dispersion"] == record["dispersion"]
    assert again["result"] == record["result"]
    # The compiled EKF backend gives the same ekf statistics as the public estimate with the
    # configured turbulence curve (the kernel backend fits none; it has no NIS series).
    fixed = {**spec.options, "config": {"turbulence_fit": False}}
    slow = execute_run(spec.run_function, scenario, camp.dispersions, fixed, 7, 1)
    kernel = {**fixed, "ekf_backend": "kernel"}
    fast = execute_run(spec.run_function, scenario, camp.dispersions, kernel, 7, 1)
    for q in ("alpha", "beta", "mach", "tas"):
        for stat in ("rms", "max", "within_2sigma"):
            ref = slow["result"]["metrics"]["ekf"][q][stat]
            assert fast["result"]["metrics"]["ekf"][q][stat] == pytest.approx(ref, rel=1e-6, abs=1e-12)
    assert "nees_ekf" in fast["result"]["consistency"]
    for name in ("nees_ekf", "nis_velocity", "nis_force"):
        c = summary["consistency"][name]
        assert c["dof"] == 3 and c["runs"] == 3 and math.isfinite(c["mean"])
    psd = summary["accel_model_error"]["psd_mean_m2_s3"]
    assert len(psd) == 3 and all(v > 0 for v in psd)
    with xr.open_dataset(tmp_path / "mc" / "campaign.nc") as ds:
        assert ds.sizes["run"] == 3 and np.all(ds["status"].values == 1)
        assert "vehicle.aero_scale.lift" in list(ds["parameter"].values)
        # the dispersions differ between runs
        assert np.unique(ds["dispersion"].sel(parameter="vehicle.aero_scale.lift").values).size == 3
    assert tune_from_campaign(tmp_path / "mc").accel_noise_psd > 0
