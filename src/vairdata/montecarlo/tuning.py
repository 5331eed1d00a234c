"""Process-noise tuning of the acceleration states from a campaign (paper Sec. IV.C).

The filter's velocity dynamics (Eq. 8) are driven by the modelled acceleration
``F_a,NED / m + g_WGS84`` plus white noise ``w_a,NED`` of intensity ``Q'`` (m^2/s^3).
The real error of that model, ``e(t) = a_true - a_model``, comes from the
aerodynamic-database uncertainty, the surrogate's approximation error, the gravity
model, and the errors of the measured angular rates, Euler angles and deflections
that enter it; a Monte Carlo over all of them gives samples of ``e``.

``e`` is not white: it is correlated over a time ``T``. The white noise that has the
same effect on the integrated velocity over times longer than ``T`` has the
intensity equal to the two-sided power spectral density of ``e`` at zero frequency,

    Q' = S_e(0) = integral of R_e(tau) d tau  ~=  dt * (C_0 + 2 sum_{k=1}^{K} C_k),

with ``C_k`` the lag-``k`` autocovariance of the samples about zero (the error of the
model, not about its mean: a bias is part of the error). For a first-order
Gauss-Markov error of variance ``sigma^2`` and time constant ``T`` this is
``2 sigma^2 T`` (compare the paper's ``sigma_w^2 = 2 sigma^2 / tau`` of Eq. 29 for a
*state* driven by white noise). The sum is cut at five times the error's
correlation time, estimated by where the autocovariance first drops below
``C_0 / e`` (or at ``max_lag_s``), which stops the noise of the long-lag estimates from
accumulating (cutting at the first non-positive lag instead biases the sum upwards).

:func:`tune_from_campaign` combines the per-run intensities of the three axes over the
runs (mean by default, or median / 95th percentile) and :func:`write_tuned_config`
writes them as the ``accel_noise_psd`` of an estimation config (TOML) the estimator
reads (:class:`vairdata.estimation.config.FilterConfig`).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vairdata.errors import InputError

FloatArray = NDArray[np.float64]


def autocovariance(x: ArrayLike, max_lag: int) -> FloatArray:
    """Biased autocovariance about zero, lags ``0..max_lag``, of each column of ``x``.

    ``C_k = (1/N) sum_t x_t x_{t+k}``; NaN samples count as zero and are left out of ``N``.
    """
    a = np.asarray(x, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    finite = np.isfinite(a)
    a = np.where(finite, a, 0.0)
    n = a.shape[0]
    max_lag = int(min(max_lag, n - 1))
    nfft = 1 << math.ceil(math.log2(max(2 * n, 2)))
    spec = np.fft.rfft(a, nfft, axis=0)
    acov = np.fft.irfft(spec * np.conj(spec), nfft, axis=0)[: max_lag + 1]
    counts = np.maximum(np.sum(finite, axis=0), 1)
    return np.asarray(acov / counts, dtype=float)


@dataclass(frozen=True)
class ErrorSpectrum:
    """Zero-frequency spectrum of a sampled error, per axis.

    Attributes
    ----------
    psd
        Two-sided PSD at zero frequency, ``S(0)`` (units^2 s), per axis.
    std
        RMS about zero, per axis.
    mean
        Mean, per axis.
    corr_time
        Integral correlation time ``S(0) / (2 C_0)``, s (``T`` of a Gauss-Markov error).
    dt
        Sample interval, s.
    n
        Number of samples.
    """

    psd: FloatArray
    std: FloatArray
    mean: FloatArray
    corr_time: FloatArray
    dt: float
    n: int

    def to_dict(self) -> dict[str, Any]:
        """The ``accel_error`` entry of a RunResult."""
        return {
            "psd": self.psd.tolist(),
            "std": self.std.tolist(),
            "mean": self.mean.tolist(),
            "corr_time": self.corr_time.tolist(),
            "dt": self.dt,
            "n": self.n,
        }


def zero_frequency_psd(
    samples: ArrayLike, dt: float, max_lag_s: float = 10.0, window: float = 5.0
) -> ErrorSpectrum:
    """Estimate ``S(0)`` of each column of ``samples`` taken every ``dt`` seconds.

    Parameters
    ----------
    samples
        ``(N,)`` or ``(N, n_axes)`` samples of the error (NaN allowed).
    dt
        Sample interval, s.
    max_lag_s
        Longest lag summed, s.
    window
        The sum runs to ``window`` times the lag where the autocovariance first drops
        below ``C_0 / e`` (the correlation time ``T`` of a Gauss-Markov error): the
        truncation then misses ``exp(-window)`` of the integral, and the noisy long-lag
        estimates are left out.
    """
    if not (dt > 0 and math.isfinite(dt)):
        raise InputError(f"sample interval must be > 0, got {dt}", field="dt")
    a = np.asarray(samples, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    n = a.shape[0]
    max_lag = max(1, min(round(max_lag_s / dt), n // 2))
    c = autocovariance(a, max_lag)
    psd = np.empty(a.shape[1])
    for j in range(a.shape[1]):
        cj = c[:, j]
        below = np.nonzero(cj[1:] < cj[0] / math.e)[0]
        if below.size and cj[0] > 0:
            k = min(cj.size - 1, math.ceil(window * (int(below[0]) + 1)))
        else:  # correlated beyond max_lag_s (e.g. a bias): sum every lag available
            k = cj.size - 1
        psd[j] = dt * (cj[0] + 2.0 * np.sum(cj[1 : k + 1]))
    c0 = c[0]
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = np.where(c0 > 0, psd / (2.0 * c0), np.nan)
    return ErrorSpectrum(
        psd=psd,
        std=np.sqrt(c0),
        mean=np.asarray(np.nanmean(a, axis=0), dtype=float),
        corr_time=np.asarray(corr, dtype=float),
        dt=float(dt),
        n=int(n),
    )


@dataclass(frozen=True)
class TuneResult:
    """Tuned process noise of the acceleration states.

    Attributes
    ----------
    accel_noise_psd
        The isotropic intensity written to the config, m^2/s^3.
    psd_axes
        The per-axis intensities (north, east, down) combined over runs, m^2/s^3.
    runs
        Runs used.
    statistic, combine
        How runs and axes were combined.
    sigma_aero_scale
        1-sigma of the truth aircraft's drag, side-force and lift scale factors declared by
        the campaign's dispersions (``vehicle.aero_scale.*``), written as the filter's
        aero-error priors; ``None`` where the campaign did not disperse them.
    """

    accel_noise_psd: float
    psd_axes: FloatArray
    runs: int
    statistic: str
    combine: str
    sigma_aero_scale: tuple[float, float, float] | None = None


def aero_prior_from_dispersions(dispersions: Any) -> tuple[float, float, float] | None:
    """The filter's ``sigma_aero_scale`` (drag, side, lift) matching a campaign's dispersions.

    The filter's aero-error states (``k_x, k_y, k_z``) model exactly the scale errors the
    campaign draws for its truth aircraft (paper Sec. IV.C: the filter tuned by a Monte Carlo
    over every source of uncertainty), so their prior is the declared spread; an axis the
    campaign does not disperse keeps the estimator's default.
    """
    if not isinstance(dispersions, dict):
        return None
    from vairdata.estimation.config import FilterConfig
    from vairdata.montecarlo.dispersions import parse_dispersions

    sigma = {d.key: d.sigma for d in parse_dispersions(dispersions)}
    default = FilterConfig().sigma_aero_scale
    found = [sigma.get(f"vehicle.aero_scale.{axis}") for axis in ("drag", "side", "lift")]
    if all(v is None for v in found):
        return None
    d, y, z = (default[i] if v is None else v for i, v in enumerate(found))
    return (d, y, z)


def combine_psd(per_run: ArrayLike, statistic: str = "mean", combine: str = "mean") -> TuneResult:
    """Combine ``(runs, 3)`` per-run intensities into one isotropic ``Q'``.

    Parameters
    ----------
    per_run
        Per-run, per-axis ``S(0)``.
    statistic
        Over runs: ``mean`` (the ensemble's S(0)), ``median`` or ``p95``.
    combine
        Over axes: ``mean`` (trace / 3: the total NEES comes out right on average) or
        ``max`` (no axis under-bounded).
    """
    a = np.asarray(per_run, dtype=float)
    a = a[np.all(np.isfinite(a), axis=1)]
    if a.shape[0] == 0:
        raise InputError("no run with acceleration-model error samples", field="accel_error")
    if statistic == "mean":
        axes = np.mean(a, axis=0)
    elif statistic == "median":
        axes = np.median(a, axis=0)
    elif statistic == "p95":
        axes = np.percentile(a, 95, axis=0)
    else:
        raise InputError(f"unknown statistic {statistic!r} (mean|median|p95)", field="--statistic")
    if combine == "mean":
        value = float(np.mean(axes))
    elif combine == "max":
        value = float(np.max(axes))
    else:
        raise InputError(f"unknown combination {combine!r} (mean|max)", field="--combine")
    return TuneResult(value, axes, int(a.shape[0]), statistic, combine)


def tune_from_campaign(
    campaign_dir: str | os.PathLike[str], statistic: str = "mean", combine: str = "mean"
) -> TuneResult:
    """Tune ``Q'`` of the acceleration states from a campaign directory's run records."""
    from vairdata.montecarlo.aggregate import load_records
    from vairdata.montecarlo.campaign import MANIFEST

    folder = Path(campaign_dir)
    manifest = folder / MANIFEST
    if not manifest.is_file():
        raise InputError("not a campaign directory (no campaign.json)", folder)
    meta = json.loads(manifest.read_text(encoding="utf-8"))
    runs = int(meta.get("runs", 0))
    aero_prior = aero_prior_from_dispersions((meta.get("definition") or {}).get("dispersions"))
    rows = []
    for rec in load_records(folder, runs):
        if not rec or rec.get("status") != "ok":
            continue
        acc = rec.get("result", {}).get("accel_error")
        if acc and acc.get("psd") is not None:
            rows.append([math.nan if v is None else float(v) for v in acc["psd"]])
    if not rows:
        raise InputError(
            "no run of this campaign has acceleration-model error samples", folder, "accel_error"
        )
    from dataclasses import replace

    return replace(combine_psd(np.asarray(rows), statistic, combine), sigma_aero_scale=aero_prior)


def write_tuned_config(
    result: TuneResult,
    path: str | os.PathLike[str],
    base_config: str | os.PathLike[str] | None = None,
    force: bool = False,
    source: str = "",
) -> Path:
    """Write an estimation config (TOML) with the tuned ``accel_noise_psd``.

    The other settings are those of ``base_config`` (a config TOML) if given, else the
    estimator's defaults. The file is validated by the estimator's config reader when
    that is available.
    """
    import tomli_w

    from vairdata.io.netcdf import write_bytes_atomic

    settings: dict[str, Any] = {}
    if base_config is not None:
        import tomllib

        try:
            with open(base_config, "rb") as fh:
                data = tomllib.load(fh)
        except FileNotFoundError:
            raise InputError("no such file", base_config) from None
        except tomllib.TOMLDecodeError as exc:
            raise InputError(f"not valid TOML: {exc}", base_config) from None
        settings = dict(data.get("estimation", data))
    settings["accel_noise_psd"] = float(result.accel_noise_psd)
    if result.sigma_aero_scale is not None:
        settings["sigma_aero_scale"] = [float(v) for v in result.sigma_aero_scale]
    try:
        from vairdata.estimation.config import FilterConfig
    except ImportError:  # pragma: no cover - the estimator not installed
        FilterConfig = None  # type: ignore[assignment,misc]
    if FilterConfig is not None:
        settings = FilterConfig.from_mapping(settings, base_config).to_dict()
    axes = ", ".join(f"{v:.6g}" for v in result.psd_axes)
    header = (
        "# Estimation config written by `vairdata tune`"
        + (f" from {source}" if source else "")
        + ".\n"
        + f"# accel_noise_psd: {result.statistic} over {result.runs} runs of the zero-frequency PSD of the\n"
        + f"# acceleration-model error, {result.combine} of the axes (north, east, down: {axes} m^2/s^3).\n"
        + (
            "# sigma_aero_scale: the campaign's declared spread of the truth aircraft's drag, side\n"
            "# force and lift (vehicle.aero_scale dispersions).\n"
            if result.sigma_aero_scale is not None
            else ""
        )
    )
    text = header + tomli_w.dumps({"estimation": settings})
    return write_bytes_atomic(text.encode("utf-8"), path, force=force)
