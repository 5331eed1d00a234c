"""Rauch-Tung-Striebel smoother over the EKF's forward pass (post-flight; beyond the paper).

With the filtered ``x_k|k, P_k|k``, the predictions ``x_k+1|k, P_k+1|k`` and the
transition Jacobians ``F_k+1`` stored by :func:`vairdata.estimation.run.run_filter`::

    C_k    = P_k|k F_k+1^T P_k+1|k^-1
    x_k|N  = x_k|k + C_k (x_k+1|N - x_k+1|k)
    P_k|N  = P_k|k + C_k (P_k+1|N - P_k+1|k) C_k^T

(the extended RTS smoother: linearised about the forward pass).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from vairdata.estimation.run import EkfRun

FloatArray = NDArray[np.float64]


def rts_smooth(
    run: EkfRun, consider: slice | NDArray[np.intp] | None = None
) -> tuple[FloatArray, FloatArray]:
    """Smoothed states ``(N, n)`` and covariances ``(N, n, n)``.

    Parameters
    ----------
    run
        Forward pass stored with ``store_for_smoother``.
    consider
        States the forward pass carried as Schmidt consider states (never updated);
        their rows of the smoother gain are zeroed so that they stay consider states.
    """
    if run.x_pred.shape[0] != run.x.shape[0]:
        raise ValueError("the forward pass was run without store_for_smoother")
    N = run.x.shape[0]
    xs = run.x.copy()
    Ps = run.P.copy()
    if N < 2:
        return xs, Ps
    # Gains of every step at once (they depend on the forward pass only):
    # C_k = P_k F_{k+1}^T Pp_{k+1}^-1  <=>  C_k^T = Pp_{k+1}^-1 F_{k+1} P_k (Pp, P symmetric)
    gains = np.swapaxes(np.linalg.solve(run.P_pred[1:], run.F[1:] @ run.P[:-1]), 1, 2)
    if consider is not None:
        gains[:, consider, :] = 0.0
    for k in range(N - 2, -1, -1):
        Pp = run.P_pred[k + 1]
        C = gains[k]
        xs[k] = run.x[k] + C @ (xs[k + 1] - run.x_pred[k + 1])
        P = run.P[k] + C @ (Ps[k + 1] - Pp) @ C.T
        Ps[k] = 0.5 * (P + P.T)
    return xs, Ps
