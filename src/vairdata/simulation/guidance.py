"""Guidance and control around JSBSim: phases, alpha and bank loops, actuators.

The flight dynamics are JSBSim's; the guidance (which angle of attack and bank to fly,
phase by phase) and the control (surface deflections) are ours. The truth aircraft is
flown without its JSBSim ``<flight_control>`` and ``<autopilot>``: the loops below
write the surface positions the aerodynamics read (``fcs/elevator-pos-rad``,
``fcs/left-aileron-pos-rad``, ``fcs/rudder-pos-rad`` for the X15) through a
first-order, rate-limited actuator.

Control laws (all angles in rad):

- pitch: ``de = k_ff alpha_c + K_a (alpha - alpha_c) + K_i int(alpha - alpha_c) + K_q q``,
  with ``k_ff = Cm_alpha / -Cm_de`` (X15: -1.2 / 1.6) the trim slope; the integrator
  runs only above a dynamic pressure and while the elevator is not saturated;
- roll: ``da = K_phi (phi_c - phi) - K_p p`` (the bank term faded out in a near-vertical
  dive, where the Euler roll angle is degenerate);
- yaw: ``dr = K_r r - K_beta beta`` (yaw damper, optional sideslip feedback).

Commands are rate-limited (``alpha_rate_limit_deg_s``, ``bank_rate_limit_deg_s``); the
alpha command is cut to keep the normal load factor below ``max_load_factor``; the
proportional gains are multiplied by ``clip(schedule_qbar_pa / qbar, 1, 5)`` because the
surfaces' effectiveness grows with the dynamic pressure (the vehicle is released at
almost zero airspeed).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: X15 control surfaces: (property the aerodynamics read, min, max) in rad.
X15_SURFACES: dict[str, tuple[str, float, float]] = {
    "elevator": ("fcs/elevator-pos-rad", -0.26, 0.61),
    "aileron": ("fcs/left-aileron-pos-rad", -0.35, 0.35),
    "rudder": ("fcs/rudder-pos-rad", -0.52, 0.52),
}

COS_60 = math.cos(math.radians(60.0))
COS_75 = math.cos(math.radians(75.0))
#: Largest low-dynamic-pressure gain multiplier.
MAX_GAIN_BOOST = 5.0

#: Trim slope of the X15 (elevator per angle of attack): Cm_alpha / -Cm_de = -1.2 / 1.6.
X15_ELEVATOR_PER_ALPHA = -0.75


def schedule_value(value: float | list[list[float]], t_phase: float) -> float:
    """Evaluate a phase schedule: a constant or ``[t, value]`` breakpoints (linear)."""
    if isinstance(value, int | float):
        return float(value)
    ts = [p[0] for p in value]
    vs = [p[1] for p in value]
    return float(np.interp(t_phase, ts, vs))


@dataclass
class FlightState:
    """What the controller sees at one step (true values; SI, rad)."""

    t: float
    alt: float
    mach: float
    qbar: float
    alpha: float
    beta: float
    roll: float
    pitch: float
    p: float
    q: float
    r: float
    gamma: float = 0.0
    """Flight-path angle (climb positive), rad."""
    load_factor: float = 1.0
    """Normal load factor ``-f_z / g0``."""


@dataclass
class Guidance:
    """Phase sequencer and control loops of one flight.

    Parameters
    ----------
    config
        The scenario's ``[guidance]`` table (gains and ``phases``).
    dt
        Step, s.
    """

    config: dict[str, Any]
    dt: float
    phase_index: int = 0
    phase_start: float = 0.0
    integrator: float = 0.0
    alpha_cmd: float | None = None
    bank_cmd: float = 0.0
    surfaces: dict[str, float] = field(default_factory=lambda: {k: 0.0 for k in X15_SURFACES})
    phase_log: list[tuple[float, str]] = field(default_factory=list)

    @property
    def phases(self) -> list[dict[str, Any]]:
        return list(self.config["phases"])

    @property
    def in_last_phase(self) -> bool:
        return self.phase_index == len(self.config["phases"]) - 1

    @property
    def phase_name(self) -> str:
        return str(self.phases[self.phase_index]["name"])

    def _phase_done(self, s: FlightState) -> bool:
        ph = self.phases[self.phase_index]
        return (
            s.t - self.phase_start >= ph["duration_s"]
            or s.mach >= ph["until_mach_above"]
            or s.mach <= ph["until_mach_below"]
            or s.alt <= ph["until_alt_below_m"]
            or math.degrees(s.gamma) >= ph["until_flight_path_above_deg"]
        )

    def step(self, s: FlightState) -> dict[str, float]:
        """Surface positions (rad) to apply for the next step."""
        if not self.phase_log:
            self.phase_log.append((s.t, self.phase_name))
        while self.phase_index < len(self.phases) - 1 and self._phase_done(s):
            self.phase_index += 1
            self.phase_start = s.t
            self.phase_log.append((s.t, self.phase_name))
        ph = self.phases[self.phase_index]
        t_phase = s.t - self.phase_start
        cfg = self.config

        target_alpha = math.radians(schedule_value(ph["alpha_deg"], t_phase))
        target_bank = math.radians(schedule_value(ph["bank_deg"], t_phase))
        if self.alpha_cmd is None:
            self.alpha_cmd = target_alpha
        a_lim = math.radians(cfg["alpha_rate_limit_deg_s"]) * self.dt
        b_lim = math.radians(cfg["bank_rate_limit_deg_s"]) * self.dt
        self.alpha_cmd += min(max(target_alpha - self.alpha_cmd, -a_lim), a_lim)
        self.bank_cmd += min(max(target_bank - self.bank_cmd, -b_lim), b_lim)
        alpha_cmd = self.alpha_cmd
        n_max = cfg["max_load_factor"]
        if s.load_factor > n_max and s.alpha > 0.0:
            # Load-factor limiter: the alpha that would give n_max at this dynamic pressure.
            alpha_cmd = min(alpha_cmd, s.alpha * n_max / s.load_factor)
            self.alpha_cmd = min(self.alpha_cmd, max(alpha_cmd, target_alpha if target_alpha < 0 else 0.0))
        # Gain scheduling: surface effectiveness grows with qbar; up to x5 at low qbar.
        boost = min(max(cfg["schedule_qbar_pa"] / max(s.qbar, 1.0), 1.0), MAX_GAIN_BOOST)

        error = s.alpha - alpha_cmd
        _name, lo, hi = X15_SURFACES["elevator"]
        de = (
            cfg["elevator_per_alpha"] * alpha_cmd
            + boost * (cfg["alpha_gain"] * error + cfg["pitch_rate_gain"] * s.q)
            + cfg["alpha_integral_gain"] * self.integrator
        )
        if s.qbar >= cfg["integrator_min_qbar_pa"] and lo < de < hi:
            self.integrator += error * self.dt
        de = min(max(de, lo), hi)
        bank_error = self.bank_cmd - s.roll
        bank_error = (bank_error + math.pi) % (2.0 * math.pi) - math.pi
        # Near a vertical dive the Euler roll angle is degenerate (it trades with yaw):
        # fade the bank feedback out between |pitch| 60 and 75 deg, keep the rate damping.
        fade = min(max((math.cos(s.pitch) - COS_75) / (COS_60 - COS_75), 0.0), 1.0)
        da = boost * (fade * cfg["bank_gain"] * bank_error - cfg["roll_rate_gain"] * s.p)
        dr = boost * (cfg["yaw_rate_gain"] * s.r - cfg["sideslip_gain"] * s.beta)
        commands = {"elevator": de, "aileron": da, "rudder": dr}
        return self._actuate(commands)

    def _actuate(self, commands: dict[str, float]) -> dict[str, float]:
        cfg = self.config
        tau = cfg["actuator_time_constant_s"]
        rate = math.radians(cfg["actuator_rate_limit_deg_s"]) * self.dt
        gain = 1.0 if tau <= 0.0 else -math.expm1(-self.dt / tau)
        for key, (_prop, lo, hi) in X15_SURFACES.items():
            cmd = min(max(commands[key], lo), hi)
            pos = self.surfaces[key]
            move = min(max(gain * (cmd - pos), -rate), rate)
            self.surfaces[key] = min(max(pos + move, lo), hi)
        return dict(self.surfaces)
