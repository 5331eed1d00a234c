"""Lockstep batch filter: up to ``LANES`` runs advanced together, the run index innermost.

The per-run batch (:func:`vairdata.estimation.batch.run_batch` with ``lockstep=False``)
runs the scalar kernel of :mod:`vairdata.estimation.kernel.ekf` once per run. Here the
same filter (``VadEkf.predict`` / ``update``) is written over structure-of-arrays: every
per-run quantity carries a last axis over the lanes (``x[i, r]``, ``P[i, j, r]``), so each
covariance operation is a loop over the lanes that LLVM vectorises (AVX2: 4 doubles per
instruction). The lane count is a run-time value on purpose: numba fully unrolls loops of
a small constant trip count and does not run LLVM's SLP vectoriser, so a constant 8 lanes
compiled to scalar code. The lane functions are compiled with ``noalias`` array arguments
(:func:`_noalias_pipeline`: no run-time overlap checks around every lane loop) and
``fastmath={"contract", "arcp"}`` (FMA, reciprocals of loop constants; no reassociation,
NaN tests intact). The run's inputs are read in place (:func:`run_addresses`). The things
that differ between runs become per-lane masks:

- a missing or gated measurement group gets a zero gain and a zero innovation for its
  lane (``P - 0`` and ``x + 0`` are exact: that lane is left as it was);
- the divergence recovery reopens the lane's covariance before the (recomputed) gain;
- a lane whose run has ended takes the next run of its group (its first step predicts
  with ``dt = 0``, an exact identity, so it starts with the update of its first sample as
  the scalar kernel does); lanes without a run left idle on harmless data until every
  lane is done.

Structure exploited (the results equal the scalar kernel's to rounding):

- ``F`` has a fixed pattern (identity plus the velocity rows, the Gauss-Markov, Dryden and
  INS blocks): ``F P F^T`` runs over that pattern's 60 nonzeros instead of testing
  each entry, in the scalar kernel's order of summation (the same prediction up to FMA
  rounding), forms only the entries of ``F P`` it reads and leaves the identity block of
  the bias and aero-error rows as it is; the three velocity rows (and the three force
  rows of ``H P``) share their columns and are formed in one pass over them;
- the measurement matrices have fixed patterns too (velocity: two identities; force:
  11 columns per row);
- the covariance is kept as its upper triangle only (readers take ``P[min, max]``);
- the covariance update: with ``K = P H^T S^-1`` and the consider rows of ``K`` set to
  zero, the Joseph form ``(I-KH)P(I-KH)^T + K R K^T`` equals, entry by entry on the upper
  triangle, ``P_ij - K_i (H P)_j`` (i estimated), ``P_ij - K_j (H P)_i`` (only j
  estimated) or ``P_ij`` (both consider states), exactly in exact arithmetic
  (``K_i S K_j^T = K_i (H P)_j`` for two estimated states; the other terms vanish), which
  is 3 products per entry instead of 27. With partial-update states (``K_i = g_i K*_i``,
  ``0 < g_i < 1``) the entry is ``P_ij - (g_i + g_j - g_i g_j) K*_i (H P)_j``, which is
  the same form with a factor. The scalar kernel keeps the expanded Joseph form;
  the two agree to about 1e-13 relative over a whole flight
  (``tests/unit/test_kernel_lockstep.py``).

The aerodynamic model: when the ADB program uses only the arithmetic, table and
accumulation instructions (:data:`LANE_OPS`; the X15's does), :func:`eval_force_lanes`
runs the same register program with the lanes innermost (the arithmetic vectorised, the
table look-ups without calls, two-dimensional tables written out; the scalar evaluator's
numbers up to FMA rounding and the cos/sin of alpha, beta formed from the velocity) and
:func:`specific_force_lanes` is a copy of ``ekf.specific_force`` over the lanes. Because
it is a copy, :func:`lane_force_agrees` checks it against the scalar function at the start
of every batch and falls back (with a warning) to the scalar ``specific_force`` per lane
if the two differ. The air data are :func:`air_data_lanes`, a copy of
``streaming.air_data_out`` (tested against it through ``run_long``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from llvmlite import ir
from numba import njit, prange, types
from numba.extending import intrinsic
from numpy.typing import NDArray

from vairdata.constants import GAMMA_AIR, R_AIR
from vairdata.estimation import state as st
from vairdata.estimation.kernel import aero_program as ap
from vairdata.estimation.kernel import ekf as K  # noqa: N812
from vairdata.estimation.kernel.aero_program import MAX_TABLE_DIM, N_SCRATCH
from vairdata.estimation.streaming import N_OUT, N_TAS_COLS

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def _noalias_pipeline() -> Any:
    """numba's compiler with the ``noalias`` flag set on the compiled function's array arguments.

    numba sets this flag itself only for the gufuncs of ``parallel=True`` loops whose arrays
    cannot alias; without it LLVM must guard every vectorised lane loop with run-time
    overlap checks of its arrays (and cannot keep their pointers in registers), which at
    16-32 lanes costs about as much as the arithmetic. Every function compiled with it is
    only ever called with distinct arrays for its written arguments (the workspaces are
    separate allocations). ``None`` (numba's default pipeline) if this numba lacks the flag.
    """
    try:
        from numba.core.compiler import Compiler, Flags
    except ImportError:  # pragma: no cover - numba's internals moved
        return None
    if not hasattr(Flags, "noalias"):  # pragma: no cover
        return None

    class NoAliasCompiler(Compiler):
        def __init__(self, typingctx: Any, targetctx: Any, library: Any, args: Any, return_type: Any,
                     flags: Any, locals: Any) -> None:  # fmt: skip
            flags = flags.copy()
            flags.noalias = True
            super().__init__(typingctx, targetctx, library, args, return_type, flags, locals)

    return NoAliasCompiler


_FASTMATH = {"contract", "arcp"}
"""LLVM fast-math flags of the lane loops: ``contract`` (a multiply and an add may fuse into one
FMA, rounding once) and ``arcp`` (a division may become a multiplication by the reciprocal). No
reassociation, no finite-math or NaN assumptions: the NaN tests of missing groups and the
summation order stay as written."""
_JIT: dict[str, Any] = {
    "cache": True,
    "boundscheck": False,
    "error_model": "numpy",
    "fastmath": _FASTMATH,
    "pipeline_class": _noalias_pipeline(),
}

LANES = 32
"""Most runs advanced together by one thread (fewer if its group has fewer runs). The lane
loops have a run-time trip count (LLVM vectorises them, 4 doubles per AVX2 instruction,
with a scalar remainder); 32 lanes amortise the loop overheads better than 16 (1.26 vs
1.42 us CPU per step on one thread), 8 is markedly slower (1.87 us)."""


#: ADB instructions :func:`eval_force_lanes` implements (the others: the scalar evaluator per lane).
_OP_ACCUM_IND = int(getattr(ap, "OP_ACCUM_IND", -1))
LANE_OPS: tuple[int, ...] = (ap.OP_CONST, ap.OP_VAR, ap.OP_MUL, ap.OP_SCALE, ap.OP_ADD, ap.OP_SUB,
                             ap.OP_TABLE_LIN, ap.OP_TABLE_NET, ap.OP_ACCUM, ap.OP_CLSQ)  # fmt: skip
if _OP_ACCUM_IND >= 0:
    LANE_OPS = (*LANE_OPS, _OP_ACCUM_IND)


def f_pattern(n: int) -> tuple[IntArray, IntArray]:
    """Row pointers and column indices (ascending) of the transition matrix's nonzeros."""
    rows: list[list[int]] = []
    hcols = h_columns(n)
    for i in range(n):
        if i < 3:
            rows.append(list(hcols))
        elif i in (st.DV, st.DW):
            rows.append([i, i + 2])  # Dryden: dv <- dv1, dw <- dw1
        elif st.E_N <= i <= st.E_D:
            rows.append([i, st.B_X, st.B_Y, st.B_Z])
        else:
            rows.append([i])
    # what predict_lanes relies on: the velocity rows' pattern is hcols, rows from B_X on are
    # the identity's, the others from 3 on start at their diagonal
    assert all(rows[i] == [i] for i in range(st.B_X, n))
    assert all(min(rows[i]) == i for i in range(3, n))
    ptr = np.zeros(n + 1, dtype=np.int64)
    ptr[1:] = np.cumsum([len(r) for r in rows])
    return ptr, np.array([c for r in rows for c in r], dtype=np.int64)


def h_columns(n: int) -> IntArray:
    """States the specific force depends on (columns of its Jacobian that may be nonzero)."""
    cols = list(range(st.DW + 1)) + (list(range(st.K_X, st.K_Z + 1)) if n > st.N_CORE else [])
    return np.array(cols, dtype=np.int64)


def estimated_states(config: Any, n: int) -> FloatArray:
    """Share of the gain each state takes: 1 estimated, 0 Schmidt consider, between for partial."""
    est = np.ones(n, dtype=np.float64)
    if n > st.N_CORE:
        weights = getattr(config, "aero_update_weights", None)
        if weights is None:  # one mode for the three aero-error states
            weights = (0.0 if config.aero_error_mode == "consider" else 1.0,) * 3
        for i, g in enumerate(weights):
            est[st.K_X + i] = float(g)
    return est


def _load_f64_typing(typingctx: Any, addr: Any, index: Any) -> Any:
    sig = types.float64(types.int64, types.int64)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        ptr = builder.inttoptr(args[0], ir.PointerType(ir.DoubleType()))
        return builder.load(builder.gep(ptr, [args[1]], inbounds=True))

    return sig, codegen


_load_f64: Any = intrinsic(_load_f64_typing)
"""``_load_f64(addr, index)``: element ``index`` (flat) of the C-contiguous float64 array whose
data address is ``addr`` (int64), in compiled code."""


def run_addresses(runs: Any) -> tuple[IntArray, list[FloatArray]]:
    """Data addresses of each run's (time, U, v_meas, f_meas) for :func:`run_group`.

    Returns the (n_runs, 4) address table and the arrays it points into (C-contiguous
    float64: the runs' own arrays when they already are, else copies); keep that list
    alive while the addresses are used. Runs that share arrays share them here too.
    """
    keep: list[FloatArray] = []
    addr = np.zeros((len(runs), 4), dtype=np.int64)
    nu = np.shape(runs[0].U)[1] if runs else 0
    for q, r in enumerate(runs):
        N = np.shape(r.time)[0]
        # the kernel reads these shapes blindly: refuse anything else (as concatenation would)
        if np.shape(r.U) != (N, nu) or np.shape(r.v_meas) != (N, 3) or np.shape(r.f_meas) != (N, 3):
            raise ValueError(
                f"run {q}: U {np.shape(r.U)}, v_meas {np.shape(r.v_meas)}, f_meas {np.shape(r.f_meas)} "
                f"do not match time ({N},) and {nu} input columns"
            )
        for c, a in enumerate((r.time, r.U, r.v_meas, r.f_meas)):
            arr = np.ascontiguousarray(a, dtype=np.float64)
            keep.append(arr)
            addr[q, c] = arr.ctypes.data
    return addr, keep


def lane_program_ok(program: Any) -> bool:
    """Whether :func:`eval_force_lanes` implements every instruction of an ADB program."""
    return bool(np.all(np.isin(program.code[:, 0], np.array(LANE_OPS))))


# --------------------------------------------------------------------------------------
# Small lane helpers
# --------------------------------------------------------------------------------------
@njit(**_JIT)
def _tas_body_lanes(x: FloatArray, u: FloatArray, uvw: FloatArray) -> None:
    """Body TAS (``ekf._tas_body``) of every lane into uvw (3, L)."""
    L = x.shape[1]
    for r in range(L):
        tn = x[0, r] - u[K.U_WN, r] - x[4, r]
        te = x[1, r] - u[K.U_WE, r] - x[3, r]
        td = x[2, r]
        for i in range(3):
            uvw[i, r] = u[3 * i, r] * tn + u[3 * i + 1, r] * te + u[3 * i + 2, r] * td + x[5 + i, r]


@njit(**_JIT)
def _dryden_lanes(
    dt: FloatArray, tas: FloatArray, sigma: FloatArray, length: FloatArray, dry: FloatArray, tmp: FloatArray
) -> None:
    """``ekf.dryden_discrete`` per lane: dry rows e1, phi_13 (= phi_24), Q00, q_main, q_cross, q_aux."""
    L = dt.shape[0]
    xq, term, t0, t1, t2 = tmp[0], tmp[1], tmp[2], tmp[3], tmp[4]
    small = True
    for r in range(L):
        xq[r] = dt[r] * tas[r] / length[r]
        term[r] = 1.0
        t0[r] = 0.0
        t1[r] = 0.0
        t2[r] = 0.0
        small = small and xq[r] < 0.05
    p1, p2, p3 = tmp[5], tmp[6], tmp[7]
    for r in range(L):
        p1[r] = xq[r] ** 1
        p2[r] = xq[r] ** 2
        p3[r] = xq[r] ** 3
    for k in range(25):  # the series of ekf._int_pow_exp for x < 0.05, all lanes at once
        for r in range(L):
            t0[r] += term[r] * p1[r] / (k + 1)
            t1[r] += term[r] * p2[r] / (k + 2)
            t2[r] += term[r] * p3[r] / (k + 3)
            term[r] *= -2.0 * xq[r] / (k + 1)
    if not small:
        for r in range(L):
            if xq[r] >= 0.05:
                t0[r] = K._int_pow_exp(0, xq[r])
                t1[r] = K._int_pow_exp(1, xq[r])
                t2[r] = K._int_pow_exp(2, xq[r])
    c = 1.0 - K.SQRT3
    for r in range(L):
        e1 = math.exp(-xq[r])
        s2 = sigma[r] * sigma[r]
        dry[0, r] = e1
        dry[1, r] = c * xq[r] * e1
        dry[2, r] = s2 * 2.0 * t0[r]
        dry[3, r] = s2 * (3.0 * t0[r] + 2.0 * K.SQRT3 * c * t1[r] + c * c * t2[r])
        dry[4, r] = s2 * (K.SQRT3 * t0[r] + c * t1[r])
        dry[5, r] = s2 * t0[r]


@njit(**_JIT)
def _inv3_lanes(S: FloatArray, Si: FloatArray) -> None:
    """``ekf._inv3`` per lane (adjugate)."""
    L = S.shape[2]
    for r in range(L):
        a, b, c = S[0, 0, r], S[0, 1, r], S[0, 2, r]
        d, e, f = S[1, 0, r], S[1, 1, r], S[1, 2, r]
        g, h, i = S[2, 0, r], S[2, 1, r], S[2, 2, r]
        A, B, C = e * i - f * h, -(d * i - f * g), d * h - e * g
        det = a * A + b * B + c * C
        inv = 1.0 / det
        Si[0, 0, r], Si[0, 1, r], Si[0, 2, r] = A * inv, -(b * i - c * h) * inv, (b * f - c * e) * inv
        Si[1, 0, r], Si[1, 1, r], Si[1, 2, r] = B * inv, (a * i - c * g) * inv, -(a * f - c * d) * inv
        Si[2, 0, r], Si[2, 1, r], Si[2, 2, r] = C * inv, -(a * h - b * g) * inv, (a * e - b * d) * inv


# --------------------------------------------------------------------------------------
# Prediction
# --------------------------------------------------------------------------------------
@njit(inline="always", **_JIT)
def _rows3_times_p(
    A: FloatArray, P: FloatArray, hcols: Any, k_end: int, out: FloatArray, n: int, L: int
) -> None:
    """``out[i, j] = sum_k A[i, k] P[k, j]`` for the three rows ``i`` of every lane.

    ``k`` runs over the pattern ``hcols`` (ascending, ``hcols[0] = 0``) below ``k_end``;
    ``P`` is kept as its upper triangle. One pass over the shared columns, each ``P`` entry
    loaded once for the three rows, each row summed over its columns in ascending order.
    Inlined into the callers (their ``noalias`` lane loops).
    """
    nh = hcols.shape[0]
    for kk in range(nh):
        k = hcols[kk]
        if k >= k_end:
            continue
        for j in range(n):
            src = P[k, j] if j >= k else P[j, k]
            if kk == 0:
                for r in range(L):
                    out[0, j, r] = A[0, k, r] * src[r]
                    out[1, j, r] = A[1, k, r] * src[r]
                    out[2, j, r] = A[2, k, r] * src[r]
            else:
                for r in range(L):
                    out[0, j, r] += A[0, k, r] * src[r]
                    out[1, j, r] += A[1, k, r] * src[r]
                    out[2, j, r] += A[2, k, r] * src[r]


@njit(**_JIT)
def predict_lanes(
    dt: FloatArray,
    u: FloatArray,
    x: FloatArray,
    P: FloatArray,
    cvalid: FloatArray,
    cf: FloatArray,
    cH: FloatArray,
    cfg: FloatArray,
    fptr: IntArray,
    fcol: IntArray,
    hcols: IntArray,
    n_aero: int,
    ws: Any,
) -> None:
    """``VadEkf.predict`` of every lane (``ekf.predict`` with the lanes innermost).

    ``cvalid[r] == 0`` lanes must have had their force and Jacobian put into ``cf``/``cH``
    by the caller (the scalar kernel evaluates them at the prior state there too).
    """
    n = x.shape[0]
    Fd, FP, xo, a, uvw, dry, tmpL, tmpD, gm = ws
    L = x.shape[1]
    for r in range(L):
        for i in range(3):
            a[i, r] = u[i, r] * cf[0, r] + u[3 + i, r] * cf[1, r] + u[6 + i, r] * cf[2, r]
        a[2, r] += u[K.U_G, r]
        om0, om1, om2 = u[K.U_OM, r], u[K.U_OM + 1, r], u[K.U_OM + 2, r]
        v0, v1, v2 = x[0, r], x[1, r], x[2, r]
        a[0, r] -= om1 * v2 - om2 * v1
        a[1, r] -= om2 * v0 - om0 * v2
        a[2, r] -= om0 * v1 - om1 * v0
    # velocity rows of F: I + dt (C_nb H) - dt skew(omega)
    for i in range(3):
        for jj in range(hcols.shape[0]):
            j = hcols[jj]
            d = 1.0 if i == j else 0.0
            for r in range(L):
                A_ij = u[i, r] * cH[0, j, r] + u[3 + i, r] * cH[1, j, r] + u[6 + i, r] * cH[2, j, r]
                Fd[i, j, r] = d + dt[r] * A_ij
    for r in range(L):
        om0, om1, om2 = u[K.U_OM, r], u[K.U_OM + 1, r], u[K.U_OM + 2, r]
        Fd[0, 1, r] -= dt[r] * (-om2)
        Fd[0, 2, r] -= dt[r] * om1
        Fd[1, 0, r] -= dt[r] * om2
        Fd[1, 2, r] -= dt[r] * (-om0)
        Fd[2, 0, r] -= dt[r] * (-om1)
        Fd[2, 1, r] -= dt[r] * om0
    # Gauss-Markov wind error (exact): gm rows phi_e, phi_n, q_e, q_n
    for r in range(L):
        rate_e = abs(u[K.U_VD, r]) * dt[r] / cfg[K.C_WSCALE_E, r]
        rate_n = abs(u[K.U_VD, r]) * dt[r] / cfg[K.C_WSCALE_N, r]
        em_e = -math.expm1(-2.0 * rate_e)
        gm[0, r] = math.exp(-rate_e)
        if rate_n == rate_e:  # equal scale heights (the default): the same values
            gm[1, r] = gm[0, r]
            em_n = em_e
        else:
            gm[1, r] = math.exp(-rate_n)
            em_n = -math.expm1(-2.0 * rate_n)
        gm[2, r] = cfg[K.C_WSIG_E, r] ** 2 * em_e
        gm[3, r] = cfg[K.C_WSIG_N, r] ** 2 * em_n
        Fd[st.DELTA_E, st.DELTA_E, r] = gm[0, r]
        Fd[st.DELTA_N, st.DELTA_N, r] = gm[1, r]
    _tas_body_lanes(x, u, uvw)
    tas = tmpL[0]
    for r in range(L):
        V = math.sqrt(uvw[0, r] * uvw[0, r] + uvw[1, r] * uvw[1, r] + uvw[2, r] * uvw[2, r])
        tas[r] = max(V, cfg[K.C_TASMIN, r])
    _dryden_lanes(dt, tas, u[K.U_TURB], cfg[K.C_LEN], dry, tmpD)
    for r in range(L):
        for i in range(5):
            Fd[5 + i, 5 + i, r] = dry[0, r]
        Fd[st.DV, st.DV1, r] = dry[1, r]
        Fd[st.DW, st.DW1, r] = dry[1, r]
    for i in range(3):
        for j in range(3):
            for r in range(L):
                Fd[st.E_N + i, st.B_X + j, r] = dt[r] * u[3 * j + i, r]
    for i in range(st.E_N, n):  # INS error, bias and aero-error states: identity diagonal
        for r in range(L):
            Fd[i, i, r] = 1.0
    # mean
    for i in range(n):
        for r in range(L):
            xo[i, r] = x[i, r]
    for r in range(L):
        for i in range(3):
            x[i, r] = xo[i, r] + dt[r] * a[i, r]
        x[st.DELTA_E, r] = gm[0, r] * xo[st.DELTA_E, r]
        x[st.DELTA_N, r] = gm[1, r] * xo[st.DELTA_N, r]
        e1, c13 = dry[0, r], dry[1, r]
        # Phi_t @ xo[5:10], in the scalar kernel's order (zeros of Phi_t add nothing)
        x[st.DU, r] = e1 * xo[st.DU, r]
        x[st.DV, r] = e1 * xo[st.DV, r] + c13 * xo[st.DV1, r]
        x[st.DW, r] = e1 * xo[st.DW, r] + c13 * xo[st.DW1, r]
        x[st.DV1, r] = e1 * xo[st.DV1, r]
        x[st.DW1, r] = e1 * xo[st.DW1, r]
        for i in range(3):
            x[st.E_N + i, r] = xo[st.E_N + i, r] + dt[r] * (
                u[i, r] * xo[st.B_X, r] + u[3 + i, r] * xo[st.B_Y, r] + u[6 + i, r] * xo[st.B_Z, r]
            )
    # P = F P F^T + Q over the pattern of F (columns ascending, as the scalar kernel sums).
    # The rows from B_X on (biases, aero errors) are rows of the identity (f_pattern checks
    # it): their block of F P F^T is P's own, left as it is (the same numbers: 1 * p * 1).
    # Only the entries of F P that the second product reads are formed: every column for
    # the velocity rows, columns k >= i for the rows 3 <= i < B_X (the pattern of a row
    # j >= 3 lies in [j, n), and only rows j >= i meet row i in the upper triangle).
    n_id = st.B_X
    # the three velocity rows share their pattern (hcols): one pass over it, each P entry
    # loaded once for the three rows (each row still summed over its columns in ascending order)
    _rows3_times_p(Fd, P, hcols, n, FP, n, L)
    for i in range(3, n_id):
        j0 = i
        p0 = fptr[i]
        k = fcol[p0]
        for j in range(j0, n):
            src = P[k, j] if j >= k else P[j, k]  # P is kept as its upper triangle
            for r in range(L):
                FP[i, j, r] = Fd[i, k, r] * src[r]
        for p in range(p0 + 1, fptr[i + 1]):
            k = fcol[p]
            for j in range(j0, n):
                src = P[k, j] if j >= k else P[j, k]
                for r in range(L):
                    FP[i, j, r] += Fd[i, k, r] * src[r]
    for j in range(n):  # upper triangle (i <= j), rows i < B_X (the identity block stays P)
        p0 = fptr[j]
        k = fcol[p0]
        i_end = min(j + 1, n_id)
        for i in range(i_end):
            for r in range(L):
                P[i, j, r] = FP[i, k, r] * Fd[j, k, r]
        for p in range(p0 + 1, fptr[j + 1]):
            k = fcol[p]
            for i in range(i_end):
                for r in range(L):
                    P[i, j, r] += FP[i, k, r] * Fd[j, k, r]
    for r in range(L):
        qv = cfg[K.C_ACC, r] * dt[r]
        q_ins = cfg[K.C_INSRW, r] ** 2 * dt[r]
        q_b = cfg[K.C_BRW, r] ** 2 * dt[r]
        for i in range(3):
            P[i, i, r] += qv
            P[st.E_N + i, st.E_N + i, r] += q_ins
            P[st.B_X + i, st.B_X + i, r] += q_b
        P[st.DELTA_E, st.DELTA_E, r] += gm[2, r]
        P[st.DELTA_N, st.DELTA_N, r] += gm[3, r]
        P[st.DU, st.DU, r] += dry[2, r]
        for m, aa in ((1, 3), (2, 4)):
            P[5 + m, 5 + m, r] += dry[3, r]
            P[5 + m, 5 + aa, r] += dry[4, r]
            P[5 + aa, 5 + aa, r] += dry[5, r]
        if n_aero:
            q_k = cfg[K.C_AERORW, r] ** 2 * dt[r]
            for i in range(3):
                P[st.K_X + i, st.K_X + i, r] += q_k


# --------------------------------------------------------------------------------------
# Update
# --------------------------------------------------------------------------------------
@njit(**_JIT)
def _gate_lane(
    g: int, r: int, nis: float, dt: float, s_rej: FloatArray, P: FloatArray, cfg: FloatArray
) -> tuple[bool, int, bool]:
    """``ekf._gate`` for lane r: (accept, quality bits, reopened)."""
    if nis <= cfg[K.C_GATE, r]:
        s_rej[g, r] = 0.0
        return True, 0, False
    s_rej[g, r] += dt
    if s_rej[g, r] < cfg[K.C_RECOV, r]:
        return False, K.Q_GATE_V if g == 0 else K.Q_GATE_F, False
    P[st.DELTA_E, st.DELTA_E, r] += cfg[K.C_WSIG_E, r] ** 2
    P[st.DELTA_N, st.DELTA_N, r] += cfg[K.C_WSIG_N, r] ** 2
    for i in range(3):
        P[i, i, r] += cfg[K.C_SV, r] ** 2
    s_rej[g, r] = 0.0
    return True, K.Q_DIVERGED, True


@njit(**_JIT)
def _hp_s_vel(P: FloatArray, sv2: FloatArray, HP: FloatArray, S: FloatArray) -> None:
    """H P and S = H P H^T + R for the velocity group (H = [I, 0, I at E_N])."""
    n = P.shape[0]
    L = P.shape[2]
    for i in range(3):
        for j in range(n):
            a = P[i, j] if j >= i else P[j, i]
            b = P[st.E_N + i, j] if j >= st.E_N + i else P[j, st.E_N + i]
            for r in range(L):
                HP[i, j, r] = a[r] + b[r]
    for i in range(3):
        for j in range(3):
            for r in range(L):
                S[i, j, r] = HP[i, j, r] + HP[i, st.E_N + j, r] + (sv2[r] if i == j else 0.0)


@njit(**_JIT)
def _hp_s_force(
    Hf: FloatArray, P: FloatArray, rf: FloatArray, hcols: IntArray, HP: FloatArray, S: FloatArray
) -> None:
    """H P and S for the force group; H = cache_H (``Hf``, its ``hcols`` columns) + I on the bias.

    The three rows share the columns ``hcols`` (one pass over them for the three rows, each
    P entry loaded once); row i alone has its bias column B_X + i. Each row is summed in the
    ascending order of its columns: hcols below B_X, the bias, hcols above.
    """
    n = P.shape[0]
    L = P.shape[2]
    nh = hcols.shape[0]
    _rows3_times_p(Hf, P, hcols, st.B_X, HP, n, L)  # the bias columns below
    for i in range(3):  # the bias column of row i: H = 1 there (1 * p = p, exactly)
        k = st.B_X + i
        for j in range(n):
            src = P[k, j] if j >= k else P[j, k]
            for r in range(L):
                HP[i, j, r] += src[r]
    for kk in range(nh):
        k = hcols[kk]
        if k < st.B_X:
            continue
        for j in range(n):
            src = P[k, j] if j >= k else P[j, k]
            for r in range(L):
                HP[0, j, r] += Hf[0, k, r] * src[r]
                HP[1, j, r] += Hf[1, k, r] * src[r]
                HP[2, j, r] += Hf[2, k, r] * src[r]
    for i in range(3):  # S[i, j] = sum_k HP[i, k] H[j, k] + R, in the same column order
        for kk in range(nh):
            k = hcols[kk]
            if k >= st.B_X:
                continue
            if kk == 0:
                for r in range(L):
                    S[i, 0, r] = HP[i, k, r] * Hf[0, k, r]
                    S[i, 1, r] = HP[i, k, r] * Hf[1, k, r]
                    S[i, 2, r] = HP[i, k, r] * Hf[2, k, r]
            else:
                for r in range(L):
                    S[i, 0, r] += HP[i, k, r] * Hf[0, k, r]
                    S[i, 1, r] += HP[i, k, r] * Hf[1, k, r]
                    S[i, 2, r] += HP[i, k, r] * Hf[2, k, r]
        for r in range(L):
            S[i, 0, r] += HP[i, st.B_X, r]
            S[i, 1, r] += HP[i, st.B_X + 1, r]
            S[i, 2, r] += HP[i, st.B_X + 2, r]
        for kk in range(nh):
            k = hcols[kk]
            if k < st.B_X:
                continue
            for r in range(L):
                S[i, 0, r] += HP[i, k, r] * Hf[0, k, r]
                S[i, 1, r] += HP[i, k, r] * Hf[1, k, r]
                S[i, 2, r] += HP[i, k, r] * Hf[2, k, r]
        for r in range(L):
            S[i, i, r] += rf[r]


@njit(**_JIT)
def _apply_gain(
    HP: FloatArray, Si: FloatArray, y: FloatArray, accept: Any, est: FloatArray, x: FloatArray, P: FloatArray,
    Kg: FloatArray,
) -> None:  # fmt: skip
    """K* = (HP)^T S^-1 on the updated rows (0 on rejected lanes); P (upper); x += g K* y.

    ``y`` is overwritten (zero on the rejected lanes). ``est[i] = g_i`` is the share of the
    optimal gain state i takes (1 estimated, 0 consider, between for partial update).

    The upper triangle ``i <= j`` of the Joseph form of the gain ``K_i = g_i K*_i``:
    ``P_ij - (g_i + g_j - g_i g_j) K*_i (HP)_j`` (``K*_i (HP)_j = K*_j (HP)_i``), i.e.
    ``P_ij - K*_i (HP)_j`` when either state is estimated, ``P_ij`` when both are consider
    states (see the module notes).
    """
    n = x.shape[0]
    L = x.shape[1]
    for i in range(n):
        if est[i] > 0.0:
            for r in range(L):
                h0, h1, h2 = HP[0, i, r], HP[1, i, r], HP[2, i, r]
                k0 = h0 * Si[0, 0, r] + h1 * Si[1, 0, r] + h2 * Si[2, 0, r]
                k1 = h0 * Si[0, 1, r] + h1 * Si[1, 1, r] + h2 * Si[2, 1, r]
                k2 = h0 * Si[0, 2, r] + h1 * Si[1, 2, r] + h2 * Si[2, 2, r]
                Kg[i, 0, r] = k0 if accept[r] else 0.0
                Kg[i, 1, r] = k1 if accept[r] else 0.0
                Kg[i, 2, r] = k2 if accept[r] else 0.0
    for i in range(n):
        gi = est[i]
        if gi == 1.0:
            for j in range(i, n):
                for r in range(L):
                    P[i, j, r] -= (
                        Kg[i, 0, r] * HP[0, j, r] + Kg[i, 1, r] * HP[1, j, r] + Kg[i, 2, r] * HP[2, j, r]
                    )
        elif gi > 0.0:  # partial update
            for j in range(i, n):
                gj = est[j]
                c = gi + gj - gi * gj
                for r in range(L):
                    P[i, j, r] -= c * (
                        Kg[i, 0, r] * HP[0, j, r] + Kg[i, 1, r] * HP[1, j, r] + Kg[i, 2, r] * HP[2, j, r]
                    )
        else:
            for j in range(i + 1, n):
                gj = est[j]
                if gj > 0.0:
                    for r in range(L):
                        P[i, j, r] -= gj * (
                            Kg[j, 0, r] * HP[0, i, r] + Kg[j, 1, r] * HP[1, i, r] + Kg[j, 2, r] * HP[2, i, r]
                        )
    for r in range(L):  # y is not read after the gain: masked in place
        for m in range(3):
            y[m, r] = y[m, r] if accept[r] else 0.0
    for i in range(n):
        gi = est[i]
        if gi > 0.0:
            for r in range(L):
                x[i, r] += gi * (Kg[i, 0, r] * y[0, r] + Kg[i, 1, r] * y[1, r] + Kg[i, 2, r] * y[2, r])


@njit(**_JIT)
def _nis_lanes(y: FloatArray, Si: FloatArray, nis: FloatArray) -> None:
    L = y.shape[1]
    for r in range(L):
        acc = 0.0
        for i in range(3):
            for j in range(3):
                acc += y[i, r] * Si[i, j, r] * y[j, r]
        nis[r] = acc


@njit(**_JIT)
def update_vel_lanes(
    dt: FloatArray,
    vm: FloatArray,
    x: FloatArray,
    P: FloatArray,
    s_rej: FloatArray,
    cvalid: FloatArray,
    cfg: FloatArray,
    est: FloatArray,
    bits: IntArray,
    ws: Any,
) -> None:
    """First half of ``VadEkf.update`` for every lane: the INS velocity group (resets ``bits``)."""
    L = x.shape[1]
    HP, S, Si, Kg, _, y, _, nis, rvec, acc, okv, _ = ws
    for r in range(L):
        bits[r] = 0
        cvalid[r] = 0.0  # the cached linearisation belongs to the sample whose force update set it
    any_v = False
    for r in range(L):
        okv[r] = math.isfinite(vm[0, r]) and math.isfinite(vm[1, r]) and math.isfinite(vm[2, r])
        any_v = any_v or okv[r]
        rvec[r] = cfg[K.C_SV, r] ** 2
        for i in range(3):
            y[i, r] = vm[i, r] - x[i, r] - x[st.E_N + i, r]
    if not any_v:
        for r in range(L):
            bits[r] |= K.Q_MISSING
        return
    _hp_s_vel(P, rvec, HP, S)
    _inv3_lanes(S, Si)
    _nis_lanes(y, Si, nis)
    reopened = False
    for r in range(L):
        if okv[r]:
            a, b, ro = _gate_lane(0, r, nis[r], dt[r], s_rej, P, cfg)
            acc[r] = a
            bits[r] |= b
            reopened = reopened or ro
        else:
            acc[r] = False
            bits[r] |= K.Q_MISSING
    if reopened:
        _hp_s_vel(P, rvec, HP, S)
        _inv3_lanes(S, Si)
    _apply_gain(HP, Si, y, acc, est, x, P, Kg)


@njit(**_JIT)
def update_force_lanes(
    dt: FloatArray,
    u: FloatArray,
    fm: FloatArray,
    okf: Any,
    fa: FloatArray,
    x: FloatArray,
    P: FloatArray,
    s_rej: FloatArray,
    cvalid: FloatArray,
    cf: FloatArray,
    cH: FloatArray,
    cfg: FloatArray,
    hcols: IntArray,
    est: FloatArray,
    bits: IntArray,
    ws: Any,
) -> None:
    """Second half of ``VadEkf.update``: the specific-force group, then the low-TAS bit.

    ``fa``, ``cH``: the force and its Jacobian at the current x (after the velocity group),
    evaluated by the caller for the lanes with a finite measurement (``okf``).
    """
    HP, S, Si, Kg, _, y, xprior, nis, rvec, acc, _, uvw = ws
    L = x.shape[1]
    any_f = False
    for r in range(L):
        any_f = any_f or okf[r]
    if any_f:
        nh = hcols.shape[0]
        for kk in range(nh):  # the states the posterior force correction below reads
            k = hcols[kk]
            for r in range(L):
                xprior[k, r] = x[k, r]
        for r in range(L):
            fp0, fp1, fp2 = fa[0, r] + x[st.B_X, r], fa[1, r] + x[st.B_Y, r], fa[2, r] + x[st.B_Z, r]
            rvec[r] = (
                cfg[K.C_SF, r] ** 2 + (cfg[K.C_FREL, r] * math.sqrt(fp0 * fp0 + fp1 * fp1 + fp2 * fp2)) ** 2
            )
            y[0, r], y[1, r], y[2, r] = fm[0, r] - fp0, fm[1, r] - fp1, fm[2, r] - fp2
        _hp_s_force(cH, P, rvec, hcols, HP, S)
        _inv3_lanes(S, Si)
        _nis_lanes(y, Si, nis)
        reopened = False
        for r in range(L):
            if okf[r]:
                a, b, ro = _gate_lane(1, r, nis[r], dt[r], s_rej, P, cfg)
                acc[r] = a
                bits[r] |= b
                reopened = reopened or ro
                cvalid[r] = 1.0
                for i in range(3):
                    cf[i, r] = fa[i, r]
            else:
                acc[r] = False
                bits[r] |= K.Q_MISSING
        if reopened:
            _hp_s_force(cH, P, rvec, hcols, HP, S)
            _inv3_lanes(S, Si)
        _apply_gain(HP, Si, y, acc, est, x, P, Kg)
        # first-order force at the posterior, reused by the next prediction (the three rows in
        # one pass over hcols; y, no longer needed, holds the sums)
        for m in range(3):
            for r in range(L):
                y[m, r] = 0.0
        for kk in range(nh):
            k = hcols[kk]
            for r in range(L):
                d = x[k, r] - xprior[k, r]
                y[0, r] += cH[0, k, r] * d
                y[1, r] += cH[1, k, r] * d
                y[2, r] += cH[2, k, r] * d
        for r in range(L):
            if acc[r]:
                cf[0, r] = fa[0, r] + y[0, r]
                cf[1, r] = fa[1, r] + y[1, r]
                cf[2, r] = fa[2, r] + y[2, r]
    else:
        for r in range(L):
            bits[r] |= K.Q_MISSING
    _tas_body_lanes(x, u, uvw)
    for r in range(L):
        V = math.sqrt(uvw[0, r] * uvw[0, r] + uvw[1, r] * uvw[1, r] + uvw[2, r] * uvw[2, r])
        if V < cfg[K.C_TASMIN, r]:
            bits[r] |= K.Q_LOW_TAS


# --------------------------------------------------------------------------------------
# Aerodynamic model, lanes innermost
# --------------------------------------------------------------------------------------
@njit(inline="always", **_JIT)
def _locate_segments(
    k: int,
    src: int,
    off: int,
    ng: int,
    pool: FloatArray,
    rv: FloatArray,
    tfr: FloatArray,
    tin: FloatArray,
    tidx: Any,
    tih: FloatArray,
    tmp: FloatArray,
    L: int,
) -> None:
    """Table axis ``k`` of every lane: clamped input, segment, fraction in it and 1/width.

    The input is register ``src``; the axis' ``ng`` breakpoints start at ``pool[off]``.
    ``tin`` is 1 where the input lies strictly inside the grid (the partial is zero at a
    clamp). Inlined into :func:`eval_force_lanes` (its ``noalias`` lane loops).
    """
    lo, hi = pool[off], pool[off + ng - 1]
    for r in range(L):
        xv = rv[src, r]
        tfr[k, r] = min(max(xv, lo), hi)
        tin[k, r] = 1.0 if (xv > lo and xv < hi) else 0.0
        tmp[0, r] = 0.0
    for kg in range(ng):  # searchsorted(grid, x, "right") by counting (the grid increases)
        gk = pool[off + kg]
        for r in range(L):
            tmp[0, r] += 1.0 if gk <= tfr[k, r] else 0.0
    for r in range(L):
        i0 = min(max(int(tmp[0, r]) - 1, 0), ng - 2)
        g0 = pool[off + i0]
        h = pool[off + i0 + 1] - g0
        tidx[k, r] = i0
        tfr[k, r] = (tfr[k, r] - g0) / h
        tih[k, r] = 1.0 / h


@njit(**_JIT)
def eval_force_lanes(
    prog: Any,
    alpha: FloatArray,
    beta: FloatArray,
    mach: FloatArray,
    tas: FloatArray,
    u: FloatArray,
    others: FloatArray,
    lw: Any,
    out: FloatArray,
    given_trig: bool = False,
) -> None:
    """``aero_program.eval_force_coefficients`` of every lane into ``out`` (5, 3, L).

    The same register program and arithmetic, each instruction over all lanes (the table
    look-ups per lane with the scalar routines). Only the instructions of :data:`LANE_OPS`.
    ``given_trig``: the cosines and sines of alpha and beta are already in ``lw[11]`` (rows
    cos a, sin a, cos b, sin b; :func:`specific_force_lanes` forms them from the velocity);
    otherwise they are computed here with the library functions, as the scalar evaluator.
    """
    code, pool, ipool, frame, term_scale, span, chord, _ = prog
    var, rv, rg, c, g, parts_l, val_l, xs, parts, sc, _, trig, tmp4, ind, tidx, tfr, tih, tin = lw
    L = alpha.shape[0]
    nc = u.shape[0] - K.U_CTRL
    for m in range(5):  # the other rows: the same entries written every call, the rest stay zero
        for r in range(L):
            var[ap.V_CLSQ, m, r] = 0.0
    if not given_trig:
        for r in range(L):
            trig[0, r], trig[1, r] = math.cos(alpha[r]), math.sin(alpha[r])
            trig[2, r], trig[3, r] = math.cos(beta[r]), math.sin(beta[r])
    for r in range(L):  # no library calls and no inner loops: vectorised
        a_, b_, v_ = alpha[r], beta[r], tas[r]
        var[ap.V_ALPHA, 0, r], var[ap.V_ALPHA, 1, r] = a_, 1.0
        var[ap.V_BETA, 0, r], var[ap.V_BETA, 2, r] = b_, 1.0
        var[ap.V_MACH, 0, r], var[ap.V_MACH, 3, r] = mach[r], 1.0
        var[ap.V_TAS, 0, r], var[ap.V_TAS, 4, r] = v_, 1.0
        var[ap.V_QBAR, 0, r] = 1.0
        var[ap.V_ALT, 0, r], var[ap.V_P, 0, r] = u[K.U_ALT, r], u[K.U_P, r]
        var[ap.V_Q, 0, r], var[ap.V_R, 0, r] = u[K.U_Q, r], u[K.U_R, r]
        safe_v = v_ if v_ != 0.0 else math.inf
        val = span / (2.0 * safe_v)
        var[ap.V_BI2VEL, 0, r], var[ap.V_BI2VEL, 4, r] = val, -val / safe_v
        val = chord / (2.0 * safe_v)
        var[ap.V_CI2VEL, 0, r], var[ap.V_CI2VEL, 4, r] = val, -val / safe_v
        ca, sa, cb, sb = trig[0, r], trig[1, r], trig[2, r], trig[3, r]
        var[ap.V_UAERO, 0, r] = v_ * ca * cb
        var[ap.V_UAERO, 1, r], var[ap.V_UAERO, 2, r], var[ap.V_UAERO, 4, r] = (
            -v_ * sa * cb,
            -v_ * ca * sb,
            ca * cb,
        )
        var[ap.V_VAERO, 0, r] = v_ * sb
        var[ap.V_VAERO, 2, r], var[ap.V_VAERO, 4, r] = v_ * cb, sb
        var[ap.V_WAERO, 0, r] = v_ * sa * cb
        var[ap.V_WAERO, 1, r], var[ap.V_WAERO, 2, r], var[ap.V_WAERO, 4, r] = (
            v_ * ca * cb,
            -v_ * sa * sb,
            sa * cb,
        )
    for k in range(nc):
        for r in range(L):
            var[ap.N_FIXED_VARS + k, 0, r] = u[K.U_CTRL + k, r]
    for k in range(others.shape[0]):
        for r in range(L):
            var[ap.N_FIXED_VARS + nc + k, 0, r] = others[k]
    for j in range(3):
        for r in range(L):
            c[j, r] = 0.0
    for j in range(12):
        for r in range(L):
            g[j, r] = 0.0
    for j in range(5):
        for r in range(L):
            ind[j, r] = 0.0
    for i in range(code.shape[0]):
        op, dst, a, b, cc = code[i, 0], code[i, 1], code[i, 2], code[i, 3], code[i, 4]
        # each instruction: one lane loop for the value and its four derivative columns
        if op == ap.OP_CONST:
            s = pool[a]
            for r in range(L):
                rv[dst, r] = s
                rg[dst, 0, r] = 0.0
                rg[dst, 1, r] = 0.0
                rg[dst, 2, r] = 0.0
                rg[dst, 3, r] = 0.0
        elif op == ap.OP_VAR:
            s = pool[b]
            for r in range(L):
                rv[dst, r] = var[a, 0, r] * s
                rg[dst, 0, r] = var[a, 1, r] * s
                rg[dst, 1, r] = var[a, 2, r] * s
                rg[dst, 2, r] = var[a, 3, r] * s
                rg[dst, 3, r] = var[a, 4, r] * s
        elif op == ap.OP_MUL:
            for r in range(L):
                va, vb = rv[a, r], rv[b, r]
                g0 = rg[a, 0, r] * vb + rg[b, 0, r] * va
                g1 = rg[a, 1, r] * vb + rg[b, 1, r] * va
                g2 = rg[a, 2, r] * vb + rg[b, 2, r] * va
                g3 = rg[a, 3, r] * vb + rg[b, 3, r] * va
                rg[dst, 0, r], rg[dst, 1, r], rg[dst, 2, r], rg[dst, 3, r] = g0, g1, g2, g3
                rv[dst, r] = va * vb
        elif op == ap.OP_SCALE:
            s = pool[b]
            for r in range(L):
                rv[dst, r] = rv[a, r] * s
                rg[dst, 0, r] = rg[a, 0, r] * s
                rg[dst, 1, r] = rg[a, 1, r] * s
                rg[dst, 2, r] = rg[a, 2, r] * s
                rg[dst, 3, r] = rg[a, 3, r] * s
        elif op == ap.OP_ADD:
            for r in range(L):
                rv[dst, r] = rv[a, r] + rv[b, r]
                rg[dst, 0, r] = rg[a, 0, r] + rg[b, 0, r]
                rg[dst, 1, r] = rg[a, 1, r] + rg[b, 1, r]
                rg[dst, 2, r] = rg[a, 2, r] + rg[b, 2, r]
                rg[dst, 3, r] = rg[a, 3, r] + rg[b, 3, r]
        elif op == ap.OP_SUB:
            for r in range(L):
                rv[dst, r] = rv[a, r] - rv[b, r]
                rg[dst, 0, r] = rg[a, 0, r] - rg[b, 0, r]
                rg[dst, 1, r] = rg[a, 1, r] - rg[b, 1, r]
                rg[dst, 2, r] = rg[a, 2, r] - rg[b, 2, r]
                rg[dst, 3, r] = rg[a, 3, r] - rg[b, 3, r]
        elif op == ap.OP_TABLE_LIN and ipool[a] == 1 and ipool[a + 3] > 1:
            # one-dimensional table, all lanes at once (as aero_program._table_linear with d = 1:
            # the same clamp, segment, weights and partial)
            src = ipool[b]
            voff, off, ng, stride = ipool[a + 1], ipool[a + 2], ipool[a + 3], ipool[a + 4]
            lo, hi = pool[off], pool[off + ng - 1]
            for r in range(L):
                xv = rv[src, r]
                tmp4[0, r] = min(max(xv, lo), hi)
                tmp4[1, r] = 1.0 if (xv > lo and xv < hi) else 0.0
                tmp4[2, r] = 0.0
            for kg in range(ng):  # searchsorted(grid, x, "right") by counting (the grid increases)
                gk = pool[off + kg]
                for r in range(L):
                    tmp4[2, r] += 1.0 if gk <= tmp4[0, r] else 0.0
            for r in range(L):
                i0 = min(max(int(tmp4[2, r]) - 1, 0), ng - 2)
                g0 = pool[off + i0]
                h = pool[off + i0 + 1] - g0
                fr = (tmp4[0, r] - g0) / h
                ih = 1.0 / h
                cv0, cv1 = pool[voff + i0 * stride], pool[voff + (i0 + 1) * stride]
                val_l[r] = (1.0 - fr) * cv0 + fr * cv1
                parts_l[0, r] = (-ih * cv0 + ih * cv1) if tmp4[1, r] != 0.0 else 0.0
            for m in range(4):
                for r in range(L):
                    rg[dst, m, r] = rg[src, m, r] * parts_l[0, r]
            for r in range(L):
                rv[dst, r] = val_l[r]
        elif op == ap.OP_TABLE_LIN and ipool[a] == 2 and cc == 2 and ipool[a + 3] > 1 and ipool[a + 6] > 1:
            # two-dimensional table: the general path below written out for d = 2 (the same
            # clamps, segments, corner order, weights and partials), its lanes vectorised
            voff = ipool[a + 1]
            for k in range(2):
                off, ng = ipool[a + 2 + 3 * k], ipool[a + 3 + 3 * k]
                _locate_segments(k, ipool[b + k], off, ng, pool, rv, tfr, tin, tidx, tih, tmp4, L)
            st0, st1 = ipool[a + 4], ipool[a + 7]
            src0, src1 = ipool[b], ipool[b + 1]
            for r in range(L):
                base = voff + tidx[0, r] * st0 + tidx[1, r] * st1
                c00, c10 = pool[base], pool[base + st0]
                c01, c11 = pool[base + st1], pool[base + st0 + st1]
                f0, f1 = tfr[0, r], tfr[1, r]
                e0, e1 = 1.0 - f0, 1.0 - f1
                ih0, ih1 = tih[0, r], tih[1, r]
                value = 0.0  # corners (0, 0), (1, 0), (0, 1), (1, 1)
                value += e0 * e1 * c00
                value += f0 * e1 * c10
                value += e0 * f1 * c01
                value += f0 * f1 * c11
                p0 = 0.0
                p0 += -ih0 * e1 * c00
                p0 += ih0 * e1 * c10
                p0 += -ih0 * f1 * c01
                p0 += ih0 * f1 * c11
                p1 = 0.0
                p1 += -ih1 * e0 * c00
                p1 += -ih1 * f0 * c10
                p1 += ih1 * e0 * c01
                p1 += ih1 * f0 * c11
                p0 = p0 if tin[0, r] != 0.0 else 0.0
                p1 = p1 if tin[1, r] != 0.0 else 0.0
                d0 = 0.0 + rg[src0, 0, r] * p0 + rg[src1, 0, r] * p1
                d1 = 0.0 + rg[src0, 1, r] * p0 + rg[src1, 1, r] * p1
                d2 = 0.0 + rg[src0, 2, r] * p0 + rg[src1, 2, r] * p1
                d3 = 0.0 + rg[src0, 3, r] * p0 + rg[src1, 3, r] * p1
                rg[dst, 0, r], rg[dst, 1, r], rg[dst, 2, r], rg[dst, 3, r] = d0, d1, d2, d3
                rv[dst, r] = value
        elif op == ap.OP_TABLE_LIN:
            # multilinear table of any dimension, per lane without calls (aero_program._table_linear:
            # the same clamps, segments, corner order, weights and partials)
            d = ipool[a]
            voff = ipool[a + 1]
            for k in range(d):
                off, ng = ipool[a + 2 + 3 * k], ipool[a + 3 + 3 * k]
                if ng == 1:
                    for r in range(L):
                        tidx[k, r] = 0
                        tfr[k, r] = 0.0
                        tih[k, r] = 0.0
                        tin[k, r] = 0.0
                    continue
                _locate_segments(k, ipool[b + k], off, ng, pool, rv, tfr, tin, tidx, tih, tmp4, L)
            for r in range(L):
                value = 0.0
                for k in range(d):
                    parts_l[k, r] = 0.0
                for corner in range(1 << d):
                    flat = voff
                    for k in range(d):
                        bit = (corner >> k) & 1
                        flat += (tidx[k, r] + (bit if ipool[a + 3 + 3 * k] > 1 else 0)) * ipool[a + 4 + 3 * k]
                    cv = pool[flat]
                    weight = 1.0
                    for k in range(d):
                        bit = (corner >> k) & 1
                        if ipool[a + 3 + 3 * k] == 1:
                            fk = 1.0 if bit == 0 else 0.0
                        else:
                            fk = tfr[k, r] if bit else 1.0 - tfr[k, r]
                        weight = weight * fk
                    value += weight * cv
                    for k in range(d):
                        if ipool[a + 3 + 3 * k] == 1:
                            continue
                        w = (1.0 if (corner >> k) & 1 else -1.0) * tih[k, r]
                        for j in range(d):
                            if j != k:
                                bj = (corner >> j) & 1
                                if ipool[a + 3 + 3 * j] == 1:
                                    fj = 1.0 if bj == 0 else 0.0
                                else:
                                    fj = tfr[j, r] if bj else 1.0 - tfr[j, r]
                                w = w * fj
                        parts_l[k, r] += w * cv
                for k in range(d):
                    if tin[k, r] == 0.0:
                        parts_l[k, r] = 0.0
                val_l[r] = value
            for m in range(4):
                for r in range(L):
                    tmp4[m, r] = 0.0
                for k in range(cc):
                    src = ipool[b + k]
                    for r in range(L):
                        tmp4[m, r] += rg[src, m, r] * parts_l[k, r]
            for m in range(4):
                for r in range(L):
                    rg[dst, m, r] = tmp4[m, r]
            for r in range(L):
                rv[dst, r] = val_l[r]
        elif op == ap.OP_TABLE_NET:
            d = ipool[a]
            for r in range(L):
                for k in range(cc):
                    xs[k] = rv[ipool[b + k], r]
                val_l[r] = ap._table_net(pool, ipool, a, xs, d, parts, sc)
                for k in range(cc):
                    parts_l[k, r] = parts[k]
            for m in range(4):
                for r in range(L):
                    tmp4[m, r] = 0.0
                for k in range(cc):
                    src = ipool[b + k]
                    for r in range(L):
                        tmp4[m, r] += rg[src, m, r] * parts_l[k, r]
            for m in range(4):
                for r in range(L):
                    rg[dst, m, r] = tmp4[m, r]
            for r in range(L):
                rv[dst, r] = val_l[r]
        elif op == ap.OP_ACCUM:
            for r in range(L):
                c[b, r] += rv[a, r]
                g[b * 4, r] += rg[a, 0, r]
                g[b * 4 + 1, r] += rg[a, 1, r]
                g[b * 4 + 2, r] += rg[a, 2, r]
                g[b * 4 + 3, r] += rg[a, 3, r]
        elif op == _OP_ACCUM_IND:  # a drag term reading aero/cl-squared: the induced-drag slots too
            for r in range(L):
                ind[0, r] += rv[a, r]
                ind[1, r] += rg[a, 0, r]
                ind[2, r] += rg[a, 1, r]
                ind[3, r] += rg[a, 2, r]
                ind[4, r] += rg[a, 3, r]
        elif op == ap.OP_CLSQ:
            for r in range(L):
                cl = c[2, r] * term_scale
                var[ap.V_CLSQ, 0, r] = cl * cl
                for m in range(4):
                    var[ap.V_CLSQ, 1 + m, r] = 2.0 * cl * g[2 * 4 + m, r] * term_scale
        else:
            raise NotImplementedError("ADB instruction outside LANE_OPS")
    for j in range(3):
        # term_scale, and for the frames other than body the sign flip of the axial and normal
        # coefficients (a multiplication by -1: exact, so one product is the same as two)
        sgn = 1.0 if (j == 1 or frame == 0) else -1.0
        f = term_scale * sgn
        for r in range(L):
            c[j, r] *= f
        for m in range(4):
            for r in range(L):
                g[j * 4 + m, r] *= f
    for j in range(5):
        for r in range(L):
            ind[j, r] *= term_scale
    if frame == 0:  # body
        for j in range(3):
            for r in range(L):
                out[0, j, r] = c[j, r]
            for m in range(4):
                for r in range(L):
                    out[1 + m, j, r] = g[j * 4 + m, r]
        return
    if frame == 1:  # axial-normal
        for r in range(L):
            for j in range(3):
                out[0, j, r] = c[j, r]
                for m in range(4):
                    out[1 + m, j, r] = g[j * 4 + m, r]
        return
    for r in range(L):
        ca, sa, cb, sb = trig[0, r], trig[1, r], trig[2, r], trig[3, r]
        if frame == 3:  # stability: no sideslip rotation
            cb, sb = 1.0, 0.0
        # T_body_from_wind applied to the coefficient and its four gradient columns
        for col in range(5):
            if col == 0:
                x, y, z = c[0, r], c[1, r], c[2, r]
            else:
                x, y, z = g[0 * 4 + col - 1, r], g[1 * 4 + col - 1, r], g[2 * 4 + col - 1, r]
            h = cb * x - sb * y
            out[col, 0, r] = ca * h - sa * z
            out[col, 1, r] = sb * x + cb * y
            out[col, 2, r] = sa * h + ca * z
        x, y, z = c[0, r], c[1, r], c[2, r]
        h = cb * x - sb * y
        out[1, 0, r] += -sa * h - ca * z
        out[1, 2, r] += ca * h - sa * z
        if frame == 2:
            dh = -sb * x - cb * y
            out[2, 0, r] += ca * dh
            out[2, 1, r] += cb * x - sb * y
            out[2, 2, r] += sa * dh


@njit(**_JIT)
def specific_force_lanes(
    x: FloatArray,
    u: FloatArray,
    n_aero: int,
    scale_form: bool,
    cfg: FloatArray,
    prog: Any,
    others: FloatArray,
    lw: Any,
    sw: Any,
    f: FloatArray,
    H: FloatArray,
) -> None:
    """``ekf.specific_force`` of every lane: f (3, L) and the Jacobian's pattern columns in H (3, n, L)."""
    L = x.shape[1]
    alpha, beta, mach, tas, J, ao, uvw = sw
    ind, trig = lw[13], lw[11]
    _tas_body_lanes(x, u, uvw)
    for r in range(L):  # the library calls (scalar), apart from the loop below (vectorised)
        uu, vv, ww = uvw[0, r], uvw[1, r], uvw[2, r]
        V = math.sqrt(uu * uu + vv * vv + ww * ww)
        alpha[r] = math.atan2(ww, uu)
        beta[r] = math.asin(max(-1.0, min(1.0, vv / V))) if V > 0 else 0.0
    degenerate = False
    for r in range(L):
        uu, vv, ww = uvw[0, r], uvw[1, r], uvw[2, r]
        V2 = uu * uu + vv * vv + ww * ww
        V = math.sqrt(V2)
        v_min = cfg[K.C_TASMIN, r]
        V2r = max(V2, v_min * v_min)
        Vr = math.sqrt(V2r)
        uw0 = math.sqrt(uu * uu + ww * ww)
        uw2 = max(uu * uu + ww * ww, v_min * v_min)
        uw = math.sqrt(uw2)
        J[0, r], J[1, r], J[2, r] = uu / Vr, vv / Vr, ww / Vr
        J[3, r], J[4, r], J[5, r] = -ww / uw2, 0.0, uu / uw2
        J[6, r], J[7, r], J[8, r] = -vv * uu / (V2r * uw), uw / V2r, -vv * ww / (V2r * uw)
        tas[r] = V
        mach[r] = V / u[K.U_A, r]
        # cos, sin of alpha = atan2(w, u) and of beta = asin(v / V), without the library calls
        # (the same values to rounding): u / |(u, w)|, w / |(u, w)|, |(u, w)| / V, v / V
        trig[0, r], trig[1, r] = uu / uw0, ww / uw0
        trig[2, r], trig[3, r] = uw0 / V, max(-1.0, min(1.0, vv / V))
        degenerate = degenerate or not (uw0 > 0.0)
    if degenerate:  # u = w = 0 (or V = 0): the library's values of the angles set above
        for r in range(L):
            uu, ww = uvw[0, r], uvw[2, r]
            if not (uu * uu + ww * ww > 0.0):
                trig[0, r], trig[1, r] = math.cos(alpha[r]), math.sin(alpha[r])
                trig[2, r], trig[3, r] = math.cos(beta[r]), math.sin(beta[r])
    eval_force_lanes(prog, alpha, beta, mach, tas, u, others, lw, ao, True)
    for r in range(L):
        V = tas[r]
        a_s = u[K.U_A, r]
        qbar = u[K.U_RHO, r] * V * V
        sm = u[K.U_SM, r]
        ca, sa = trig[0, r], trig[1, r]  # cos, sin of alpha and beta from eval_force_lanes
        c0, c1, c2 = ao[0, 0, r], ao[0, 1, r], ao[0, 2, r]
        dva = ao[4, 0, r] + ao[3, 0, r] / a_s
        dvb = ao[4, 1, r] + ao[3, 1, r] / a_s
        dvc = ao[4, 2, r] + ao[3, 2, r] / a_s
        r0, r1, r2 = 0.0, 0.0, 0.0
        if n_aero:
            cs0 = ca * c0 + sa * c2
            cs1 = c1
            cs2 = -sa * c0 + ca * c2
            k0, k1, k2 = x[st.K_X, r], x[st.K_Y, r], x[st.K_Z, r]
            if scale_form:
                r0, r1, r2 = cs0, cs1, cs2
                s0, s1, s2 = 1.0 + k0, 1.0 + k1, 1.0 + k2
                e0, e1, e2 = s0 * cs0, s1 * cs1, s2 * cs2
            else:
                r0, r1, r2 = abs(cs0), abs(cs1), abs(cs2)
                s0, s1, s2 = 1.0, 1.0, 1.0
                e0, e1, e2 = cs0 + k0 * r0, cs1 + k1 * r1, cs2 + k2 * r2
            # induced drag of the corrected lift (as ekf.specific_force; zero without the slots)
            cdi = ind[0, r]
            sign_cl = 1.0 if cs2 <= 0.0 else -1.0
            if scale_form:
                lam, dlam = 1.0 + k2, 1.0
            else:
                lam, dlam = 1.0 - k2 * sign_cl, -sign_cl
            fac = lam * lam - 1.0
            cbt, sbt = trig[2, r], trig[3, r]
            dd = cdi * fac
            e0 -= cbt * dd
            e1 -= sbt * dd
            ce0, ce1, ce2 = ca * e0 - sa * e2, e1, sa * e0 + ca * e2
            m0, m2 = -sa * e0 - ca * e2, ca * e0 - sa * e2
            t0, t2 = -sa * c0 + ca * c2, -ca * c0 - sa * c2
            if scale_form:
                a0 = t0 + (ca * ao[1, 0, r] + sa * ao[1, 2, r])
                a1 = ao[1, 1, r]
                a2 = t2 + (-sa * ao[1, 0, r] + ca * ao[1, 2, r])
                dca0 = m0 + (ca * s0 * a0 - sa * s2 * a2)
                dca1 = s1 * a1
                dca2 = m2 + (sa * s0 * a0 + ca * s2 * a2)
                b0 = ca * ao[2, 0, r] + sa * ao[2, 2, r]
                b2 = -sa * ao[2, 0, r] + ca * ao[2, 2, r]
                dcb0, dcb1, dcb2 = ca * s0 * b0 - sa * s2 * b2, s1 * ao[2, 1, r], sa * s0 * b0 + ca * s2 * b2
                w0 = ca * dva + sa * dvc
                w2 = -sa * dva + ca * dvc
                dcv0, dcv1, dcv2 = ca * s0 * w0 - sa * s2 * w2, s1 * dvb, sa * s0 * w0 + ca * s2 * w2
            else:
                dca0 = m0 + (ca * t0 - sa * t2) + ao[1, 0, r]
                dca1 = ao[1, 1, r]
                dca2 = m2 + (sa * t0 + ca * t2) + ao[1, 2, r]
                dcb0, dcb1, dcb2 = ao[2, 0, r], ao[2, 1, r], ao[2, 2, r]
                dcv0, dcv1, dcv2 = dva, dvb, dvc
            va = -fac * ind[1, r]
            dca0 += ca * cbt * va
            dca1 += sbt * va
            dca2 += sa * cbt * va
            vb = -fac * ind[2, r]
            vb0, vb1 = cbt * vb + sbt * dd, sbt * vb - cbt * dd
            dcb0 += ca * vb0
            dcb1 += vb1
            dcb2 += sa * vb0
            vv = -fac * (ind[4, r] + ind[3, r] / a_s)
            dcv0 += ca * cbt * vv
            dcv1 += sbt * vv
            dcv2 += sa * cbt * vv
        else:
            ce0, ce1, ce2 = c0, c1, c2
            dca0, dca1, dca2 = ao[1, 0, r], ao[1, 1, r], ao[1, 2, r]
            dcb0, dcb1, dcb2 = ao[2, 0, r], ao[2, 1, r], ao[2, 2, r]
            dcv0, dcv1, dcv2 = dva, dvb, dvc
        sq = sm * qbar
        f[0, r], f[1, r], f[2, r] = sq * ce0, sq * ce1, sq * ce2
        dq = 2.0 * u[K.U_RHO, r] * V
        ce = (ce0, ce1, ce2)
        dcv = (dcv0, dcv1, dcv2)
        dca = (dca0, dca1, dca2)
        dcb = (dcb0, dcb1, dcb2)
        for i in range(3):
            g0 = ce[i] * dq + qbar * dcv[i]
            g1 = qbar * dca[i]
            g2 = qbar * dcb[i]
            D0 = sm * (g0 * J[0, r] + g1 * J[3, r] + g2 * J[6, r])
            D1 = sm * (g0 * J[1, r] + g1 * J[4, r] + g2 * J[7, r])
            D2 = sm * (g0 * J[2, r] + g1 * J[5, r] + g2 * J[8, r])
            for j in range(3):
                H[i, j, r] = D0 * u[j, r] + D1 * u[3 + j, r] + D2 * u[6 + j, r]
            H[i, st.DELTA_N, r] = -H[i, 0, r]
            H[i, st.DELTA_E, r] = -H[i, 1, r]
            H[i, st.DU, r] = D0
            H[i, st.DV, r] = D1
            H[i, st.DW, r] = D2
        if n_aero:
            H[0, st.K_X, r], H[0, st.K_Y, r], H[0, st.K_Z, r] = sq * ca * r0, 0.0, -sq * sa * r2
            H[1, st.K_X, r], H[1, st.K_Y, r], H[1, st.K_Z, r] = 0.0, sq * r1, 0.0
            H[2, st.K_X, r], H[2, st.K_Y, r], H[2, st.K_Z, r] = sq * sa * r0, 0.0, sq * ca * r2
            kz = sq * cdi * 2.0 * lam * dlam
            H[0, st.K_Z, r] -= kz * ca * cbt
            H[1, st.K_Z, r] -= kz * sbt
            H[2, st.K_Z, r] -= kz * sa * cbt


# --------------------------------------------------------------------------------------
# Air data (streaming.air_data_out), lanes innermost
# --------------------------------------------------------------------------------------
@njit(**_JIT)
def air_data_lanes(
    x: FloatArray,
    P: FloatArray,
    u: FloatArray,
    sigma_t: FloatArray,
    bits: IntArray,
    out: FloatArray,
    aws: Any,
) -> None:
    """``streaming.air_data_out`` of every lane: air data (Eq. 17) and 1-sigma into out (N_OUT, L)."""
    L = x.shape[1]
    uvw, jad, g, a_s, var = aws
    for r in range(L):
        tn = x[0, r] - u[K.U_WN, r] - x[st.DELTA_N, r]
        te = x[1, r] - u[K.U_WE, r] - x[st.DELTA_E, r]
        td = x[2, r]
        for i in range(3):
            uvw[i, r] = u[3 * i, r] * tn + u[3 * i + 1, r] * te + u[3 * i + 2, r] * td + x[5 + i, r]
    for r in range(L):
        uu, vv, ww = uvw[0, r], uvw[1, r], uvw[2, r]
        V2 = uu * uu + vv * vv + ww * ww
        V = math.sqrt(V2)
        out[0, r] = math.atan2(ww, uu)
        out[1, r] = math.asin(min(1.0, max(-1.0, vv / V))) if V > 0 else 0.0
        a_s[r] = math.sqrt(GAMMA_AIR * R_AIR * u[K.U_T, r])
        out[2, r] = V / a_s[r]
        out[3, r] = V
        uw2 = uu * uu + ww * ww
        uw = math.sqrt(uw2)
        jad[0, r], jad[1, r], jad[2, r] = uu / V, vv / V, ww / V
        jad[3, r], jad[4, r], jad[5, r] = -ww / uw2, 0.0, uu / uw2
        jad[6, r], jad[7, r], jad[8, r] = -vv * uu / (V2 * uw), uw / V2, -vv * ww / (V2 * uw)
    for q in range(3):
        # g = J_ad[q] @ d TAS_body / d x on the states 0-7 (streaming._jrow)
        for r in range(L):
            j0, j1, j2 = jad[3 * q, r], jad[3 * q + 1, r], jad[3 * q + 2, r]
            for a in range(3):
                g[a, r] = j0 * u[a, r] + j1 * u[3 + a, r] + j2 * u[6 + a, r]
            g[st.DELTA_N, r] = -(j0 * u[0, r] + j1 * u[3, r] + j2 * u[6, r])
            g[st.DELTA_E, r] = -(j0 * u[1, r] + j1 * u[4, r] + j2 * u[7, r])
            g[st.DU, r], g[st.DV, r], g[st.DW, r] = j0, j1, j2
            var[q, r] = 0.0
        for a in range(N_TAS_COLS):
            for r in range(L):
                jad[9, r] = 0.0
            for b in range(N_TAS_COLS):
                for r in range(L):
                    jad[9, r] += P[min(a, b), max(a, b), r] * g[b, r]
            for r in range(L):
                var[q, r] += g[a, r] * jad[9, r]
    for r in range(L):
        tas_std = math.sqrt(max(var[0, r], 0.0))
        T = u[K.U_T, r]
        rel_t = sigma_t[r] / (2.0 * T) if T > 0 else 0.0
        mach = out[2, r]
        out[4, r] = u[K.U_WN, r] + x[st.DELTA_N, r]
        out[5, r] = u[K.U_WE, r] + x[st.DELTA_E, r]
        out[6, r] = math.sqrt(max(var[1, r], 0.0))
        out[7, r] = math.sqrt(max(var[2, r], 0.0))
        out[8, r] = math.sqrt((tas_std / a_s[r]) ** 2 + (mach * rel_t) ** 2)
        out[9, r] = tas_std
        out[10, r] = math.sqrt(max(P[st.DELTA_N, st.DELTA_N, r], 0.0))
        out[11, r] = math.sqrt(max(P[st.DELTA_E, st.DELTA_E, r], 0.0))
        out[12, r], out[13, r] = T, u[K.U_PS, r]
        out[14, r] = 0.5 * GAMMA_AIR * u[K.U_PS, r] * mach**2
        out[15, r] = bits[r]


# --------------------------------------------------------------------------------------
# Driver
# --------------------------------------------------------------------------------------
@njit(**_JIT)
def _force_scalar(
    r: int, x: FloatArray, urow: FloatArray, flags: Any, cfg: FloatArray, prog: Any, others: FloatArray,
    aw: Any, xl: FloatArray, fl: FloatArray, Hl: FloatArray, hcols: IntArray, f_out: FloatArray,
    H_out: FloatArray, dt: float, update_lowpass: bool, lps: FloatArray, lpw: Any,
) -> None:  # fmt: skip
    """The scalar ``ekf.force_and_jacobian`` of lane r (gathered, evaluated, scattered); ``cfg``
    the lane's configuration column, ``lps`` its filter scalars (the Jacobian low-pass)."""
    n = x.shape[0]
    n_aero, scale_form = flags[K.F_NAERO], flags[K.F_FORM_SCALE] != 0
    tas_min = cfg[K.C_TASMIN]
    mean_flow = flags[K.F_MEAN_FLOW] != 0
    for i in range(n):
        xl[i] = x[i, r]
    if mean_flow:  # the Jacobian at the mean flow (gust states zeroed) first
        for i in range(5):
            xl[st.DU + i] = 0.0
    K.specific_force(xl, urow, n_aero, scale_form, tas_min, prog, others, aw, fl, Hl)
    if cfg[K.C_JLP] > 0.0:
        K._lowpass_terms(xl, urow, fl, Hl, n_aero, dt, cfg, lps, update_lowpass, lpw[0], lpw[1])
    for i in range(3):
        for kk in range(hcols.shape[0]):
            H_out[i, hcols[kk], r] = Hl[i, hcols[kk]]
    if mean_flow:  # the force at x, without derivatives
        for i in range(n):
            xl[i] = x[i, r]
        K.specific_force(xl, urow, n_aero, scale_form, tas_min, prog, others, aw, fl, Hl, False)
    for i in range(3):
        f_out[i, r] = fl[i]


@njit(**_JIT)
def _lowpass_lanes(
    xj: FloatArray, u: FloatArray, fj: FloatArray, cH: FloatArray, n_aero: int, dt: FloatArray,
    cfg: FloatArray, okf: Any, lps: FloatArray, hcols: IntArray, xl: FloatArray, ul: FloatArray,
    fl: FloatArray, Hl: FloatArray, cl: FloatArray, lpw: Any,
) -> None:  # fmt: skip
    """``ekf._lowpass_terms`` (with the update) on the lanes with a force update (``okf``)."""
    n, L = xj.shape[0], xj.shape[1]
    for r in range(L):
        if not okf[r] or cfg[K.C_JLP, r] <= 0.0:
            continue
        for i in range(n):
            xl[i] = xj[i, r]
        for c in range(u.shape[0]):
            ul[c] = u[c, r]
        for c in range(cfg.shape[0]):
            cl[c] = cfg[c, r]
        for i in range(3):
            fl[i] = fj[i, r]
            for kk in range(hcols.shape[0]):
                Hl[i, hcols[kk]] = cH[i, hcols[kk], r]
        K._lowpass_terms(xl, ul, fl, Hl, n_aero, dt[r], cl, lps[r], True, lpw[0], lpw[1])
        for i in range(3):
            for kk in range(hcols.shape[0]):
                cH[i, hcols[kk], r] = Hl[i, hcols[kk]]


@njit(**_JIT)
def run_group(
    runs: IntArray,
    offsets: IntArray,
    addr: IntArray,
    nu: int,
    x0: FloatArray,
    P0: FloatArray,
    dt_nominal: FloatArray,
    cfgs: FloatArray,
    flags: Any,
    prog: Any,
    others: FloatArray,
    n_reg: int,
    n_vars: int,
    sigma_t: FloatArray,
    fptr: IntArray,
    fcol: IntArray,
    hcols: IntArray,
    est: FloatArray,
    x_out: FloatArray,
    Pd_out: FloatArray,
    air_out: FloatArray,
    L: int,
    lane_adb: bool,
) -> None:
    """Filter the runs ``runs`` ``L`` at a time.

    Run ``q``'s inputs are read where they are: ``addr[q]`` holds the data addresses of its
    C-contiguous float64 arrays time (N,), U (N, nu), v_meas (N, 3) and f_meas (N, 3)
    (:func:`run_addresses`; the caller keeps the arrays alive). Its outputs go to the rows
    ``offsets[q]:offsets[q + 1]`` of the concatenated outputs: per sample, as
    :func:`vairdata.estimation.batch._run_air`, the state, the diagonal of its covariance and
    the air-data row.
    """
    n = x0.shape[1]
    n_aero = flags[K.F_NAERO]
    x = np.zeros((n, L))
    P = np.zeros((n, n, L))
    cfg = np.zeros((K.N_CFG, L))
    s_rej = np.zeros((2, L))
    cvalid = np.zeros(L)
    cf = np.zeros((3, L))
    cH = np.zeros((3, n, L))
    fa = np.zeros((3, L))
    uP = np.zeros((nu, L))
    uC = np.zeros((nu, L))
    vm = np.zeros((3, L))
    fm = np.zeros((3, L))
    dtp = np.zeros(L)
    dtu = np.zeros(L)
    bits = np.zeros(L, dtype=np.int64)
    lane_run = np.full(L, -1, dtype=np.int64)
    lane_k = np.zeros(L, dtype=np.int64)
    lane_idx = np.zeros(L, dtype=np.int64)
    active = np.zeros(L, dtype=np.bool_)
    okf = np.zeros(L, dtype=np.bool_)
    pws = (
        np.zeros((n, n, L)), np.zeros((n, n, L)), np.zeros((n, L)), np.zeros((3, L)), np.zeros((3, L)),
        np.zeros((6, L)), np.zeros((1, L)), np.zeros((8, L)), np.zeros((4, L)),
    )  # fmt: skip
    uws = (
        np.zeros((3, n, L)), np.zeros((3, 3, L)), np.zeros((3, 3, L)), np.zeros((n, 3, L)),
        np.zeros((3, n, L)), np.zeros((3, L)), np.zeros((n, L)), np.zeros(L), np.zeros(L),
        np.zeros(L, dtype=np.bool_), np.zeros(L, dtype=np.bool_), np.zeros((3, L)),
    )  # fmt: skip
    aw = (
        np.zeros(n_reg), np.zeros((n_reg, 4)), np.zeros((n_vars, 5)), np.zeros(N_SCRATCH),
        np.zeros(MAX_TABLE_DIM, dtype=np.int64), np.zeros((5, 3)), np.zeros(3), np.zeros((3, 3)),
    )  # fmt: skip
    lw, sw = _lane_force_workspace(n_reg, n_vars, L)
    scale_form = flags[K.F_FORM_SCALE] != 0
    mean_flow = flags[K.F_MEAN_FLOW] != 0
    xm = np.zeros((n, L))
    lps = np.zeros((L, K.N_SCAL))  # per lane: the Jacobian low-pass (ekf S_LP_SET, S_LP)
    lpw = (np.zeros(3), np.zeros(12))
    cl = np.zeros(K.N_CFG)
    Hs = np.zeros((3, n, L))
    xl = np.zeros(n)
    ul = np.zeros(nu)
    fl = np.zeros(3)
    Hl = np.zeros((3, n))
    airL = np.zeros((N_OUT, L))
    sig_l = np.zeros(L)
    aws = (np.zeros((3, L)), np.zeros((10, L)), np.zeros((N_TAS_COLS, L)), np.zeros(L), np.zeros((3, L)))
    nxt = 0
    n_runs = runs.shape[0]

    first = -1
    for r in range(L):
        # first runs into the lanes (a run of no samples is skipped)
        while nxt < n_runs and offsets[runs[nxt] + 1] == offsets[runs[nxt]]:
            nxt += 1
        if nxt < n_runs:
            _load_lane(r, runs[nxt], x0, P0, cfgs, x, P, cfg, s_rej, cvalid, cf, cH, lane_run, lane_k, active,
                       lps)  # fmt: skip
            lane_idx[r] = offsets[runs[nxt]]
            if first < 0:
                first = r
            nxt += 1
    if first < 0:
        return
    for r in range(L):  # lanes without a run idle on a copy of the first (valid, finite data)
        if not active[r]:
            _load_lane(r, lane_run[first], x0, P0, cfgs, x, P, cfg, s_rej, cvalid, cf, cH, lane_run, lane_k,
                       active, lps)  # fmt: skip
            lane_idx[r] = lane_idx[first]
            active[r] = False
    while True:
        any_active = False
        for r in range(L):
            any_active = any_active or active[r]
        if not any_active:
            break
        for r in range(L):
            for c in range(nu):
                uP[c, r] = uC[c, r]
            run = lane_run[r]
            k = lane_k[r]  # an idle lane (active False) keeps reading the sample it stopped at
            if active[r]:
                if k == 0:
                    dtp[r] = 0.0  # a fresh lane: the prediction is the identity
                    dtu[r] = dt_nominal[run]
                else:
                    dtp[r] = _load_f64(addr[run, 0], k) - _load_f64(addr[run, 0], k - 1)
                    dtu[r] = dtp[r]
                lane_idx[r] = offsets[run] + k
            else:
                dtp[r] = 0.0
                dtu[r] = 0.0
            sig_l[r] = sigma_t[run]
            au, av, af = addr[run, 1], addr[run, 2], addr[run, 3]
            for c in range(nu):
                uC[c, r] = _load_f64(au, k * nu + c)
            for i in range(3):
                vm[i, r] = _load_f64(av, 3 * k + i)
                fm[i, r] = _load_f64(af, 3 * k + i)
        for r in range(L):
            if cvalid[r] == 0.0:  # the force at the previous sample's inputs (uP)
                for c in range(nu):
                    ul[c] = uP[c, r]
                for c in range(cfg.shape[0]):
                    cl[c] = cfg[c, r]
                _force_scalar(
                    r, x, ul, flags, cl, prog, others, aw, xl, fl, Hl, hcols, cf, cH, dtp[r], False, lps[r],
                    lpw,
                )
        predict_lanes(dtp, uP, x, P, cvalid, cf, cH, cfg, fptr, fcol, hcols, n_aero, pws)
        update_vel_lanes(dtu, vm, x, P, s_rej, cvalid, cfg, est, bits, uws)
        any_f = False
        for r in range(L):
            okf[r] = math.isfinite(fm[0, r]) and math.isfinite(fm[1, r]) and math.isfinite(fm[2, r])
            any_f = any_f or okf[r]
        if lane_adb and any_f:
            if mean_flow:  # Jacobian at the mean flow (gust states zeroed), force at x
                for i in range(n):
                    for r in range(L):
                        xm[i, r] = x[i, r]
                for i in range(5):
                    for r in range(L):
                        xm[st.DU + i, r] = 0.0
                specific_force_lanes(xm, uC, n_aero, scale_form, cfg, prog, others, lw, sw, fa, cH)
                _lowpass_lanes(xm, uC, fa, cH, n_aero, dtu, cfg, okf, lps, hcols, xl, ul, fl, Hl, cl, lpw)
                specific_force_lanes(x, uC, n_aero, scale_form, cfg, prog, others, lw, sw, fa, Hs)
            else:
                specific_force_lanes(x, uC, n_aero, scale_form, cfg, prog, others, lw, sw, fa, cH)
                _lowpass_lanes(x, uC, fa, cH, n_aero, dtu, cfg, okf, lps, hcols, xl, ul, fl, Hl, cl, lpw)
        for r in range(L):
            if okf[r] and not lane_adb:
                for c in range(nu):
                    ul[c] = uC[c, r]
                for c in range(cfg.shape[0]):
                    cl[c] = cfg[c, r]
                _force_scalar(
                    r, x, ul, flags, cl, prog, others, aw, xl, fl, Hl, hcols, fa, cH, dtu[r], True, lps[r],
                    lpw,
                )
        update_force_lanes(dtu, uC, fm, okf, fa, x, P, s_rej, cvalid, cf, cH, cfg, hcols, est, bits, uws)
        air_data_lanes(x, P, uC, sig_l, bits, airL, aws)
        for r in range(L):
            if not active[r]:
                continue
            idx = lane_idx[r]
            for i in range(n):
                x_out[idx, i] = x[i, r]
                Pd_out[idx, i] = P[i, i, r]
            for i in range(N_OUT):
                air_out[idx, i] = airL[i, r]
            run = lane_run[r]
            if offsets[run] + lane_k[r] + 1 >= offsets[run + 1]:
                while nxt < n_runs and offsets[runs[nxt] + 1] == offsets[runs[nxt]]:
                    nxt += 1
                if nxt < n_runs:
                    _load_lane(r, runs[nxt], x0, P0, cfgs, x, P, cfg, s_rej, cvalid, cf, cH, lane_run, lane_k,
                               active, lps)  # fmt: skip
                    nxt += 1
                else:
                    active[r] = False  # lane_k stays on the run's last sample (read while idle)
            else:
                lane_k[r] += 1


@njit(**_JIT)
def _load_lane(
    r: int, run: int, x0: FloatArray, P0: FloatArray, cfgs: FloatArray, x: FloatArray, P: FloatArray,
    cfg: FloatArray, s_rej: FloatArray, cvalid: FloatArray, cf: FloatArray, cH: FloatArray,
    lane_run: IntArray, lane_k: IntArray, active: Any, lps: FloatArray,
) -> None:  # fmt: skip
    """Put run ``run``'s prior into lane r (its cached force: zero, so that the first,
    ``dt = 0`` prediction is exactly the identity)."""
    n = x.shape[0]
    for i in range(n):
        x[i, r] = x0[run, i]
        for j in range(n):
            P[i, j, r] = P0[run, i, j]
    for c in range(cfgs.shape[1]):
        cfg[c, r] = cfgs[run, c]
    s_rej[0, r] = 0.0
    s_rej[1, r] = 0.0
    cvalid[r] = 1.0
    for i in range(3):
        cf[i, r] = 0.0
        for j in range(n):
            cH[i, j, r] = 0.0
    lane_run[r] = run
    lane_k[r] = 0
    active[r] = True
    for m in range(lps.shape[1]):
        lps[r, m] = 0.0


@njit(cache=True, parallel=True)
def run_groups(
    groups: IntArray,
    gptr: IntArray,
    offsets: IntArray,
    addr: IntArray,
    nu: int,
    x0: FloatArray,
    P0: FloatArray,
    dt_nominal: FloatArray,
    cfgs: FloatArray,
    flags: Any,
    prog: Any,
    others: FloatArray,
    n_reg: int,
    n_vars: int,
    sigma_t: FloatArray,
    fptr: IntArray,
    fcol: IntArray,
    hcols: IntArray,
    est: FloatArray,
    x_out: FloatArray,
    Pd_out: FloatArray,
    air_out: FloatArray,
    lanes: IntArray,
    lane_adb: bool,
) -> None:
    """One :func:`run_group` per ``prange`` iteration (the runs ``groups[gptr[g]:gptr[g+1]]``)."""
    for g in prange(gptr.shape[0] - 1):
        run_group(
            groups[gptr[g]:gptr[g + 1]], offsets, addr, nu, x0, P0, dt_nominal, cfgs, flags,
            prog, others, n_reg, n_vars, sigma_t, fptr, fcol, hcols, est, x_out, Pd_out, air_out, lanes[g],
            lane_adb,
        )  # fmt: skip


def split_groups(lengths: IntArray, n_groups: int) -> tuple[IntArray, IntArray]:
    """Runs dealt into ``n_groups`` groups of about equal total length (longest first).

    Returns (run indices grouped, group pointers). Within a group the runs go through the
    lanes in the order given.
    """
    n_groups = max(1, min(int(n_groups), len(lengths)))
    load = np.zeros(n_groups)
    members: list[list[int]] = [[] for _ in range(n_groups)]
    for r in np.argsort(-np.asarray(lengths), kind="stable"):
        g = int(np.argmin(load))
        members[g].append(int(r))
        load[g] += float(lengths[r])
    ptr = np.zeros(n_groups + 1, dtype=np.int64)
    ptr[1:] = np.cumsum([len(m) for m in members])
    return np.array([r for m in members for r in m], dtype=np.int64), ptr


def lane_force_agrees(model: Any, run: Any, lanes: int = 8, rtol: float = 1e-12) -> bool:
    """Whether :func:`specific_force_lanes` reproduces the scalar ``ekf.specific_force``.

    Checked on ``lanes`` samples spread over ``run`` (a :class:`~vairdata.estimation.batch.
    RunInput`) at its prior state, force and Jacobian to ``rtol``. False, with a warning,
    if the program uses an instruction the lane evaluator lacks or the two disagree (the
    scalar model changed and this copy did not follow): the batch then evaluates the
    aerodynamic model lane by lane with the scalar kernel (same numbers, slower).
    """
    import warnings

    if not lane_program_ok(model.program):
        return False
    n, N = model.n, run.time.shape[0]
    if N == 0:
        return True
    idx = np.linspace(0, N - 1, lanes).astype(np.int64)
    U = np.ascontiguousarray(run.U[idx].T)
    x = np.repeat(np.asarray(run.x0, dtype=float)[:, None], lanes, axis=1)
    x[st.K_X :, :] += 0.01 * np.arange(1, lanes + 1)[None, :] * (n > st.N_CORE)
    cfg = np.repeat(model.cfg[:, None], lanes, axis=1)
    f, H = np.zeros((3, lanes)), np.zeros((3, n, lanes))
    lw, sw = _lane_force_workspace(model.program.n_reg, model.program.n_vars, lanes)
    flags = model.flags
    specific_force_lanes(x, U, flags[K.F_NAERO], flags[K.F_FORM_SCALE] != 0, cfg, model.prog,
                         model.program.other_values, lw, sw, f, H)  # fmt: skip
    aw, _ = model.workspace()
    fl, Hl = np.zeros(3), np.zeros((3, n))
    ok = True
    for r in range(lanes):
        xr = np.ascontiguousarray(x[:, r])
        tas_min = float(model.cfg[K.C_TASMIN])
        K.specific_force(xr, run.U[idx[r]], flags[K.F_NAERO], flags[K.F_FORM_SCALE] != 0, tas_min,
                         model.prog, model.program.other_values, aw, fl, Hl)  # fmt: skip
        scale_f = max(float(np.max(np.abs(fl))), 1e-300)
        scale_H = max(float(np.max(np.abs(Hl))), 1e-300)
        ok = ok and bool(np.all(np.abs(f[:, r] - fl) <= rtol * scale_f))
        ok = ok and bool(np.all(np.abs(H[:, :, r] - Hl) <= rtol * scale_H))
    if not ok:
        warnings.warn(
            "lockstep: the lane copy of specific_force disagrees with ekf.specific_force; "
            "evaluating the aerodynamic model lane by lane with the scalar kernel",
            RuntimeWarning,
            stacklevel=2,
        )
    return ok


@njit(cache=True)
def _lane_force_workspace(n_reg: int, n_vars: int, L: int) -> tuple[Any, Any]:
    """Scratch of :func:`specific_force_lanes` (``lw``, ``sw``) for L lanes."""
    lw = (
        np.zeros((n_vars, 5, L)),
        np.zeros((n_reg, L)),
        np.zeros((n_reg, 4, L)),
        np.zeros((3, L)),
        np.zeros((12, L)),
        np.zeros((MAX_TABLE_DIM, L)),
        np.zeros(L),
        np.zeros(MAX_TABLE_DIM),
        np.zeros(MAX_TABLE_DIM),
        np.zeros(N_SCRATCH),
        np.zeros(MAX_TABLE_DIM, dtype=np.int64),
        np.zeros((4, L)),
        np.zeros((4, L)),
        np.zeros((5, L)),
        np.zeros((MAX_TABLE_DIM, L), dtype=np.int64),
        np.zeros((MAX_TABLE_DIM, L)),
        np.zeros((MAX_TABLE_DIM, L)),
        np.zeros((MAX_TABLE_DIM, L)),
    )
    sw = (
        np.zeros(L),
        np.zeros(L),
        np.zeros(L),
        np.zeros(L),
        np.zeros((9, L)),
        np.zeros((5, 3, L)),
        np.zeros((3, L)),
    )
    return lw, sw
