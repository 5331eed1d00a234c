"""Corrections of an ADB identified after flight (``vairdata adb calibrate``) and their algebra.

A calibrated ADB is the source ADB with one scale factor per force axis (drag, side force,
lift) applied to its coefficients, and the covariance of what is still unknown about them:

* the factors are named functions of the ADB, ``vairdata/calibration/drag`` (``side``,
  ``lift``), each term of that axis multiplied by its function
  (:func:`apply_scale_factors`). A reader that knows nothing of calibrations evaluates
  the corrected coefficients; the filter compiles them like any other function;
* the covariance (3 x 3, drag, side, lift) is that of the remaining relative errors of the
  corrected coefficients, i.e. of the filter's aero-error states ``(k_x, k_y, k_z)``
  (:mod:`vairdata.estimation.state`) with respect to the calibrated ADB. The filter takes
  its diagonal as its prior ``sigma_aero_scale``
  (:meth:`vairdata.estimation.config.FilterConfig.with_adb_prior`).

The flights are combined by :func:`fuse_flights`, an information-weighted fusion that
counts the common prior once (docs/adb_calibration.md says why and what it assumes).

This module is pure data and algebra: it runs no filter (the orchestration is
:mod:`vairdata.adb_calibration`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vairdata.errors import InputError

FloatArray = NDArray[np.float64]

#: The force axes of the corrections, in the order of the filter's ``(k_x, k_y, k_z)``.
AXES: tuple[str, str, str] = ("drag", "side", "lift")
#: The ADB function holding an axis's scale factor.
FUNCTION_PREFIX = "vairdata/calibration/"
#: Force frames whose terms are drag, side force and lift (axes 0, 1, 2).
SCALABLE_FRAMES = ("wind", "stability")


@dataclass
class AdbCalibration:
    """What a calibration did to an ADB.

    Attributes
    ----------
    scale
        Total factors on the source ADB's (drag, side force, lift) coefficients (3,).
    covariance
        Covariance (3, 3) of the remaining relative errors of the corrected coefficients.
    flights
        Per flight: its file, the ADS fused or not, the end-of-flight estimate ``k`` (3,) and
        its 1-sigma ``k_std`` (3,) (JSON-ready dictionaries).
    note
        How the corrections were obtained (free text).
    consistency
        Per axis, the flights' agreement with each other: ``chi2``, ``dof``, ``p``
        (:func:`vairdata.adb_calibration.consistency`; empty for one flight).
    """

    scale: FloatArray
    covariance: FloatArray
    flights: list[dict[str, Any]] = field(default_factory=list)
    note: str = ""
    consistency: dict[str, dict[str, float]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.scale = np.asarray(self.scale, dtype=float).reshape(3)
        self.covariance = np.asarray(self.covariance, dtype=float).reshape(3, 3)

    @property
    def sigma(self) -> FloatArray:
        """1-sigma of each axis's remaining relative error (the filter's prior)."""
        return np.sqrt(np.clip(np.diag(self.covariance), 0.0, None))


def check_calibration(scale: Any, covariance: Any, path: Any = None) -> tuple[FloatArray, FloatArray]:
    """The factors and covariance as arrays, or :class:`InputError` naming the bad one."""
    try:
        s = np.asarray(scale, dtype=float)
        c = np.asarray(covariance, dtype=float)
    except (TypeError, ValueError):
        raise InputError("calibration values are not numbers", path, "calibration_scale") from None
    if s.shape != (3,) or not np.all(np.isfinite(s)) or np.any(s <= 0):
        raise InputError("needs three finite factors > 0 (drag, side, lift)", path, "calibration_scale")
    if c.shape != (3, 3) or not np.all(np.isfinite(c)):
        raise InputError("needs a finite 3 x 3 matrix (drag, side, lift)", path, "calibration_covariance")
    if not np.allclose(c, c.T, rtol=1e-9, atol=1e-15):
        raise InputError("is not symmetric", path, "calibration_covariance")
    if np.min(np.linalg.eigvalsh(c)) < -1e-12 * max(1.0, float(np.max(np.abs(c)))) or np.any(np.diag(c) <= 0):
        raise InputError("is not positive definite", path, "calibration_covariance")
    return s, c


def fuse_flights(
    means: Any, covariances: Any, prior_mean: Any, prior_covariance: Any
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Combine per-flight posteriors of a shared parameter that all started from one prior.

    Each flight ``i`` gives a Gaussian posterior ``N(m_i, P_i)`` of the ADB error ``k``
    (3,), computed from the common prior ``N(m_0, P_0)`` and that flight's data. When the
    flights' data are independent given ``k`` (their wind errors, turbulence and sensor
    noise independent from flight to flight), the joint posterior is Gaussian with

        P^-1     = P_0^-1 + sum_i (P_i^-1 - P_0^-1)
        P^-1 m   = P_0^-1 m_0 + sum_i (P_i^-1 m_i - P_0^-1 m_0)

    (Bayes' rule with the prior counted once; the "information filter" form of a
    distributed fusion, e.g. Bar-Shalom, Li & Kirubarajan 2001, Sec. 8.8). A flight that
    taught nothing about an axis (``P_i = P_0`` there) adds nothing. Each flight's
    information gain ``P_i^-1 - P_0^-1`` is clipped to positive semidefinite: a filter whose
    stated covariance grew above its prior (a random walk, a re-opened covariance) is
    counted as no information on those directions, never as negative.

    Parameters
    ----------
    means, covariances
        ``(F, 3)`` and ``(F, 3, 3)``: the flights' end-of-flight estimates and covariances.
    prior_mean, prior_covariance
        ``(3,)`` and ``(3, 3)``: the prior every flight started from.

    Returns
    -------
    mean, covariance, clipped
        The fused ``(3,)`` estimate, its ``(3, 3)`` covariance and, per flight, the sum of
        the negative eigenvalues clipped from its information gain (0: none).
    """
    m = np.atleast_2d(np.asarray(means, dtype=float))
    P = np.asarray(covariances, dtype=float).reshape(m.shape[0], m.shape[1], m.shape[1])
    m0 = np.asarray(prior_mean, dtype=float)
    P0 = np.asarray(prior_covariance, dtype=float)
    I0 = _inverse(P0)
    info = I0.copy()
    vec = I0 @ m0
    clipped = np.zeros(m.shape[0])
    for i in range(m.shape[0]):
        Ii = _inverse(P[i])
        gain = Ii - I0
        w, V = np.linalg.eigh(0.5 * (gain + gain.T))
        clipped[i] = float(-np.sum(w[w < 0]))
        gain_psd = (V * np.clip(w, 0.0, None)) @ V.T
        info += gain_psd
        # the flight's information vector, less the prior's, along the kept directions
        vec += gain_psd @ _likelihood_mean(Ii, m[i], I0, m0, gain_psd)
    cov = _inverse(info)
    return cov @ vec, 0.5 * (cov + cov.T), clipped


def _likelihood_mean(
    Ii: FloatArray, mi: FloatArray, I0: FloatArray, m0: FloatArray, gain: FloatArray
) -> FloatArray:
    """The mean of a flight's likelihood, ``(P_i^-1 - P_0^-1)^+ (P_i^-1 m_i - P_0^-1 m_0)``,
    on the directions its information gain keeps (pseudo-inverse elsewhere)."""
    return np.asarray(np.linalg.pinv(gain, rcond=1e-10, hermitian=True) @ (Ii @ mi - I0 @ m0), dtype=float)


def _inverse(P: FloatArray) -> FloatArray:
    P = 0.5 * (P + P.T)
    return np.asarray(np.linalg.inv(P), dtype=float)


def scale_function_name(axis: str) -> str:
    """The ADB function holding the scale factor of ``axis`` (drag, side, lift)."""
    return FUNCTION_PREFIX + axis


def current_scale(vehicle: Any) -> FloatArray:
    """The factors already applied to the vehicle's coefficients (ones for an uncalibrated ADB)."""
    cal = getattr(vehicle, "calibration", None)
    return np.ones(3) if cal is None else np.asarray(cal.scale, dtype=float).copy()


def apply_scale_factors(vehicle: Any, calibration: AdbCalibration) -> Any:
    """A new vehicle whose drag, side-force and lift coefficients are ``calibration.scale``
    times the source ADB's, carrying ``calibration`` (the input vehicle is not changed).

    Each force term of axis ``a`` becomes ``vairdata/calibration/<axis> * term`` (the
    function a ``product`` of the factor's function and the term's own expression), exactly
    as the simulator scales a JSBSim aircraft's axis (every function of the axis times the
    factor; :func:`vairdata.simulation.jsbsim_flight.truth_aircraft_xml`). For a wind-axis
    ADB this scales the wind-axis coefficients; the filter's errors are on stability axes:
    the two differ by the sideslip rotation, a second-order difference at the small
    sideslip of a calibration flight. An induced drag that reads ``aero/cl-squared`` follows
    the corrected lift. A vehicle already calibrated gets its factors replaced (they are
    totals over the source ADB), not stacked.
    """
    from vairdata.aero.expr import Const, FuncRef, Op
    from vairdata.aero.vehicle import Vehicle

    if vehicle.force_frame not in SCALABLE_FRAMES:
        raise InputError(
            f"the ADB's force frame is {vehicle.force_frame!r}: scale factors on drag, side force and lift "
            f"are applied to ADBs whose terms are drag, side force and lift ({', '.join(SCALABLE_FRAMES)})",
            None, "force_frame",
        )  # fmt: skip
    check_calibration(calibration.scale, calibration.covariance)
    functions = dict(vehicle.functions)
    names = {scale_function_name(a) for a in AXES}
    for axis, factor in zip(AXES, calibration.scale, strict=True):
        functions[scale_function_name(axis)] = Const(float(factor))
    for term in vehicle.terms:
        name = str(term["name"])
        expr = functions[name]
        ref = FuncRef(scale_function_name(AXES[int(term["axis"])]))
        already = (
            isinstance(expr, Op)
            and expr.op == "product"
            and any(isinstance(a, FuncRef) and a.name in names for a in expr.args)
        )
        if not already:
            functions[name] = Op("product", (ref, expr))
    out = Vehicle(
        name=vehicle.name,
        reference_area_m2=vehicle.reference_area_m2,
        span_m=vehicle.span_m,
        chord_m=vehicle.chord_m,
        mass_kg=vehicle.mass_kg,
        force_frame=vehicle.force_frame,
        term_scale=vehicle.term_scale,
        terms=[dict(t) for t in vehicle.terms],
        functions=functions,
        tables=vehicle.tables,
        controls=vehicle.control_properties,
        others=vehicle.other_inputs,
        source=vehicle.source,
        mass_note=vehicle.mass_note,
    )
    out.calibration = calibration
    return out


# ----------------------------------------------------------------------------- file layout
#: NetCDF names of a calibration in an ADB file (additive to format ``vairdata-adb-1``).
SCALE_VAR = "calibration_scale"
COVARIANCE_VAR = "calibration_covariance"
AXIS_DIM = "calibration_axis"
AXIS_DIM_2 = "calibration_axis_2"
FLIGHTS_ATTR = "calibration_flights"
NOTE_ATTR = "calibration_note"
CONSISTENCY_ATTR = "calibration_consistency"


def to_variables(cal: AdbCalibration) -> tuple[dict[str, Any], dict[str, Any]]:
    """The calibration's NetCDF variables (``name -> (dims, values, attrs)``) and global attributes."""
    variables = {
        SCALE_VAR: ((AXIS_DIM,), cal.scale, {
            "units": "1", "long_name": "factors applied to the source ADB's drag, side-force and lift "
            "coefficients (the functions vairdata/calibration/<axis>)"}),
        COVARIANCE_VAR: ((AXIS_DIM, AXIS_DIM_2), cal.covariance, {
            "units": "1", "long_name": "covariance of the remaining relative errors of the corrected "
            "coefficients (the filter's aero-error states k_x, k_y, k_z); its diagonal is the filter's "
            "prior sigma_aero_scale^2"}),
    }  # fmt: skip
    attrs = {
        FLIGHTS_ATTR: json.dumps(cal.flights, separators=(",", ":")),
        NOTE_ATTR: cal.note,
        CONSISTENCY_ATTR: json.dumps(cal.consistency, separators=(",", ":")),
    }
    return variables, attrs


def from_variables(ds: Any, path: Any = None) -> AdbCalibration | None:
    """The calibration of an ADB dataset, ``None`` if it has none; bad values are :class:`InputError`."""
    if SCALE_VAR not in ds.variables and COVARIANCE_VAR not in ds.variables:
        return None
    for name in (SCALE_VAR, COVARIANCE_VAR):
        if name not in ds.variables:
            raise InputError("a calibrated ADB needs both calibration_scale and calibration_covariance",
                             path, name)  # fmt: skip
    scale, cov = check_calibration(ds[SCALE_VAR].values, ds[COVARIANCE_VAR].values, path)
    raw = ds.attrs.get(FLIGHTS_ATTR, "[]")
    try:
        flights = json.loads(raw)
    except (json.JSONDecodeError, TypeError, RecursionError):
        raise InputError("attribute is not valid JSON", path, FLIGHTS_ATTR) from None
    if not isinstance(flights, list):
        raise InputError("must be a JSON list", path, FLIGHTS_ATTR)
    try:
        agree = json.loads(ds.attrs.get(CONSISTENCY_ATTR, "{}"))
    except (json.JSONDecodeError, TypeError, RecursionError):
        raise InputError("attribute is not valid JSON", path, CONSISTENCY_ATTR) from None
    if not isinstance(agree, dict):
        raise InputError("must be a JSON object", path, CONSISTENCY_ATTR)
    return AdbCalibration(scale, cov, flights, str(ds.attrs.get(NOTE_ATTR, "")), agree)


def check_functions(vehicle: Any, cal: AdbCalibration, path: Any = None) -> None:
    """The ADB's ``vairdata/calibration/<axis>`` functions hold the recorded factors."""
    from vairdata.aero.expr import Const

    for axis, factor in zip(AXES, cal.scale, strict=True):
        expr = vehicle.functions.get(scale_function_name(axis))
        if not isinstance(expr, Const) or not np.isclose(expr.value, factor, rtol=1e-12, atol=0.0):
            raise InputError(
                f"the function {scale_function_name(axis)} does not hold the recorded factor {factor:.6g}",
                path, SCALE_VAR,
            )  # fmt: skip
