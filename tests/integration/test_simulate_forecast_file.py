"""``simulate`` with ``weather.forecast_file``: the truth follows the file's 4-D field.

The file (tests/forecast_fixtures.py) is hydrostatic, 3 K colder than US 1976 at 06 UTC
and 1 K at 12 UTC, with a 0.3 K/deg latitude gradient and a jet; the reference is the
file sampled along the true trajectory by ``open_forecast`` (what ``estimate`` uses)."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from vairdata.errors import InputError
from vairdata.io.forecast import open_forecast, write_grib
from vairdata.simulation.scenario import load_scenario
from vairdata.simulation.simulate import simulate

_FIXTURES = Path(__file__).parents[1] / "forecast_fixtures.py"
_spec = importlib.util.spec_from_file_location("forecast_fixtures", _FIXTURES)
assert _spec is not None and _spec.loader is not None
fx: Any = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fx)


@pytest.fixture(scope="module")
def real_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("fc") / "real.grib2"
    write_grib(fx.base_grid(), path)
    return path


def _along(path: Path, truth: Any) -> Any:
    t0 = np.datetime64(truth.attrs["time_origin"].rstrip("Z"), "ns")
    times = t0 + np.round(truth["time"].values * 1e9).astype("timedelta64[ns]")
    return open_forecast(path).sample(times, truth["lat"].values, truth["lon"].values, truth["alt"].values)


def test_truth_temperature_pressure_and_wind_follow_the_file(real_file: Path) -> None:
    scn = load_scenario("dtft1").with_overrides({
        "weather.forecast_file": str(real_file),
        "weather.temperature_error.sigma_k": 0.0,
        "weather.temperature_error.bias_k": 0.0,
        "stop.max_time_s": 20.0,
    })
    truth = simulate(scn, seed=1).truth
    s = _along(real_file, truth)
    d_t = truth["temperature"].values - s.temperature
    d_p = truth["pressure"].values / s.pressure - 1.0
    assert np.max(np.abs(d_t)) < 0.3 * 0.1  # K (measured 0.002 K: JSBSim's R vs the contract's)
    assert np.max(np.abs(d_p)) < 0.2e-2 * 0.01  # relative (measured 3e-7)
    # JSBSim flew in the file's atmosphere, not in a shifted standard one
    assert np.max(np.abs(truth["pressure"].values - truth["pressure"].values[0])) > 1000.0
    # wind: the file's plus the Gauss-Markov error plus the turbulence (NED)
    np.testing.assert_allclose(truth["wind_forecast_n"].values, s.wind_n, atol=1e-4)
    np.testing.assert_allclose(truth["wind_forecast_e"].values, s.wind_e, atol=1e-4)
    np.testing.assert_allclose(truth["temperature_forecast"].values, s.temperature, atol=1e-9)


def test_truth_temperature_is_the_file_plus_the_temperature_error(real_file: Path) -> None:
    scn = load_scenario("dtft1").with_overrides({
        "weather.forecast_file": str(real_file),
        "weather.temperature_error.sigma_k": 0.0,
        "weather.temperature_error.bias_k": 1.5,
        "stop.max_time_s": 10.0,
    })
    truth = simulate(scn, seed=2).truth
    s = _along(real_file, truth)
    np.testing.assert_allclose(truth["temperature"].values - s.temperature, 1.5, atol=0.01)
    np.testing.assert_allclose(truth["pressure"].values / s.pressure, 1.0, atol=1e-5)


def test_a_file_that_does_not_cover_the_mission_exits_2(
    real_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    low = tmp_path / "low.grib2"
    g = fx.base_grid()
    write_grib(g.sel(pressure_level=[p for p in g["pressure_level"].values if p >= 300]), low)
    scn = load_scenario("dtft1").with_overrides({"weather.forecast_file": str(low)})
    with pytest.raises(InputError, match=r"does not cover the mission .*above the highest level \(300 hPa"):
        simulate(scn, seed=1)
    late = load_scenario("dtft1").with_overrides({
        "weather.forecast_file": str(real_file), "launch.time_utc": "2007-02-25T10:00:00Z"})
    with pytest.raises(InputError, match=r"does not cover the mission .*valid times"):
        simulate(late, seed=1)
    from vairdata.cli.main import main

    toml = tmp_path / "low.toml"
    toml.write_text(scn.to_toml())
    capsys.readouterr()
    with pytest.raises(SystemExit) as info:
        main(["simulate", "--scenario", str(toml), "--seed", "1", "--out", str(tmp_path / "out")])
    assert info.value.code == 2
    # one error line (the progress lines before it, "[  0 s] simulating ...", are not errors)
    err = capsys.readouterr().err.splitlines()
    lines = [x for x in err if x.strip() and not re.match(r"\[\s*\d+ s\]", x)]
    assert len(lines) == 1 and "does not cover the mission" in lines[0], lines
    assert not (tmp_path / "out" / "flight.nc").exists()
