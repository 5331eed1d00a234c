"""WGS84 normal gravity with its height correction (``g^WGS84`` of Eq. 8).

Somigliana's closed formula on the ellipsoid and the second-order expansion in height
above the ellipsoid of NIMA TR8350.2 (3rd ed., Eq. 4-1 and 4-3).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vairdata.constants import WGS84_A, WGS84_E2, WGS84_F, WGS84_GAMMA_E, WGS84_K, WGS84_M


def normal_gravity_ellipsoid(lat_rad: ArrayLike) -> NDArray[np.float64]:
    """Normal gravity on the WGS84 ellipsoid, m/s^2 (Somigliana, TR8350.2 Eq. 4-1)."""
    s2 = np.sin(np.asarray(lat_rad, dtype=float)) ** 2
    return WGS84_GAMMA_E * (1.0 + WGS84_K * s2) / np.sqrt(1.0 - WGS84_E2 * s2)


def normal_gravity(lat_rad: ArrayLike, height_m: ArrayLike) -> NDArray[np.float64]:
    """WGS84 normal gravity at geodetic latitude and height, m/s^2 (TR8350.2 Eq. 4-3).

    ``g_h = g_0 [1 - 2/a (1 + f + m - 2 f sin^2 lat) h + 3 h^2 / a^2]``; the down
    component of gravity in the NED frame of Eq. 8 (the centrifugal part of the Earth's
    rotation is included, as normal gravity does).

    Parameters
    ----------
    lat_rad
        Geodetic latitude, rad.
    height_m
        Height above the ellipsoid, m (mean sea level is within ~100 m of it, a
        relative error in g below 3e-5).
    """
    lat = np.asarray(lat_rad, dtype=float)
    h = np.asarray(height_m, dtype=float)
    s2 = np.sin(lat) ** 2
    g0 = normal_gravity_ellipsoid(lat)
    return g0 * (
        1.0 - 2.0 / WGS84_A * (1.0 + WGS84_F + WGS84_M - 2.0 * WGS84_F * s2) * h + 3.0 * h**2 / WGS84_A**2
    )
