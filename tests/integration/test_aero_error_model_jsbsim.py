"""The filter's aerodynamic-error model against JSBSim's own forces on a mis-modelled aircraft.

The truth X15 of a scenario with ``vehicle.aero_scale`` has its LIFT and DRAG axes scaled in
JSBSim's XML. JSBSim's induced drag reads ``aero/cl-squared`` of the *scaled* lift, so the
drag of the truth aircraft is ``s_drag (C_D0 + C_Di s_lift^2)``, not ``s_drag C_D``. The
filter's force model (the numpy oracle, tests/oracle/model.py, equal to the compiled filter)
with the aero-error
states set to the truth's scale errors must reproduce JSBSim's specific force along the
flown trajectory when the induced-drag coupling is on, and must not without it.
"""

from __future__ import annotations

import numpy as np
import pytest

from oracle.model import StepInput, VehicleAero, specific_force
from vairdata.aero import load_vehicle
from vairdata.estimation import state as st
from vairdata.frames import C_body_from_ned
from vairdata.simulation.scenario import load_scenario
from vairdata.simulation.simulate import simulate

LIFT, DRAG = 0.93, 1.08


@pytest.fixture(scope="module")
def truth():  # type: ignore[no-untyped-def]
    scenario = load_scenario("dtft1").with_overrides(
        {"vehicle.aero_scale.lift": LIFT, "vehicle.aero_scale.drag": DRAG, "stop.max_time_s": 45.0}
    )
    return simulate(scenario, seed=3).truth


def _model_force(truth, induced: bool) -> tuple[np.ndarray, np.ndarray]:  # type: ignore[no-untyped-def]
    vehicle = load_vehicle("X15")
    aero = VehicleAero(vehicle, "table")
    n = st.N_CORE + 3
    V = lambda name: np.asarray(truth[name].values, float)  # noqa: E731
    t = V("time") if "time" in truth else truth["time"].values
    f_true = np.stack([V("f_x"), V("f_y"), V("f_z")], axis=1)
    keep = np.flatnonzero((V("tas") > 100.0) & (t > 5.0))[::25]
    out = np.empty((keep.size, 3))
    for row, k in enumerate(keep):
        C_bn = C_body_from_ned(V("roll")[k], V("pitch")[k], V("yaw")[k])
        x = np.zeros(n)
        x[st.VEL] = [V("v_n")[k], V("v_e")[k], V("v_d")[k]]
        # TAS_body = C_bn (V - W); the vertical wind enters through the body-axis gust states.
        x[st.TURB_BODY] = -C_bn[:, 2] * V("wind_d")[k]
        x[st.AERO] = [DRAG - 1.0, 0.0, LIFT - 1.0]  # scale form: diag(1 + k) C_stab
        u = StepInput(
            C_bn=C_bn, wind_n=float(V("wind_n")[k]), wind_e=float(V("wind_e")[k]),
            temperature=float(V("temperature")[k]), pressure=float(V("pressure")[k]), g=9.8,
            altitude=float(V("alt")[k]), p=float(V("p")[k]), q=float(V("q")[k]), r=float(V("r")[k]),
            controls={c: float(V(c)[k]) for c in vehicle.control_names},
            s_over_m=vehicle.reference_area_m2 / float(V("mass")[k]), omega_c=np.zeros(3),
            v_down_meas=float(V("v_d")[k]),
        )
        out[row], _ = specific_force(x, u, aero, 3, 5.0, jacobian=False, induced_drag=induced)
    return out, f_true[keep]


def test_lift_error_acts_on_the_induced_drag_as_in_jsbsim(truth) -> None:  # type: ignore[no-untyped-def]
    coupled, f_true = _model_force(truth, induced=True)
    plain, _ = _model_force(truth, induced=False)
    scale = np.linalg.norm(f_true, axis=1)
    err_coupled = np.linalg.norm(coupled - f_true, axis=1) / scale
    err_plain = np.linalg.norm(plain - f_true, axis=1) / scale
    # JSBSim's one-frame lag of aero/cl-squared and the table interpolation leave ~0.1 %.
    assert np.median(err_coupled) < 2e-3, np.median(err_coupled)
    assert np.percentile(err_coupled, 95) < 1e-2
    # Without the coupling the model misses JSBSim's induced-drag change (1 - 0.93^2 = 13.5 %).
    assert np.median(err_plain) > 3.0 * np.median(err_coupled)



# Both scales far off (the X15 drop-manoeuvre of the validation tuning set that made the
# learnt lift confidently wrong had drag +34 %, lift +13 %): the drag scale then multiplies
# the induced drag's change too, s_drag C_Di (s_lift^2 - 1), which only the scaled form has.
LIFT_BIG, DRAG_BIG = 1.13, 1.34


@pytest.fixture(scope="module")
def truth_big():  # type: ignore[no-untyped-def]
    scenario = load_scenario("dtft1").with_overrides(
        {"vehicle.aero_scale.lift": LIFT_BIG, "vehicle.aero_scale.drag": DRAG_BIG}
    )
    return simulate(scenario, seed=3).truth


def _drag_force(truth, induced_scaled: bool) -> tuple[np.ndarray, np.ndarray]:  # type: ignore[no-untyped-def]
    """The model's and JSBSim's specific force along the airspeed (the drag), m/s^2."""
    vehicle = load_vehicle("X15")
    aero = VehicleAero(vehicle, "table")
    n = st.N_CORE + 3
    V = lambda name: np.asarray(truth[name].values, float)  # noqa: E731
    t = V("time")
    f_true = np.stack([V("f_x"), V("f_y"), V("f_z")], axis=1)
    keep = np.flatnonzero((V("tas") > 100.0) & (t > 5.0))[::25]
    model, meas = np.empty(keep.size), np.empty(keep.size)
    for row, k in enumerate(keep):
        C_bn = C_body_from_ned(V("roll")[k], V("pitch")[k], V("yaw")[k])
        x = np.zeros(n)
        x[st.VEL] = [V("v_n")[k], V("v_e")[k], V("v_d")[k]]
        x[st.TURB_BODY] = -C_bn[:, 2] * V("wind_d")[k]
        x[st.AERO] = [DRAG_BIG - 1.0, 0.0, LIFT_BIG - 1.0]
        u = StepInput(
            C_bn=C_bn, wind_n=float(V("wind_n")[k]), wind_e=float(V("wind_e")[k]),
            temperature=float(V("temperature")[k]), pressure=float(V("pressure")[k]), g=9.8,
            altitude=float(V("alt")[k]), p=float(V("p")[k]), q=float(V("q")[k]), r=float(V("r")[k]),
            controls={c: float(V(c)[k]) for c in vehicle.control_names},
            s_over_m=vehicle.reference_area_m2 / float(V("mass")[k]), omega_c=np.zeros(3),
            v_down_meas=float(V("v_d")[k]),
        )  # fmt: skip
        f, _ = specific_force(
            x, u, aero, 3, 5.0, jacobian=False, induced_drag=True, induced_scaled=induced_scaled
        )
        tas = C_bn @ (x[st.VEL] - np.array([u.wind_n, u.wind_e, V("wind_d")[k]]))
        e_v = tas / np.linalg.norm(tas)
        model[row], meas[row] = -f @ e_v, -f_true[k] @ e_v
    return model, meas


def test_drag_scale_multiplies_the_induced_drag_change_as_in_jsbsim(truth_big) -> None:  # type: ignore[no-untyped-def]
    scaled, drag_true = _drag_force(truth_big, induced_scaled=True)
    plain, _ = _drag_force(truth_big, induced_scaled=False)
    err_scaled = np.abs(scaled - drag_true) / np.abs(drag_true)
    err_plain = np.abs(plain - drag_true) / np.abs(drag_true)
    # measured: median 0.25 % (the one-frame lag of aero/cl-squared, table kinks) against 2.2 %
    assert np.median(err_scaled) < 4e-3, np.median(err_scaled)
    # the additive form misses DRAG_BIG - 1 of the induced drag's change (0.34 x 28 %)
    assert np.median(err_plain) > 5.0 * np.median(err_scaled), (np.median(err_plain), np.median(err_scaled))
