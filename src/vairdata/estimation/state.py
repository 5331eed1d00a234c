"""State layout of the advanced-VAD filter: the single source of truth for indices.

The state of Eq. 8 (10 states) is followed by optional aerodynamic-error states:

====  ===========  =====================================================================
idx   name         meaning
====  ===========  =====================================================================
0-2   v_n v_e v_d  inertial velocity V_NED, m/s (Eq. 8)
3     delta_e      east forecast-wind error, m/s (Eq. 1-3, 15)
4     delta_n      north forecast-wind error, m/s
5-7   du dv dw     Dryden turbulence, body axes, m/s (Eq. 16, 30-31)
8-9   dv1 dw1      auxiliary states of the second-order v, w shaping filters (Eq. 31)
10-12 e_n e_e e_d  INS velocity error, m/s: ``V_meas = V_NED + e``
13-15 b_x b_y b_z  accelerometer bias, body, m/s^2: ``f_meas = f_aero + b``, ``de/dt = C_nb b``
16    k_x          relative error of the stability-axis x force coefficient (drag side)
17    k_y          relative error of the side-force coefficient
18    k_z          relative error of the stability-axis z force coefficient (lift side)
====  ===========  =====================================================================

Optional air-data-system block (``--air-data fuse``, issue 21), appended after them:

====  ============  ====================================================================
idx   name          meaning
====  ============  ====================================================================
+0    ads_b_alpha   alpha-vane bias, rad: ``alpha_meas = (1 + k) alpha_local + b``
+1    ads_k_alpha   alpha-vane upwash scale error
+2    ads_b_beta    beta-vane bias, rad
+3    ads_k_beta    beta-vane upwash scale error
+4    ads_b_pt      pitot bias, Pa: ``pt_meas = p (1 + dp) F(M) + b``
+5    ads_dp        relative error of the forecast static pressure ``p`` (forecast, altimeter)
+6    ads_k_ps      static-port position error: ``ps_meas = p (1 + dp) + k qbar``
+7    ads_vane_alpha       the alpha vane's own angle, rad (its second-order response to the
                           local angle of attack): ``alpha_meas = (1 + k) vane + b``
+8    ads_vane_rate_alpha  its rate, rad/s
+9    ads_vane_beta        the beta vane's angle, rad
+10   ads_vane_rate_beta   its rate, rad/s
====  ============  ====================================================================

The vane states carry the vane's dynamics (``FilterConfig.ads_vane_frequency_hz``; with 0
they are idle and a reading is the local angle's, the vane's ringing then white noise).

(``+0`` is :data:`N_CORE` plus the aero-error states; the block is absent by default, so the
state of a filter without it is unchanged.)

Optional last state, ``e_rho``: the relative error of the atmosphere's density (a reentry,
above the forecast's top; ``density_error``): ``qbar = rho/2 (1 + e_rho) TAS^2``.

States 10-18 are beyond the paper. The INS states carry the velocity drift of an INS
integrating biased accelerometers (the DTFT vehicles had no GPS, Sec. V): without them
the filter trusts a velocity that drifts by metres per second over a two-minute flight.
The aerodynamic-error states: the force in stability axes is
``F_stab = qbar S (C_stab^ADB + k |C_stab^ADB|)`` (Eq. 13 with relative errors). They keep
the filter honest when the ADB is wrong by several per cent; without them the filter
reads a drag error as dynamic pressure (see docs/estimation.md).

Everything else (filter, smoother, output) indexes the state through these names.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Final

V_N: Final = 0
V_E: Final = 1
V_D: Final = 2
DELTA_E: Final = 3
DELTA_N: Final = 4
DU: Final = 5
DV: Final = 6
DW: Final = 7
DV1: Final = 8
DW1: Final = 9
E_N: Final = 10
E_E: Final = 11
E_D: Final = 12
B_X: Final = 13
B_Y: Final = 14
B_Z: Final = 15
K_X: Final = 16
K_Y: Final = 17
K_Z: Final = 18

#: Slices of the blocks.
VEL: Final = slice(0, 3)
WIND_ERR: Final = slice(3, 5)
TURB: Final = slice(5, 10)
TURB_BODY: Final = slice(5, 8)
INS_ERR: Final = slice(10, 13)
ACC_BIAS: Final = slice(13, 16)
AERO: Final = slice(16, 19)

BASE_NAMES: Final = ("v_n", "v_e", "v_d", "delta_e", "delta_n", "du", "dv", "dw", "dv1", "dw1")
INS_NAMES: Final = ("e_n", "e_e", "e_d", "b_x", "b_y", "b_z")
AERO_NAMES: Final = ("k_x", "k_y", "k_z")
ATMO_NAMES: Final = ("e_rho",)
ADS_NAMES: Final = (
    "ads_b_alpha", "ads_k_alpha", "ads_b_beta", "ads_k_beta", "ads_b_pt", "ads_dp", "ads_k_ps",
    "ads_vane_alpha", "ads_vane_rate_alpha", "ads_vane_beta", "ads_vane_rate_beta",
)  # fmt: skip
#: Offsets inside the ADS block.
A_BA, A_KA, A_BB, A_KB, A_BPT, A_DP, A_KPS = range(7)
#: The vanes' angle and rate (alpha vane, beta vane: ``A_VANE + 2 s``, ``A_VANE + 2 s + 1``).
A_VANE: Final = 7
N_ADS: Final = len(ADS_NAMES)
N_BASE: Final = len(BASE_NAMES)
"""The 10 states of Eq. 8."""
N_CORE: Final = N_BASE + len(INS_NAMES)
"""States always carried (Eq. 8 and the INS errors)."""

#: Measurement layout (Eq. 19): INS velocity, body specific force (fused in the other order, step.py).
MEAS_NAMES: Final = ("v_n", "v_e", "v_d", "f_x", "f_y", "f_z")
MEAS_VEL: Final = slice(0, 3)
MEAS_FORCE: Final = slice(3, 6)


@dataclass(frozen=True)
class StateLayout:
    """Names and size of the state vector for a given configuration.

    Parameters
    ----------
    aero_error
        Whether the three aerodynamic scale-factor states are carried.
    ads
        Whether the air-data-system error block (:data:`ADS_NAMES`) is appended (``--air-data
        fuse``).
    density_error
        Whether the relative density error ``e_rho`` is carried (last).
    """

    aero_error: bool = True
    ads: bool = False
    density_error: bool = False

    @classmethod
    def of(cls, config: Any) -> StateLayout:
        """The layout of a :class:`~vairdata.estimation.config.FilterConfig`."""
        return cls(
            bool(config.aero_error), bool(getattr(config, "ads_fuse", False)),
            bool(getattr(config, "density_error", False)),
        )  # fmt: skip

    @property
    def names(self) -> tuple[str, ...]:
        """State names in order."""
        aero = AERO_NAMES if self.aero_error else ()
        return (
            BASE_NAMES + INS_NAMES + aero + (ADS_NAMES if self.ads else ())
            + (ATMO_NAMES if self.density_error else ())
        )  # fmt: skip

    @property
    def i_rho(self) -> int:
        """Index of ``e_rho`` (-1 without it)."""
        return self.index("e_rho") if self.density_error else -1

    @property
    def n(self) -> int:
        """Number of states (16 or 19; 7 more with the ADS block, one more with ``e_rho``)."""
        return len(self.names)

    @property
    def ads0(self) -> int:
        """Index of the first ADS state (where the block starts when carried)."""
        return N_CORE + (len(AERO_NAMES) if self.aero_error else 0)

    def index(self, name: str) -> int:
        """Index of a named state."""
        return self.names.index(name)
