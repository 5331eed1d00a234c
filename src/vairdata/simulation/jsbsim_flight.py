"""The JSBSim side of a simulated mission: truth aircraft, initial conditions, the loop.

The truth aircraft is a copy of the bundled JSBSim model written to a temporary
directory, with

- its ``<flight_control>`` and ``<autopilot>`` removed (our guidance writes the
  surface positions, :mod:`vairdata.simulation.guidance`);
- every aerodynamic function of an axis multiplied by the scenario's scale factor for
  that axis (``vehicle.aero_scale``: lift, drag, side, roll, pitch, yaw), so that the
  estimator's aerodynamic model (the unmodified X15) is wrong the way real ones are;
- its empty weight multiplied by ``vehicle.mass_scale``.

Each step: the wind for the next step is evaluated at the position predicted one
step ahead and written to ``atmosphere/wind-{north,east,down}-fps``; JSBSim
integrates; the state after the step is recorded with the wind it was computed with,
so that ``TAS_body = C_body_from_ned (V_NED - W)`` reproduces JSBSim's
``aero/alpha-rad``, ``aero/beta-rad``, ``velocities/vtrue-fps`` to rounding.

Specific force is ``forces/fb{x,y,z}-total-lbs / inertia/mass-slugs`` (the total
non-gravitational force: JSBSim's ``accelerations/N*`` lag one step).
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vairdata.atmosphere.standard import standard_atmosphere
from vairdata.constants import FT_TO_M, G0, GAMMA_AIR, LBF_TO_N, PSF_TO_PA, R_AIR, RANKINE_TO_K, SLUG_TO_KG
from vairdata.errors import VairdataError
from vairdata.frames import C_body_from_ned, tas_body_from_air_data
from vairdata.simulation.guidance import X15_SURFACES, FlightState, Guidance
from vairdata.simulation.weather import TrueWeather

FloatArray = NDArray[np.float64]

#: Scenario ``aero_scale`` keys and the JSBSim axis names they scale.
AXIS_NAMES: dict[str, tuple[str, ...]] = {
    "lift": ("LIFT",),
    "drag": ("DRAG",),
    "side": ("SIDE",),
    "roll": ("ROLL",),
    "pitch": ("PITCH",),
    "yaw": ("YAW",),
}

#: Gas constant JSBSim uses for dry air (``Rstar / Mair`` in its FGAtmosphere), J/kg/K:
#: 287.052 against the contract's 287.05. The truth temperature is therefore taken as
#: ``a^2 / (gamma R_AIR)`` from JSBSim's speed of sound ``atmosphere/a-fps``, so that
#: Eq. 17 with the contract's constants gives JSBSim's Mach exactly; it differs from
#: JSBSim's ``atmosphere/T-R`` by 7e-6 relative (0.002 K).
JSBSIM_R_AIR = 1716.557 * FT_TO_M**2 / RANKINE_TO_K

#: Properties recorded every step: (name in the raw truth, JSBSim property, scale to SI).
RECORD: tuple[tuple[str, str, float], ...] = (
    ("t", "simulation/sim-time-sec", 1.0),
    ("lat", "position/lat-geod-deg", 1.0),
    ("lon", "position/long-gc-deg", 1.0),
    ("alt", "position/h-sl-ft", FT_TO_M),
    ("v_n", "velocities/v-north-fps", FT_TO_M),
    ("v_e", "velocities/v-east-fps", FT_TO_M),
    ("v_d", "velocities/v-down-fps", FT_TO_M),
    ("roll", "attitude/phi-rad", 1.0),
    ("pitch", "attitude/theta-rad", 1.0),
    ("yaw", "attitude/psi-rad", 1.0),
    ("p", "velocities/p-rad_sec", 1.0),
    ("q", "velocities/q-rad_sec", 1.0),
    ("r", "velocities/r-rad_sec", 1.0),
    ("fx_lbs", "forces/fbx-total-lbs", LBF_TO_N),
    ("fy_lbs", "forces/fby-total-lbs", LBF_TO_N),
    ("fz_lbs", "forces/fbz-total-lbs", LBF_TO_N),
    ("mass", "inertia/mass-slugs", SLUG_TO_KG),
    ("alpha_jsbsim", "aero/alpha-rad", 1.0),
    ("beta_jsbsim", "aero/beta-rad", 1.0),
    ("mach_jsbsim", "velocities/mach", 1.0),
    ("tas_jsbsim", "velocities/vtrue-fps", FT_TO_M),
    ("temperature_jsbsim", "atmosphere/T-R", RANKINE_TO_K),
    ("speed_of_sound", "atmosphere/a-fps", FT_TO_M),
    ("pressure", "atmosphere/P-psf", PSF_TO_PA),
    ("qbar", "aero/qbar-psf", PSF_TO_PA),
    ("u_body", "velocities/u-fps", FT_TO_M),
    ("v_body", "velocities/v-fps", FT_TO_M),
    ("w_body", "velocities/w-fps", FT_TO_M),
    ("delta_elevator", "fcs/elevator-pos-rad", 1.0),
    ("delta_left_aileron", "fcs/left-aileron-pos-rad", 1.0),
    ("delta_rudder", "fcs/rudder-pos-rad", 1.0),
)


@dataclass
class RawFlight:
    """Time histories of one JSBSim flight (SI, rad; lat/lon in deg)."""

    data: dict[str, FloatArray]
    phases: list[tuple[float, str]] = field(default_factory=list)
    control_properties: dict[str, str] = field(default_factory=dict)


def truth_aircraft_xml(source_xml: str, aero_scale: dict[str, float], mass_scale: float) -> str:
    """The truth aircraft's XML: FCS removed, aerodynamics and mass scaled."""
    root = ET.fromstring(source_xml)
    for tag in ("flight_control", "autopilot"):
        for element in root.findall(tag):
            root.remove(element)
    aero = root.find("aerodynamics")
    if aero is not None:
        for key, axes in AXIS_NAMES.items():
            scale = float(aero_scale.get(key, 1.0))
            if scale == 1.0:
                continue
            for axis in aero.findall("axis"):
                if axis.get("name", "").upper() not in axes:
                    continue
                for function in axis.findall("function"):
                    children = [c for c in function if c.tag != "description"]
                    product = ET.Element("product")
                    value = ET.SubElement(product, "value")
                    value.text = repr(scale)
                    for child in children:
                        function.remove(child)
                        product.append(child)
                    function.append(product)
    if mass_scale != 1.0:
        empty = root.find("mass_balance/emptywt")
        if empty is not None and empty.text:
            empty.text = repr(float(empty.text) * mass_scale)
    return ET.tostring(root, encoding="unicode")


def _ned_from_body(
    roll: float, pitch: float, yaw: float, x: float, y: float, z: float
) -> tuple[float, float, float]:
    """``C_ned_from_body @ (x, y, z)`` in scalar arithmetic (Eq. 10; per-step use)."""
    cf, sf = math.cos(roll), math.sin(roll)
    ct, st = math.cos(pitch), math.sin(pitch)
    cp, sp = math.cos(yaw), math.sin(yaw)
    return (
        ct * cp * x + (-sp * cf + cp * st * sf) * y + (sp * sf + cp * st * cf) * z,
        sp * ct * x + (cp * cf + sp * st * sf) * y + (-cp * sf + sp * st * cf) * z,
        -st * x + ct * sf * y + ct * cf * z,
    )


def _make_fdm(scenario: Any, rate_hz: float) -> Any:
    import jsbsim

    os.environ.setdefault("JSBSIM_DEBUG", "0")  # the banner is printed in the constructor
    root = Path(jsbsim.get_default_root_dir())
    name = scenario["vehicle.name"]
    source = (root / "aircraft" / name / f"{name}.xml").read_text(encoding="utf-8")
    xml = truth_aircraft_xml(source, scenario["vehicle.aero_scale"], scenario["vehicle.mass_scale"])
    tmp = Path(tempfile.mkdtemp(prefix="vairdata-aircraft-"))
    try:
        (tmp / name).mkdir()
        (tmp / name / f"{name}.xml").write_text(xml, encoding="utf-8")
        fdm = jsbsim.FGFDMExec(None)
        fdm.set_debug_level(0)
        fdm.set_aircraft_path(str(tmp))
        fdm.set_engine_path(str(root / "engine"))
        fdm.set_systems_path(str(root / "systems"))
        if not fdm.load_model(name):
            raise RuntimeError(f"JSBSim could not load the truth aircraft {name}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    fdm.set_dt(1.0 / rate_hz)
    return fdm


def fly(scenario: Any, weather: TrueWeather, launch_time: datetime) -> RawFlight:
    """Fly the scenario in JSBSim through the true weather; return the raw truth."""
    rate = scenario["simulation.rate_hz"]
    dt = 1.0 / rate
    fdm = _make_fdm(scenario, rate)
    pm = fdm.get_property_manager()
    launch = scenario["launch"]

    fdm["atmosphere/delta-T"] = weather.delta_t_k / RANKINE_TO_K
    fdm["atmosphere/P-sl-psf"] = weather.sea_level_pressure_pa / PSF_TO_PA
    fdm["atmosphere/turb-type"] = 0

    lat, lon, alt = launch["lat_deg"], launch["lon_deg"], launch["alt_m"]
    w_e, w_n = weather.sampler.wind(0.0, lat, lon, alt)
    d_e, d_n = weather.wind_error(alt)
    wind = np.array([w_n + d_n, w_e + d_e, 0.0])
    fdm["atmosphere/wind-north-fps"] = wind[0] / FT_TO_M
    fdm["atmosphere/wind-east-fps"] = wind[1] / FT_TO_M
    fdm["atmosphere/wind-down-fps"] = wind[2] / FT_TO_M
    # Initial condition. JSBSim's ic/mach and ic/alpha-deg interact with a non-zero wind
    # in ways that move the attitude; instead the ground-relative body velocity is
    # given (ic/u-fps, v-fps, w-fps, which keep the attitude), and the wind last
    # (run_ic() replaces the atmosphere's wind by the IC's; ic/vw-north-fps and
    # ic/vw-east-fps are read-only: magnitude and the direction it blows towards).
    roll0, pitch0, yaw0 = (math.radians(launch[k]) for k in ("roll_deg", "pitch_deg", "heading_deg"))
    t_std = float(standard_atmosphere(alt).temperature)
    a0 = math.sqrt(GAMMA_AIR * JSBSIM_R_AIR * (t_std + weather.delta_t_k))
    tas_body0 = tas_body_from_air_data(
        launch["mach"] * a0, math.radians(launch["alpha_deg"]), math.radians(launch["beta_deg"])
    )
    v_body0 = tas_body0 + C_body_from_ned(roll0, pitch0, yaw0) @ wind
    fdm["ic/lat-geod-deg"] = lat
    fdm["ic/long-gc-deg"] = lon
    fdm["ic/h-sl-ft"] = alt / FT_TO_M
    fdm["ic/phi-rad"] = roll0
    fdm["ic/theta-rad"] = pitch0
    fdm["ic/psi-true-rad"] = yaw0
    fdm["ic/u-fps"] = v_body0[0] / FT_TO_M
    fdm["ic/v-fps"] = v_body0[1] / FT_TO_M
    fdm["ic/w-fps"] = v_body0[2] / FT_TO_M
    fdm["ic/vw-mag-fps"] = math.hypot(wind[0], wind[1]) / FT_TO_M
    fdm["ic/vw-dir-deg"] = math.degrees(math.atan2(wind[1], wind[0]))
    for prop, _lo, _hi in X15_SURFACES.values():
        fdm[prop] = 0.0
    if not fdm.run_ic():
        raise RuntimeError("JSBSim failed to initialise the flight")
    fdm["propulsion/cutoff_cmd"] = 1
    fdm["propulsion/engine[0]/set-running"] = 0

    nodes = [(key, pm.get_node(prop, False), scale) for key, prop, scale in RECORD]
    surface_nodes = {key: pm.get_node(prop, False) for key, (prop, _lo, _hi) in X15_SURFACES.items()}
    wind_nodes = [pm.get_node(f"atmosphere/wind-{d}-fps", False) for d in ("north", "east", "down")]

    guidance = Guidance(scenario["guidance"], dt)
    max_steps = round(scenario["stop.max_time_s"] * rate)
    min_alt = scenario["stop.min_alt_m"]
    min_mach = scenario["stop.min_mach"]
    out_lists: dict[str, list[float]] = {key: [] for key, _node, _scale in nodes}
    winds = np.empty((max_steps + 1, 3))
    fc_wind = np.empty((max_steps + 1, 2))
    err_wind = np.empty((max_steps + 1, 2))
    turb_ned = np.empty((max_steps + 1, 3))
    distance = np.empty(max_steps + 1)
    air_distance = 0.0

    fc_wind[0] = (w_n, w_e)
    err_wind[0] = (d_n, d_e)
    turb_ned[0] = 0.0
    winds[0] = wind
    n = 0
    deg_per_m_lat = 180.0 / (math.pi * 6371000.0)
    for k in range(max_steps + 1):
        values = {key: node.get_double_value() * scale for key, node, scale in nodes}
        for key, value in values.items():
            out_lists[key].append(value)
        distance[k] = air_distance
        n = k + 1
        if not (math.isfinite(values["alt"]) and math.isfinite(values["tas_jsbsim"])):
            raise VairdataError(
                f"the JSBSim flight diverged at t = {values['t']:.2f} s (check the guidance phases)"
            )
        if (
            k == max_steps
            or values["alt"] <= min_alt
            or (guidance.in_last_phase and values["mach_jsbsim"] <= min_mach)
        ):
            break
        # Guidance and control for the next step.
        state = FlightState(
            t=values["t"],
            alt=values["alt"],
            mach=values["mach_jsbsim"],
            qbar=values["qbar"],
            alpha=values["alpha_jsbsim"],
            beta=values["beta_jsbsim"],
            roll=values["roll"],
            pitch=values["pitch"],
            p=values["p"],
            q=values["q"],
            r=values["r"],
            gamma=math.atan2(-values["v_d"], math.hypot(values["v_n"], values["v_e"])),
            load_factor=-values["fz_lbs"] / values["mass"] / G0,
        )
        surfaces = guidance.step(state)
        for key, node in surface_nodes.items():
            node.set_double_value(surfaces[key])
        # Wind for the next step, at the position predicted one step ahead.
        tas = values["tas_jsbsim"]
        air_distance += tas * dt
        alt_next = values["alt"] - values["v_d"] * dt
        lat_next = values["lat"] + values["v_n"] * dt * deg_per_m_lat
        lon_next = values["lon"] + values["v_e"] * dt * deg_per_m_lat / max(
            math.cos(math.radians(values["lat"])), 1e-6
        )
        hours = (values["t"] + dt) / 3600.0
        w_e, w_n = weather.sampler.wind(hours, lat_next, lon_next, alt_next)
        d_e, d_n = weather.wind_error(alt_next)
        sigma = weather.turbulence_sigma_at(alt_next)
        du, dv, dw = (sigma * x for x in weather.turbulence_at(air_distance))
        # Delta is added to the body TAS (Eq. 16): the air moves by -C_ned_from_body Delta.
        w_turb = _ned_from_body(values["roll"], values["pitch"], values["yaw"], -du, -dv, -dw)
        wind_next = (w_n + d_n + w_turb[0], w_e + d_e + w_turb[1], w_turb[2])
        for node, value in zip(wind_nodes, wind_next, strict=True):
            node.set_double_value(value / FT_TO_M)
        fc_wind[k + 1] = (w_n, w_e)
        err_wind[k + 1] = (d_n, d_e)
        turb_ned[k + 1] = w_turb
        winds[k + 1] = wind_next
        fdm.run()

    data = {key: np.array(values_list) for key, values_list in out_lists.items()}
    data["wind_n"], data["wind_e"], data["wind_d"] = (
        winds[:n, 0].copy(),
        winds[:n, 1].copy(),
        winds[:n, 2].copy(),
    )
    data["wind_forecast_n"], data["wind_forecast_e"] = fc_wind[:n, 0].copy(), fc_wind[:n, 1].copy()
    data["wind_error_n"], data["wind_error_e"] = err_wind[:n, 0].copy(), err_wind[:n, 1].copy()
    data["turbulence_ned"] = turb_ned[:n].copy()
    data["air_distance"] = distance[:n].copy()
    # The temperature whose sqrt(gamma R_AIR T) is JSBSim's speed of sound (see JSBSIM_R_AIR).
    data["temperature"] = data["speed_of_sound"] ** 2 / (GAMMA_AIR * R_AIR)
    data["f_x"] = data.pop("fx_lbs") / data["mass"]
    data["f_y"] = data.pop("fy_lbs") / data["mass"]
    data["f_z"] = data.pop("fz_lbs") / data["mass"]
    controls = {
        "delta_elevator": X15_SURFACES["elevator"][0],
        "delta_left_aileron": X15_SURFACES["aileron"][0],
        "delta_rudder": X15_SURFACES["rudder"][0],
    }
    return RawFlight(data=data, phases=list(guidance.phase_log), control_properties=controls)
