"""Filter settings: a documented dataclass with defaults, readable from TOML.

Every setting is SI. The TOML file holds the same keys, either at the top level or
in an ``[estimation]`` table; unknown keys and impossible values are bad input
(:class:`vairdata.errors.InputError`). Example::

    [estimation]
    accel_noise_psd = 0.02
    sigma_aero_scale = [0.1, 0.15, 0.1]
    turbulence_severity = "moderate"

Discretisation (stated once here for the whole filter): the Gauss-Markov wind error and
the Dryden turbulence blocks use their exact transition and process-noise covariance
(closed-form Van Loan integrals); the velocity and aerodynamic-error blocks use the
first-order ``Phi = I + A T_c``, ``Q_k = Q' T_c`` of Eq. 23.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import asdict, dataclass, field, fields, replace
from os import PathLike
from typing import Any

from vairdata.errors import InputError

#: Words of ``aero_error_mode``.
AERO_MODE_WORDS = ("estimate", "consider", "partial")

#: Settings removed on 22 Dec 2026 (issue 19: options that lost their comparison), with the
#: one value that remains: a settings file may still name it.
RETIRED: dict[str, Any] = {
    "force_iterations": 1,
    "aero_error_form": "scale",
    "force_jacobian": "mean-flow",
    "backend": "kernel",
}


@dataclass(frozen=True)
class FilterConfig:
    """Settings of the advanced-VAD EKF and smoother (paper Sec. IV).

    Attributes
    ----------
    sigma_v_meas
        1-sigma white noise of the INS velocity, per axis, m/s (R' of Eq. 19). 0.02, the DTFT
        sensor set's INS noise (the scenarios' ``sensors.ins.noise_sigma_m_s``); until 22 Dec
        2026 0.1, five times the sensor's, which left the velocity NIS at 0.11 against 3.
        Measured: the velocity NIS 1.51 on dtft1/dtft2 (tuning seeds 11, 12), the accuracy
        table of the built-in missions (seeds 1-4) unchanged within 0.01 m/s (issue 20).
    sigma_f_meas
        1-sigma white noise of the accelerometers, per axis, m/s^2 (R' of Eq. 19).
    f_model_rel
        Relative error of the aerodynamic force model not carried by the scale-factor
        states (surrogate fit, unmodelled terms), as a fraction of |f| predicted; added in
        quadrature to ``sigma_f_meas``.
    sigma_accel_bias
        Prior 1-sigma of each accelerometer bias, m/s^2 (the INS velocity drifts by
        its integral).
    sigma_ins_v0
        Prior 1-sigma of the INS velocity error at the first sample, m/s.
    ins_velocity_rw, accel_bias_rw
        Random-walk intensities of the INS velocity error (m/s/sqrt(s)) and of the
        accelerometer bias (m/s^2/sqrt(s)).
    accel_noise_psd
        White-noise intensity of the NED acceleration (Q' of w_a_NED, Eq. 8), m^2/s^3.
    aero_error
        Carry the three aerodynamic-error states (``k_x, k_y, k_z``).
    aero_error_mode
        ``consider``: Schmidt consider states (covariance enters every gain and every
        stated sigma, never updated); ``estimate``: ordinary states; or one word per axis
        (drag, side, lift). Default ``estimate,consider,consider``: the drag scale error is
        estimated (its effect changes with Mach along the flight, so it is observable and
        it is what sets TAS and Mach); side force and lift are consider states. Estimating
        the lift error too (``estimate,consider,estimate``) cuts the alpha, Mach and TAS
        errors by 30-60 % on the built-in missions and puts the EKF at or below the basic
        VAD on 93 % of the validation campaign's tuning flights (77 % with the lift
        considered), but its alpha bounds become overconfident on some built-in runs
        (77 % inside 2 sigma on dtft1 seed 2; 59 % on a toy drop) and it drifts in
        turbulence the filter is not told of, so it is not the default
        (docs/notes/2026-12-22-along-track-study.md).
        ``partial``: the state is updated with ``aero_partial_weight`` times its Kalman
        gain and its covariance is the Joseph form of that gain (a partial-update
        Schmidt-Kalman filter, Brink 2017): between consider (0) and estimate (1), it
        learns the error slowly and keeps the bounds of what it has not learnt. Measured
        on 21 Dec 2026 (docs/estimation.md, "Partial update"): a partial lift cuts the
        alpha and Mach errors on the built-in missions by a third to a half and the
        alpha error of most other aircraft checked, but some runs become confidently
        wrong, so it is not the default.
    aero_partial_weight
        Share of the gain a ``partial`` state takes, drag, side, lift (each 0 < w < 1).
    aero_error_induced_drag
        Let the lift error ``k_z`` change the induced drag where the ADB's drag reads
        ``aero/cl-squared`` (the drag of the actual lift, see
        :mod:`vairdata.estimation.measurements.specific_force`).
    aero_error_induced_drag_scaled
        With ``aero_error_induced_drag``: the drag scale ``1 + k_x`` multiplies the induced
        drag's change too, ``C_drag = (1 + k_x) (C_D + C_Di ((1 + k_z)^2 - 1))``, the drag of
        an ADB whose every drag term, the induced one included, is ``1 + k_x`` times off
        (off: ``(1 + k_x) C_D + C_Di ((1 + k_z)^2 - 1)``, the form before 22 Dec 2026).
        Off by default (docs/notes/2026-12-22-learnt-lift-honesty.md).
    sigma_aero_scale
        Prior 1-sigma of ``(k_x, k_y, k_z)``, the relative errors of the stability-axis
        force coefficients (drag, side force, lift side): 10 %, 10 %, 7 % by default
        (lift, the largest and best-measured coefficient, is usually known best). The
        side force's was 15 % until 21 Dec 2026; 10 % leaves the beta bounds less
        inflated with an exact ADB (RMS error / RMS sigma 0.47 -> 0.55 on the built-in
        missions) at the same accuracy and at most 2 points less inside 2 sigma
        (docs/estimation.md).
    aero_scale_rw
        Random-walk intensity of each aero-error state, 1/sqrt(s) (the error may change
        with Mach number along the flight). Small (3e-4): a larger walk let the lift
        error wander along its weakly observable valley with alpha and the wind error.
    wind_sigma_east, wind_sigma_north, wind_scale_east_m, wind_scale_north_m
        Gauss-Markov forecast wind-error model (Eq. 1); ``None`` takes the forecast's
        ``wind_error_model``, and the defaults below where it has none.
    default_wind_sigma, default_wind_scale_m
        Used when neither the settings nor the forecast give the wind-error model.
    wind_error_inflation
        Factor (> 0) on the forecast's wind-error RMS that the EKF and the smoother carry
        (their prior, Gauss-Markov noise and divergence re-inflation; the basic VAD's
        bounds keep the RMS itself). Default 1 (the RMS as given). With the lift error
        estimated (``aero_error_mode = "estimate,consider,estimate"``) the lift scale is
        told from the along-track forecast error only through that error's prior (in
        steady flight the lift measures ``k_z + 2 delta / V``): told the exact RMS, the
        filter learnt a 1.5-sigma forecast draw as a lift error with too narrow a bound;
        1.4 with that mode and ``aero_scale_rw = 1e-3`` halves the alpha error of the
        default on the JSBSim checks but fails in severe turbulence the filter is not
        told of (docs/estimation.md, "A learnt lift with a wider wind-error prior").
    turbulence_severity
        ``none``, ``light``, ``moderate`` or ``severe`` (MIL-F-8785C, Eq. 5).
    turbulence_sigma
        Fixed Dryden intensity, m/s, instead of the altitude curve (``None``: curve).
    turbulence_fit
        Post-flight (``estimate``, methods ``ekf`` and ``smoother``) with the altitude
        curve: scale the curve by one factor fitted to the log by covariance matching
        (:mod:`vairdata.estimation.turbulence_fit`, a few extra filter passes), so that a
        flight in lighter or heavier turbulence than ``turbulence_severity`` gets honest
        bounds. The configured class is kept while the fitted factor is within a factor
        1.6 of 1 (the fit's spread on the built-in missions). Beyond x1.6 the next heavier
        class's curve (light -> moderate -> severe) replaces it where the log holds that
        class's turbulence (its own factor at least 1/1.3; the classes differ in shape:
        the moderate curve is zero above 65 kft). The estimate's attributes
        ``turbulence_scale_fitted`` (on the configured curve), ``turbulence_class`` and
        ``turbulence_scale`` (the curve and factor applied), and
        ``turbulence_scale_heavier_fitted`` where the heavier class was applied, record it.
        Streaming, the Monte Carlo batch and a fixed ``turbulence_sigma`` use the
        intensity as configured.
    turbulence_sigma_min
        Floor of the Dryden intensity, m/s (keeps a little turbulence where the
        MIL-F-8785C curve is zero).
    turbulence_length_m
        Dryden scale length L, m (1750 ft, Eq. 5).
    tas_min
        Below this true airspeed, m/s, the air data are flagged (quality bit 4) and the
        turbulence time constant L/V is held at L/tas_min.
    sigma_temperature
        1-sigma of the forecast static temperature, K; enters the Mach 1-sigma only.
    climatological_wind_sigma
        1-sigma of the horizontal wind assumed by the ``zero-wind`` method, m/s (its
        stated bounds; the zero-wind estimate ignores the wind).
    gate_probability
        Probability of a false rejection by the NIS gate, per measurement group
        (chi-square with 3 degrees of freedom). 0 disables gating.
    gate_recovery_s
        After this long of consecutive rejections of a group the filter flags
        divergence (quality bit 16), inflates the covariance and accepts the data.
    frozen_window_s
        An accelerometer axis repeating exactly one value this long (s) while another
        axis changes is frozen: withheld from the filter, quality bit 64
        (:mod:`vairdata.estimation.health`). 0 disables the check.
    jacobian_lowpass_s
        The specific-force Jacobian is taken at the mean flow (the estimate with the Dryden
        gust states set to zero; the predicted force is the full model at the estimate): a
        Jacobian that moves with the gust estimate correlates the gain with the innovation
        and the filter drifts along the weakly observable direction where lift, drag and
        dynamic pressure scale together (docs/notes/2026-12-13-force-jacobian-drift.md).
        This setting is the time constant, s, of the first-order low-pass of the previous
        samples' force-proportional Jacobian terms (the coefficient in the dynamic-pressure part of the
        airspeed columns, the aero-error columns) used instead of the current sample's, so
        that the gain does not share the current prediction's noise (noisy control
        deflections, attitude) with the innovation; 0 disables. Default 0.2 s: with
        ``mean-flow`` it removes the drift on every aircraft measured (F-16 Mach 0.0110 ->
        0.0055, global5000 0.0096 -> 0.0061, the X15 on the F-16's glide 0.0126 -> 0.0097,
        dtft1/dtft2 0.0047 -> 0.0041; docs/estimation.md). The mean flow alone is worse than
        the textbook filter where input noise drives the drift.
    coriolis
        Include the Coriolis and transport-rate terms in the velocity dynamics.
    basic_guard_s, basic_guard_sigma
        The guard against the basic VAD (:mod:`vairdata.estimation.guard`): when the EKF's
        TAS and the basic VAD's disagree by more than ``basic_guard_sigma`` times their
        combined 1-sigma for ``basic_guard_s`` seconds, the estimated aero-error states'
        covariance is re-opened to its prior and the sample flagged (``quality`` 128).
        ``basic_guard_s = 0`` turns it off.
    density_error, density_sigma, density_scale_m
        Carry a relative density error ``e_rho`` (``qbar = rho/2 (1 + e_rho) TAS^2`` in the
        force model; the last state): Gauss-Markov in altitude with the
        vertical scale ``density_scale_m`` (the density waves of the middle atmosphere have
        vertical wavelengths of 5-25 km) and the 1-sigma ``density_sigma`` within the
        forecast (default 0.005: a forecast's density is ``p / R T``, 1 K in 200-290 K is
        0.35-0.5 %, its pressure 0.1-0.3 %), growing above its top to NRLMSIS's
        (:meth:`~vairdata.atmosphere.upper.UpperAtmosphereField.uncertainty`). Observable
        through the drag once it is above the accelerometer's noise; it carries what the drag
        says about the density over to the lift, i.e. alpha. ``estimate --upper-atmosphere``
        turns it on (a reentry); off by default.
    representation
        Aerodynamic model representation the filter compiles (``table``: the ADB's own
        tables, clamped multilinear, with analytic derivatives, default; ``surrogate``: the
        tanh networks of Sec. IV.B).
    linearise_at_prior
        Fuse the specific force (and the ADS units) before the INS velocity at each sample, so
        that the nonlinear force model is linearised at the predicted state, as in the
        textbook EKF's joint update; the velocity measurement is linear in the state, so its
        place in the sequence changes nothing else. Default True. With False (the filter
        until 22 Dec 2026) the velocity is fused first and moves the state by this sample's
        INS noise before the force model is linearised there: the force gain and the force
        innovation then share that noise, and their product biases the update along the
        valley where drag, lift and dynamic pressure trade. Where the INS noise is a sizeable
        part of the airspeed (a sailplane at 28 m/s: 0.02 m/s is 0.04 deg of alpha and 0.05
        m/s^2 of lift, five times the accelerometer's noise) the drag state drifted to -0.6
        in 15 minutes of calm air with the INS noise the only error
        (docs/notes/2026-12-22-update-order.md).
    mach_statistical_linearisation
        Linearise the force model's Mach dependence over the Mach uncertainty rather than at
        the estimate: the force is evaluated at ``M +- sqrt(3) sigma_M`` (the 3-point
        Gauss-Hermite rule; ``sigma_M`` from the state covariance and the forecast
        temperature's sigma), the Mach column of the force Jacobian takes the secant slope
        between them and the force noise gains their curvature, ``(f+ + f- - 2 f0)^2 / 18``
        per axis (statistical linear regression). The ADB's tables are linear between
        breakpoints: at a kink within the Mach uncertainty (the transonic drag rise) the
        slope at the estimate is not the slope the truth sees, and the filter would gain
        airspeed information it does not have (docs/notes/2026-12-22-mach-slr.md).
    ads_fuse
        Fuse the log's air-data system (``alpha_meas``, ``beta_meas``, ``pt_meas``,
        ``ps_meas``) as measurement units with their own error states, test each sensor's
        innovations and exclude a faulty one for the rest of the flight (``vairdata estimate
        --air-data fuse``; docs/air_data_system.md). Default off: the pure VAD, unchanged.
    ads_vane_arm_m
        Distance of the vanes ahead of the CG, m (the flow curvature ``q l / V``, ``r l / V``).
    ads_vane_sigma, ads_pitot_sigma_pa, ads_static_sigma_pa
        Measurement 1-sigma of a vane (rad: its noise, with the vane dynamics modelled; the
        vane innovations of the simulated DTFT flights, seeds 1-2, are 0.11-0.13 deg RMS), the
        pitot and the static port (Pa).
    ads_vane_qbar_ref_pa, ads_vane_turbulence_gain
        Without the vane dynamics (``ads_vane_frequency_hz = 0``; tuned with
        ``ads_vane_sigma`` 0.3 deg) a vane's variance is ``(ads_vane_sigma^2 +
        (ads_vane_turbulence_gain sigma_turb / TAS)^2) (1 + ads_vane_qbar_ref_pa / qbar)``
        (``sigma_turb`` the Dryden intensity of the sample): a vane is a lightly damped
        spring-mass whose natural frequency falls with the dynamic pressure, and turbulence
        rings it (the simulated DTFT vanes in severe
        turbulence: 0.24 deg of error at 30 kPa, 0.5 deg at 10 kPa, 0.76 deg at 4 kPa). With
        the vane dynamics modelled (``ads_vane_frequency_hz > 0``) neither term is used: the
        ringing is the vane states' response to the turbulence states.
    ads_vane_frequency_hz, ads_vane_frequency_qbar_pa, ads_vane_damping
        The vanes' second-order dynamics (their calibration): natural frequency at the
        dynamic pressure ``ads_vane_frequency_qbar_pa``, ``w_n = 2 pi f sqrt(qbar / qbar_ref)``
        (the aerodynamic spring), damping ratio (< 1). Each vane's angle and rate are states
        (:data:`vairdata.estimation.state.ADS_NAMES`) driven by the filter's local flow angle
        (with its turbulence states), so the time-correlated ringing is predicted, not noise.
        0: no dynamics (a reading is the local angle's, the ringing white noise).
    ads_vane_initial_sigma
        1-sigma of a vane's angle about the local flow angle at the first sample, rad (before
        release a vane rests at an angle of its own).
    ads_vane_rate_noise
        Random walk of the vane rate, rad/s per sqrt(s): what the modelled dynamics miss (the
        filter's dynamic pressure and so ``w_n``, the turbulence finer than the Dryden states).
        On dtft2, seeds 1-5, 0.1 and 0.3 gave false alarms of the alpha vane in severe
        turbulence at low qbar (alpha swinging 2 deg in 0.2 s), 1 none; 3 cost alpha accuracy.
    ads_pressure_lag_s
        First-order pneumatic lag of the pitot and static-port lines, s (the prediction is
        lagged the same way; 0: none).
    ads_sigma_vane_bias, ads_sigma_vane_scale, ads_sigma_pitot_bias_pa, ads_sigma_pressure_rel,
    ads_sigma_position_error
        Prior 1-sigma of the ADS error states (:data:`vairdata.estimation.state.ADS_NAMES`):
        vane bias (rad) and upwash scale, pitot bias (Pa), relative error of the forecast
        static pressure, static-port position error (fraction of qbar). Near zero sideslip the
        beta scale is unobservable and trades with the side-force scale: with a wide prior
        (0.02) and the side force estimated, dtft1 learnt a beta scale of 0.28 with a
        side-force error of 0.25 (beta 0.2 deg off) without the vane dynamics; so the scale
        prior is the installation's (0.01; 0: not estimated). With it and the vane dynamics
        the side force is learnt while the ADS is fused (``ads_aero_error_mode``; as a
        consider state the side-force error was read as a beta-vane scale error of 2-5 %).
    ads_vane_bias_rw, ads_pressure_rel_rw
        Random walks (per sqrt(s)) of the vane biases and of the static-pressure error.
    ads_position_error_rw
        Random walk of the position error per sqrt(Mach): it moves with the Mach number (the
        transonic change of a real port's error), not with time.
    ads_qbar_min_pa
        A sensor is neither fused nor tested below this dynamic pressure (the vanes swing
        widely at low qbar, paper Fig. 7).
    ads_warmup_s
        Time fused above ``ads_qbar_min_pa`` before a sensor is tested (its error states
        converge).
    ads_gate_probability
        Per-sample gate of an ADS reading (chi-square, 1 dof): a rejected reading is not fused.
    ads_block_s, ads_cusum_k, ads_cusum_h, ads_persist_n, ads_persist_window
        Fault tests on the normalised innovation ``z = y / sqrt(S)`` in blocks of
        ``ads_block_s``: a two-sided CUSUM of the block means (slack ``k``, threshold ``h``),
        and persistence: ``ads_persist_n`` of the last ``ads_persist_window`` blocks with at
        least half their samples rejected by the gate. Either alarm excludes the sensor.
    ads_stuck_window_s, ads_stuck_ratio, ads_stuck_min_motion, ads_stuck_persist, ads_stuck_min_motion_pa
        The stuck test of the vanes and the pitot (the monitor's, on exponential moving
        variances of time constant ``ads_stuck_window_s``): a sensor whose reading varies less
        than ``ads_stuck_ratio`` times its innovation while its predicted reading moves (the
        prediction's moving standard deviation above ``ads_stuck_min_motion``, rad, for a vane,
        ``ads_stuck_min_motion_pa`` for the pitot) on ``ads_stuck_persist`` blocks in a row is
        stuck (a seized vane, a pitot blocked with its drain closed). With the vane states the
        vane's innovation here is its reading less the local flow angle's (the vane state
        follows a stuck reading).
    ads_flat_noise_ratio
        The pitot's flatness test: a reading whose last five block means vary less than this
        times a block mean's noise variance (``ads_pitot_sigma_pa^2 / n``) while the static
        pressure changed by more than ``ads_stuck_min_motion_pa`` of the reading is frozen (a
        pitot blocked with its drain closed, which the filter follows through its turbulence
        states).
    ads_isolation_s
        A vane's exclusion stays provisional this long: if the pitot alarms meanwhile, the
        vane is re-admitted (a blocked pitot drags the filter's airspeed and with it the
        predicted angles; measured on dtft1/dtft2, seeds 6-15: without it the alpha vane was
        named first in half of the drain-closed blockages). With the vane dynamics as states
        a vane is tighter and alarms first in most drain-closed blockages (the frozen pitot
        drags the airspeed, and through the lift the angle of attack), 1.3-9 s before the
        pitot is found (dtft1/dtft2, seeds 1-5); 10 s (1 s before) covers that.
    ads_aero_error_mode
        ``aero_error_mode`` while the alpha vane and the pitot are both fused (the drag, side
        and lift errors are observable); after either fails the filter reverts to
        ``aero_error_mode`` and carries on as the pure VAD with what it learnt.
    """

    sigma_v_meas: float = 0.02
    sigma_f_meas: float = 0.05
    f_model_rel: float = 0.01
    sigma_accel_bias: float = 0.015
    sigma_ins_v0: float = 0.05
    ins_velocity_rw: float = 0.005
    accel_bias_rw: float = 1e-4
    accel_noise_psd: float = 0.05
    aero_error: bool = True
    sigma_aero_scale: tuple[float, float, float] = (0.1, 0.1, 0.07)
    aero_scale_rw: float = 0.0003
    wind_sigma_east: float | None = None
    wind_sigma_north: float | None = None
    wind_scale_east_m: float | None = None
    wind_scale_north_m: float | None = None
    default_wind_sigma: float = 2.5
    default_wind_scale_m: float = 3000.0
    wind_error_inflation: float = 1.0
    turbulence_severity: str = "moderate"
    turbulence_sigma: float | None = None
    turbulence_fit: bool = True
    turbulence_sigma_min: float = 0.05
    turbulence_length_m: float = 1750.0 * 0.3048
    tas_min: float = 5.0
    sigma_temperature: float = 1.0
    climatological_wind_sigma: float = 20.0
    gate_probability: float = 1e-6
    gate_recovery_s: float = 1.0
    frozen_window_s: float = 0.25
    aero_error_mode: str = "estimate,consider,consider"
    aero_partial_weight: tuple[float, float, float] = (0.1, 0.1, 0.1)
    aero_error_induced_drag: bool = True
    jacobian_lowpass_s: float = 0.2
    basic_guard_s: float = 3.0
    basic_guard_sigma: float = 2.0
    density_error: bool = False
    density_sigma: float = 0.005
    density_scale_m: float = 5000.0
    coriolis: bool = True
    representation: str = field(default="table")
    linearise_at_prior: bool = True
    mach_statistical_linearisation: bool = False
    ads_fuse: bool = False
    ads_vane_arm_m: float = 0.0
    ads_vane_sigma: float = math.radians(0.15)
    ads_vane_qbar_ref_pa: float = 10000.0
    ads_vane_turbulence_gain: float = 0.5
    ads_vane_frequency_hz: float = 8.0
    ads_vane_frequency_qbar_pa: float = 10000.0
    ads_vane_damping: float = 0.08
    ads_vane_initial_sigma: float = math.radians(20.0)
    ads_vane_rate_noise: float = 1.0
    ads_pitot_sigma_pa: float = 12.0
    ads_static_sigma_pa: float = 4.0
    ads_pressure_lag_s: float = 0.1
    ads_sigma_vane_bias: float = math.radians(0.3)
    ads_sigma_vane_scale: float = 0.01
    ads_sigma_pitot_bias_pa: float = 30.0
    ads_sigma_pressure_rel: float = 0.003
    ads_sigma_position_error: float = 0.015
    ads_vane_bias_rw: float = 1e-5
    ads_pressure_rel_rw: float = 1e-4
    ads_position_error_rw: float = 0.03
    ads_qbar_min_pa: float = 1500.0
    ads_warmup_s: float = 3.0
    ads_gate_probability: float = 1e-4
    ads_block_s: float = 0.2
    ads_cusum_k: float = 0.3
    ads_cusum_h: float = 1.5
    ads_persist_n: int = 3
    ads_persist_window: int = 5
    ads_stuck_window_s: float = 1.0
    ads_stuck_ratio: float = 0.6
    ads_stuck_min_motion: float = math.radians(0.1)
    ads_stuck_persist: int = 1
    ads_stuck_min_motion_pa: float = 30.0
    ads_flat_noise_ratio: float = 2.0
    ads_isolation_s: float = 10.0
    ads_aero_error_mode: str = "estimate,estimate,estimate"
    aero_error_induced_drag_scaled: bool = False

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or isinstance(value, str) or value is None:
                continue
            values = value if isinstance(value, tuple) else (value,)
            for v in values:
                if not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                    raise InputError(f"must be a finite number >= 0, got {value!r}", field=f.name)
        if len(self.sigma_aero_scale) != 3:
            raise InputError("needs three values (x, y, z)", field="sigma_aero_scale")
        if self.turbulence_severity not in ("none", "light", "moderate", "severe"):
            raise InputError(
                f"unknown severity {self.turbulence_severity!r} (none|light|moderate|severe)",
                field="turbulence_severity",
            )
        modes = self._aero_modes()
        if len(modes) not in (1, 3) or any(m not in AERO_MODE_WORDS for m in modes):
            raise InputError(
                "must be 'consider', 'estimate', 'partial' or three of them for drag, side, "
                "lift (e.g. 'estimate,consider,partial')",
                field="aero_error_mode",
            )
        if len(self.aero_partial_weight) != 3 or not all(0.0 < w < 1.0 for w in self.aero_partial_weight):
            raise InputError(
                f"needs three values (drag, side, lift) between 0 and 1 (exclusive), got "
                f"{self.aero_partial_weight!r}",
                field="aero_partial_weight",
            )
        ads_modes = [m.strip() for m in self.ads_aero_error_mode.split(",")]
        if len(ads_modes) not in (1, 3) or any(m not in AERO_MODE_WORDS for m in ads_modes):
            raise InputError("must be like aero_error_mode", field="ads_aero_error_mode")
        if not (self.ads_vane_frequency_hz >= 0 and 0 < self.ads_vane_damping < 1
                and self.ads_vane_frequency_qbar_pa > 0):  # fmt: skip
            raise InputError("needs ads_vane_frequency_hz >= 0, 0 < ads_vane_damping < 1, "
                             "ads_vane_frequency_qbar_pa > 0", field="ads_vane_frequency_hz")  # fmt: skip
        if not (0 < self.ads_gate_probability < 1):
            raise InputError("must be in (0, 1)", field="ads_gate_probability")
        if self.ads_block_s <= 0 or not (1 <= self.ads_persist_n <= self.ads_persist_window <= 30):
            raise InputError("needs ads_block_s > 0 and 1 <= ads_persist_n <= ads_persist_window <= 30",
                             field="ads_block_s/ads_persist_n/ads_persist_window")  # fmt: skip
        if self.representation not in ("table", "surrogate"):
            raise InputError("must be 'table' or 'surrogate'", field="representation")
        if self.turbulence_length_m <= 0:
            raise InputError("must be > 0", field="turbulence_length_m")
        if self.wind_error_inflation <= 0:
            raise InputError("must be > 0", field="wind_error_inflation")
        if self.gate_probability >= 1:
            raise InputError("must be < 1", field="gate_probability")
        if self.sigma_v_meas <= 0 or self.sigma_f_meas <= 0:
            raise InputError("measurement noise must be > 0", field="sigma_v_meas/sigma_f_meas")

    def _aero_modes(self) -> list[str]:
        """The words of ``aero_error_mode`` (one for all axes, or drag, side, lift)."""
        return [m.strip() for m in self.aero_error_mode.split(",")]

    def carried_wind_sigma(self, wind_sigma: Any) -> tuple[float, float]:
        """The wind-error RMS ``(east, north)`` the EKF and smoother carry for a forecast's
        ``wind_sigma``: times ``wind_error_inflation`` (every filter path takes it here)."""
        c = float(self.wind_error_inflation)
        return (float(wind_sigma[0]) * c, float(wind_sigma[1]) * c)

    @property
    def aero_update_weights(self) -> tuple[float, float, float]:
        """Share of the Kalman gain applied to ``(k_x, k_y, k_z)``.

        1 for ``estimate``, 0 for ``consider`` (Schmidt), ``aero_partial_weight`` for
        ``partial`` (the partial-update Schmidt-Kalman filter, Brink 2017, JGCD 40(9)),
        per axis (drag, side, lift).
        """
        modes = self._aero_modes()
        if len(modes) == 1:
            modes = modes * 3
        weights = [
            {"estimate": 1.0, "consider": 0.0, "partial": float(w)}[m]
            for m, w in zip(modes, self.aero_partial_weight, strict=True)
        ]
        return (weights[0], weights[1], weights[2])

    @property
    def ads_update_weights(self) -> tuple[float, float, float]:
        """:attr:`aero_update_weights` of ``ads_aero_error_mode`` (while the ADS is fused)."""
        return self.replace(aero_error_mode=self.ads_aero_error_mode).aero_update_weights

    @property
    def aero_consider_axes(self) -> tuple[bool, bool, bool]:
        """Which aero-error states ``(k_x, k_y, k_z)`` are not fully estimated.

        True for ``consider`` (never updated) and ``partial`` (updated with a share of the
        gain): the filter's covariance is that of its (suboptimal) gain, and the smoother
        conditions these axes on the ADB (docs/estimation.md, "Smoother").
        """
        w = self.aero_update_weights
        return (w[0] < 1.0, w[1] < 1.0, w[2] < 1.0)

    def with_adb_prior(self, vehicle: Any) -> FilterConfig:
        """These settings with the calibrated ADB's remaining uncertainty as the aero-error prior.

        A vehicle calibrated by ``vairdata adb calibrate`` (its ``calibration``,
        :class:`vairdata.aero.calibration.AdbCalibration`) carries the covariance of its
        corrected coefficients' relative errors; its diagonal's square root becomes
        ``sigma_aero_scale`` (drag, side, lift; the filter's prior is diagonal, so the
        correlations are dropped). An uncalibrated vehicle leaves the settings unchanged.
        ``vairdata estimate`` applies it unless the ``--config`` file sets ``sigma_aero_scale``.
        """
        cal = getattr(vehicle, "calibration", None)
        if cal is None:
            return self
        sigma = tuple(float(s) for s in cal.sigma)
        return self.replace(sigma_aero_scale=(sigma[0], sigma[1], sigma[2]))

    def to_dict(self) -> dict[str, Any]:
        """Plain dictionary (TOML-writable: ``None`` entries dropped)."""
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items() if v is not None}

    def replace(self, **changes: Any) -> FilterConfig:
        """A copy with some settings changed."""
        return replace(self, **changes)

    @classmethod
    def from_mapping(cls, data: dict[str, Any], path: str | PathLike[str] | None = None) -> FilterConfig:
        """Build from a mapping (e.g. parsed TOML); unknown keys are bad input."""
        if "estimation" in data and isinstance(data["estimation"], dict):
            data = data["estimation"]
        known = {f.name: f for f in fields(cls)}
        kwargs: dict[str, Any] = {}
        for key, value in data.items():
            if key in RETIRED:
                kept = RETIRED[key]
                if value != kept:
                    raise InputError(
                        f"retired setting: only {kept!r} remains (the others were removed on 22 Dec 2026, "
                        "docs/estimation.md)", path, key,
                    )  # fmt: skip
                continue
            if key not in known:
                raise InputError(f"unknown setting (known: {', '.join(sorted(known))})", path, key)
            if isinstance(value, list):
                value = tuple(float(v) for v in value)
            kwargs[key] = value
        try:
            return cls(**kwargs)
        except InputError as exc:
            raise InputError(exc.reason, path, exc.field) from None
        except TypeError as exc:  # pragma: no cover - defensive
            raise InputError(str(exc), path) from None

    @classmethod
    def from_toml(cls, path: str | PathLike[str]) -> FilterConfig:
        """Read settings from a TOML file."""
        try:
            with open(path, "rb") as fh:
                data = tomllib.load(fh)
        except FileNotFoundError:
            raise InputError("no such file", path) from None
        except tomllib.TOMLDecodeError as exc:
            raise InputError(f"not valid TOML: {exc}", path) from None
        return cls.from_mapping(data, path)
