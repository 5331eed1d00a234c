"""Physical constants and unit conversions (SI floats).

Units are converted only at the edges of the program; inside, everything is SI and
angles are in radians.
"""

from typing import Final

GAMMA_AIR: Final = 1.4
"""Ratio of specific heats of air (paper, Nomenclature)."""

R_AIR: Final = 287.05
"""Specific gas constant of air, J/kg/K (paper, Nomenclature)."""

FT_TO_M: Final = 0.3048
LBF_TO_N: Final = 4.4482216152605
SLUG_TO_KG: Final = 14.593902937206364
LB_TO_KG: Final = 0.45359237
PSF_TO_PA: Final = LBF_TO_N / FT_TO_M**2
FT2_TO_M2: Final = FT_TO_M**2
KT_TO_MS: Final = 1852.0 / 3600.0
DEG_TO_RAD: Final = 0.017453292519943295
RANKINE_TO_K: Final = 5.0 / 9.0

# WGS84 ellipsoid and normal gravity (NIMA TR8350.2, 3rd ed., Tables 3.1-3.4).
WGS84_A: Final = 6378137.0
"""Semi-major axis, m."""
WGS84_F: Final = 1.0 / 298.257223563
"""Flattening."""
WGS84_B: Final = WGS84_A * (1.0 - WGS84_F)
"""Semi-minor axis, m."""
WGS84_E2: Final = WGS84_F * (2.0 - WGS84_F)
"""First eccentricity squared."""
WGS84_GM: Final = 3.986004418e14
"""Earth's gravitational constant, m^3/s^2."""
WGS84_OMEGA: Final = 7.292115e-5
"""Angular velocity of the Earth, rad/s."""
WGS84_GAMMA_E: Final = 9.7803253359
"""Normal gravity at the equator, m/s^2."""
WGS84_GAMMA_P: Final = 9.8321849378
"""Normal gravity at the poles, m/s^2."""
WGS84_K: Final = 0.00193185265241
"""Somigliana's constant k = (b gamma_p) / (a gamma_e) - 1."""
WGS84_M: Final = 0.00344978650684
"""m = omega^2 a^2 b / GM."""

G0: Final = 9.80665
"""Standard gravity, m/s^2 (geopotential metre definition)."""
