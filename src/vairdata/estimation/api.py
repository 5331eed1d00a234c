"""Python API of the estimators.

>>> from vairdata.io.flight_log import read_flight_log          # doctest: +SKIP
>>> from vairdata.io.forecast import open_forecast
>>> from vairdata.aero import load_vehicle
>>> from vairdata.estimation import estimate, evaluate
>>> est = estimate(read_flight_log("run1/flight.nc"), open_forecast("run1/forecast.grib2"),
...                load_vehicle("X15"), method="ekf")
>>> evaluate(est, truth)["alpha"]["rms"]
"""

from __future__ import annotations

import logging
import time as _time
from typing import Any, Literal

import numpy as np
import xarray as xr
from numpy.typing import NDArray

from vairdata.errors import InputError
from vairdata.estimation import state as st
from vairdata.estimation.airdata import AIR_COLUMNS, OUTPUTS, air_data_dataset, tas_from_states
from vairdata.estimation.basic import algebraic_tas
from vairdata.estimation.config import FilterConfig
from vairdata.estimation.health import screen
from vairdata.estimation.inputs import MAX_FRAME_RATE, FlightInputs, prepare_inputs
from vairdata.estimation.layout import Q_GAP, Q_LOW_TAS, Q_MISSING, U_ALT, U_TSIG, U_TURB
from vairdata.estimation.run import CompiledModel, EkfRun, compiling, input_matrix, run_filter
from vairdata.estimation.smoother import rts_smooth

FloatArray = NDArray[np.float64]
log = logging.getLogger(__name__)
Method = Literal["ekf", "smoother", "basic", "zero-wind"]
METHODS: tuple[str, ...] = ("ekf", "smoother", "basic", "zero-wind")


def _states_to_tas(x: FloatArray, P: FloatArray, U: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Body TAS vector (N, 3) and covariance (N, 3, 3) from filter states (Eq. 15-16)."""
    with compiling():
        return tas_from_states(np.ascontiguousarray(x), np.ascontiguousarray(P), np.ascontiguousarray(U))


def _filter_dataset(
    inp: FlightInputs,
    U: FloatArray,
    config: FilterConfig,
    run: EkfRun,
    x: FloatArray,
    P: FloatArray,
    method: str,
    tas_shift: FloatArray | None = None,
    tas_cov_shift: FloatArray | None = None,
) -> xr.Dataset:
    tas_b, P_tas = _states_to_tas(x, P, U)
    if tas_shift is not None:
        tas_b = tas_b + tas_shift
    if tas_cov_shift is not None:
        # The smoother's variance reduction (negative semidefinite) on the consider filter's
        # covariance, kept positive definite: no eigenvalue below 1 % of the filter's.
        P_new = P_tas + tas_cov_shift
        P_new = 0.5 * (P_new + np.swapaxes(P_new, 1, 2))
        w, Q = np.linalg.eigh(P_new)
        floor = 1e-2 * np.linalg.eigvalsh(P_tas)[:, :1]
        P_tas = np.einsum("kij,kj,klj->kil", Q, np.maximum(w, floor), Q)
    wind_n = inp.wind_n + x[:, st.DELTA_N]
    wind_e = inp.wind_e + x[:, st.DELTA_E]
    std = np.sqrt(np.clip(np.diagonal(P, axis1=1, axis2=2), 0.0, None))
    extra = _filter_extra(run.quality, run.nis, run.innovation, run.innovation_std, x, std, config)
    ds = air_data_dataset(
        inp.time, tas_b, P_tas, wind_n, wind_e, std[:, st.DELTA_N], std[:, st.DELTA_E], inp.temperature,
        inp.pressure, inp.temperature_sigma, method, attrs=dict(inp.attrs), extra=extra,
    )
    ds = ds.assign_coords(measurement=("measurement", list(st.MEAS_NAMES)))
    return _turn_back(ds, inp.wander)


def _filter_extra(
    quality: Any, nis: FloatArray, innovation: FloatArray, innovation_std: FloatArray, x: FloatArray,
    std: FloatArray, config: FilterConfig,
) -> dict[str, Any]:  # fmt: skip
    """The filters' variables beyond the air data: quality, NIS, innovations, error states."""
    extra: dict[str, Any] = {
        "quality": (("time",), quality.astype(np.int32), {
            "units": "1", "long_name": "bit flags: 1 velocity gated, 2 force gated, 4 low TAS, "
            "8 measurement missing, 16 divergence recovery, 32 after a data gap, 64 accelerometer axis "
            "frozen (0: all good)"}),
        "nis_velocity": (("time",), nis[:, 0], {"units": "1", "dof": 3, "long_name":
                         "NIS of the INS velocity (chi-square, dof: its finite axes, 3 when all are)"}),
        "nis_force": (("time",), nis[:, 1], {"units": "1", "dof": 3, "long_name":
                      "NIS of the specific force (chi-square, dof: its finite axes, 3 when all are)"}),
        "innovation": (("time", "measurement"), innovation, {"units": "m/s; m/s^2",
                       "long_name": "forward-pass innovations (v_n v_e v_d f_x f_y f_z)"}),
        "innovation_std": (("time", "measurement"), innovation_std, {"units": "m/s; m/s^2",
                           "long_name": "predicted 1-sigma of the innovations, sqrt diag(H P H^T + R)"}),
    }
    names = st.StateLayout.of(config).names
    ads_units = {"ads_b_alpha": "rad", "ads_b_beta": "rad", "ads_b_pt": "Pa", "ads_vane_alpha": "rad",
                 "ads_vane_beta": "rad", "ads_vane_rate_alpha": "rad/s",
                 "ads_vane_rate_beta": "rad/s"}  # fmt: skip
    for i, name in enumerate(names):
        if name.startswith(("delta_", "k_", "e_", "b_", "ads_")):
            units = ads_units.get(name, "1") if name.startswith("ads_") else {"k": "1", "b": "m/s^2"}.get(
                name[0], "m/s")  # fmt: skip
            extra[f"state_{name}"] = (("time",), x[:, i], {"units": units, "long_name": f"state {name}"})
            extra[f"state_{name}_std"] = (
                ("time",), std[:, i], {"units": units, "long_name": f"1-sigma {name}"}
            )
    return extra


def estimate(
    flight: xr.Dataset,
    forecast: Any,
    vehicle: Any,
    method: Method | str = "ekf",
    config: FilterConfig | None = None,
) -> xr.Dataset:
    """Estimate the air data of a flight (paper Sec. II and IV).

    Parameters
    ----------
    flight
        Flight log (contract names; ``read_flight_log``).
    forecast
        Forecast field (``open_forecast``), or ``None`` for the standard atmosphere
        with zero wind.
    vehicle
        Vehicle (``load_vehicle``) or a vehicle name/path.
    method
        ``ekf`` (advanced VAD), ``smoother`` (EKF + RTS), ``basic`` (V_NED - W_forecast)
        or ``zero-wind`` (V_NED).
    config
        Filter settings (default: :class:`FilterConfig`, with a calibrated vehicle's
        aero-error prior, :meth:`FilterConfig.with_adb_prior`).

    Returns
    -------
    xarray.Dataset
        Contract "Estimate" variables with 1-sigma companions, ``quality``, and for the
        filters the NIS, innovations and the wind-error and aero-error states;
        ``attrs['method']``.
    """
    if method not in METHODS:
        raise InputError(f"unknown method {method!r} (ekf|smoother|basic|zero-wind)", field="method")
    if isinstance(vehicle, str):
        from vairdata.aero import load_vehicle

        vehicle = load_vehicle(vehicle)
    # a calibrated ADB (``vairdata adb calibrate``) sets the default aero-error prior
    config = config if config is not None else FilterConfig().with_adb_prior(vehicle)
    if method in ("ekf", "smoother"):
        _warn_below_documented_rate(flight)
    if config.ads_fuse and method != "ekf":
        raise InputError(f"the ADS is fused by the ekf method only, not {method!r}", field="ads_fuse")
    if method == "ekf":
        return _estimate_compact(flight, forecast, vehicle, config)
    inp = prepare_inputs(flight, forecast, vehicle, config)
    # Frozen accelerometer axes withheld, data gaps found (docs/reliability.md).
    f_screened, health_bits = screen(inp.time, inp.f_meas, config.frozen_window_s)
    if method in ("basic", "zero-wind"):
        use = method == "basic"
        sig = (  # the forecast's wind-error RMS (grown above its top), else the climatology's
            (inp.wind_sigma[1] * inp.wind_sigma_scale, inp.wind_sigma[0] * inp.wind_sigma_scale)
            if use
            else (np.full(inp.time.shape, config.climatological_wind_sigma),) * 2
        )
        tas_b, P_tas, wn, we = algebraic_tas(
            inp, use, sig, config.sigma_v_meas, config.sigma_ins_v0, config.sigma_accel_bias
        )
        quality = np.where(np.linalg.norm(tas_b, axis=1) < config.tas_min, Q_LOW_TAS, 0).astype(np.int32)
        # Never NaN silently: where the INS velocity is missing (a dropout) the algebraic
        # estimate is NaN, and flagged.
        quality[~np.all(np.isfinite(inp.v_meas), axis=1)] |= Q_MISSING
        quality |= health_bits & Q_GAP
        flags = "bit flags: 4 low TAS, 8 INS velocity missing (estimate NaN), 32 after a data gap"
        extra = {"quality": (("time",), quality, {"units": "1", "long_name": flags})}
        return _turn_back(air_data_dataset(
            inp.time, tas_b, P_tas, wn, we, sig[0], sig[1],
            inp.temperature, inp.pressure, inp.temperature_sigma, method, attrs=dict(inp.attrs),
            extra=extra,
        ), inp.wander)
    inp.f_meas = f_screened
    model = CompiledModel(vehicle, config, inp.wind_sigma, inp.wind_scale_m)
    U = input_matrix(inp, model.control_names)
    consider = config.aero_error and any(config.aero_consider_axes)
    if config.turbulence_fit and config.turbulence_sigma is None:
        _fit_turbulence(inp, U, model, config)
    U[:, U_TURB] = inp.turb_sigma
    run = run_filter(model, inp.time, U, inp.v_meas, inp.f_meas, keep=(method == "smoother" and not consider))
    run.quality = (run.quality | health_bits).astype(np.int32)
    if method == "smoother" and consider:
        shift, cov_shift = _consider_smoother(inp, U, config, vehicle, run)
        return _filter_dataset(
            inp, U, config, run, run.x, run.P, method, tas_shift=shift, tas_cov_shift=cov_shift
        )
    if method == "smoother":
        xs, Ps = rts_smooth(run)
        return _filter_dataset(inp, U, config, run, xs, Ps, method)
    return _filter_dataset(inp, U, config, run, run.x, run.P, method)


#: Lowest sample rate (Hz) whose 1-sigma bounds were measured as at 100 Hz on the built-in
#: missions (docs/reliability.md, "Sample rates"); below it ``estimate`` warns.
DOCUMENTED_RATE_HZ = 20.0


def _warn_below_documented_rate(flight: xr.Dataset) -> None:
    t = np.asarray(flight["time"].values, dtype=float) if "time" in flight.variables else np.zeros(0)
    if t.size < 3 or not np.all(np.isfinite(t)):
        return
    step = float(np.median(np.diff(t)))
    if step > 0 and 1.0 / step < DOCUMENTED_RATE_HZ * (1.0 - 1e-6):
        src = flight.encoding.get("source") or flight.attrs.get("source_path") or "flight log"
        log.warning(
            "%s: sampled at %.3g Hz, below %g Hz: the estimate is about as accurate (RMS), but its "
            "1-sigma bounds may be too narrow (5-10 Hz: 82-88 %% of the samples inside 2 sigma in one "
            "of six runs of the built-in missions; docs/reliability.md, 'Sample rates')",
            src, 1.0 / step, DOCUMENTED_RATE_HZ,
        )  # fmt: skip


def _fit_turbulence(inp: FlightInputs, U: FloatArray, model: CompiledModel, config: FilterConfig) -> None:
    """The Dryden intensity fitted to the log (covariance matching, docs/estimation.md): sets
    ``inp.turb_sigma`` and the fit's attributes in ``inp.attrs``."""
    inp.turb_sigma, fit_attrs, _ = _fitted_sigma(
        model, inp.time, U, inp.v_meas, inp.f_meas, inp.turb_sigma, inp.alt, config
    )
    inp.attrs = {**inp.attrs, **fit_attrs}


def _fitted_sigma(
    model: CompiledModel, time: FloatArray, U: FloatArray, v_meas: FloatArray, f_meas: FloatArray,
    turb_sigma: FloatArray, alt: FloatArray, config: FilterConfig,
) -> tuple[FloatArray, dict[str, object], int]:  # fmt: skip
    """The fitted Dryden intensity per sample, the fit's attributes and its number of filter
    passes. The root search filters block means at ``turbulence_fit.FIT_RATE_HZ``, a few
    passes at the log's own rate refine its root (the module's docstring says why); the
    intensity returned is per sample of the whole log."""
    from vairdata.estimation.batch import FitPasses
    from vairdata.estimation.turbulence_fit import (
        applied_scale,
        bounded_sigma,
        class_sigma,
        fit_decimation,
        fit_turbulence_scale,
        heavier_class_sigma,
    )

    passes = FitPasses(model, time, U, v_meas, f_meas, fit_decimation(time))
    full = FitPasses(model, time, U, v_meas, f_meas, 1)
    sel = passes.sel
    fitted, _ = fit_turbulence_scale(passes, turb_sigma[sel], config.turbulence_sigma_min, (full, turb_sigma))
    turbulence_scale = applied_scale(fitted)
    fit_attrs: dict[str, object] = {"turbulence_scale_fitted": float(fitted)}
    # A log far above the configured class may hold the next heavier class's shape.
    switched = heavier_class_sigma(passes, alt[sel], config, fitted, (full, alt))
    if switched is not None:
        _, heavier, fitted_heavier = switched
        turb_sigma = class_sigma(alt, heavier, fitted_heavier, config.turbulence_sigma_min)
        turbulence_class: str = heavier
        turbulence_scale = applied_scale(fitted_heavier)
        fit_attrs["turbulence_scale_heavier_fitted"] = fitted_heavier
    else:
        turbulence_class = config.turbulence_severity
        if turbulence_scale != 1.0:
            turb_sigma = bounded_sigma(turb_sigma * turbulence_scale, config.turbulence_sigma_min)
    fit_attrs.update(turbulence_class=turbulence_class, turbulence_scale=float(turbulence_scale))
    log.debug("turbulence fit: %d passes on %d-sample block means, %d at the log's rate",
              passes.count, passes.k, full.count)  # fmt: skip
    return turb_sigma, fit_attrs, passes.count + full.count


#: Samples of the log whose model inputs are computed at a time by the ``ekf`` method.
INPUT_CHUNK = 60000


def _estimate_compact(
    flight: xr.Dataset, forecast: Any, vehicle: Any, config: FilterConfig, chunk: int = INPUT_CHUNK
) -> xr.Dataset:
    """``estimate(method="ekf")`` in memory that grows with the output only.

    The same filter, screening and turbulence fit as the smoother's forward pass, but the
    model inputs are computed ``chunk`` samples at a time into one compact input matrix, and
    every pass (the turbulence fit's search on 20 Hz block means and its refinement at the
    log's rate, :class:`~vairdata.estimation.batch.FitPasses`; the final one) stores only the
    state, the diagonal of its covariance and the per-sample rows
    of the output (:func:`vairdata.estimation.batch.filter_output`), never the (N, n, n)
    covariances: about 1 kB per sample in all (a 3-hour 100 Hz log: about 1 GB), against
    3 kB per sample for the covariances alone before.
    """
    from vairdata.estimation import batch

    if forecast is None:
        from vairdata.io.forecast import open_forecast

        forecast = open_forecast(None)
    w0 = _time.perf_counter()
    run, attrs = batch.prepare_run_chunked(flight, forecast, vehicle, config, chunk)
    run.f_meas, health_bits = screen(run.time, run.f_meas, config.frozen_window_s)
    model = CompiledModel(vehicle, config, run.wind_sigma, run.wind_scale_m)
    w1 = _time.perf_counter()
    n_passes = 0
    if config.turbulence_fit and config.turbulence_sigma is None:
        turb, fit_attrs, n_passes = _fitted_sigma(
            model, run.time, run.U, run.v_meas, run.f_meas, run.U[:, U_TURB].copy(), run.U[:, U_ALT].copy(),
            config,
        )  # fmt: skip
        run.U[:, U_TURB] = turb
        attrs.update(fit_attrs, turbulence_fit_passes=n_passes)
    w2 = _time.perf_counter()
    out = batch.filter_output(model, run)
    log.debug("ekf of %d samples: inputs %.2f s, turbulence fit %d passes %.2f s, final pass %.2f s",
              run.time.size, w1 - w0, n_passes, w2 - w1, _time.perf_counter() - w2)  # fmt: skip
    # the inputs are not needed any more: free them before the output is assembled (its peak)
    nu = run.U.shape[1]
    sigma_temperature = run.U[:, U_TSIG].copy()
    run.U, run.v_meas, run.f_meas = np.empty((0, nu)), np.empty((0, 3)), np.empty((0, 3))
    col = {name: i for i, name in enumerate(OUTPUTS)}
    quality = (out.air[:, col["quality"]].astype(np.int32) | health_bits).astype(np.int32)
    air = out.air
    rows = np.ascontiguousarray(air[:, [col[c] for c in AIR_COLUMNS]])
    std = np.sqrt(np.clip(out.P_diag, 0.0, None, out=out.P_diag), out=out.P_diag)  # in place
    fused = out.ads_quality is not None
    extra = _filter_extra(quality, out.nis[:, :2], out.innovation[:, :6], out.innovation_std[:, :6], out.x,
                          std, config)  # fmt: skip
    if fused:
        extra.update(_ads_extra(out, run.ads))
    ds = air_data_dataset(
        run.time, out.tas_body, None, air[:, col["wind_n"]], air[:, col["wind_e"]], air[:, col["wind_n_std"]],
        air[:, col["wind_e_std"]], air[:, col["temperature"]], air[:, col["pressure"]],
        sigma_temperature, "ekf", attrs=attrs, extra=extra, rows=rows,
    )  # fmt: skip
    if fused:
        _ads_results(ds, out, run.ads)
    return _turn_back(ds.assign_coords(measurement=("measurement", list(st.MEAS_NAMES))), run.wander)


def _ads_extra(out: Any, ads: Any) -> dict[str, Any]:
    """The fused ADS units' NIS and innovations (``--air-data fuse``)."""
    from vairdata.io.variables import ADS_COLUMNS

    units = {"alpha_meas": "rad", "beta_meas": "rad", "pt_meas": "Pa", "ps_meas": "Pa"}
    extra: dict[str, Any] = {}
    for i, c in enumerate(ADS_COLUMNS):
        if not np.any(np.isfinite(ads[:, i])):
            continue
        extra[f"nis_{c}"] = (("time",), out.nis[:, 2 + i], {"units": "1", "dof": 1, "long_name":
                             f"NIS of {c} (NaN: not fused at that sample)"})  # fmt: skip
        extra[f"innovation_{c}"] = (("time",), out.innovation[:, 6 + i], {"units": units[c],
                                    "long_name": f"innovation of {c}, measured - predicted"})  # fmt: skip
        extra[f"innovation_std_{c}"] = (("time",), out.innovation_std[:, 6 + i], {
            "units": units[c], "long_name": f"predicted 1-sigma of the innovation of {c}"})  # fmt: skip
    return extra


def _ads_results(ds: xr.Dataset, out: Any, ads: Any) -> None:
    """``ads_quality`` and ``ads_fault_time_<column>`` of the fused filter (ads_monitor's outputs)."""
    from vairdata.estimation.ads_monitor import ADS_BITS, write_ads_results
    from vairdata.io.variables import ADS_COLUMNS

    t = np.asarray(ds["time"].values, dtype=float)
    q = out.ads_quality
    faults: dict[str, tuple[float, str | None]] = {}
    checked: dict[str, int] = {}
    for i, c in enumerate(ADS_COLUMNS):
        if not np.any(np.isfinite(ads[:, i])):
            continue
        checked[c] = int(np.isfinite(out.nis[:, 2 + i]).sum())
        on = (q & ADS_BITS[c]) != 0
        if on[-1]:  # excluded for good: from the last time the bit was set (a vane's may be provisional)
            start = int(np.flatnonzero(~on)[-1]) + 1 if not on.all() else 0
            faults[c] = (float(t[start] - t[0]), "innovation")
    write_ads_results(ds, q, faults, checked, "fuse")


def _turn_back(ds: xr.Dataset, alpha: FloatArray | None) -> xr.Dataset:
    """Horizontal outputs from the filter's wander-azimuth frame (near a pole,
    :func:`vairdata.estimation.inputs.wander_angle`) back to north and east.

    The compact pass keeps the variances of the two components, not their covariance, so a
    turned component's 1-sigma is bounded: ``sigma_n <= |cos a| sigma_x + |sin a| sigma_y``.
    """
    if alpha is None:
        return ds
    c, s = np.cos(alpha), np.sin(alpha)

    def pair(x: FloatArray, y: FloatArray) -> tuple[FloatArray, FloatArray]:
        return c * x - s * y, s * x + c * y

    def std_pair(x: FloatArray, y: FloatArray) -> tuple[FloatArray, FloatArray]:
        return np.abs(c) * x + np.abs(s) * y, np.abs(s) * x + np.abs(c) * y

    def turn(n: str, e: str, fn: Any) -> None:
        if n in ds and e in ds:
            a, b = fn(ds[n].values, ds[e].values)
            ds[n] = (ds[n].dims, a, ds[n].attrs)
            ds[e] = (ds[e].dims, b, ds[e].attrs)

    turn("wind_n", "wind_e", pair)
    turn("wind_n_std", "wind_e_std", std_pair)
    turn("state_delta_n", "state_delta_e", pair)
    turn("state_delta_n_std", "state_delta_e_std", std_pair)
    for name, fn in (("innovation", pair), ("innovation_std", std_pair)):
        if name in ds:
            v = np.array(ds[name].values, copy=True)
            v[:, 0], v[:, 1] = fn(v[:, 0], v[:, 1])
            ds[name] = (ds[name].dims, v, ds[name].attrs)
    ds.attrs["horizontal_frame"] = (
        f"wander azimuth near a pole (the filter's frame turns at most {MAX_FRAME_RATE:g} rad/s): winds, "
        f"wind-error states and velocity innovations turned back to north/east, their 1-sigma bounded; "
        f"largest azimuth {np.degrees(np.max(np.abs(alpha))):.1f} deg"
    )
    return ds


def _consider_smoother(
    inp: FlightInputs, U: FloatArray, config: FilterConfig, vehicle: Any, run13: EkfRun
) -> tuple[FloatArray, FloatArray]:
    """Smoothing correction of the body TAS vector for a filter with consider aero states.

    An RTS pass straight over a consider (Schmidt) forward pass was found unstable (alpha
    errors of 1.8 deg on dtft1 with a 10 % consider prior). So the smoother runs a second
    forward pass in which every aero axis is estimated under the filter's own prior (the
    consider axes too), smooths it (RTS) and adds its correction ``x_smoothed -
    x_filtered``, mapped to the body TAS vector, to the consider EKF's output; the stated
    covariance is the consider EKF's plus that pass's change of covariance (the variance it
    removes), floored at 1 % of the filter's. Returns the ``(N, 3)`` shift of ``tas_body``
    and the ``(N, 3, 3)`` change of its covariance.

    Until 22 Dec 2026 the second pass conditioned the consider axes on the ADB (their prior
    ~0): its correction then assumed an exact lift, and on flights whose lift was off it
    doubled the smoother's Mach error (docs/notes/2026-12-22-consider-smoother-pass.md).
    """
    cfg_s = config.replace(aero_error_mode="estimate")
    model_s = CompiledModel(vehicle, cfg_s, inp.wind_sigma, inp.wind_scale_m)
    run_s = run_filter(model_s, inp.time, U, inp.v_meas, inp.f_meas, keep=True)
    xs, Ps = rts_smooth(run_s)
    tas_s, P_s = _states_to_tas(xs, Ps, U)
    tas_f, P_f = _states_to_tas(run_s.x, run_s.P, U)
    return tas_s - tas_f, P_s - P_f
