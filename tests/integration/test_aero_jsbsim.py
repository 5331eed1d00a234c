"""The imported ADB (exact tables) reproduces JSBSim's own aerodynamic forces.

JSBSim is the independent reference: at random states its ``forces/fb{x,y,z}-aero-lbs``
must equal ``qbar S c_body`` of the imported model, evaluated on the property values
JSBSim used, to 1e-6 relative.
"""

from __future__ import annotations

import numpy as np
import pytest

from vairdata.aero import load_vehicle
from vairdata.aero.jsbsim_check import compare_with_jsbsim, jsbsim_samples

# X15: wind axes, Mach/altitude tables, cl-squared; f16: alpha/beta/elevator 2-D tables,
# ground effect, six controls; c172p: light aircraft with pre-functions, flaps, stall
# hysteresis; Shuttle: hypersonic tables over Mach and altitude.
AIRCRAFT = ["X15", "f16", "c172p", "Shuttle"]


@pytest.mark.parametrize("aircraft", AIRCRAFT)
def test_exact_tables_reproduce_jsbsim_forces(aircraft: str) -> None:
    vehicle = load_vehicle(aircraft, use_bundled=False)
    result = compare_with_jsbsim(vehicle, aircraft, n=300, seed=7, representations=("table",))
    assert result["table"]["max_rel_error"] < 1e-6, result
    # the random states really exercised the controls
    assert any(v > 0.05 for v in result["controls_moved"].values())


def test_self_consistent_cl_squared_matches_a_converged_jsbsim_state() -> None:
    """Without JSBSim's lagged aero/cl-squared, the model uses C_L^2 of the same state.

    With the controls held at zero, repeated run_ic passes converge JSBSim's
    cl-squared to the square of its own lift coefficient; the model must then agree
    without being told the value.
    """
    vehicle = load_vehicle("X15", use_bundled=False)
    assert vehicle.uses_cl_squared
    state, qbar, forces = jsbsim_samples(
        vehicle, "X15", 20, np.random.default_rng(3), random_controls=False, passes=12
    )
    assert state.others is not None
    lagged = state.others.pop("aero/cl-squared")
    assert np.max(lagged) > 0.01  # the induced-drag term matters at these states
    f = vehicle.force_body_newton(state, qbar, representation="table")
    rel = np.linalg.norm(f - forces, axis=1) / np.linalg.norm(forces, axis=1)
    assert np.max(rel) < 1e-6


# T38 is checked on the simulator's truth aircraft (tests/integration/test_aero_norm_controls.py):
# its flight control writes only fcs/elevator-pos-norm, which the ADB reads as a function of
# delta_elevator (fcs/elevator-pos-rad), a position its own flight control never writes.
@pytest.mark.parametrize(
    "aircraft", ["737", "A320", "global5000", "c310", "pc7", "f22", "x24b", "paraglider"]
)
def test_more_bundled_aircraft(aircraft: str) -> None:
    vehicle = load_vehicle(aircraft, use_bundled=False)
    result = compare_with_jsbsim(vehicle, aircraft, n=40, seed=5, representations=("table",))
    assert result["table"]["max_rel_error"] < 1e-6, result
