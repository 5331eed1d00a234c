"""A surface's ``-pos-norm`` form read by the force terms is a function of its control.

The global5000's ``Drag_elevator`` reads ``|fcs/elevator-pos-norm|``. The importer writes
that form as ``max(d, 0) / max + min(d, 0) / -min`` of ``delta_elevator`` with the limits
the simulator flies the surface with (:func:`vairdata.aero.jsbsim_surfaces.position_limits`).
Independent references:

* JSBSim with the aircraft's own flight control, which computes the norm form itself
  (global5000: an ``aerosurface_scale`` from the rad position, domain +-0.35 rad);
* the simulator's truth aircraft (flight control removed), whose surface forms are written
  by :func:`vairdata.simulation.jsbsim_flight._set_surface`: the truth and the estimator's
  ADB must give the same forces at deflected surfaces (T38: its flight control writes only
  the norm form, so only the truth aircraft defines the rad position).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vairdata.aero import AeroState, Vehicle, load_vehicle
from vairdata.aero.expr import Leaf, walk
from vairdata.aero.jsbsim_check import append_state, compare_with_jsbsim
from vairdata.constants import LBF_TO_N, PSF_TO_PA


def _reads(vehicle: Vehicle, leaf: str) -> bool:
    return any(isinstance(n, Leaf) and n.name == leaf for e in vehicle.functions.values() for n in walk(e))


def test_global5000_norm_form_is_the_elevator_control() -> None:
    vehicle = load_vehicle("global5000", use_bundled=False)
    assert "delta_elevator" in vehicle.control_names
    assert vehicle.control_properties["delta_elevator"] == "fcs/elevator-pos-rad"
    assert "fcs/elevator-pos-norm" not in vehicle.other_inputs
    assert not _reads(vehicle, "other:fcs/elevator-pos-norm")


def test_global5000_matches_jsbsim_with_its_own_flight_control(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    vehicle = load_vehicle("global5000", use_bundled=False)
    monkeypatch.chdir(tmp_path)
    result = compare_with_jsbsim(vehicle, "global5000", n=40, seed=11, representations=("table",))
    # The aircraft's own <output> directive (a global5000.csv) is not written into the
    # user's working directory (it was, into the repository root, by this test).
    assert list(tmp_path.iterdir()) == []
    # the elevator really moved (norm up to ~1): the held-at-0 norm form was off by 1e-3..1e-2
    assert result["controls_moved"]["delta_elevator"] > 0.2
    assert result["table"]["max_rel_error"] < 1e-6, result


def _truth_samples(name: str, n: int, seed: int) -> tuple[Vehicle, AeroState, np.ndarray, np.ndarray, float]:
    """States of the simulator's truth aircraft with its pitch, roll and yaw surfaces at random
    positions within their limits (written as the simulator does), its JSBSim forces."""
    from vairdata.simulation import jsbsim_flight as jf
    from vairdata.simulation.scenario import load_scenario

    scenario = load_scenario("f16-glide").with_overrides({"vehicle.name": name})
    model = jf.aircraft_model(name)
    fdm = jf._make_fdm(scenario, 100.0, model)
    vehicle = load_vehicle(name, use_bundled=False)
    rng = np.random.default_rng(seed)
    cols: dict[str, list[float]] = {
        k: [] for k in ("alpha", "beta", "mach", "tas", "altitude", "p", "q", "r")
    }
    ctrl: dict[str, list[float]] = {k: [] for k in vehicle.control_names}
    qbar: list[float] = []
    forces: list[list[float]] = []
    max_norm = 0.0
    for _ in range(n):
        jf._hold_inputs(fdm, model)
        fdm["ic/h-sl-ft"] = rng.uniform(20000.0, 40000.0)
        fdm["ic/mach"] = rng.uniform(0.5, 0.85)
        fdm["ic/alpha-deg"] = rng.uniform(-2.0, 10.0)
        fdm["ic/beta-deg"] = rng.uniform(-3.0, 3.0)
        for surface in model.surfaces:  # flight-control surfaces; flaps, speedbrake ... stay held
            if surface.pitch or surface.roll or surface.yaw:
                jf._set_surface(fdm, surface, rng.uniform(surface.lo, surface.hi))
        assert fdm.run_ic()
        for surface in model.surfaces:
            for kind, prop in surface.forms:
                if kind == "norm":
                    max_norm = max(max_norm, abs(fdm[prop]))
        append_state(fdm, vehicle, cols, ctrl)
        qbar.append(fdm["aero/qbar-psf"] * PSF_TO_PA)
        forces.append([fdm[f"forces/fb{a}-aero-lbs"] * LBF_TO_N for a in "xyz"])
    arr = {k: np.array(v) for k, v in cols.items()}
    state = AeroState(
        arr["alpha"],
        arr["beta"],
        arr["mach"],
        arr["tas"],
        arr["altitude"],
        arr["p"],
        arr["q"],
        arr["r"],
        controls={k: np.array(v) for k, v in ctrl.items()},
    )
    return vehicle, state, np.array(qbar), np.array(forces), max_norm


@pytest.mark.parametrize("name", ["global5000", "T38"])
def test_truth_aircraft_forces_equal_the_adb_at_deflected_surfaces(name: str) -> None:
    vehicle, state, qbar, f_ref, max_norm = _truth_samples(name, 25, seed=3)
    assert max_norm > 0.5  # the norm form the force terms read was far from 0
    f = vehicle.force_body_newton(state, qbar, representation="table")
    rel = np.linalg.norm(f - f_ref, axis=1) / np.linalg.norm(f_ref, axis=1)
    assert np.max(rel) < 1e-6
