"""Guidance and control around JSBSim: phases, alpha and bank loops, actuators.

The flight dynamics are JSBSim's; the guidance (which angle of attack and bank to fly,
phase by phase) and the control (surface deflections) are ours. The truth aircraft is
flown without its JSBSim ``<flight_control>`` and ``<autopilot>``: the loops below
compute three commands (pitch ``de``, roll ``da``, yaw ``dr``, rad) and write them to
the aircraft's own surfaces (:class:`Surface`: for the X15 ``fcs/elevator-pos-rad``,
``fcs/left-aileron-pos-rad``, ``fcs/rudder-pos-rad``; for another aircraft whatever
its aerodynamics read, found and signed by :mod:`vairdata.simulation.jsbsim_flight`)
through a first-order, rate-limited actuator. Each surface takes
``pitch * de + roll * da + yaw * dr`` with per-surface mixing factors (+-1 or 0), so
that an elevon or a differential tail serves two axes.

Sign convention of the commands (the X15's own, kept for every aircraft by the signs of
the mixing factors): positive ``de`` pitches nose down, positive ``da`` rolls right,
positive ``dr`` yaws nose left.

Control laws (all angles in rad):

- pitch: ``de = k_ff alpha_c + K_a (alpha - alpha_c) + K_i int(alpha - alpha_c) + K_q q``,
  with ``k_ff = Cm_alpha / -Cm_de`` (X15: -1.2 / 1.6) the trim slope; the integrator
  runs only above a dynamic pressure and while the pitch command is not saturated;
- roll: ``da = K_phi (phi_c - phi) - K_p p`` (the bank term faded out in a near-vertical
  dive, where the Euler roll angle is degenerate);
- yaw: ``dr = K_r r - K_beta beta`` (yaw damper, optional sideslip feedback).

A phase's alpha command is its ``alpha_deg`` (a constant or a schedule in the phase's
time) or, if the phase gives ``alpha_vs_mach``, a schedule in the flown Mach (the
Orbiter's entry: alpha against relative velocity); bank reversals are phases that end at
a Mach (``until_mach_below``) and bank the other way.

Commands are rate-limited (``alpha_rate_limit_deg_s``, ``bank_rate_limit_deg_s``); the
alpha command is cut to keep the normal load factor below ``max_load_factor``; the
proportional gains are multiplied by ``clip(schedule_qbar_pa / qbar, f, 5)`` (``f`` =
``schedule_min_factor``, 1 by default) because the
surfaces' effectiveness grows with the dynamic pressure (the vehicle is released at
almost zero airspeed).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Surface:
    """One control surface of the truth aircraft and how the three commands drive it.

    Attributes
    ----------
    key
        The surface's base name (``elevator``, ``left-aileron``, ``dht-left`` ...).
    prop
        Its JSBSim position property in rad (``fcs/elevator-pos-rad``).
    lo, hi
        Position limits, rad.
    pitch, roll, yaw
        Mixing factors: position command ``pitch * de + roll * da + yaw * dr``.
    forms
        Other properties of the same position the aerodynamics read, each written
        with it: ``("norm", "fcs/elevator-pos-norm")``, ``("mag", ...)``, ``("deg", ...)``.
    """

    key: str
    prop: str
    lo: float
    hi: float
    pitch: float = 0.0
    roll: float = 0.0
    yaw: float = 0.0
    forms: tuple[tuple[str, str], ...] = ()

    def command(self, de: float, da: float, dr: float) -> float:
        """The position command (rad, not yet limited) for the three axis commands."""
        total = 0.0
        terms = [(c, u) for c, u in ((self.pitch, de), (self.roll, da), (self.yaw, dr)) if c != 0.0]
        if len(terms) == 1 and terms[0][0] == 1.0:
            return terms[0][1]  # the common case, exactly (X15: today's numbers)
        for c, u in terms:
            total += c * u
        return total

    def form_value(self, kind: str, pos: float) -> float:
        """Value of another form of this position: ``norm`` (zero-centred, +-1 at the limits),
        ``mag`` (absolute value, rad) or ``deg``."""
        if kind == "mag":
            return abs(pos)
        if kind == "deg":
            return math.degrees(pos)
        if kind == "norm":
            return pos / self.hi if pos >= 0.0 else pos / -self.lo
        raise ValueError(f"unknown form {kind!r}")


#: X15 control surfaces (limits from its flight_control clipto; signs verified by
#: probing JSBSim's moments, see tests): the surfaces the guidance flew before it knew
#: other aircraft, kept as the default of :class:`Guidance`.
X15_SURFACES: tuple[Surface, ...] = (
    Surface("elevator", "fcs/elevator-pos-rad", -0.26, 0.61, pitch=1.0),
    Surface("aileron", "fcs/left-aileron-pos-rad", -0.35, 0.35, roll=1.0),
    Surface("rudder", "fcs/rudder-pos-rad", -0.52, 0.52, yaw=1.0),
)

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


def mach_schedule_value(table: list[list[float]], mach: float) -> float:
    """Evaluate a ``[[Mach, value], ...]`` schedule at ``mach`` (linear; end values hold)."""
    return float(np.interp(mach, [p[0] for p in table], [p[1] for p in table]))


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
    controls
        The aircraft's surfaces (default: the X15's).
    elevator_per_alpha
        Trim slope ``k_ff`` (rad of ``de`` per rad of alpha); ``None`` takes the
        config's ``elevator_per_alpha`` (``"auto"``: the X15's, with the X15's surfaces).
    """

    config: dict[str, Any]
    dt: float
    controls: tuple[Surface, ...] = X15_SURFACES
    elevator_per_alpha: float | None = None
    phase_index: int = 0
    phase_start: float = 0.0
    integrator: float = 0.0
    alpha_cmd: float | None = None
    bank_cmd: float = 0.0
    surfaces: dict[str, float] = field(default_factory=dict)
    phase_log: list[tuple[float, str]] = field(default_factory=list)
    pitch_range: tuple[float, float] = field(default=(-math.inf, math.inf), init=False)

    def __post_init__(self) -> None:
        if not self.surfaces:
            self.surfaces = {s.key: 0.0 for s in self.controls}
        if self.elevator_per_alpha is None:
            slope = self.config["elevator_per_alpha"]
            if isinstance(slope, str):  # "auto": only the X15's is known without a probe
                if self.controls != X15_SURFACES:
                    raise ValueError("elevator_per_alpha 'auto' needs the probed slope for this aircraft")
                slope = X15_ELEVATOR_PER_ALPHA
            self.elevator_per_alpha = float(slope)
        # Range of the pitch command that no pitch surface clips (X15: the elevator's).
        lo, hi = -math.inf, math.inf
        for s in self.controls:
            if s.pitch > 0.0:
                lo, hi = max(lo, s.lo / s.pitch), min(hi, s.hi / s.pitch)
            elif s.pitch < 0.0:
                lo, hi = max(lo, s.hi / s.pitch), min(hi, s.lo / s.pitch)
        self.pitch_range = (lo, hi)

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

        by_mach = ph.get("alpha_vs_mach")
        if by_mach:  # the Orbiter's way: alpha scheduled against the flown Mach
            target_alpha = math.radians(mach_schedule_value(by_mach, s.mach))
        else:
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
        floor = cfg["schedule_min_factor"]  # 1 unless a reentry lowers it
        boost = min(max(cfg["schedule_qbar_pa"] / max(s.qbar, 1.0), floor), MAX_GAIN_BOOST)

        error = s.alpha - alpha_cmd
        lo, hi = self.pitch_range
        k_ff = self.elevator_per_alpha
        assert k_ff is not None
        de = (
            k_ff * alpha_cmd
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
        return self._actuate(de, da, dr)

    def _actuate(self, de: float, da: float, dr: float) -> dict[str, float]:
        cfg = self.config
        tau = cfg["actuator_time_constant_s"]
        rate = math.radians(cfg["actuator_rate_limit_deg_s"]) * self.dt
        gain = 1.0 if tau <= 0.0 else -math.expm1(-self.dt / tau)
        for s in self.controls:
            lo, hi = s.lo, s.hi
            cmd = min(max(s.command(de, da, dr), lo), hi)
            pos = self.surfaces[s.key]
            move = min(max(gain * (cmd - pos), -rate), rate)
            self.surfaces[s.key] = min(max(pos + move, lo), hi)
        return dict(self.surfaces)
