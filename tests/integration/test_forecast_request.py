"""``vairdata forecast request``: the request covers what ``estimate`` reads for the flight."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vairdata.atmosphere.standard import standard_atmosphere
from vairdata.cli.forecast import forecast_request
from vairdata.errors import InputError
from vairdata.io.forecast import grid_from_profiles, open_forecast, write_grib
from vairdata.simulation.simulate import simulate, write_result


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory) -> tuple[object, Path]:
    from vairdata.simulation.scenario import load_scenario

    out = tmp_path_factory.mktemp("req")
    result = simulate(load_scenario("dtft1").with_overrides({"stop.max_time_s": 30.0}), seed=1)
    paths = write_result(result, out)
    return result.flight, paths["flight"]


def _file_for(req: dict, path: Path, drop_top: int = 0) -> Path:
    a = req["area"]
    lat = np.arange(a["south"], a["north"] + 1e-9, 0.25)
    lon = np.arange(a["west"], a["east"] + 1e-9, 0.25)
    times = np.array(req["times"], dtype="datetime64[ns]")
    alt = np.linspace(-500.0, 50000.0, 300)
    t = standard_atmosphere(alt).temperature + 4.0  # a warm day: levels higher than US 1976
    g = grid_from_profiles(
        alt,
        t,
        np.full(alt.size, 10.0),
        np.zeros(alt.size),
        valid_time=times,
        latitude=lat,
        longitude=lon,
        pressure_bottom_pa=101325.0 * np.exp(500 / 8400),
        levels_hpa=req["levels_hpa"][: len(req["levels_hpa"]) - drop_top],
    )
    write_grib(g, path, force=True)
    return path


def test_request_covers_the_flight_and_no_less(
    flight: tuple, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    log, flight_path = flight
    req = forecast_request(log)
    assert req["times"] == ["2007-02-24T10", "2007-02-24T11"]
    t0 = np.datetime64(log.attrs["time_origin"].rstrip("Z"), "ns")
    times = t0 + np.round(log["time"].values * 1e9).astype("timedelta64[ns]")
    args = (times, log["lat"].values, log["lon"].values, log["alt"].values)
    field = open_forecast(_file_for(req, tmp_path / "req.grib2"), crop_to=log)
    field.sample(*args)  # what estimate samples: covered
    assert times.min() >= np.datetime64(req["times"][0]) and times.max() <= np.datetime64(req["times"][-1])
    # one spare level above (a colder day); without it and the next, the top is not covered
    short = open_forecast(_file_for(req, tmp_path / "short.grib2", drop_top=2), crop_to=log)
    with pytest.raises(InputError, match="above the highest level"):
        short.sample(*args)
    # the area is estimate's crop of a global file (flight extent + 0.5 deg), on the 0.25 grid
    ext_lat = (log["lat"].values.min() - 0.5, log["lat"].values.max() + 0.5)
    assert req["area"]["south"] <= ext_lat[0] < req["area"]["south"] + 0.25
    assert req["area"]["north"] - 0.25 < ext_lat[1] <= req["area"]["north"]
    from vairdata.cli.main import main

    main(["forecast", "request", str(flight_path)])
    out = capsys.readouterr().out
    assert (
        '"reanalysis-era5-pressure-levels"' in out
        and "levtype  = pl" in out
        and "grid     = 0.25/0.25" in out
    )
