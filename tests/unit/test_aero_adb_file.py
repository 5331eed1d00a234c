"""The ADB NetCDF file: round trip, a user-built ADB, and bad files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from vairdata.aero import AeroState, load_vehicle
from vairdata.aero.adb_file import from_dataset, read_adb, to_dataset, write_adb
from vairdata.errors import InputError


def _state(rng: np.random.Generator, n: int = 40) -> AeroState:
    return AeroState(
        alpha=rng.uniform(-0.05, 0.2, n),
        beta=rng.uniform(-0.05, 0.05, n),
        mach=rng.uniform(0.3, 3.0, n),
        tas=rng.uniform(100, 900, n),
        altitude=rng.uniform(3000, 20000, n),
        p=np.zeros(n),
        q=np.zeros(n),
        r=np.zeros(n),
        controls={"delta_elevator": rng.uniform(-0.1, 0.1, n)},
    )


def test_round_trip_reproduces_every_representation(tmp_path: Path, rng: np.random.Generator) -> None:
    v = load_vehicle("X15")
    path = write_adb(v, tmp_path / "x15.nc")
    w = load_vehicle(path)
    s = _state(rng)
    for rep in ("table", "spline", "surrogate"):
        a, b = v.force_coefficients(s, rep), w.force_coefficients(s, rep)
        np.testing.assert_array_equal(a.c_body, b.c_body)
        np.testing.assert_array_equal(a.d_alpha, b.d_alpha)
    assert (w.name, w.mass_kg, w.control_names) == (v.name, v.mass_kg, v.control_names)
    with pytest.raises(InputError, match="exists"):
        write_adb(v, path)


def test_user_built_adb_from_own_tables(rng: np.random.Generator) -> None:
    """C_L = CLa(M) alpha + CLde delta_e, C_D = CD0(M, alpha), in stability axes."""
    mach = np.array([0.2, 0.8, 1.2, 2.0])
    alpha = np.radians([-5.0, 0.0, 5.0, 10.0, 15.0])
    cla = np.array([4.0, 4.5, 3.5, 2.5])
    cd0 = 0.02 + 0.5 * alpha[None, :] ** 2 + 0.01 * mach[:, None]
    ds = xr.Dataset(
        {
            "table_CLa": xr.DataArray(
                cla, dims=["CLa__mach"], coords={"CLa__mach": mach}, attrs={"inputs": '[{"var": "mach"}]'}
            ),
            "table_CD0": xr.DataArray(
                cd0,
                dims=["CD0__mach", "CD0__alpha"],
                coords={"CD0__mach": mach, "CD0__alpha": alpha},
                attrs={"inputs": '[{"var": "mach"}, {"var": "alpha"}]'},
            ),
        },
        attrs={
            "name": "mine",
            "reference_area_m2": 2.0,
            "span_m": 3.0,
            "chord_m": 0.7,
            "mass_kg": 120.0,
            "force_frame": "stability",
            "terms": json.dumps(
                [{"name": "CD", "axis": 0}, {"name": "CLa", "axis": 2}, {"name": "CLde", "axis": 2}]
            ),
            "functions": json.dumps(
                {
                    "CD": {"table": "CD0"},
                    "CLa": {"op": "product", "args": [{"var": "alpha"}, {"table": "CLa"}]},
                    "CLde": {"op": "product", "args": [0.6, {"var": "ctrl:delta_elevator"}]},
                }
            ),
            "controls": json.dumps({"delta_elevator": "fcs/elevator-pos-rad"}),
        },
    )
    v = from_dataset(ds)
    s = _state(rng)
    s.beta = np.zeros_like(s.alpha)
    c = v.force_coefficients(s, "table")
    cl = np.interp(s.mach, mach, cla) * s.alpha + 0.6 * s.controls["delta_elevator"]
    cd = np.array(
        [
            np.interp(a, alpha, [np.interp(m, mach, cd0[:, j]) for j in range(alpha.size)])
            for m, a in zip(s.mach, s.alpha, strict=True)
        ]
    )
    ca, sa = np.cos(s.alpha), np.sin(s.alpha)
    np.testing.assert_allclose(c.c_body[:, 0], -cd * ca + cl * sa, rtol=1e-12)  # Eq. 11, 13
    np.testing.assert_allclose(c.c_body[:, 2], -cd * sa - cl * ca, rtol=1e-12)
    np.testing.assert_allclose(c.c_body[:, 1], 0.0)
    v.train_surrogates()  # a user ADB gets surrogates too
    assert all(e.net is not None for e in v.tables.values())


def test_bad_files(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="file not found"):
        read_adb(tmp_path / "none.nc")
    p = tmp_path / "junk.nc"
    p.write_text("not netcdf")
    with pytest.raises(InputError):
        read_adb(p)
    ds = to_dataset(load_vehicle("X15"))
    del ds.attrs["reference_area_m2"]
    with pytest.raises(InputError, match="reference_area_m2"):
        from_dataset(ds, "x.nc")
    ds = to_dataset(load_vehicle("X15"))
    ds = ds.drop_vars("table_CDmin")
    with pytest.raises(InputError, match="table_CDmin"):
        from_dataset(ds, "x.nc")


def test_round_trip_of_an_untrained_adb_with_other_inputs(tmp_path: Path, rng: np.random.Generator) -> None:
    """f16: property-named table inputs (aero/h_b-mac-ft) become NetCDF-safe dimensions."""
    v = load_vehicle("f16", use_bundled=False)
    assert "aero/h_b-mac-ft" in v.other_inputs
    w = load_vehicle(write_adb(v, tmp_path / "f16.nc"))
    s = _state(rng)
    s.controls = {c: rng.uniform(-0.1, 0.1, s.alpha.size) for c in v.control_names}
    s.others = {"aero/h_b-mac-ft": rng.uniform(0.0, 1.5, s.alpha.size)}
    for rep in ("table", "spline"):
        np.testing.assert_array_equal(
            v.force_coefficients(s, rep).c_body, w.force_coefficients(s, rep).c_body
        )
    assert w.other_inputs == v.other_inputs
    assert w.control_properties == v.control_properties
