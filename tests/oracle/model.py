"""Test oracle: the advanced-VAD process and measurement models with analytic Jacobians (Sec. IV).

Independent numpy reference of :mod:`vairdata.estimation.process` and
:mod:`vairdata.estimation.measurements` (not part of the package); its Jacobians are
checked against complex-step derivatives in tests/unit/test_estimation_model.py.

Process (Eq. 8), in continuous time::

    dV_NED/dt = C_ned_from_body f_body(x) + (0, 0, g) - (2 w_ie + w_en) x V_NED + w_a
    d delta/dt = -delta / tau_delta + w_delta,        tau_delta = H / |V_z|  (Eq. 29)
    Dryden shaping filters of Eq. 30-31                tau = L / TAS
    dk/dt = w_k                                        (aero scale factors, random walk)

Measurements (Eq. 19): ``z = (V_NED, f_body)`` with ``h_V = V_NED`` and::

    f_body = qbar S / m * C_body_from_stab(alpha) diag(1 + k) C_stab_from_body(alpha) c_body

where ``c_body`` is the ADB force coefficient (Eq. 12-14; F_body = qbar S c_body),
``qbar = rho/2 TAS^2 = gamma/2 p_s M^2`` (Eq. 13) with the forecast p_s, T_s, and
``TAS_body = C_body_from_ned (V_NED - W_forecast - delta) + Delta`` (Eq. 15-16).

Departures from the printed text:

- Eq. 8's printed Delta-v row reads ``-Du/tau + ...``. From
  ``H_v(s) = (1 + sqrt3 tau s) / (1 + tau s)^2`` (Eq. 7) with Eq. 31 it is
  ``-Dv/tau + (1 - sqrt3)/tau Dv1 + sqrt3 n / tau``; the same for w.
- The v and dv1 channels are driven by the same white noise n (Eq. 31), so their process
  noise is correlated (Eq. 32 lists only the diagonal). The intensities are
  ``2 tau sigma^2`` (u) and ``tau sigma^2`` (v, w) for two-sided white noise, which give
  the exact stationary variance sigma^2 (the printed ``/pi`` values belong to one-sided
  spectra).
- Nothing divides by V_z or by the airspeed: the Gauss-Markov rate is ``|V_z| / H``
  and the Dryden rate ``TAS / L`` (TAS held at ``tas_min`` or above), so both stay
  finite in level flight and at release.
- The dependence of the time constants on the state (TAS, V_z) is not differentiated
  (they are treated as known parameters at each step, a standard EKF simplification).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from vairdata.atmosphere.turbulence import DrydenTurbulence
from vairdata.constants import GAMMA_AIR, R_AIR
from vairdata.estimation import state as st

FloatArray = NDArray[np.float64]


class AeroModel(Protocol):
    """Force coefficients of a vehicle at one sample (Eq. 14, 26-28).

    ``coefficients`` returns ``(c_body, d_alpha, d_beta, d_mach, d_tas)``, each shape
    ``(3,)``: the body-axis force coefficient (``F_body = qbar S c_body``) and its
    partial derivatives with respect to alpha, beta (rad), Mach and TAS (m/s, at fixed
    Mach; e.g. through the dynamic-derivative terms ``p b / 2V``).
    """

    reference_area_m2: float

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
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]: ...


# --------------------------------------------------------------------------------------
# Exact discrete blocks
# --------------------------------------------------------------------------------------
def dryden_discrete(dt: float, tas: float, sigma: float, length_m: float) -> tuple[FloatArray, FloatArray]:
    """Exact transition and process noise of the Dryden block ``[du, dv, dw, dv1, dw1]``.

    Closed form of ``expm(A dt)`` and of the Van Loan integral of Eq. 30-31 (with the
    corrected Delta-v row and the correlated v/v1 noise): see
    :meth:`vairdata.atmosphere.turbulence.DrydenTurbulence.discrete`.

    Parameters
    ----------
    dt
        Step, s.
    tas
        True airspeed, m/s (``tau = L / tas``).
    sigma
        Dryden intensity, m/s.
    length_m
        Scale length L, m.
    """
    return DrydenTurbulence(sigma, length_m).discrete(dt, tas)


def dryden_stationary(sigma: float) -> FloatArray:
    """Stationary covariance of ``[du, dv, dw, dv1, dw1]`` (each of du, dv, dw: sigma^2)."""
    return DrydenTurbulence(sigma).stationary_covariance()


def gauss_markov_transition(
    dt: float, v_down: float, sigma: FloatArray, scale_m: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Exact Gauss-Markov step of ``(delta_e, delta_n)`` (Eq. 1-3, 29).

    ``phi = exp(-|V_z| dt / H)``, ``q = sigma^2 (1 - phi^2)``: finite as V_z -> 0.
    """
    rate = abs(v_down) * dt / scale_m
    phi = np.exp(-rate)
    return phi, sigma**2 * -np.expm1(-2.0 * rate)


# --------------------------------------------------------------------------------------
# Air data and forces
# --------------------------------------------------------------------------------------
def tas_body(x: FloatArray, C_bn: FloatArray, wind_n: float, wind_e: float) -> FloatArray:
    """Body TAS vector of Eq. 15-16."""
    tas_ned = np.array([x[st.V_N] - wind_n - x[st.DELTA_N], x[st.V_E] - wind_e - x[st.DELTA_E], x[st.V_D]])
    return C_bn @ tas_ned + x[st.TURB_BODY]


#: Number of leading states TAS_body depends on (V, delta_e, delta_n, du, dv, dw).
N_TAS_STATES: int = st.DW + 1


def tas_body_jacobian_block(C_bn: FloatArray) -> FloatArray:
    """``d TAS_body / d x[:N_TAS_STATES]`` (Eq. 15-16) for ``C_bn`` of shape (..., 3, 3).

    The rest of the Jacobian is zero. Returns shape (..., 3, N_TAS_STATES).
    """
    C_bn = np.asarray(C_bn, dtype=float)
    J = np.zeros((*C_bn.shape[:-2], 3, N_TAS_STATES))
    J[..., st.VEL] = C_bn
    J[..., st.DELTA_N] = -C_bn[..., 0]
    J[..., st.DELTA_E] = -C_bn[..., 1]
    J[..., 0, st.DU] = J[..., 1, st.DV] = J[..., 2, st.DW] = 1.0
    return J


def tas_body_jacobian(C_bn: FloatArray, n: int) -> FloatArray:
    """``d TAS_body / d x``, shape (3, n) (Eq. 15-16)."""
    J = np.zeros((3, n))
    J[:, :N_TAS_STATES] = tas_body_jacobian_block(C_bn)
    return J


def air_data_scalar(uvw: FloatArray, v_min: float) -> tuple[float, float, float, FloatArray]:
    """``(TAS, alpha, beta)`` of Eq. 17 and their Jacobian w.r.t. (u, v, w).

    Denominators are held at ``v_min`` so that the Jacobian stays finite at release.
    """
    u, v, w = float(uvw[0]), float(uvw[1]), float(uvw[2])
    V2 = u * u + v * v + w * w
    V = math.sqrt(V2)
    alpha = math.atan2(w, u)
    beta = math.asin(max(-1.0, min(1.0, v / V))) if V > 0 else 0.0
    V2r = max(V2, v_min * v_min)
    Vr = math.sqrt(V2r)
    uw2 = max(u * u + w * w, v_min * v_min)
    uw = math.sqrt(uw2)
    J = np.empty((3, 3))
    J[0, 0], J[0, 1], J[0, 2] = u / Vr, v / Vr, w / Vr
    J[1, 0], J[1, 1], J[1, 2] = -w / uw2, 0.0, u / uw2
    J[2, 0], J[2, 1], J[2, 2] = -v * u / (V2r * uw), uw / V2r, -v * w / (V2r * uw)
    return V, alpha, beta, J


def _stab(alpha: float) -> tuple[FloatArray, FloatArray]:
    """``C_body_from_stab(alpha)`` (Eq. 11) and its derivative in alpha."""
    ca, sa = math.cos(alpha), math.sin(alpha)
    M = np.array([[ca, 0.0, -sa], [0.0, 1.0, 0.0], [sa, 0.0, ca]])
    dM = np.array([[-sa, 0.0, -ca], [0.0, 0.0, 0.0], [ca, 0.0, -sa]])
    return M, dM


class StepInput:
    """Inputs of the model at one sample (Eq. 18), as plain floats and small arrays."""

    __slots__ = (
        "C_bn",
        "a_sound",
        "altitude",
        "controls",
        "g",
        "omega_c",
        "p",
        "pressure",
        "q",
        "r",
        "rho_half",
        "s_over_m",
        "temperature",
        "v_down_meas",
        "wind_e",
        "wind_n",
    )

    def __init__(
        self,
        C_bn: FloatArray,
        wind_n: float,
        wind_e: float,
        temperature: float,
        pressure: float,
        g: float,
        altitude: float,
        p: float,
        q: float,
        r: float,
        controls: Mapping[str, float],
        s_over_m: float,
        omega_c: FloatArray,
        v_down_meas: float,
    ) -> None:
        self.C_bn = C_bn
        self.wind_n = wind_n
        self.wind_e = wind_e
        self.temperature = temperature
        self.pressure = pressure
        self.g = g
        self.altitude = altitude
        self.p = p
        self.q = q
        self.r = r
        self.controls = controls
        self.s_over_m = s_over_m
        self.omega_c = omega_c
        self.v_down_meas = v_down_meas
        self.a_sound = math.sqrt(GAMMA_AIR * R_AIR * temperature)
        self.rho_half = 0.5 * pressure / (R_AIR * temperature)


def specific_force(
    x: FloatArray,
    u: StepInput,
    aero: AeroModel,
    n_aero: int,
    v_min: float,
    jacobian: bool = True,
    c_ref: FloatArray | None = None,
    auto_ref: bool = False,
    induced_drag: bool = False,
    induced_scaled: bool = False,
) -> tuple[FloatArray, FloatArray | None]:
    """Predicted body specific force (Eq. 12-14, 19) and its Jacobian ``(3, n)``.

    ``induced_scaled`` (``FilterConfig.aero_error_induced_drag_scaled``, scale form only):
    the induced drag's change is times ``1 + k_x`` too; the force only (``jacobian=False``).

    Parameters
    ----------
    x
        State (see :mod:`vairdata.estimation.state`).
    u
        Inputs at this sample.
    aero
        Force-coefficient model.
    n_aero
        0 or 3: number of aerodynamic scale-factor states carried.
    v_min
        Floor of the airspeed in the air-data Jacobian denominators.
    jacobian
        Also return the Jacobian.
    c_ref
        Reference magnitudes of the stability-axis coefficients, (3,). Given, the aero
        error enters additively, ``C_stab + k * c_ref`` with ``c_ref`` an input (not
        differentiated; the filter passes ``|C_stab|`` at its prediction), which keeps
        the model nearly linear in ``(alpha, k)``. ``None``: the multiplicative form
        ``diag(1 + k) C_stab``.
    auto_ref
        Take ``c_ref = |C_stab|`` at this x (as an input: not differentiated).
    induced_drag
        Let the lift error ``k_z`` act on the induced drag too, where the ADB's drag reads
        ``aero/cl-squared`` (``aero.coefficients_and_induced``, where the aero model has it:
        the part ``C_Di`` of C_D read through it,
        taken as linear in C_L^2): a lift ``lambda`` times the ADB's (``lambda = 1 - k_z
        sign(C_L)`` in the bias form, ``1 + k_z`` in the scale form) changes the drag by
        ``C_Di (lambda^2 - 1)``, along the wind-axis drag direction. A real vehicle whose
        lift differs from its ADB's has the induced drag of its actual lift; without this
        coupling the filter reads that drag change as a drag or airspeed error.
    """
    n = x.shape[0]
    uvw = tas_body(x, u.C_bn, u.wind_n, u.wind_e)
    V, alpha, beta, J_ad = air_data_scalar(uvw, v_min)
    mach = V / u.a_sound
    with_induced = getattr(aero, "coefficients_and_induced", None) if (n_aero and induced_drag) else None
    ind: FloatArray | None
    if with_induced is not None:
        c, d_a, d_b, d_m, d_v, ind = with_induced(alpha, beta, mach, V, u.altitude, u.p, u.q, u.r, u.controls)
    else:
        c, d_a, d_b, d_m, d_v = aero.coefficients(alpha, beta, mach, V, u.altitude, u.p, u.q, u.r, u.controls)
        ind = None
    qbar = u.rho_half * V * V
    if n_aero:
        M, dM = _stab(alpha)
        c_stab = M.T @ c
        if auto_ref:
            c_ref = np.abs(c_stab)
        if c_ref is None:
            scale = 1.0 + x[st.AERO]
            c_err = scale * c_stab
        else:
            c_err = c_stab + x[st.AERO] * c_ref
        if ind is not None:
            # Induced drag of the corrected lift (see ``induced_drag``); wind-axis drag
            # direction in stability axes: (-cos beta, -sin beta, 0).
            k_z = float(x[st.K_Z])
            sign_cl = 1.0 if c_stab[2] <= 0.0 else -1.0  # C_L = -C_stab,z
            lam = 1.0 + k_z if c_ref is None else 1.0 - k_z * sign_cl
            dlam = 1.0 if c_ref is None else -sign_cl
            factor = lam * lam - 1.0
            if induced_scaled:
                if jacobian or c_ref is not None:
                    raise NotImplementedError("induced_scaled: the scale form's force only")
                factor *= 1.0 + float(x[st.K_X])
            drag_dir = np.array([-math.cos(beta), -math.sin(beta), 0.0])
            dC_drag = float(ind[0]) * factor
            c_err = c_err + drag_dir * dC_drag
        c_eff = M @ c_err
    else:
        c_eff = np.asarray(c, dtype=float)
    f = u.s_over_m * qbar * c_eff
    if not jacobian:
        return f, None
    if n_aero and c_ref is None:
        MK = M * scale  # M @ diag(scale)
        dc_alpha = dM @ c_err + MK @ (dM.T @ c) + MK @ (M.T @ d_a)
        dc_beta = MK @ (M.T @ d_b)
        dc_V = MK @ (M.T @ (d_v + d_m / u.a_sound))
    elif n_aero:
        dc_alpha = dM @ c_err + M @ (dM.T @ c) + np.asarray(d_a, dtype=float)
        dc_beta = np.asarray(d_b, dtype=float)
        dc_V = np.asarray(d_v, dtype=float) + np.asarray(d_m, dtype=float) / u.a_sound
    else:
        dc_alpha = np.asarray(d_a, dtype=float)
        dc_beta = np.asarray(d_b, dtype=float)
        dc_V = np.asarray(d_v, dtype=float) + np.asarray(d_m, dtype=float) / u.a_sound
    if ind is not None:
        d_dir_beta = np.array([math.sin(beta), -math.cos(beta), 0.0])
        dc_alpha = dc_alpha + M @ (drag_dir * (factor * ind[1]))
        dc_beta = dc_beta + M @ (drag_dir * (factor * ind[2]) + d_dir_beta * dC_drag)
        dc_V = dc_V + M @ (drag_dir * (factor * (ind[4] + ind[3] / u.a_sound)))
    dq = 2.0 * u.rho_half * V  # d qbar / d TAS
    df_duvw = u.s_over_m * (
        np.outer(c_eff * dq + qbar * dc_V, J_ad[0])
        + qbar * np.outer(dc_alpha, J_ad[1])
        + qbar * np.outer(dc_beta, J_ad[2])
    )
    Hf = df_duvw @ tas_body_jacobian(u.C_bn, n)
    if n_aero:
        Hf[:, st.AERO] = u.s_over_m * qbar * M * (c_stab if c_ref is None else c_ref)
        if ind is not None:
            Hf[:, st.K_Z] += u.s_over_m * qbar * (M @ drag_dir) * (float(ind[0]) * 2.0 * lam * dlam)
    return f, Hf


def stability_coefficients(x: FloatArray, u: StepInput, aero: AeroModel, v_min: float) -> FloatArray:
    """``C_stab`` of the ADB at state x (no aero-error correction), (3,)."""
    uvw = tas_body(x, u.C_bn, u.wind_n, u.wind_e)
    V, alpha, beta, _ = air_data_scalar(uvw, v_min)
    c, *_ = aero.coefficients(alpha, beta, V / u.a_sound, V, u.altitude, u.p, u.q, u.r, u.controls)
    M, _ = _stab(alpha)
    return M.T @ np.asarray(c, dtype=float)


def skew(w: FloatArray) -> FloatArray:
    """Cross-product matrix: ``skew(w) @ v = w x v``."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def mean_flow(x: FloatArray) -> FloatArray:
    """The state with the Dryden gust states set to zero: the mean flow about which the
    force is linearised (``FilterConfig.force_jacobian = "mean-flow"``)."""
    x_mean = np.array(x, dtype=float)
    x_mean[st.TURB] = 0.0
    return x_mean


def force_linearisation(
    x: FloatArray,
    u: StepInput,
    aero: AeroModel,
    n_aero: int,
    v_min: float,
    mean_flow_jacobian: bool,
    c_ref: FloatArray | None = None,
    auto_ref: bool = False,
    induced_drag: bool = False,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """:func:`specific_force` at x with its Jacobian at x or at the mean flow: ``(f, H, x_j, f_j)``.

    ``mean_flow_jacobian``: the Jacobian is taken at ``x_j =`` :func:`mean_flow` ``(x)`` (the
    gusts enter it as a perturbation of the mean flow, as in gust-response analysis), the
    force f itself at x; ``f_j`` is the force at ``x_j`` (both evaluated once). A Jacobian
    that moves with the gust estimate correlates the gain with the innovation (a
    Ljung-type bias of the joint estimate), and along the weakly observable direction
    where lift, drag and dynamic pressure scale together that bias accumulates
    (docs/estimation.md, "The force Jacobian and the drift of the along-track wind"). The
    force is not linearised in the gusts (``f(x_m) + H Delta``): across the kinks of an
    ADB's tables that was measurably worse (F-16 glide, smoother Mach 0.0102 against 0.0057).
    """

    def at(z: FloatArray, jacobian: bool) -> tuple[FloatArray, FloatArray | None]:
        return specific_force(
            z, u, aero, n_aero, v_min, jacobian=jacobian, c_ref=c_ref, auto_ref=auto_ref,
            induced_drag=induced_drag,
        )  # fmt: skip

    x_j = mean_flow(x) if mean_flow_jacobian else x
    f_j, H = at(x_j, True)
    assert H is not None
    f = at(x, False)[0] if mean_flow_jacobian else f_j
    return f, H, x_j, f_j


def with_lowpassed_terms(
    H: FloatArray, x_j: FloatArray, u: StepInput, f_j: FloatArray, low: FloatArray | None, v_min: float
) -> tuple[FloatArray, FloatArray]:
    """H with its force-proportional terms from ``low``, and this sample's terms ``now``.

    The terms of the force Jacobian H taken at ``x_j`` (where the force is ``f_j``), (12,):
    ``c_eff = f_j / (qbar S/m)`` (the coefficient in the dynamic-pressure part ``2 f / V``
    of the airspeed columns) and the aero-error block ``H[:, k] / (qbar S/m)`` (3 x 3,
    row-major; zero without aero-error states). ``low`` (``None``: ``now``) is their
    low-pass over the previous samples (``FilterConfig.jacobian_lowpass_s``), so that the
    gain does not share the predicted force's noise with the innovation (docs/estimation.md,
    "The force Jacobian and the drift of the along-track wind").
    """
    uvw = tas_body(x_j, u.C_bn, u.wind_n, u.wind_e)
    V, _, _, J_ad = air_data_scalar(uvw, v_min)
    sq = u.s_over_m * u.rho_half * V * V
    n = H.shape[1]
    now = np.zeros(12)
    if sq > 0.0:
        now[:3] = f_j / sq
        if n > st.N_CORE:
            now[3:] = (H[:, st.AERO] / sq).ravel()
    if low is None:
        low = now
    dq = 2.0 * u.rho_half * V
    H = H + u.s_over_m * np.outer((low[:3] - now[:3]) * dq, J_ad[0]) @ tas_body_jacobian(u.C_bn, n)
    if n > st.N_CORE:
        H[:, st.AERO] = sq * low[3:].reshape(3, 3)
    return H, now


def ned_acceleration(
    x: FloatArray,
    u: StepInput,
    aero: AeroModel,
    n_aero: int,
    v_min: float,
    c_ref: FloatArray | None = None,
    auto_ref: bool = False,
    induced_drag: bool = False,
    mean_flow_jacobian: bool = False,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Velocity derivative of Eq. 8 and its Jacobian ``(3, n)``; also the specific force.

    ``dV/dt = C_ned_from_body f_body + (0, 0, g) - omega_c x V`` with
    ``omega_c = 2 w_ie + w_en`` (an input, computed from the measured trajectory).
    ``mean_flow_jacobian``: the force's Jacobian at the mean flow (:func:`force_linearisation`).
    """
    f, Hf, _, _ = force_linearisation(
        x, u, aero, n_aero, v_min, mean_flow_jacobian,
        c_ref=c_ref, auto_ref=auto_ref, induced_drag=induced_drag,
    )  # fmt: skip
    a, A = acceleration_from_force(x, u, f, Hf)
    return a, A, f


def acceleration_from_force(
    x: FloatArray, u: StepInput, f: FloatArray, Hf: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Eq. 8's ``dV/dt = C_ned_from_body f + (0, 0, g) - omega_c x V`` and its Jacobian from the
    specific force f and its Jacobian Hf (3, n)."""
    C_nb = u.C_bn.T
    a = C_nb @ f
    a[2] += u.g
    A = C_nb @ Hf
    a -= np.cross(u.omega_c, x[st.VEL])
    A[:, st.VEL] -= skew(u.omega_c)
    return a, A


class VehicleAero:
    """Adapter: a :class:`vairdata.aero` vehicle as the oracle's per-sample aero model."""

    def __init__(self, vehicle: Any, representation: str = "table") -> None:
        self.vehicle = vehicle
        self.representation = representation
        self.reference_area_m2 = float(vehicle.reference_area_m2)

    def coefficients(self, *args: Any) -> tuple[Any, ...]:
        """Force coefficient and its derivatives at one sample (shapes (3,)); arguments as
        :meth:`AeroModel.coefficients`."""
        return self.coefficients_and_induced(*args)[:5]

    def coefficients_and_induced(
        self, alpha: float, beta: float, mach: float, tas: float, altitude: float, p: float, q: float,
        r: float, controls: Mapping[str, float],
    ) -> tuple[Any, ...]:  # fmt: skip
        """:meth:`coefficients`, and ``(C_Di, its 4 derivatives)`` of the induced drag or None."""
        from vairdata.aero import AeroState

        def one(v: float) -> FloatArray:
            return np.array([v], dtype=float)

        state = AeroState(
            alpha=one(alpha), beta=one(beta), mach=one(mach), tas=one(tas), altitude=one(altitude),
            p=one(p), q=one(q), r=one(r), controls={k: one(v) for k, v in controls.items()},
        )  # fmt: skip
        co = self.vehicle.force_coefficients(state, self.representation)
        induced = (
            None
            if co.c_induced is None or co.d_induced is None
            else np.concatenate([np.asarray(co.c_induced, float)[:1], np.asarray(co.d_induced, float)[0]])
        )
        parts = (co.c_body, co.d_alpha, co.d_beta, co.d_mach, co.d_tas)
        return (*(np.asarray(a, dtype=float)[0] for a in parts), induced)


def step_inputs(inp: Any) -> list[StepInput]:
    """The oracle's per-sample inputs of a :class:`~vairdata.estimation.inputs.FlightInputs`."""
    out = []
    for k in range(inp.time.shape[0]):
        vd = float(inp.v_meas[k, 2])
        out.append(StepInput(
            C_bn=inp.C_bn[k], wind_n=float(inp.wind_n[k]), wind_e=float(inp.wind_e[k]),
            temperature=float(inp.temperature[k]), pressure=float(inp.pressure[k]), g=float(inp.g[k]),
            altitude=float(inp.alt[k]), p=float(inp.rates[k, 0]), q=float(inp.rates[k, 1]),
            r=float(inp.rates[k, 2]), controls={name: float(v[k]) for name, v in inp.controls.items()},
            s_over_m=float(inp.s_over_m[k]), omega_c=inp.omega_c[k],
            v_down_meas=vd if math.isfinite(vd) else 0.0,
        ))  # fmt: skip
    return out
