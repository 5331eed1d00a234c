"""Compare an imported ADB with JSBSim's own aerodynamic forces.

JSBSim is put at random states (initial conditions and control commands), run
through ``run_ic`` twice (JSBSim computes ``aero/cl-squared`` from the previous
frame's lift, so the second pass makes it consistent), and the property values its
aerodynamics actually read are fed to the imported model. The body forces
``forces/fb{x,y,z}-aero-lbs`` are compared with ``qbar S c_body``.
"""

from __future__ import annotations

import contextlib
import io
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from vairdata.aero.vehicle import AeroState, Vehicle
from vairdata.constants import FT_TO_M, LBF_TO_N, PSF_TO_PA

_CMD_PROPS = ("fcs/elevator-cmd-norm", "fcs/aileron-cmd-norm", "fcs/rudder-cmd-norm")


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    """Silence JSBSim's console output (it writes to the C-level stdout)."""
    try:
        fd = os.dup(1)
    except OSError:  # pragma: no cover
        yield
        return
    with open(os.devnull, "w") as null:
        os.dup2(null.fileno(), 1)
        try:
            with contextlib.redirect_stdout(io.StringIO()):
                yield
        finally:
            os.dup2(fd, 1)
            os.close(fd)


def default_envelope(vehicle: Vehicle) -> dict[str, tuple[float, float]]:
    """Random-state ranges: inside the Mach tables for fast vehicles, low speed otherwise."""
    mach_hi = 0.0
    for e in vehicle.tables.values():
        for name, bp in zip(e.input_names, e.grid.breakpoints, strict=True):
            if name == "mach":
                mach_hi = max(mach_hi, float(bp[-1]))
    if mach_hi > 0:
        mach = (0.2, min(mach_hi, 4.0))
        alt = (5000.0, 60000.0)
    else:
        mach = (0.08, 0.2)
        alt = (1000.0, 8000.0)
    return {
        "mach": mach,
        "h_ft": alt,
        "alpha_deg": (-4.0, 14.0),
        "beta_deg": (-5.0, 5.0),
        "rate": (-0.3, 0.3),
        "cmd": (-1.0, 1.0),
    }


def append_state(
    fdm: Any,
    vehicle: Vehicle,
    cols: dict[str, list[float]],
    ctrl: dict[str, list[float]],
    p_rate: str = "velocities/p-aero-rad_sec",
) -> None:
    """Append JSBSim's current air data (SI) and the vehicle's control positions to the columns.

    ``cols`` has the ``AeroState`` keys ``alpha beta mach tas altitude p q r``; ``ctrl`` the
    vehicle's control names. ``p_rate`` is the roll-rate property the aerodynamics read
    (``velocities/p-rad_sec`` or ``velocities/p-aero-rad_sec``); q and r follow it.
    """
    cols["alpha"].append(fdm["aero/alpha-rad"])
    cols["beta"].append(fdm["aero/beta-rad"])
    cols["mach"].append(fdm["velocities/mach"])
    cols["tas"].append(fdm["velocities/vt-fps"] * FT_TO_M)
    cols["altitude"].append(fdm["position/h-sl-ft"] * FT_TO_M)
    for k in ("p", "q", "r"):
        cols[k].append(fdm[p_rate.replace("p-", f"{k}-")])
    for name, prop in vehicle.control_properties.items():
        ctrl[name].append(fdm[prop])


def jsbsim_samples(
    vehicle: Vehicle,
    aircraft: str,
    n: int,
    rng: np.random.Generator,
    root_dir: str | None = None,
    random_controls: bool = True,
    passes: int = 2,
) -> tuple[AeroState, np.ndarray, np.ndarray]:
    """States read back from JSBSim, its qbar (Pa) and its body aero forces (N), at ``n`` random points.

    ``passes`` is the number of ``run_ic`` calls per state; without ``random_controls``
    the control commands stay at 0.
    """
    with tempfile.TemporaryDirectory(prefix="vairdata-jsbsim-out-") as sink:
        return _jsbsim_samples(vehicle, aircraft, n, rng, root_dir, random_controls, passes, sink)


def _jsbsim_samples(
    vehicle: Vehicle,
    aircraft: str,
    n: int,
    rng: np.random.Generator,
    root_dir: str | None,
    random_controls: bool,
    passes: int,
    output_dir: str,
) -> tuple[AeroState, np.ndarray, np.ndarray]:
    import jsbsim

    env = default_envelope(vehicle)
    with _quiet():
        fdm = jsbsim.FGFDMExec(root_dir)
        fdm.set_debug_level(0)
        # An aircraft's own <output> directives (global5000: a CSV file) write into
        # output_dir, a temporary folder, not into the user's working directory.
        fdm.set_output_path(output_dir)
        if not fdm.load_model(aircraft):
            raise RuntimeError(f"JSBSim cannot load {aircraft!r}")
    cols: dict[str, list[float]] = {
        k: [] for k in ("alpha", "beta", "mach", "tas", "altitude", "p", "q", "r")
    }
    ctrl: dict[str, list[float]] = {k: [] for k in vehicle.control_names}
    oth: dict[str, list[float]] = {k: [] for k in vehicle.other_inputs}
    if vehicle.uses_cl_squared:
        oth["aero/cl-squared"] = []  # JSBSim lags it by a frame: feed its own value
    qbar, forces = [], []
    uses = {n for e in vehicle.functions.values() for n in _leaf_names(e)}
    prate = "velocities/p-rad_sec" if "p" in uses else "velocities/p-aero-rad_sec"
    for _ in range(n):
        fdm["ic/h-sl-ft"] = rng.uniform(*env["h_ft"])
        fdm["ic/mach"] = rng.uniform(*env["mach"])
        fdm["ic/alpha-deg"] = rng.uniform(*env["alpha_deg"])
        fdm["ic/beta-deg"] = rng.uniform(*env["beta_deg"])
        for k in ("p", "q", "r"):
            fdm[f"ic/{k}-rad_sec"] = rng.uniform(*env["rate"])
        for prop in _CMD_PROPS:
            fdm[prop] = rng.uniform(*env["cmd"]) if random_controls else 0.0
        with _quiet():
            for _ in range(passes):
                fdm.run_ic()
        append_state(fdm, vehicle, cols, ctrl, prate)
        for prop in oth:
            oth[prop].append(fdm[prop])
        qbar.append(fdm["aero/qbar-psf"] * PSF_TO_PA)
        forces.append([fdm[f"forces/fb{a}-aero-lbs"] * LBF_TO_N for a in "xyz"])
    arr = {k: np.array(v) for k, v in cols.items()}
    state = AeroState(
        **arr,
        controls={k: np.array(v) for k, v in ctrl.items()},
        others={k: np.array(v) for k, v in oth.items()},
    )
    return state, np.array(qbar), np.array(forces)


def _leaf_names(node: Any) -> set[str]:
    from vairdata.aero.expr import Leaf, walk

    return {n.name for n in walk(node) if isinstance(n, Leaf)}


def compare_with_jsbsim(
    vehicle: Vehicle,
    aircraft: str,
    n: int = 200,
    seed: int = 1,
    representations: tuple[str, ...] = ("table",),
    root_dir: str | None = None,
) -> dict[str, Any]:
    """Relative force error ``|F - F_jsbsim| / |F_jsbsim|`` at ``n`` random states per representation."""
    rng = np.random.default_rng(seed)
    state, qbar, f_ref = jsbsim_samples(vehicle, aircraft, n, rng, root_dir=root_dir)
    norm = np.linalg.norm(f_ref, axis=1)
    out: dict[str, Any] = {"aircraft": aircraft, "states": n, "mach_range": default_envelope(vehicle)["mach"]}
    for rep in representations:
        f = vehicle.force_body_newton(state, qbar, representation=rep)
        err = np.linalg.norm(f - f_ref, axis=1)
        rel = err / np.where(norm > 0, norm, 1.0)
        dc = err / (qbar * vehicle.reference_area_m2)  # |delta c_body|, coefficient units
        out[rep] = {
            "max_rel_error": float(np.max(rel)),
            "rms_rel_error": float(np.sqrt(np.mean(rel**2))),
            "max_coefficient_error": float(np.max(dc)),
            "rms_coefficient_error": float(np.sqrt(np.mean(dc**2))),
        }
    # The largest deflection seen per control: the random states really moved them.
    out["controls_moved"] = {k: float(np.max(np.abs(v))) for k, v in state.controls.items()}
    return out


def jsbsim_source(vehicle: Vehicle) -> tuple[str | None, str] | None:
    """(root_dir or None for JSBSim's own, aircraft name) if the vehicle came from JSBSim XML."""
    src = vehicle.source
    if src.startswith("jsbsim:"):
        return None, src[len("jsbsim:") :]
    p = Path(src) if src else None
    if p is None or p.suffix.lower() != ".xml" or not p.is_file():
        return None
    if p.parent.name == p.stem and p.parent.parent.name == "aircraft":
        return str(p.parents[2]), p.stem
    return None
