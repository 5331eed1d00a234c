"""US Standard Atmosphere 1976, through the ``ambiance`` library.

``ambiance`` implements the ICAO Standard Atmosphere 1993, which is identical to the
US Standard Atmosphere 1976 from -5 km to 80 km geopotential altitude (the range it
covers). No table is typed in here.

The temperature, pressure and speed of sound are the standard atmosphere's; the paper's
filter takes T_s and p_s from the forecast (Eq. 13, 17), and the standard atmosphere is
used when no forecast is given, for the pressure-altitude output, and as a reference in
tests.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from ambiance import CONST, Atmosphere
from numpy.typing import ArrayLike, NDArray

from vairdata.errors import InputError

FloatArray = NDArray[np.float64]

#: Geometric altitude range covered by ``ambiance`` (m).
ALTITUDE_RANGE_M = (-5004.0, 81020.0)
#: Static pressures with a pressure altitude (``ambiance``: 0.9 Pa at 81 km to 177837 Pa), Pa.
PRESSURE_RANGE_PA = (1.0, 177_000.0)


@dataclass(frozen=True)
class StandardAtmosphere:
    """Standard-atmosphere state at a set of altitudes (SI)."""

    temperature: FloatArray
    """Static temperature, K."""
    pressure: FloatArray
    """Static pressure, Pa."""
    density: FloatArray
    """Density, kg/m^3."""
    speed_of_sound: FloatArray
    """Speed of sound, m/s."""


def _check_range(alt_m: FloatArray) -> None:
    lo, hi = ALTITUDE_RANGE_M
    if not np.all(np.isfinite(alt_m)):
        raise InputError("altitude is not finite", field="alt")
    if alt_m.size and (alt_m.min() < lo or alt_m.max() > hi):
        raise InputError(
            f"altitude {float(alt_m.min()):.0f}..{float(alt_m.max()):.0f} m is outside the standard "
            f"atmosphere's {lo:.0f}..{hi:.0f} m",
            field="alt",
        )


def standard_atmosphere(alt_m: ArrayLike) -> StandardAtmosphere:
    """US 1976 standard atmosphere at geometric altitude ``alt_m`` (m above MSL).

    Parameters
    ----------
    alt_m
        Geometric height above mean sea level, m, any shape.

    Returns
    -------
    StandardAtmosphere
        Arrays of the shape of ``alt_m``.
    """
    h = np.asarray(alt_m, dtype=float)
    _check_range(h)
    atm = Atmosphere(h.ravel())
    shape = h.shape
    return StandardAtmosphere(
        temperature=np.asarray(atm.temperature, dtype=float).reshape(shape),
        pressure=np.asarray(atm.pressure, dtype=float).reshape(shape),
        density=np.asarray(atm.density, dtype=float).reshape(shape),
        speed_of_sound=np.asarray(atm.speed_of_sound, dtype=float).reshape(shape),
    )


def geometric_from_geopotential(h_geopotential_m: ArrayLike) -> FloatArray:
    """Geometric height from geopotential height with the standard-atmosphere Earth radius."""
    return np.asarray(Atmosphere.geop2geom_height(np.asarray(h_geopotential_m, dtype=float)), dtype=float)


def geopotential_from_geometric(h_geometric_m: ArrayLike) -> FloatArray:
    """Geopotential height from geometric height with the standard-atmosphere Earth radius."""
    return np.asarray(Atmosphere.geom2geop_height(np.asarray(h_geometric_m, dtype=float)), dtype=float)


def pressure_altitude(pressure_pa: ArrayLike) -> FloatArray:
    """Pressure (barometric) altitude: the standard-atmosphere altitude of pressure ``p``.

    Returned as *geopotential* altitude, m, which is what an altimeter set to
    1013.25 hPa indicates and what the ISA tables tabulate; use
    :func:`geometric_from_geopotential` for the geometric equivalent.

    The closed-form inverse of ``ambiance``'s layers (its base heights, temperatures,
    lapse rates and base pressures; hydrostatic equation with a constant lapse rate
    ``beta`` in each layer): ``H = H_b + T_b / beta ((p / p_b)^(-beta R / g_0) - 1)``, and
    ``H = H_b - R T_b / g_0 ln(p / p_b)`` where ``beta = 0``. (``Atmosphere.from_pressure``
    inverts by a Newton search: about 25 us a sample, and some samples of a long log did not
    converge in its 50 iterations.) Above 80 km the top layer is extended.

    Parameters
    ----------
    pressure_pa
        Static pressure, Pa, any shape.
    """
    p = np.asarray(pressure_pa, dtype=float)
    if not np.all(np.isfinite(p)) or np.any(p <= 0):
        raise InputError("pressure must be finite and positive", field="pressure")
    h_b, t_b, beta, p_b = _layers()
    # the layer: the last whose base pressure is at least p (p_b falls with height)
    i = np.clip(np.searchsorted(-p_b, -p, side="right") - 1, 0, p_b.size - 1)
    ratio = p / p_b[i]
    b = beta[i]
    lapse = b != 0.0
    safe_b = np.where(lapse, b, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        gradient = t_b[i] / safe_b * (ratio ** (-safe_b * CONST.R / CONST.g_0) - 1.0)
    isothermal = -CONST.R * t_b[i] / CONST.g_0 * np.log(ratio)
    return np.asarray(h_b[i] + np.where(lapse, gradient, isothermal), dtype=float)


@functools.lru_cache(maxsize=1)
def _layers() -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """``ambiance``'s layers, bottom up: base geopotential height (m), base temperature (K),
    lapse rate (K/m), base pressure (Pa)."""
    rows = [CONST.LAYER_DICTS[k] for k in sorted(CONST.LAYER_DICTS)]
    h_b, t_b, beta, p_b = (np.array([float(r[key]) for r in rows]) for key in ("H_base", "T", "beta", "p"))
    return h_b, t_b, beta, p_b
