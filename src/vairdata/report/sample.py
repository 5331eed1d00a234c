"""A synthetic run directory from analytic curves, to try and test the report.

:func:`write_sample_run` writes ``flight.nc``, ``truth.nc`` and ``estimate_<method>.nc``
files that follow the data contract (names, units, CF time) without any simulation: a
drop from 20 km that speeds up to about Mach 1 and slows down, with vanes that ring at
low airspeed. The curves are not physics, only plausible shapes; each estimate is truth
plus Gaussian noise of its own declared standard deviation, so about 95 % of its samples
lie within 2 sigma. Every random draw comes from a ``numpy.random.Generator`` seeded by
``seed``.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np
import xarray as xr

from vairdata.constants import DEG_TO_RAD, G0
from vairdata.io.variables import CONTROL_UNITS, FLIGHT_LOG_OPTIONAL, FLIGHT_LOG_REQUIRED

TIME_ORIGIN = "2007-02-24T10:00:00Z"
_UNITS = {
    "alpha": "rad", "beta": "rad", "mach": "1", "tas": "m/s", "wind_n": "m/s", "wind_e": "m/s",
    "wind_d": "m/s", "temperature": "K", "pressure": "Pa", "qbar": "Pa", "total_pressure": "Pa",
    "pressure_altitude": "m",
}  # fmt: skip
_STD = {"zero-wind": 4.0, "basic": 2.0, "ekf": 1.0, "smoother": 0.7}
"""Scale of each method's error (multiplies the base sigma of each quantity)."""
_BASE_SIGMA = {
    "alpha": 0.3 * DEG_TO_RAD,
    "beta": 0.3 * DEG_TO_RAD,
    "mach": 0.004,
    "tas": 1.5,
    "wind_n": 2.0,
    "wind_e": 2.0,
}


def _ar1(n: int, rate_hz: float, rng: np.random.Generator, tau: float = 2.0) -> np.ndarray:
    """Unit-variance first-order Gauss-Markov sequence, correlation time ``tau`` s (smooth errors)."""
    phi = np.exp(-1.0 / (rate_hz * tau))
    drive = rng.standard_normal(n) * np.sqrt(1.0 - phi**2)
    out = np.empty(n)
    out[0] = rng.standard_normal()
    for k in range(1, n):
        out[k] = phi * out[k - 1] + drive[k]
    return out


def _time_var(t: np.ndarray, origin: str) -> xr.Variable:
    return xr.Variable("time", t, {"units": f"seconds since {origin}", "calendar": "standard"})


def _dataset(t: np.ndarray, data: dict[str, np.ndarray], origin: str, attrs: dict[str, str]) -> xr.Dataset:
    ds = xr.Dataset(coords={"time": _time_var(t, origin)}, attrs=dict(attrs))
    for name, values in data.items():
        unit = _UNITS.get(name.removesuffix("_std"), "1")
        ds[name] = xr.Variable("time", np.asarray(values, dtype=np.float64), {"units": unit})
    return ds


def _write(ds: xr.Dataset, path: Path) -> None:
    # time stays numeric with its CF units: no decoding on the way out either
    ds.to_netcdf(path, encoding={"time": {"dtype": "float64"}})


def sample_truth(t: np.ndarray) -> dict[str, np.ndarray]:
    """Analytic 'true' curves on ``t`` (s since release): plausible shapes, not physics."""
    s = t / max(float(t[-1]), 1.0)
    tas = 15.0 + 320.0 * np.sin(np.pi * np.clip(s * 1.1, 0.0, 1.0)) ** 1.5 + 5.0 * s
    alt = 20000.0 - 12000.0 * s**1.3
    temperature = 216.65 + 0.004 * np.maximum(11000.0 - alt, 0.0) * 1.6
    pressure = 101325.0 * np.exp(-alt / 7000.0)
    speed_of_sound = np.sqrt(1.4 * 287.05 * temperature)
    mach = tas / speed_of_sound
    alpha = (4.0 + 2.0 * np.sin(2 * np.pi * t / 25.0)) * DEG_TO_RAD
    beta = (0.3 * np.sin(2 * np.pi * t / 17.0) + 0.8 * np.exp(-(((t - 26.0) / 2.5) ** 2))) * DEG_TO_RAD
    wind_n = 8.0 + 6.0 * s
    wind_e = -12.0 + 10.0 * np.sin(np.pi * s)
    return {
        "alpha": alpha, "beta": beta, "mach": mach, "tas": tas,
        "wind_n": wind_n, "wind_e": wind_e, "wind_d": np.zeros_like(t),
        "temperature": temperature, "pressure": pressure, "qbar": 0.7 * pressure * mach**2,
        "alt": alt,
    }  # fmt: skip


def write_sample_run(
    run_dir: str | Path,
    *,
    methods: Iterable[str] = ("zero-wind", "basic", "ekf", "smoother"),
    flight: bool = True,
    truth: bool = True,
    duration: float = 60.0,
    rate_hz: float = 10.0,
    seed: int = 20070224,
    time_origin: str = TIME_ORIGIN,
    estimate_origin: str | None = None,
    flight_format: str = "nc",
) -> Path:
    """Write a contract-conformant synthetic run directory.

    Parameters
    ----------
    run_dir
        Directory to write into (created).
    methods
        Estimates to write, ``estimate_<method>.nc``; ekf carries ``innovation`` (3) with
        ``innovation_std`` and ``nis`` with a ``dof`` attribute; smoother carries the layout
        of ``vairdata.estimation`` (``innovation`` over v_n..f_z in ``"m/s; m/s^2"``,
        ``nis_velocity``, ``nis_force``); both carry ``quality`` bit flags; basic carries
        ``forecast_wind_n``/``forecast_wind_e``.
    flight, truth
        Whether to write ``flight.nc`` and ``truth.nc``.
    duration, rate_hz
        Length (s) and sample rate of the common time axis.
    seed
        Seed of the random generator.
    time_origin
        Origin of the CF time units.
    estimate_origin
        Different origin for the estimates (the same instants, other numbers), to test the
        reader's shift onto a common origin.
    flight_format
        ``"nc"`` (``flight.nc``), or ``"csv"`` / ``"parquet"``: the same log as
        ``flight.csv`` / ``flight.parquet`` with time in seconds, as a real flight's
        log may come.

    Returns
    -------
    Path
        ``run_dir``.
    """
    rng = np.random.default_rng(seed)
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    n = round(duration * rate_hz) + 1
    t = np.arange(n) / rate_hz
    true = sample_truth(t)

    if flight:
        tas = true["tas"]
        ring = np.exp(-t / 6.0) * (30.0 / np.maximum(tas, 30.0))
        alpha_meas = true["alpha"] + 6.0 * DEG_TO_RAD * ring * np.sin(2 * np.pi * 0.9 * t)
        beta_meas = true["beta"] + 4.0 * DEG_TO_RAD * ring * np.sin(2 * np.pi * 1.1 * t + 0.5)
        alpha_meas += rng.normal(0.0, 0.15 * DEG_TO_RAD, n)
        beta_meas += rng.normal(0.0, 0.15 * DEG_TO_RAD, n)
        f_y = G0 * (0.02 * np.sin(2 * np.pi * t / 17.0) + 0.08 * np.exp(-(((t - 26.0) / 2.5) ** 2)))
        data = {
            "lat": np.full(n, 40.0), "lon": np.full(n, 9.5) + 1e-5 * t, "alt": true["alt"],
            "v_n": true["wind_n"] + 0.1 * true["tas"], "v_e": true["wind_e"], "v_d": 0.9 * true["tas"],
            "roll": np.zeros(n), "pitch": -1.2 + 0.01 * t, "yaw": np.full(n, 0.3),
            "p": np.zeros(n), "q": np.full(n, 0.01), "r": np.zeros(n),
            "f_x": -0.5 * G0 * np.ones(n), "f_y": f_y, "f_z": -G0 * (0.2 + 0.01 * t),
            "delta_elevator": np.full(n, -0.05),
            "alpha_meas": alpha_meas, "beta_meas": beta_meas,
            "mach_meas": true["mach"] + rng.normal(0.0, 0.004, n) - 0.01 * (true["mach"] > 0.9),
            "tas_meas": true["tas"] + rng.normal(0.0, 1.0, n),
        }  # fmt: skip
        ds = _dataset(t, {}, time_origin, {"title": "synthetic flight log (vairdata.report.sample)"})
        units = {**FLIGHT_LOG_REQUIRED, **FLIGHT_LOG_OPTIONAL, "delta_elevator": CONTROL_UNITS}
        for name, values in data.items():
            ds[name] = xr.Variable("time", np.asarray(values, dtype=np.float64), {"units": units[name]})
        if flight_format == "nc":
            _write(ds, run_dir / "flight.nc")
        elif flight_format in ("csv", "parquet"):
            frame = ds.reset_coords(drop=True).to_dataframe().reset_index()
            frame["time"] = t
            if flight_format == "csv":
                frame.to_csv(run_dir / "flight.csv", index=False)
            else:
                frame.to_parquet(run_dir / "flight.parquet")
        else:
            raise ValueError(f"flight_format must be nc, csv or parquet, not {flight_format!r}")

    if truth:
        names = (
            "alpha",
            "beta",
            "mach",
            "tas",
            "wind_n",
            "wind_e",
            "wind_d",
            "temperature",
            "pressure",
            "qbar",
        )
        _write(
            _dataset(t, {k: true[k] for k in names}, time_origin, {"title": "synthetic truth"}),
            run_dir / "truth.nc",
        )

    est_origin = estimate_origin or time_origin
    shift = 0.0
    if estimate_origin is not None:
        shift = float(
            (np.datetime64(time_origin.rstrip("Z")) - np.datetime64(estimate_origin.rstrip("Z")))
            / np.timedelta64(1, "s")
        )
    for method in methods:
        scale = _STD.get(method, 1.5)
        data = {}
        for name in ("alpha", "beta", "mach", "tas", "wind_n", "wind_e"):
            # sigma decays from 3x over the first 10 s: filters converge
            sigma = scale * _BASE_SIGMA[name] * (1.0 + 2.0 * np.exp(-t / 3.0))
            data[name] = true[name] + sigma * _ar1(n, rate_hz, rng)
            data[f"{name}_std"] = sigma
        if method == "zero-wind":
            data["wind_n"] = np.zeros(n)
            data["wind_e"] = np.zeros(n)
        data["temperature"] = true["temperature"] + rng.normal(0.0, 0.5, n)
        data["pressure"] = true["pressure"] * (1 + rng.normal(0.0, 1e-3, n))
        data["qbar"] = true["qbar"] * (1 + rng.normal(0.0, 5e-3, n))
        data["total_pressure"] = data["pressure"] + data["qbar"]
        data["pressure_altitude"] = -7000.0 * np.log(data["pressure"] / 101325.0)
        if method == "basic":
            data["forecast_wind_n"] = true["wind_n"] + 1.5
            data["forecast_wind_e"] = true["wind_e"] - 2.0
        ds = _dataset(
            t + shift, data, est_origin, {"method": method, "title": f"synthetic {method} estimate"}
        )
        if method == "ekf":
            # one NIS with its degrees of freedom, innovations with their predicted sigma
            innov_std = np.stack([np.full(n, 0.05), np.full(n, 0.05), np.full(n, 0.08)], axis=1)
            innov = innov_std * rng.standard_normal((n, 3))
            ds = ds.assign_coords(measurement=("measurement", ["f_x", "f_y", "f_z"]))
            ds["innovation"] = xr.Variable(("time", "measurement"), innov, {"units": "m/s^2"})
            ds["innovation_std"] = xr.Variable(("time", "measurement"), innov_std, {"units": "m/s^2"})
            ds["nis"] = xr.Variable(
                "time", np.sum((innov / innov_std) ** 2, axis=1), {"units": "1", "dof": 3}
            )
        if method == "smoother":
            # the layout vairdata.estimation writes: two NIS groups, six innovations, mixed units
            sigma_v, sigma_f = 0.05, 0.08
            innov = np.concatenate(
                [sigma_v * rng.standard_normal((n, 3)), sigma_f * rng.standard_normal((n, 3))], axis=1
            )
            ds = ds.assign_coords(measurement=("measurement", ["v_n", "v_e", "v_d", "f_x", "f_y", "f_z"]))
            ds["innovation"] = xr.Variable(("time", "measurement"), innov, {"units": "m/s; m/s^2"})
            ds["nis_velocity"] = xr.Variable("time", np.sum((innov[:, :3] / sigma_v) ** 2, axis=1))
            ds["nis_force"] = xr.Variable("time", np.sum((innov[:, 3:] / sigma_f) ** 2, axis=1))
        if method in ("ekf", "smoother"):
            quality = np.where(t < 10.0, 4, 0).astype(np.int32) | np.where(np.abs(t - 26.0) < 1.0, 1, 0)
            ds["quality"] = xr.Variable(
                "time", quality.astype(np.int32), {"units": "1", "long_name": "bit flags: 1 gated, 4 low TAS"}
            )
        _write(ds, run_dir / f"estimate_{method}.nc")
    return run_dir


def write_sample_campaign(
    folder: str | Path,
    *,
    runs: int = 20,
    noise_scale: float = 1.0,
    failed_runs: Iterable[int] = (7,),
    seed: int = 20070224,
    duration: float = 60.0,
) -> Path:
    """Write an aggregated synthetic campaign directory (records, campaign.nc, summary.json).

    Each run's record has what :func:`vairdata.montecarlo.runner.run_one` writes, from
    analytic curves instead of a simulation: per method, the error statistics of alpha,
    beta, mach, tas (errors drawn with the method's own sigma, so about 95 % lie within
    2 sigma), the NEES of the air data (3 dof, chi-square), the NIS of the INS velocity
    and of the specific force (3 dof), error samples with the truth's Mach number and
    altitude, and an acceleration-model error spectrum. ``noise_scale`` is the factor by
    which the filter's assumed measurement noise is mistuned: its innovation covariance
    grows by ``noise_scale**2``, so the NIS shrinks by that factor (the NEES and errors are
    left as they are). The runs in ``failed_runs`` are recorded as failed.
    """
    from vairdata.montecarlo.aggregate import aggregate_campaign
    from vairdata.montecarlo.campaign import MANIFEST, write_record

    folder = Path(folder)
    (folder / "runs").mkdir(parents=True, exist_ok=True)
    failed = set(failed_runs)
    step = 0.5
    t = np.arange(15.0, duration + 1e-9, step)
    rate_hz = 1.0 / step
    for i in range(runs):
        rng = np.random.default_rng([seed, i])
        if i in failed:
            write_record(
                folder,
                {
                    "run": i,
                    "seed": i,
                    "status": "failed",
                    "error": f"InputError: synthetic failure of run {i}",
                    "dispersion": {},
                },
            )
            continue
        true = sample_truth(
            np.linspace(0.0, duration, t.size + 30)[30:] * (1.0 + 0.05 * rng.standard_normal())
        )
        metrics: dict[str, dict[str, dict[str, float]]] = {}
        samples: dict[str, dict[str, list[float]]] = {
            "truth": {"time": t.tolist(), "mach": true["mach"].tolist(), "alt": true["alt"].tolist()}
        }
        for method in ("zero-wind", "basic", "ekf", "smoother"):
            metrics[method], samples[method] = {}, {}
            for q in ("alpha", "beta", "mach", "tas"):
                # sigma grows near Mach 1 (the transonic regime), errors follow it
                sigma = (
                    _STD[method] * _BASE_SIGMA[q] * (1.0 + 1.5 * np.exp(-(((true["mach"] - 1.0) / 0.1) ** 2)))
                )
                err = sigma * _ar1(t.size, rate_hz, rng, tau=1.0)
                metrics[method][q] = {
                    "rms": float(np.sqrt(np.mean(err**2))), "max": float(np.max(np.abs(err))),
                    "within_2sigma": float(np.mean(np.abs(err) <= 2 * sigma)), "bias": float(np.mean(err)),
                    "n": int(t.size),
                }  # fmt: skip
                samples[method][q] = err.tolist()
                samples[method][f"{q}_std"] = sigma.tolist()
        consistency = {
            f"nees_{m}": {"dof": 3, "time": t.tolist(), "values": rng.chisquare(3, t.size).tolist()}
            for m in ("ekf", "smoother")
        }
        for name in ("nis_velocity", "nis_force"):
            values = rng.chisquare(3, t.size) / noise_scale**2
            consistency[name] = {"dof": 3, "time": t.tolist(), "values": values.tolist()}
        psd = (0.05 * (1.0 + 0.2 * rng.standard_normal(3))).tolist()
        accel = {"psd": psd, "std": [0.3, 0.3, 0.4], "mean": [0.0, 0.0, 0.0], "corr_time": [0.5, 0.5, 0.4],
                 "dt": 0.01, "n": 6000}  # fmt: skip
        write_record(folder, {
            "run": i, "seed": i, "status": "ok", "dispersion": {"vehicle.aero_scale.lift": 1.0},
            "elapsed_s": 1.0, "cpu_s": 1.0,
            "result": {"metrics": metrics, "consistency": consistency, "samples": samples,
                       "accel_error": accel, "flight_duration_s": duration},
        })  # fmt: skip
    config = {"sigma_v_meas": 0.1 * noise_scale, "sigma_f_meas": 0.05 * noise_scale}
    manifest = {"format": 1, "runs": runs, "definition": {
        "name": "synthetic", "seed": seed, "scenario": {}, "dispersions": {}, "run_function": "synthetic",
        "options": {"methods": ["ekf", "smoother", "basic", "zero-wind"], "config": config},
    }}  # fmt: skip
    import json

    (folder / MANIFEST).write_text(json.dumps(manifest, indent=1, sort_keys=True), encoding="utf-8")
    aggregate_campaign(folder, runs, name="synthetic", wall_time_s=float(runs))
    return folder
