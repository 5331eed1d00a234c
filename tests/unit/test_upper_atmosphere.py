"""The upper atmosphere above the forecast: NRLMSIS 2.1 against its published reference
output, and the blend of a forecast into it (continuity, derivatives, uncertainty)."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from vairdata.atmosphere.forecast_field import (
    GridForecastField,
    StandardAtmosphereField,
    geopotential_to_height,
)
from vairdata.atmosphere.upper import (
    AVOGADRO,
    SpaceWeather,
    UpperAtmosphereField,
    climatological_wind_sigma,
    msis_density_rel_sigma,
    msis_state,
)
from vairdata.errors import InputError

_spec = importlib.util.spec_from_file_location(
    "forecast_fixtures", Path(__file__).parents[1] / "forecast_fixtures.py"
)
assert _spec is not None and _spec.loader is not None
fx: Any = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fx)
TIMES, base_grid = fx.TIMES, fx.base_grid

#: Lines of the NRLMSIS 2.1 reference test output (``msis2.1_test_ref_dp.txt`` of the NRL
#: distribution): iyd, sec, alt km, glat, glong, stl, f107a, f107, Ap, then He, O, N2, O2,
#: Ar number densities (cm^-3), rho (g/cm^3), H, N, O*, NO (cm^-3), T (K).
REFERENCE = """
70165   6144   41.0  -42.9   -7.2   1.22  158.1  194.2    8.0   0.3296E+12   0.9999E-37   0.4950E+17   0.1327E+17   0.5916E+15   0.3047E-05   0.9999E-37   0.9999E-37   0.9999E-37   0.9999E-37  239.29
70365  13741   51.9  -65.4  324.5   1.45  155.2  133.4    2.0   0.1054E+12   0.3340E+10   0.1583E+17   0.4246E+16   0.1892E+15   0.9747E-06   0.9999E-37   0.9999E-37   0.9999E-37   0.9999E-37  280.96
70042  59285   62.0  -47.1  143.9   2.06  164.2  174.9    3.0   0.2824E+11   0.4085E+08   0.4241E+16   0.1137E+16   0.5069E+14   0.2611E-06   0.9999E-37   0.9999E-37   0.9999E-37   0.9999E-37  237.73
70132  15320   73.6  -72.0  283.0  23.12  163.1  172.7   15.0   0.2809E+10   0.5839E+09   0.4218E+15   0.1131E+15   0.5040E+13   0.2596E-07   0.9999E-37   0.9999E-37   0.9999E-37   0.4027E+08  227.21
12339  43649   88.8  -67.7  266.6   5.90  120.4   96.7    4.0   0.6003E+09   0.9982E+11   0.7589E+14   0.1981E+14   0.8791E+12   0.4644E-08   0.2212E+09   0.9999E-37   0.9999E-37   0.1097E+08  149.16
12104  37819   96.0   50.9  210.5   0.54  117.3   95.3   20.0   0.1987E+09   0.8001E+12   0.1815E+14   0.4681E+13   0.2031E+12   0.1128E-08   0.6931E+08   0.5275E+05   0.9999E-37   0.5162E+08  191.36
13319  80974  102.0  -82.3   66.2   2.91  145.6  175.7   10.0   0.8703E+08   0.2131E+12   0.4486E+13   0.1024E+13   0.4243E+11   0.2715E-09   0.3175E+08   0.1761E+06   0.9999E-37   0.9512E+08  198.98
11154  26650  115.0   10.6   42.1  10.21   95.8  111.6    3.0   0.4479E+08   0.9400E+11   0.5959E+12   0.1122E+12   0.3433E+10   0.3641E-10   0.8157E+07   0.1084E+07   0.9999E-37   0.3748E+08  277.19
11104  81874  135.0   61.8  173.4  10.30  107.8  117.7    4.0   0.1712E+08   0.2051E+11   0.5937E+11   0.8120E+10   0.2130E+09   0.3753E-11   0.1394E+07   0.6171E+07   0.2433E-28   0.2022E+08  555.61
76032  25650  148.9   18.9  143.2  16.67   72.3   71.2   24.0   0.1364E+08   0.1175E+11   0.2514E+11   0.2919E+10   0.4852E+08   0.1640E-11   0.8669E+06   0.1511E+08   0.6140E-23   0.6665E+07  646.00
"""  # noqa: E501
BOLTZMANN = 1.380649e-23


def _reference_rows() -> list[list[float]]:
    return [[float(x) for x in line.split()] for line in REFERENCE.strip().splitlines()]


def _date(iyd: float, sec: float) -> np.datetime64:
    year = int(iyd) // 1000
    year += 1900 if year > 60 else 2000
    day = np.timedelta64(int(iyd) % 1000 - 1, "D")
    return np.datetime64(f"{year}-01-01") + day + np.timedelta64(int(sec), "s")


@pytest.mark.parametrize("row", _reference_rows(), ids=lambda r: f"{r[2]:g}km")
def test_msis_against_nrlmsis21_reference_output(row: list[float]) -> None:
    iyd, sec, alt_km, lat, lon, _stl, f107a, f107, ap = row[:9]
    he, o, n2, o2, ar, rho_cgs, h, n, o_anom, no, temp = row[9:]
    st = msis_state(_date(iyd, sec), lat, lon, alt_km * 1000.0, SpaceWeather(f107=f107, f107a=f107a, ap=ap))
    # the reference prints 4 digits (3 significant in the last): 2e-3 relative
    np.testing.assert_allclose(st.density, rho_cgs * 1e3, rtol=2e-3)
    np.testing.assert_allclose(st.temperature, temp, rtol=2e-3)
    numbers = np.array([he, o, n2, o2, ar, h, n, o_anom, no]) * 1e6
    n_ref = numbers[numbers > 1e-30].sum()
    np.testing.assert_allclose(st.number_density, n_ref, rtol=3e-3)
    molar = rho_cgs * 1e3 / n_ref * AVOGADRO
    np.testing.assert_allclose(st.molar_mass, molar, rtol=4e-3)
    # the pressure the filter gets is the kinetic pressure n k T, through rho R_air T_M
    np.testing.assert_allclose(st.pressure, n_ref * BOLTZMANN * temp, rtol=5e-3)


def test_molar_mass_falls_above_the_turbopause() -> None:
    t = np.datetime64("2026-06-21T12:00")
    st = msis_state(t, 35.0, -117.0, np.array([50e3, 80e3, 120e3, 150e3]))
    m = st.molar_mass * 1e3
    assert abs(m[0] - 28.96) < 0.05 and abs(m[1] - 28.96) < 0.05
    assert m[2] < 27.5 and m[3] < m[2] and m[3] > 20.0
    # molecular-scale temperature: T_M = T M0 / M, equal to T below the turbopause
    assert abs(st.molecular_temperature[0] / st.temperature[0] - 1.0) < 1e-3
    assert st.molecular_temperature[3] > 1.1 * st.temperature[3]


def test_msis_never_looks_up_space_weather(monkeypatch: pytest.MonkeyPatch) -> None:
    import pymsis.msis
    import pymsis.utils

    def forbidden(*_a: object, **_k: object) -> None:
        raise AssertionError("space-weather file read or download attempted")

    monkeypatch.setattr(pymsis.msis, "get_f107_ap", forbidden)
    monkeypatch.setattr(pymsis.utils, "download_f107_ap", forbidden)
    st = msis_state(np.datetime64("2030-01-01T00:00"), 10.0, 20.0, 90e3)
    assert np.isfinite(st.density) and st.density > 0


@pytest.mark.parametrize("bad", [{"f107": -1.0}, {"f107a": float("nan")}, {"ap": 900.0}])
def test_space_weather_rejects_bad_indices(bad: dict[str, float]) -> None:
    with pytest.raises(InputError):
        SpaceWeather(**bad)


@pytest.fixture(scope="module")
def field() -> GridForecastField:
    return GridForecastField.from_grid(base_grid())


def _at(n: int) -> np.ndarray:
    return np.full(n, TIMES[0] + np.timedelta64(150, "m"))


def test_top_height_is_the_top_level_of_the_column(field: GridForecastField) -> None:
    g = base_grid()
    top = g["z"].sel(pressure_level=min(g["pressure_level"].values))
    node = top.isel(valid_time=0).sel(latitude=40.0, longitude=9.0)
    z = field.top_height_m(TIMES[0], 40.0, 9.0)
    np.testing.assert_allclose(z, geopotential_to_height(float(node), 40.0), rtol=1e-12)
    # between nodes the top is the blended column's: inside the range of the corners
    zs = field.top_height_m(_at(1), 40.2, 9.1)
    corners = geopotential_to_height(top.sel(latitude=[40.0, 40.5], longitude=[9.0, 9.5]).values, 40.2)
    assert corners.min() - 1 < zs[0] < corners.max() + 1


def test_below_the_top_the_forecast_is_returned_unchanged(field: GridForecastField) -> None:
    up = UpperAtmosphereField(field)
    n = 50
    z_top = float(field.top_height_m(_at(1), 39.5, 8.3)[0])
    alt = np.linspace(0.0, z_top, n)
    a = field.sample(_at(n), 39.5, 8.3, alt).as_dict()
    b = up.sample(_at(n), 39.5, 8.3, alt).as_dict()
    for k in a:
        assert np.array_equal(a[k], b[k]), k
    # mixed: the samples below the top still bit for bit
    alt2 = np.concatenate([alt, z_top + np.array([10.0, 5e3, 40e3])])
    c = up.sample(_at(alt2.size), 39.5, 8.3, alt2).as_dict()
    for k in a:
        assert np.array_equal(a[k], c[k][:n]), k
        assert np.all(np.isfinite(c[k]))


@pytest.mark.parametrize("base_kind", ["grid", "standard"])
def test_blend_is_continuous_at_the_top(field: GridForecastField, base_kind: str) -> None:
    base = field if base_kind == "grid" else StandardAtmosphereField(warn=False)
    up = UpperAtmosphereField(base)
    z_top = float(up.top_height_m(_at(1), 40.2, 9.1)[0])
    d = 1e-3
    lo = up.sample(_at(1), 40.2, 9.1, z_top - d).as_dict()
    hi = up.sample(_at(1), 40.2, 9.1, z_top + d).as_dict()
    for k in ("temperature", "pressure"):
        assert abs(hi[k] / lo[k] - 1.0) < 1e-6, k
    for k in ("wind_n", "wind_e"):
        assert abs(hi[k] - lo[k]) < 1e-6 * max(1.0, abs(lo[k])), k
    # C1: the vertical derivatives match too (to the forecast's own accuracy at its top)
    assert abs(hi["dpressure_dalt"] / lo["dpressure_dalt"] - 1.0) < 1e-5
    assert abs(hi["dtemperature_dalt"] - lo["dtemperature_dalt"]) < 1e-6


def test_blend_derivatives_are_the_derivatives_of_the_blend(field: GridForecastField) -> None:
    up = UpperAtmosphereField(field)
    z_top = float(up.top_height_m(_at(1), 40.2, 9.1)[0])
    z = z_top + np.array([200.0, 3e3, 12e3, 30e3, 60e3, 100e3])
    z = z[z < 149e3]
    h = 5.0
    mid = up.sample(_at(z.size), 40.2, 9.1, z).as_dict()
    p1 = up.sample(_at(z.size), 40.2, 9.1, z + h).as_dict()
    m1 = up.sample(_at(z.size), 40.2, 9.1, z - h).as_dict()
    for k, dk in (("pressure", "dpressure_dalt"), ("temperature", "dtemperature_dalt"),
                  ("wind_e", "dwind_e_dalt")):
        fd = (p1[k] - m1[k]) / (2 * h)
        scale = np.abs(mid[dk]) + (1e-6 if k == "wind_e" else 1e-4 * np.abs(mid[dk]).max())
        assert np.all(np.abs(fd - mid[dk]) < 0.02 * scale), k


def test_blend_is_nearly_hydrostatic_and_becomes_msis(field: GridForecastField) -> None:
    from vairdata.atmosphere.gravity import normal_gravity
    from vairdata.constants import R_AIR

    up = UpperAtmosphereField(field)
    z = np.array([50e3, 70e3, 90e3, 120e3, 145e3])
    s = up.sample(_at(z.size), 40.2, 9.1, z)
    rho = s.pressure / (R_AIR * s.temperature)
    g = normal_gravity(np.radians(40.2), z)
    # dp/dz = -rho g: NRLMSIS is built hydrostatic; the blend offset decays slowly
    np.testing.assert_allclose(s.dpressure_dalt, -rho * g, rtol=0.05)
    m = msis_state(_at(z.size), 40.2, 9.1, z)
    far = z > 110e3
    np.testing.assert_allclose(s.temperature[far], m.molecular_temperature[far], rtol=2e-3)
    np.testing.assert_allclose(rho[far], m.density[far], rtol=2e-3)
    np.testing.assert_allclose(s.wind_e[far], 0.0, atol=0.01)


def test_uncertainty_grows_from_the_forecast_to_the_model(field: GridForecastField) -> None:
    up = UpperAtmosphereField(field, forecast_density_rel_sigma=0.02)
    z_top = float(up.top_height_m(_at(1), 40.2, 9.1)[0])
    z = np.concatenate([[z_top - 5e3, z_top], z_top + np.linspace(1.0, 110e3, 60)])
    u = up.uncertainty(_at(z.size), 40.2, 9.1, z)
    assert not u.above_top[0] and not u.above_top[1] and np.all(u.above_top[2:])
    np.testing.assert_allclose(u.density_rel_sigma[:2], 0.02)
    assert np.all(np.diff(u.density_rel_sigma[1:]) >= -1e-12)
    assert np.all(np.diff(u.wind_sigma[1:]) >= -1e-12)
    np.testing.assert_allclose(u.density_rel_sigma[-1], msis_density_rel_sigma(z[-1]), rtol=1e-6)
    np.testing.assert_allclose(u.wind_sigma[-1], climatological_wind_sigma(z[-1]), rtol=1e-6)
    assert 0.10 <= msis_density_rel_sigma(100e3) <= 0.20


def test_filter_sigmas_are_the_forecasts_up_to_its_top_and_grow_above(field: GridForecastField) -> None:
    """``inputs.atmosphere_sigmas``: within the forecast the filter's own 1-sigmas (wind scale
    1 and no growth, ``sigma_temperature``, ``density_sigma``); above, each variance gains
    what the blend's gains over its value at the top (so continuous there), and the growth
    inputs are the log-derivatives of the scales with height."""
    from vairdata.estimation.config import FilterConfig
    from vairdata.estimation.inputs import atmosphere_sigmas

    up = UpperAtmosphereField(field)
    z_top = float(up.top_height_m(_at(1), 40.2, 9.1)[0])
    z = np.concatenate([[z_top - 5e3, z_top, z_top + 1e-6], z_top + np.linspace(100.0, 50e3, 40)])
    t = _at(z.size)
    lat, lon = np.full(z.size, 40.2), np.full(z.size, 9.1)
    temperature = np.asarray(up.sample(t, 40.2, 9.1, z).temperature, dtype=float)
    cfg = FilterConfig(sigma_temperature=1.5, density_sigma=0.01)
    wind_sigma = np.array([3.0, 2.0])  # the filter's (east, north): 2.55 m/s per component
    sig_w = np.hypot(3.0, 2.0) / np.sqrt(2.0)
    scale, growth, t_sigma, rho_sigma, rho_growth = atmosphere_sigmas(
        up, t, lat, lon, z, temperature, cfg, wind_sigma
    )
    for a, below in ((scale, 1.0), (growth, 0.0), (t_sigma, 1.5), (rho_sigma, 0.01), (rho_growth, 0.0)):
        np.testing.assert_array_equal(a[:2], below)
    np.testing.assert_allclose([scale[2], t_sigma[2], rho_sigma[2]], [1.0, 1.5, 0.01], rtol=1e-6)

    def wind(alt: np.ndarray) -> np.ndarray:  # s^2 = 1 + (w^2 - w_top^2) / sig_w^2
        w = up.uncertainty(_at(alt.size), 40.2, 9.1, alt).wind_sigma
        return np.sqrt(1.0 + (w**2 - up.forecast_wind_sigma**2) / sig_w**2)

    def density(alt: np.ndarray) -> np.ndarray:
        r = up.uncertainty(_at(alt.size), 40.2, 9.1, alt).density_rel_sigma
        return np.sqrt(0.01**2 + r**2 - up.forecast_density_rel_sigma**2)

    above = z > z_top
    np.testing.assert_allclose(scale[above], wind(z[above]), rtol=1e-12)
    np.testing.assert_allclose(rho_sigma[above], density(z[above]), rtol=1e-12)
    r_t = up.uncertainty(t, 40.2, 9.1, z).temperature_rel_sigma
    expect = np.sqrt(1.5**2 + temperature**2 * (r_t**2 - up.forecast_temperature_rel_sigma**2))
    np.testing.assert_allclose(t_sigma[above], expect[above], rtol=1e-12)
    assert scale[-1] > 10.0 and rho_sigma[-1] > 0.05 and t_sigma[-1] > 5.0
    # the growth inputs: d ln / d alt against a central difference on a wider step
    h = 50.0
    far = z > z_top + 1000.0  # the kink and the strong curvature just above the top left out
    for g, f in ((growth, wind), (rho_growth, density)):
        ref = (np.log(f(z[far] + h)) - np.log(f(z[far] - h))) / (2 * h)
        np.testing.assert_allclose(g[far], ref, rtol=2e-3, atol=1e-9)
    # a plain forecast (no uncertainty model): the filter's own everywhere
    plain = atmosphere_sigmas(field, t, lat, lon, z, temperature, cfg, wind_sigma)
    for a, value in zip(plain, (1.0, 0.0, 1.5, 0.01, 0.0), strict=True):
        assert np.all(a == value)


def test_without_forecast_it_is_msis_everywhere() -> None:
    up = UpperAtmosphereField(None)
    z = np.array([1e3, 40e3, 100e3])
    s = up.sample(_at(3), 10.0, 10.0, z)
    m = msis_state(_at(3), 10.0, 10.0, z)
    np.testing.assert_allclose(s.temperature, m.molecular_temperature, rtol=1e-12)
    np.testing.assert_allclose(s.pressure, m.pressure, rtol=1e-12)
    assert np.all(s.wind_n == 0.0)
    with pytest.raises(InputError, match="above the upper atmosphere"):
        up.sample(_at(1), 10.0, 10.0, 151e3)


@pytest.mark.parametrize("text", ["150,abc", "150,150", "150,150,900", "-5,150,4"])
def test_estimate_space_weather_option_rejects_bad_text(text: str) -> None:
    from vairdata.cli.estimate import _upper_atmosphere

    with pytest.raises(InputError) as info:
        _upper_atmosphere(StandardAtmosphereField(warn=False), text)
    assert info.value.field == "--space-weather"
    field = _upper_atmosphere(StandardAtmosphereField(warn=False), "70,80,15")
    assert field.space_weather == SpaceWeather(70.0, 80.0, 15.0)
