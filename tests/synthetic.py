"""A small, self-contained synthetic drop test for the estimators' tests (test helper).

Independent of JSBSim and of the forecast readers: a point-mass vehicle with a toy
linear aerodynamic model (known analytic derivatives), flown through a known wind
profile plus a Gauss-Markov forecast error (in altitude) and Dryden turbulence, with
noisy INS velocity and accelerometers. Used to test the filter mechanics (Jacobians,
consistency) where the real simulation is not needed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr
from numpy.typing import NDArray

from vairdata.atmosphere.gravity import normal_gravity
from vairdata.atmosphere.turbulence import DrydenTurbulence
from vairdata.constants import GAMMA_AIR, R_AIR
from vairdata.frames import C_body_from_wind, C_ned_from_body, air_data_from_tas_body

FloatArray = NDArray[np.float64]


@dataclass
class ToyAero:
    """Linear lift/drag/side-force model in stability axes with analytic derivatives.

    ``C_L = CL0 + CLa alpha + CLq q c / 2V + CLde delta_elevator``,
    ``C_D = CD0 + CDM (M - 0.8)^2 + k C_L^2``, ``C_Y = CYb beta``;
    ``c_body = C_body_from_stab(alpha) (-C_D s_d, C_Y s_y, -C_L s_l)`` with truth scale
    factors ``scales = (s_d, s_y, s_l)``.
    """

    reference_area_m2: float = 3.6
    mass_kg: float = 1250.0
    chord_m: float = 1.5
    CL0: float = 0.02
    CLa: float = 3.2
    CLq: float = 4.0
    CLde: float = 0.4
    CD0: float = 0.035
    CDM: float = 0.05
    k: float = 0.25
    CYb: float = -0.9
    scales: tuple[float, float, float] = (1.0, 1.0, 1.0)
    name: str = "toy"
    control_names: tuple[str, ...] = ("delta_elevator",)

    def coefficients(
        self,
        alpha: float,
        beta: float,
        mach: float,
        tas: float,
        altitude: float,
        p: float,
        q: float,
        r: float,
        controls: Mapping[str, float],
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        """Body force coefficient and its partial derivatives (shapes (3,))."""
        de = float(controls.get("delta_elevator", 0.0))
        V = max(tas, 1.0)
        qn = q * self.chord_m / (2.0 * V)
        CL = self.CL0 + self.CLa * alpha + self.CLq * qn + self.CLde * de
        CD = self.CD0 + self.CDM * (mach - 0.8) ** 2 + self.k * CL * CL
        CY = self.CYb * beta
        sd, sy, sl = self.scales
        cs = np.array([-CD * sd, CY * sy, -CL * sl])
        ca, sa = math.cos(alpha), math.sin(alpha)
        M = np.array([[ca, 0.0, -sa], [0.0, 1.0, 0.0], [sa, 0.0, ca]])
        dM = np.array([[-sa, 0.0, -ca], [0.0, 0.0, 0.0], [ca, 0.0, -sa]])
        dCL_da = self.CLa
        dCL_dV = -self.CLq * qn / V if tas > 1.0 else 0.0
        d_alpha = dM @ cs + M @ np.array([-2 * self.k * CL * dCL_da * sd, 0.0, -dCL_da * sl])
        d_beta = M @ np.array([0.0, self.CYb * sy, 0.0])
        d_mach = M @ np.array([-2 * self.CDM * (mach - 0.8) * sd, 0.0, 0.0])
        d_tas = M @ np.array([-2 * self.k * CL * dCL_dV * sd, 0.0, -dCL_dV * sl])
        return M @ cs, d_alpha, d_beta, d_mach, d_tas


def isa(alt: float) -> tuple[float, float]:
    """(T, p) of the ISA troposphere/lower stratosphere, up to 32 km."""
    if alt < 11000.0:
        T = 288.15 - 0.0065 * alt
        p = 101325.0 * (T / 288.15) ** 5.255877
    elif alt < 20000.0:
        T = 216.65
        p = 22632.06 * math.exp(-9.80665 * (alt - 11000.0) / (R_AIR * T))
    else:
        T = 216.65 + 0.001 * (alt - 20000.0)
        p = 5474.889 * (T / 216.65) ** (-9.80665 / (R_AIR * 0.001))
    return T, p


def forecast_wind(alt: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Deterministic forecast wind profile (north, east), m/s."""
    a = np.asarray(alt, dtype=float)
    return 6.0 * np.cos(a / 3000.0), 12.0 + 10.0 * np.sin(a / 4000.0)


@dataclass
class ForecastSample:
    """Forecast values along a track."""

    wind_n: FloatArray
    wind_e: FloatArray
    temperature: FloatArray
    pressure: FloatArray


class SyntheticForecast:
    """Forecast field: the profile of :func:`forecast_wind` and the ISA."""

    def __init__(self, sigma: float = 2.5, scale_m: float = 3000.0) -> None:
        from vairdata.atmosphere.forecast_error import GaussMarkovWindError

        self.wind_error_model = GaussMarkovWindError(sigma, sigma, scale_m, scale_m)

    def sample(self, time_utc: Any, lat: FloatArray, lon: FloatArray, alt: FloatArray) -> ForecastSample:
        """Values at the given points."""
        a = np.asarray(alt, dtype=float)
        wn, we = forecast_wind(a)
        tp = np.array([isa(h) for h in a.ravel()]).reshape(*a.shape, 2)
        return ForecastSample(wn, we, tp[..., 0], tp[..., 1])


def simulate_drop(
    aero: ToyAero,
    rng: np.random.Generator,
    duration: float = 40.0,
    dt: float = 0.01,
    alt0: float = 15000.0,
    wind_sigma: float = 2.5,
    wind_scale_m: float = 3000.0,
    turb_sigma: float = 1.0,
    sigma_v: float = 0.05,
    sigma_f: float = 0.03,
    substeps: int = 4,
    attitude_air: str = "true",
) -> tuple[xr.Dataset, xr.Dataset]:
    """Fly a guided drop (alpha and bank commands) and record the log and the truth.

    ``attitude_air``: the air the commanded alpha, beta and bank are flown against, i.e.
    what the attitude responds to. ``"true"`` (the default): the true mean air (forecast
    plus its error), so the attitude weathervanes into the forecast error, as a vehicle
    holding its angle of attack does. ``"forecast"``: the forecast's air only (the attitude
    does not depend on the wind error). ``"gusty"``: the true air with the Dryden gusts,
    so the attitude weathervanes into the gusts too.

    Returns
    -------
    flight, truth
        Contract flight log and truth datasets (time_origin 2007-02-24T10:00:00Z).
    """
    if attitude_air not in ("true", "forecast", "gusty"):
        raise ValueError(f"attitude_air must be true, forecast or gusty, got {attitude_air!r}")
    n = round(duration / dt) + 1
    h = dt / substeps
    lat0, lon0 = 40.0, 9.0
    wn0, we0 = forecast_wind(np.array(alt0))
    V = np.array([float(wn0), float(we0), 40.0])
    pos_h = alt0
    delta = wind_sigma * rng.standard_normal(2)  # (east, north)
    P_turb = DrydenTurbulence(max(turb_sigma, 1e-6)).stationary_covariance() + 1e-12 * np.eye(5)
    turb = np.linalg.cholesky(P_turb) @ rng.standard_normal(5)
    rec: dict[str, list[float]] = {k: [] for k in (
        "v_n", "v_e", "v_d", "roll", "pitch", "yaw", "p", "q", "r", "f_x", "f_y", "f_z", "alt",
        "delta_elevator", "alpha", "beta", "mach", "tas", "wind_n", "wind_e", "temperature", "pressure",
        "qbar")}
    for k in range(n):
        t = k * dt
        for s in range(substeps):
            T, p = isa(pos_h)
            wn, we = forecast_wind(np.array(pos_h))
            W = np.array([float(wn) + delta[1], float(we) + delta[0], 0.0])
            tas_ned = V - W
            alpha_cmd = math.radians(4.0 + 2.0 * math.sin(2 * math.pi * t / 17.0))
            beta_cmd = math.radians(0.5 * math.sin(2 * math.pi * t / 11.0))
            mu = math.radians(25.0 * math.sin(2 * math.pi * t / 23.0))
            ref = V - np.array([float(wn), float(we), 0.0]) if attitude_air == "forecast" else tas_ned
            for _ in range(3 if attitude_air == "gusty" else 1):  # gusty: a fixed point in C_nb
                Vt = float(np.linalg.norm(ref))
                chi = math.atan2(ref[1], ref[0])
                gam = -math.asin(max(-1.0, min(1.0, ref[2] / max(Vt, 1e-6))))
                C_nw = C_ned_from_body(mu, gam, chi)
                C_nb = C_nw @ C_body_from_wind(alpha_cmd, beta_cmd).T
                if attitude_air == "gusty":
                    ref = tas_ned + C_nb @ turb[:3]
            C_bn = C_nb.T
            tas_b = C_bn @ tas_ned + turb[:3]
            Vb, al, be, M = (float(v) for v in air_data_from_tas_body(tas_b, T))
            de = math.radians(-2.0 + 1.0 * math.sin(2 * math.pi * t / 7.0))
            c, *_ = aero.coefficients(al, be, M, Vb, pos_h, 0.0, 0.0, 0.0, {"delta_elevator": de})
            qbar = 0.5 * GAMMA_AIR * p * M * M
            f_b = qbar * aero.reference_area_m2 / aero.mass_kg * c
            if s == 0:
                pitch = -math.asin(C_nb[2, 0])
                roll = math.atan2(C_nb[2, 1], C_nb[2, 2])
                yaw = math.atan2(C_nb[1, 0], C_nb[0, 0])
                for key, val in (
                    ("v_n", V[0]), ("v_e", V[1]), ("v_d", V[2]),
                    ("roll", roll), ("pitch", pitch), ("yaw", yaw),
                    ("p", 0.0), ("q", 0.0), ("r", 0.0), ("f_x", f_b[0]),
                    ("f_y", f_b[1]), ("f_z", f_b[2]), ("alt", pos_h), ("delta_elevator", de), ("alpha", al),
                    ("beta", be), ("mach", M), ("tas", Vb), ("wind_n", W[0]), ("wind_e", W[1]),
                    ("temperature", T), ("pressure", p), ("qbar", qbar),
                ):
                    rec[key].append(float(val))
            g = float(normal_gravity(math.radians(lat0), pos_h))
            acc = C_nb @ f_b + np.array([0.0, 0.0, g])
            dh = -V[2] * h
            V = V + h * acc
            pos_h += dh
            phi = math.exp(-abs(dh) / wind_scale_m)
            delta = phi * delta + wind_sigma * math.sqrt(1 - phi * phi) * rng.standard_normal(2)
            Phi, Qd = DrydenTurbulence(turb_sigma, 533.4).discrete(h, max(Vb, 5.0))
            Lq = np.linalg.cholesky(Qd + 1e-14 * np.eye(5))
            turb = Phi @ turb + Lq @ rng.standard_normal(5)
    time = np.arange(n) * dt
    attrs = {"time_origin": "2007-02-24T10:00:00Z"}
    N = time.size

    def a(key: str) -> FloatArray:
        return np.asarray(rec[key], dtype=float)

    units = {"v_n": "m/s", "v_e": "m/s", "v_d": "m/s", "roll": "rad", "pitch": "rad", "yaw": "rad",
             "p": "rad/s", "q": "rad/s", "r": "rad/s", "f_x": "m/s^2", "f_y": "m/s^2", "f_z": "m/s^2",
             "alt": "m", "delta_elevator": "rad"}
    fv: dict[str, Any] = {k: (("time",), a(k), {"units": u}) for k, u in units.items()}
    for key in ("v_n", "v_e", "v_d"):
        fv[key] = (("time",), a(key) + sigma_v * rng.standard_normal(N), {"units": "m/s"})
    for key in ("f_x", "f_y", "f_z"):
        fv[key] = (("time",), a(key) + sigma_f * rng.standard_normal(N), {"units": "m/s^2"})
    fv["lat"] = (("time",), np.full(N, lat0), {"units": "deg"})
    fv["lon"] = (("time",), np.full(N, lon0), {"units": "deg"})
    flight = xr.Dataset(fv, coords={"time": ("time", time, {"units": "s"})}, attrs=dict(attrs))
    tv: dict[str, Any] = {}
    for key, u in (("alpha", "rad"), ("beta", "rad"), ("mach", "1"), ("tas", "m/s"), ("wind_n", "m/s"),
                   ("wind_e", "m/s"), ("temperature", "K"), ("pressure", "Pa"), ("qbar", "Pa")):
        tv[key] = (("time",), a(key), {"units": u})
    tv["wind_d"] = (("time",), np.zeros(N), {"units": "m/s"})
    truth = xr.Dataset(tv, coords={"time": ("time", time, {"units": "s"})}, attrs=dict(attrs))
    return flight, truth


def toy_aircraft_xml(aero: ToyAero | None = None) -> str:
    """:class:`ToyAero` (unit scales) as a JSBSim aircraft: body-axis X, Y, Z force terms.

    ``c_body = C_body_from_stab(alpha) (-C_D, C_Y, -C_L)``: ``X = -C_D cos a + C_L sin a``,
    ``Y = C_Y``, ``Z = -C_D sin a - C_L cos a`` (JSBSim's body axes take the force as given).
    """
    a = aero or ToyAero()
    prop = "<property>{}</property>".format
    alpha, mach, de = prop("aero/alpha-rad"), prop("velocities/mach"), prop("fcs/elevator-pos-rad")
    qs = prop("aero/qbar-psf") + prop("metrics/Sw-sqft")
    cl = prop("aero/function/CL")
    cd = (
        f"<sum><value>{a.CD0!r}</value><product><value>{a.CDM!r}</value>"
        f"<difference>{mach}<value>0.8</value></difference><difference>{mach}<value>0.8</value></difference>"
        f"</product><product><value>{a.k!r}</value>{cl}{cl}</product></sum>"
    )
    return f"""<?xml version="1.0"?>
<fdm_config name="{a.name}">
  <metrics>
    <wingarea unit="M2"> {a.reference_area_m2!r} </wingarea>
    <wingspan unit="M"> 6.0 </wingspan>
    <chord unit="M"> {a.chord_m!r} </chord>
  </metrics>
  <mass_balance><emptywt unit="KG"> {a.mass_kg!r} </emptywt></mass_balance>
  <aerodynamics>
    <function name="aero/function/CL">
      <sum>
        <value>{a.CL0!r}</value>
        <product><value>{a.CLa!r}</value>{alpha}</product>
        <product><value>{a.CLq!r}</value>{prop("velocities/q-rad_sec")}{prop("aero/ci2vel")}</product>
        <product><value>{a.CLde!r}</value>{de}</product>
      </sum>
    </function>
    <axis name="X">
      <function name="aero/force/X">
        <product>{qs}<sum>
          <product><value>-1.0</value>{cd}<cos>{alpha}</cos></product>
          <product>{cl}<sin>{alpha}</sin></product>
        </sum></product>
      </function>
    </axis>
    <axis name="Y">
      <function name="aero/force/Y">
        <product>{qs}<value>{a.CYb!r}</value>{prop("aero/beta-rad")}</product>
      </function>
    </axis>
    <axis name="Z">
      <function name="aero/force/Z">
        <product>{qs}<sum>
          <product><value>-1.0</value>{cd}<sin>{alpha}</sin></product>
          <product><value>-1.0</value>{cl}<cos>{alpha}</cos></product>
        </sum></product>
      </function>
    </axis>
  </aerodynamics>
</fdm_config>
"""


def toy_vehicle(aero: ToyAero | None = None) -> Any:
    """:class:`ToyAero` as a vairdata Vehicle (through a temporary aircraft XML)."""
    import tempfile
    from pathlib import Path

    from vairdata.aero import load_vehicle

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "toy.xml"
        path.write_text(toy_aircraft_xml(aero))
        return load_vehicle(str(path))
