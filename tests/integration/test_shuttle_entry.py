"""The shuttle-entry mission on JSBSim's Shuttle, its first 150 s (65 km, Mach 8.8, the
dive, the pull-out, the first bank and its reversal): the specific force is the Shuttle's
tables (evaluated here by hand from its XML, so the trim moment adds no force), the Mach
range stays inside the tables, the alpha schedule against Mach is held, and both
estimators give finite air data with bounds."""

from __future__ import annotations

import numpy as np
import pytest

from vairdata.constants import FT_TO_M
from vairdata.simulation.guidance import mach_schedule_value
from vairdata.simulation.scenario import load_scenario
from vairdata.simulation.simulate import SimulationResult, simulate

pytestmark = pytest.mark.slow

CUT_S = 150.0

#: JSBSim's Shuttle.xml (aircraft/Shuttle), its force terms: wing area 2690 ft^2;
#: CD = 0.061 + k(Mach) CL^2 (CDmin, CDi on aero/cl-squared); CL = 6 alpha + CLDe(Mach) de;
#: CY = -1.4 beta - 0.05 da + 0.45 dr.
S_M2 = 2690.0 * FT_TO_M**2
CDI = (
    (0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 9.0),
    (0.2, 0.2, 0.23, 0.4, 0.5, 0.8, 0.93, 1.05, 1.15, 1.33),
)
CLDE = (
    (0.0, 0.6, 1.0, 1.2, 1.6, 2.0, 2.4, 3.0, 5.6, 6.0, 9.0),
    (1.0, 1.05, 1.15, 1.0, 0.66, 0.5, 0.4, 0.31, 0.21, 0.2, 0.2),
)


@pytest.fixture(scope="module")
def run() -> SimulationResult:
    return simulate(load_scenario("shuttle-entry").with_overrides({"stop.max_time_s": CUT_S}), 1)


def _tables_specific_force(tr: object) -> np.ndarray:
    """Body-axis specific force of the Shuttle's tables at JSBSim's own alpha, beta, Mach,
    dynamic pressure, surfaces and mass (wind to body axes as JSBSim's ``Tw2b``)."""
    get = tr.__getitem__  # type: ignore[attr-defined]
    alpha, beta, mach = (np.asarray(get(k).values) for k in ("alpha_jsbsim", "beta_jsbsim", "mach_jsbsim"))
    de, da, dr = (np.asarray(get(k).values) for k in ("delta_elevator", "delta_left_aileron", "delta_rudder"))
    qs = np.asarray(get("qbar").values) * S_M2
    cl = 6.0 * alpha + np.interp(mach, *CLDE) * de
    # JSBSim's aero/cl-squared is the previous frame's lift over this frame's qbar S, squared
    clsq = np.empty_like(cl)
    clsq[1:] = (cl[:-1] * qs[:-1] / qs[1:]) ** 2
    clsq[0] = cl[0] ** 2
    cd = 0.061 + np.interp(mach, *CDI) * clsq
    cy = -1.4 * beta - 0.05 * da + 0.45 * dr
    lift, drag, side = qs * cl, qs * cd, qs * cy
    ca, sa, cb, sb = np.cos(alpha), np.sin(alpha), np.cos(beta), np.sin(beta)
    fx = -drag * ca * cb - side * ca * sb + lift * sa
    fy = -drag * sb + side * cb
    fz = -drag * sa * cb - side * sa * sb - lift * ca
    return np.stack([fx, fy, fz]) / np.asarray(get("mass").values)


def test_specific_force_is_the_shuttle_tables_force(run: SimulationResult) -> None:
    tr = run.truth
    model = _tables_specific_force(tr)[:, 5:]
    truth = np.stack([tr[k].values for k in ("f_x", "f_y", "f_z")])[:, 5:]
    scale = np.max(np.abs(truth), axis=0)
    assert np.all(np.abs(model - truth) <= 1e-9 * scale + 1e-12)  # to rounding
    assert np.max(-truth[2]) > 5.0  # the pull-out: more than half a g of lift
    # the flight log's accelerometers are these plus their bias and noise
    logged = np.stack([run.flight[k].values for k in ("f_x", "f_y", "f_z")])[:, 5:]
    assert np.sqrt(np.mean((logged - truth) ** 2)) < 0.1


def test_the_motion_is_the_specific_force_plus_gravity_and_earth_rates(run: SimulationResult) -> None:
    """JSBSim's velocity obeys the filter's velocity dynamics with the specific force written:
    ``dV_NED/dt = C_nb f + (0, 0, g_WGS84) - (2 w_ie + w_en) x V`` (at 2600 m/s the Earth-rate
    and transport-rate terms are about 1.3 m/s^2)."""
    from vairdata.atmosphere.gravity import normal_gravity
    from vairdata.estimation.inputs import coriolis_rate
    from vairdata.frames import C_ned_from_body

    tr = run.truth
    dt = 1.0 / run.scenario["simulation.rate_hz"]
    v = np.stack([tr[k].values for k in ("v_n", "v_e", "v_d")], axis=1)
    f = np.stack([tr[k].values for k in ("f_x", "f_y", "f_z")], axis=1)
    lat, alt = np.radians(tr["lat"].values), tr["alt"].values
    c_nb = np.array(
        [
            C_ned_from_body(*e)
            for e in zip(tr["roll"].values, tr["pitch"].values, tr["yaw"].values, strict=True)
        ]
    )
    model = np.einsum("nij,nj->ni", c_nb, f)
    model[:, 2] += normal_gravity(lat, alt)
    rates = np.cross(coriolis_rate(lat, alt, v), v)
    model -= rates
    residual = (v[2:] - v[:-2]) / (2.0 * dt) - model[1:-1]
    assert np.max(np.sqrt(np.mean(rates**2, axis=0))) > 0.5  # the Earth-rate terms matter here
    assert np.max(np.abs(residual.mean(axis=0))) < 2e-3
    assert np.max(np.sqrt(np.mean(residual**2, axis=0))) < 1e-2


def test_flies_the_segment_inside_the_tables(run: SimulationResult) -> None:
    tr = run.truth
    alt, mach = tr["alt"].values, tr["mach_jsbsim"].values
    assert alt[0] == pytest.approx(65e3, abs=1.0) and mach[0] == pytest.approx(8.8, abs=0.01)
    assert mach.max() < 9.0  # CDi and CLDe end at Mach 9
    assert mach[-1] < 5.5 and 30e3 < alt.min() < 45e3
    np.testing.assert_allclose(tr["mach"].values, mach, rtol=1e-4)
    # bank right, then the first reversal to the left
    roll = np.degrees(tr["roll"].values)
    right = np.flatnonzero(roll > 50.0)
    assert right.size and np.any(roll[right[0] :] < -50.0)
    assert np.all(np.isfinite(tr["alpha"].values))


def test_holds_the_alpha_schedule_on_the_trim_moment(run: SimulationResult) -> None:
    tr = run.truth
    phase = run.scenario.phases[0]
    t = tr["time"].values - tr["time"].values[0]
    late = t >= 10.0
    mach = tr["mach_jsbsim"].values[late]
    wanted = np.array([mach_schedule_value(phase["alpha_vs_mach"], m) for m in mach])
    err = np.degrees(tr["alpha_jsbsim"].values[late]) - wanted
    assert np.sqrt(np.mean(err**2)) < 0.3 and np.max(np.abs(err)) < 1.0
    # the offset trims the schedule: the elevator only corrects
    de = np.degrees(tr["delta_elevator"].values[late])
    assert np.median(np.abs(de)) < 1.5


def test_estimators_give_finite_air_data_with_bounds(run: SimulationResult) -> None:
    from vairdata.aero import load_vehicle
    from vairdata.atmosphere.forecast_field import GridForecastField
    from vairdata.atmosphere.upper import SpaceWeather, UpperAtmosphereField
    from vairdata.estimation import FilterConfig
    from vairdata.estimation.api import estimate

    ua = run.scenario["weather.upper_atmosphere"]
    field = UpperAtmosphereField(
        GridForecastField.from_grid(run.forecast_grid),
        SpaceWeather(f107=ua["f107"], f107a=ua["f107a"], ap=ua["ap"]),
    )
    vehicle = load_vehicle("Shuttle")
    tr = run.truth
    for method, config in (("basic", FilterConfig()), ("ekf", FilterConfig(density_error=True))):
        est = estimate(run.flight, field, vehicle, method=method, config=config)
        for name in ("alpha", "beta", "mach", "alpha_std", "beta_std", "mach_std"):
            assert np.all(np.isfinite(est[name].values)), (method, name)
            if name.endswith("_std"):
                assert np.all(est[name].values > 0.0), (method, name)
        err = np.degrees(est["alpha"].values - tr["alpha"].values)
        assert np.sqrt(np.mean(err**2)) < 0.5, method
        merr = est["mach"].values - tr["mach"].values
        assert np.sqrt(np.mean(merr**2)) < 0.3, method
