"""Fuzz tests (hypothesis) of every reader: bad input is an InputError, never a traceback.

Readers: the flight log (NetCDF, CSV, Parquet: structured datasets with random names,
units and values; the byte-level fuzz is in test_properties_core.py), the forecast
(GRIB and ERA5 NetCDF mutated from valid files, sounding text), the vehicle XML
(mutated from a valid aircraft) and the scenario TOML (random keys and values). Each
example either reads (and then honours the reader's promises) or raises
:class:`InputError` with one line naming the file.
"""

from __future__ import annotations

import tempfile
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
import tomli_w
import xarray as xr
from hypothesis import HealthCheck, event, example, given, settings
from hypothesis import strategies as st
from test_aero_import import MINIMAL
from test_forecast_analytic import AnalyticForecast

from vairdata.errors import InputError
from vairdata.io.flight_log import INS_VELOCITY, MAX_GAP_S, data_gaps, read_flight_log
from vairdata.io.variables import FLIGHT_LOG_REQUIRED

FUZZ = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
T0 = "2007-02-24T10:00:00Z"


@contextmanager
def tmpdir() -> Iterator[Path]:
    with tempfile.TemporaryDirectory() as tmp:
        yield Path(tmp)


def check_input_error(exc: InputError, path: Path) -> None:
    event(f"InputError on '{exc.field}'")
    assert "\n" not in str(exc), str(exc)
    assert str(path) in str(exc), str(exc)


# ------------------------------------------------------------------ flight log
GOOD_UNITS = dict(FLIGHT_LOG_REQUIRED)
UNIT_POOL = ["m", "m/s", "rad", "rad/s", "deg", "m/s^2", "ft", "kg", "1", "", "degrees_north", "knots"]
NAMES = [*FLIGHT_LOG_REQUIRED, "mass", "delta_elevator", "alpha_meas", "mach_meas", "junk"]
values_st = st.floats(allow_nan=True, allow_infinity=True, width=64)


@st.composite
def flight_logs(draw: Any) -> xr.Dataset:
    n = draw(st.integers(0, 12))
    base = np.arange(n) * 0.01
    kind = draw(st.sampled_from(["regular", "jitter", "random", "gap"]))
    if kind == "jitter":
        base = base + np.asarray(draw(st.lists(st.floats(-0.004, 0.004), min_size=n, max_size=n)))
    elif kind == "random":
        base = np.asarray(draw(st.lists(values_st, min_size=n, max_size=n)), dtype=float)
    elif kind == "gap" and n > 3:
        base[n // 2:] += draw(st.floats(0.0, 3.0))
    names = draw(st.lists(st.sampled_from(NAMES), unique=True, min_size=0, max_size=len(NAMES)))
    if draw(st.booleans()):
        names = sorted(set(names) | set(FLIGHT_LOG_REQUIRED))
    data = {}
    for name in names:
        good = GOOD_UNITS.get(name, {"mass": "kg", "mach_meas": "1"}.get(name, "rad"))
        units = good if draw(st.integers(0, 19)) else draw(st.sampled_from([*UNIT_POOL, None]))
        sane = {"lat": 40.0, "lon": 9.0, "alt": 1e4, "f_z": -9.8, "mass": 5000.0}.get(name, 0.1)
        vals = np.full(n, sane)
        if draw(st.booleans()) and n:
            k = draw(st.integers(0, n - 1))
            vals[k] = draw(values_st)
        data[name] = ("time", vals, {} if units is None else {"units": units})
    return xr.Dataset(data, coords={"time": ("time", base)}, attrs={"time_origin": T0})


def _check_log_promises(ds: xr.Dataset) -> None:
    t = ds["time"].values
    assert t.size >= 2 and np.all(np.diff(t) > 0)
    gaps = data_gaps(t)[1]
    assert np.all(gaps <= MAX_GAP_S)
    for name in FLIGHT_LOG_REQUIRED:
        v = ds[name].values
        ok = np.isfinite(v) | (np.isnan(v) if name in INS_VELOCITY else False)
        assert np.all(ok), name
    for name in INS_VELOCITY:
        assert np.isfinite(ds[name].values[0])


@FUZZ
@given(ds=flight_logs(), fmt=st.sampled_from(["nc", "csv", "parquet"]))
def test_structured_flight_logs_read_or_fail_cleanly(ds: xr.Dataset, fmt: str) -> None:
    with tmpdir() as tmp:
        path = tmp / f"log.{fmt}"
        if fmt == "nc":
            enc = ds.copy()
            enc["time"].attrs["units"] = f"seconds since {T0}"
            enc.to_netcdf(path)
        else:
            frame = pd.DataFrame({"time": ds["time"].values, **{n: ds[n].values for n in ds.data_vars}})
            if fmt == "csv":
                frame.to_csv(path, index=False)
            else:
                frame.to_parquet(path)
        try:
            out = read_flight_log(path, t0=T0)
        except InputError as exc:
            check_input_error(exc, path)
        else:
            event("read")
            _check_log_promises(out)


@FUZZ
@given(
    columns=st.lists(st.sampled_from([*NAMES, "time"]), min_size=1, max_size=8, unique=True),
    cells=st.lists(st.one_of(st.text(max_size=4), st.floats(), st.integers(), st.none()), max_size=40),
)
def test_parquet_with_odd_types(columns: list[str], cells: list[Any]) -> None:
    n = max(1, len(cells) // len(columns))
    frame = pd.DataFrame({c: pd.Series([cells[(i * len(columns) + j) % max(len(cells), 1)] if cells else None
                                        for i in range(n)], dtype=object).astype(str)
                          for j, c in enumerate(columns)})
    with tmpdir() as tmp:
        path = tmp / "log.parquet"
        frame.to_parquet(path)
        try:
            read_flight_log(path, t0=T0)
        except InputError as exc:
            check_input_error(exc, path)


# ------------------------------------------------------------------ forecast
@pytest.fixture(scope="module")
def forecast_files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, bytes]:
    from vairdata.io.forecast import write_era5_netcdf, write_grib

    grid = AnalyticForecast().grid().isel(valid_time=[0, 1], latitude=slice(0, 3), longitude=slice(0, 3),
                                          pressure_level=slice(None, None, 3))
    d = tmp_path_factory.mktemp("fc")
    write_grib(grid, d / "f.grib2")
    write_grib(grid, d / "f.grib1", edition=1)
    write_era5_netcdf(grid, d / "f.nc")
    return {name: (d / name).read_bytes() for name in ("f.grib2", "f.grib1", "f.nc")}


def _open_and_sample(path: Path) -> None:
    from vairdata.io.forecast import open_forecast

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            field = open_forecast(path)
            info = field.info()
            assert isinstance(info, dict)
            field.sample(np.array([np.datetime64("2007-02-24T10:00:00", "ns")]), np.array([40.0]),
                         np.array([9.0]), np.array([10_000.0]))
            event("read and sampled")
        except InputError as exc:
            check_input_error(exc, path)


CHILD = """
import sys, warnings
from pathlib import Path
import numpy as np
from vairdata.errors import InputError
from vairdata.io.forecast import open_forecast
warnings.simplefilter("ignore")
for name in sys.argv[1:]:
    path = Path(name)
    try:
        field = open_forecast(path)
        field.info()
        field.sample(np.array([np.datetime64("2007-02-24T10:00:00", "ns")]), np.array([40.0]),
                     np.array([9.0]), np.array([10_000.0]))
        print("ok", flush=True)
    except InputError as exc:
        print("IE", str(exc).replace(chr(10), "<newline>"), flush=True)
"""


def _mutation_fuzz(data0: bytes, which: str, n: int, seed: int, tmp_path: Path) -> None:
    """Random byte edits and truncations of a valid file, read in a child process.

    ecCodes (through cfgrib) aborted the interpreter on corrupted GRIB messages (a
    double free, after raising) until the reader checked every message first: a crash
    cannot be caught in-process, so the files are read by a child, which must print
    one verdict per file and exit 0.
    """
    import subprocess
    import sys

    rng = np.random.default_rng(seed)
    paths = []
    for i in range(n):
        data = bytearray(data0)
        for _ in range(int(rng.integers(1, 9))):
            data[int(rng.integers(0, len(data)))] = int(rng.integers(0, 256))
        if rng.random() < 0.3:
            data = data[: int(rng.integers(0, len(data)))]
        path = tmp_path / f"m{i:02d}_{which}"
        path.write_bytes(bytes(data))
        paths.append(path)
    child = subprocess.run([sys.executable, "-c", CHILD, *map(str, paths)], capture_output=True, text=True,
                           timeout=300)
    verdicts = child.stdout.splitlines()
    crashed = paths[len(verdicts)] if len(verdicts) < len(paths) else None
    assert child.returncode == 0, (crashed, child.returncode, child.stderr[-500:])
    assert len(verdicts) == len(paths)
    for path, line in zip(paths, verdicts, strict=True):
        clean = line.startswith("IE ") and str(path) in line and "<newline>" not in line
        assert line == "ok" or clean, line


@pytest.mark.parametrize(("which", "n"), [("f.grib2", 12), ("f.grib1", 12), ("f.nc", 30)])
def test_mutated_forecast_files(forecast_files: dict[str, bytes], which: str, n: int, tmp_path: Path) -> None:
    _mutation_fuzz(forecast_files[which], which, n, sum(map(ord, which)), tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("which", ["f.grib2", "f.grib1", "f.nc"])
def test_mutated_forecast_files_long_run(
    forecast_files: dict[str, bytes], which: str, tmp_path: Path
) -> None:
    _mutation_fuzz(forecast_files[which], which, 300, 1 + sum(map(ord, which)), tmp_path)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                  HealthCheck.function_scoped_fixture])
@given(
    drop=st.lists(st.sampled_from(["u", "v", "t", "z", "latitude", "longitude", "pressure_level"]),
                  max_size=2, unique=True),
    units=st.dictionaries(st.sampled_from(["u", "v", "t", "z"]), st.sampled_from(["K", "degC", "m s**-1",
                          "knots", "m**2 s**-2", "gpm", "", "furlongs"]), max_size=2),
    nan_in=st.one_of(st.none(), st.sampled_from(["u", "t", "z"])),
    flip=st.booleans(),
)
def test_structurally_broken_era5_netcdf(forecast_files: dict[str, bytes], drop: list[str],
                                         units: dict[str, str], nan_in: str | None, flip: bool) -> None:
    with tmpdir() as tmp:
        src = tmp / "src.nc"
        src.write_bytes(forecast_files["f.nc"])
        with xr.open_dataset(src) as ds:
            ds = ds.load()
        ds = ds.drop_vars([d for d in drop if d in ds.variables])
        for name, u in units.items():
            if name in ds:
                ds[name].attrs["units"] = u
        if nan_in is not None and nan_in in ds:
            ds[nan_in] = ds[nan_in].where(ds[nan_in] > ds[nan_in].mean())
        if flip and "latitude" in ds.dims:
            ds = ds.isel(latitude=slice(None, None, -1))
        path = tmp / "broken.nc"
        ds.to_netcdf(path)
        _open_and_sample(path)


sounding_tokens = st.sampled_from(["height_m", "pressure_hpa", "temperature_k", "wind_e", "wind_n", "speed",
                                   "direction", ",", " ", "\n", "1000", "-5", "nan", "1e9", "abc", "#", "\t"])


@FUZZ
@given(tokens=st.lists(sounding_tokens, max_size=80))
def test_sounding_like_text(tokens: list[str]) -> None:
    with tmpdir() as tmp:
        path = tmp / "sounding.csv"
        path.write_text("height_m,temperature_k,wind_e,wind_n\n" + "".join(tokens))
        _open_and_sample(path)


# ------------------------------------------------------------------ vehicle XML
GOOD_XML = MINIMAL.replace("BODY", "<value>0.5</value>")


@FUZZ
@given(
    cut=st.tuples(st.floats(0.0, 1.0), st.integers(0, 40)),
    insert=st.sampled_from(["", "<", ">", "</metrics>", "<value>x</value>", "&", "unit=\"FURLONG\"",
                            "<table><tableData>1 2\n3</tableData></table>", "\x00",
                            "<property>nope</property>"]),
)
@example(cut=(0.09823448734321108, 13), insert=">")  # zero wing area: was a ZeroDivisionError
def test_mutated_vehicle_xml(cut: tuple[float, int], insert: str) -> None:
    from vairdata.aero import load_vehicle

    at = int(cut[0] * len(GOOD_XML))
    text = GOOD_XML[:at] + insert + GOOD_XML[at + cut[1]:]
    with tmpdir() as tmp:
        path = tmp / "mini.xml"
        path.write_text(text, errors="replace")
        try:
            vehicle = load_vehicle(path)
        except InputError as exc:
            check_input_error(exc, path)
        else:
            event("read")
            assert vehicle.reference_area_m2 > 0 and vehicle.mass_kg > 0


# ------------------------------------------------------------------ scenario TOML
SCENARIO_KEYS = ["name", "seed", "vehicle.name", "vehicle.mass_scale", "launch.time_utc", "launch.lat_deg",
                 "launch.alt_m", "launch.mach", "launch.pitch_deg", "stop.max_time_s", "stop.min_alt_m",
                 "simulation.rate_hz", "guidance.alpha_gain", "weather.forecast.lead_time_h",
                 "weather.turbulence.severity", "sensors.vanes.damping_ratio", "launch.nonsense", "bogus"]
scalar = st.one_of(st.integers(-10**6, 10**6), st.floats(allow_nan=True), st.text(max_size=12), st.booleans(),
                   st.lists(st.integers(), max_size=3))


@FUZZ
@given(entries=st.dictionaries(st.sampled_from(SCENARIO_KEYS), scalar, max_size=5))
def test_random_scenarios(entries: dict[str, Any]) -> None:
    from vairdata.simulation.scenario import load_scenario

    doc: dict[str, Any] = {}
    for dotted, value in entries.items():
        node = doc
        *parents, leaf = dotted.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = value
    with tmpdir() as tmp:
        path = tmp / "mission.toml"
        try:
            path.write_bytes(tomli_w.dumps(doc).encode())
        except (TypeError, ValueError):  # not representable in TOML (NaN is; mixed lists may not be)
            return
        try:
            scenario = load_scenario(path)
        except InputError as exc:
            check_input_error(exc, path)
        else:
            event("read")
            assert scenario["stop.max_time_s"] > 0


@FUZZ
@given(text=st.text(alphabet=st.sampled_from(list("[]=.\"' \nabcdeghilmnorstu0123456789-_#")), max_size=200))
def test_toml_like_text(text: str) -> None:
    from vairdata.simulation.scenario import load_scenario

    with tmpdir() as tmp:
        path = tmp / "mission.toml"
        path.write_text(text)
        try:
            load_scenario(path)
        except InputError as exc:
            check_input_error(exc, path)
