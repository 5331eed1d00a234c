"""INS velocity measurement unit (Eq. 19): ``V_meas = V_NED + e``.

The INS velocity error ``e`` (states ``e_n, e_e, e_d``, driven by the accelerometer bias)
is beyond the paper: the DTFT vehicles had no GPS (Sec. V), so their INS velocity drifts.
Noise ``R = sigma_v^2`` per axis; a non-finite axis (a dropout) is left out.
"""

from __future__ import annotations

import math
from typing import Any

from numba import njit

from vairdata.estimation import state as st


@njit(cache=True, inline="always")
def measure(x: Any, v_meas: Any, cfg: Any, mem: Any, wk: Any) -> int:
    """Innovation, Jacobian and noise of the finite axes into ``wk.y``, ``wk.Hm``, ``wk.R``;
    returns their number."""
    n = x.shape[0]
    wk.Hm[:, :] = 0.0
    wk.R[:, :] = 0.0
    m = 0
    for i in range(3):
        if not math.isfinite(v_meas[i]):
            continue
        y = v_meas[i] - x[st.V_N + i] - x[st.E_N + i]
        mem.innovation[i] = y
        wk.rows[m] = i
        for j in range(n):
            wk.Hm[m, j] = 0.0
        wk.Hm[m, st.V_N + i] = 1.0
        wk.Hm[m, st.E_N + i] = 1.0
        wk.R[m, m] = cfg.sigma_v**2
        wk.y[m] = y
        m += 1
    return m
