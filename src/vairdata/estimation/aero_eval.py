"""Compiled evaluation of a flattened aerodynamic database (Eq. 24-28), nopython mode.

The instruction set, variable slots and scratch layout of the register programs that
:func:`vairdata.estimation.aero_program.compile_vehicle` builds, and
:func:`eval_force_coefficients`, which runs one with forward-mode derivatives with respect
to ``(alpha, beta, mach, tas)``: the chain rule of Eq. 26-28 node by node, exactly as
:mod:`vairdata.aero.expr` does it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

from vairdata.estimation.jitcall import call_as

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

# Variable slots (the leaf values of the expressions).
V_ALPHA, V_BETA, V_MACH, V_TAS, V_QBAR, V_ALT, V_P, V_Q, V_R = range(9)
V_BI2VEL, V_CI2VEL, V_UAERO, V_VAERO, V_WAERO, V_CLSQ = range(9, 15)
N_FIXED_VARS = 15
_FIXED = {
    "alpha": V_ALPHA, "beta": V_BETA, "mach": V_MACH, "tas": V_TAS, "qbar": V_QBAR, "altitude": V_ALT,
    "p": V_P, "q": V_Q, "r": V_R, "bi2vel": V_BI2VEL, "ci2vel": V_CI2VEL, "u_aero": V_UAERO,
    "v_aero": V_VAERO, "w_aero": V_WAERO, "clsq": V_CLSQ,
}  # fmt: skip

# Opcodes. Row layout: (op, dst, a, b, c).
OP_CONST, OP_VAR, OP_MUL, OP_SCALE, OP_ADD, OP_SUB, OP_DIV, OP_POW = range(8)
OP_UNARY, OP_MIN, OP_MAX, OP_CMP, OP_AND, OP_OR, OP_NOT, OP_IFTHEN = range(8, 16)
OP_SWITCH, OP_INTERP1, OP_TABLE_LIN, OP_TABLE_NET, OP_ACCUM, OP_CLSQ, OP_ATAN2 = range(16, 23)
#: Accumulate a DRAG term that reads aero/cl-squared into the induced-drag slots too.
OP_ACCUM_IND = 23
UNARY = (
    "sqrt", "abs", "sign", "sin", "cos", "tan", "asin", "acos", "atan", "exp", "ln", "log10", "log2",
    "toradians", "todegrees", "square", "integer", "floor", "ceil", "fraction",
)  # fmt: skip
CMP = ("lt", "le", "gt", "ge", "eq", "nq")
FRAMES = {"body": 0, "axial_normal": 1, "wind": 2, "stability": 3}
MAX_TABLE_DIM = 8
# float scratch: c (3), g (12), xs, parts, frac, inv_h, inside, u, du_dx, du (8 each)
SC_C, SC_G, SC_XS, SC_PARTS, SC_FRAC = 0, 3, 15, 23, 31
SC_INVH, SC_IN, SC_U, SC_DUDX, SC_DU = 39, 47, 55, 63, 71
#: Induced-drag part of C_D (value, then d alpha, d beta, d Mach, d TAS), after the call.
SC_IND = 79
N_SCRATCH = 84


# --------------------------------------------------------------------------------------
# nopython evaluation
# --------------------------------------------------------------------------------------
@njit(cache=True)
def _binary(x: float) -> bool:
    return abs(x) >= 1e-9  # JSBSim GetBinary


@njit(cache=True)
def _unary(kind: int, x: float) -> tuple[float, float]:
    """Value and derivative of the unary operator ``UNARY[kind]`` (as vairdata.aero.expr)."""
    if kind == 0:
        y = math.sqrt(x) if x >= 0 else math.nan
        return y, 0.5 / y
    if kind == 1:
        return abs(x), (-1.0 if x < 0.0 else 1.0)
    if kind == 2:
        return (-1.0 if x < 0.0 else 1.0), 0.0
    if kind == 3:
        return math.sin(x), math.cos(x)
    if kind == 4:
        return math.cos(x), -math.sin(x)
    if kind == 5:
        y = math.tan(x)
        return y, 1.0 + y * y
    if kind == 6:
        return (math.asin(x) if abs(x) <= 1 else math.nan), 1.0 / math.sqrt(1.0 - x * x) if abs(
            x
        ) < 1 else math.nan
    if kind == 7:
        return (math.acos(x) if abs(x) <= 1 else math.nan), -1.0 / math.sqrt(1.0 - x * x) if abs(
            x
        ) < 1 else math.nan
    if kind == 8:
        return math.atan(x), 1.0 / (1.0 + x * x)
    if kind == 9:
        y = math.exp(x)
        return y, y
    if kind in (10, 11, 12):
        base = math.e if kind == 10 else (10.0 if kind == 11 else 2.0)
        y = math.log(x) / math.log(base) if x > 0.0 else -math.inf
        return y, 1.0 / (x * math.log(base)) if kind != 10 else 1.0 / x
    if kind == 13:
        return x * (math.pi / 180.0), math.pi / 180.0
    if kind == 14:
        return x * (180.0 / math.pi), 180.0 / math.pi
    if kind == 15:
        return x * x, 2.0 * x
    if kind == 16:
        return float(math.trunc(x)), 0.0
    if kind == 17:
        return float(math.floor(x)), 0.0
    if kind == 18:
        return float(math.ceil(x)), 0.0
    return x - math.trunc(x), 1.0


@njit(cache=True)
def _search(pool: FloatArray, off: int, n: int, x: float) -> int:
    """``clip(searchsorted(bp, x, 'right') - 1, 0, n - 2)`` for the breakpoints at pool[off:off+n]."""
    lo, hi = 0, n
    while lo < hi:
        mid = (lo + hi) // 2
        if pool[off + mid] <= x:
            lo = mid + 1
        else:
            hi = mid
    i = lo - 1
    if i < 0:
        i = 0
    if i > n - 2:
        i = n - 2
    return i


@njit(cache=True)
def _table_linear(
    pool: FloatArray,
    ipool: IntArray,
    meta: int,
    xs: FloatArray,
    d: int,
    partials: FloatArray,
    sc: FloatArray,
    idx: IntArray,
) -> float:
    """Clamped multilinear interpolation and its partials (as ``GridTable.linear``)."""
    voff = ipool[meta + 1]
    frac = sc[SC_FRAC : SC_FRAC + MAX_TABLE_DIM]
    inv_h = sc[SC_INVH : SC_INVH + MAX_TABLE_DIM]
    inside = sc[SC_IN : SC_IN + MAX_TABLE_DIM]
    for k in range(d):
        off = ipool[meta + 2 + 3 * k]
        n = ipool[meta + 3 + 3 * k]
        partials[k] = 0.0
        if n == 1:
            idx[k] = 0
            frac[k] = 0.0
            inv_h[k] = 0.0
            inside[k] = 0.0
            continue
        x = xs[k]
        lo, hi = pool[off], pool[off + n - 1]
        inside[k] = 1.0 if (x > lo and x < hi) else 0.0
        xc = min(max(x, lo), hi)
        i = _search(pool, off, n, xc)
        h = pool[off + i + 1] - pool[off + i]
        idx[k] = i
        frac[k] = (xc - pool[off + i]) / h
        inv_h[k] = 1.0 / h
    value = 0.0
    for corner in range(1 << d):
        flat = voff
        for k in range(d):
            n = ipool[meta + 3 + 3 * k]
            bit = (corner >> k) & 1
            j = idx[k] + (bit if n > 1 else 0)
            flat += j * ipool[meta + 4 + 3 * k]
        cv = pool[flat]
        weight = 1.0
        for k in range(d):
            n = ipool[meta + 3 + 3 * k]
            bit = (corner >> k) & 1
            if n == 1:
                f = 1.0 if bit == 0 else 0.0
            else:
                f = frac[k] if bit else 1.0 - frac[k]
            weight = weight * f
        value += weight * cv
        for k in range(d):
            if ipool[meta + 3 + 3 * k] == 1:
                continue
            w = (1.0 if (corner >> k) & 1 else -1.0) * inv_h[k]
            for j in range(d):
                if j != k:
                    nj = ipool[meta + 3 + 3 * j]
                    bj = (corner >> j) & 1
                    if nj == 1:
                        fj = 1.0 if bj == 0 else 0.0
                    else:
                        fj = frac[j] if bj else 1.0 - frac[j]
                    w = w * fj
            partials[k] += w * cv
    for k in range(d):
        if inside[k] == 0.0:
            partials[k] = 0.0
    return value


@njit(cache=True)
def _table_net(
    pool: FloatArray, ipool: IntArray, meta: int, xs: FloatArray, d: int, partials: FloatArray, sc: FloatArray
) -> float:
    """Tanh surrogate (Eq. 25) and its partials (Eq. 28), as ``TanhNet.__call__``."""
    H = ipool[meta + 1]
    w1, b1, w2, so = ipool[meta + 2], ipool[meta + 3], ipool[meta + 4], ipool[meta + 5]
    u = sc[SC_U : SC_U + MAX_TABLE_DIM]
    du_dx = sc[SC_DUDX : SC_DUDX + MAX_TABLE_DIM]
    du = sc[SC_DU : SC_DU + MAX_TABLE_DIM]
    for k in range(d):
        u[k] = 0.0
        du_dx[k] = 0.0
        du[k] = 0.0
    for k in range(d):
        off = ipool[meta + 6 + 3 * k]
        n = ipool[meta + 7 + 3 * k]
        coff = ipool[meta + 8 + 3 * k]
        if n < 2:
            continue
        x = xs[k]
        lo, hi = pool[off], pool[off + n - 1]
        xc = min(max(x, lo), hi)
        i = _search(pool, off, n, xc)
        t = xc - pool[off + i]
        c3, c2, c1, c0 = (
            pool[coff + 4 * i],
            pool[coff + 4 * i + 1],
            pool[coff + 4 * i + 2],
            pool[coff + 4 * i + 3],
        )
        u[k] = c0 + t * (c1 + t * (c2 + t * c3))
        du_dx[k] = (c1 + t * (2.0 * c2 + 3.0 * t * c3)) if (x > lo and x < hi) else 0.0
    acc = 0.0
    for j in range(H):
        s = 0.0
        for k in range(d):
            s += u[k] * pool[w1 + j * d + k]
        h = math.tanh(s + pool[b1 + j])
        acc += h * pool[w2 + j]
        g = (1.0 - h * h) * pool[w2 + j]
        for k in range(d):
            du[k] += g * pool[w1 + j * d + k]
    scale = pool[so + 1]
    for k in range(d):
        partials[k] = du[k] * du_dx[k] * scale
    return (acc + pool[so]) * scale + pool[so + 2]


@njit(cache=True, inline="always")
def _chain_rows(
    rg: FloatArray, ipool: IntArray, b: int, cc: int, dst: int, parts: FloatArray, ngrad: int
) -> None:
    """A table's gradient row: ``rg[dst] = sum_k parts[k] rg[ipool[b + k]]`` (the chain rule
    through its ``cc`` inputs)."""
    for m in range(ngrad):
        acc = 0.0
        for k in range(cc):
            acc += rg[ipool[b + k], m] * parts[k]
        rg[dst, m] = acc


@njit(cache=True)
def _other_op(
    op: int, dst: int, a: int, b: int, cc: int, pool: FloatArray, ipool: IntArray, rv: FloatArray,
    rg: FloatArray, xs: FloatArray, parts: FloatArray, sc: FloatArray, ngrad: int,
) -> tuple[int, int, int, float, float]:  # fmt: skip
    """One of :func:`eval_force_coefficients`'s less common operators (powers, atan2, unary
    functions, min/max, comparisons and logic, if-then, switch, interpolation, tanh tables): sets
    ``rv[dst]`` and returns the gradient row's ``(rows, ga, gb, wa, wb)`` as the caller's loop
    reads them. Reached through its address (:func:`~vairdata.estimation.jitcall.call_as`), it is
    compiled only for a program that uses one of them."""
    rows, ga, gb, wa, wb = 0, a, b, 1.0, 1.0
    if op == OP_POW:
        x, y = rv[a], rv[b]
        out_v = x**y if (x > 0 or y == math.floor(y)) else math.nan
        dxp = y * (x ** (y - 1.0)) if (x > 0 or y == math.floor(y)) else math.nan
        lg = math.log(x) if x > 0 else 0.0
        rows, wa, wb = 2, dxp, out_v * lg
        rv[dst] = out_v
    elif op == OP_ATAN2:
        yy, xx = rv[a], rv[b]
        r2 = xx * xx + yy * yy
        r2 = r2 if r2 > 0 else 1.0
        rows, wa, wb = 2, xx / r2, -yy / r2
        rv[dst] = math.atan2(yy, xx)
    elif op == OP_UNARY:
        y, dy = _unary(b, rv[a])
        rows, wa = 1, dy
        rv[dst] = y
    elif op == OP_MIN or op == OP_MAX:
        pick_b = rv[b] < rv[a] if op == OP_MIN else rv[b] > rv[a]
        ga = b if pick_b else a
        rv[dst] = rv[ga]
        rows = 1
    elif op == OP_CMP:
        x, y = rv[a], rv[b]
        res = (x < y, x <= y, x > y, x >= y, x == y, x != y)[cc]
        rv[dst] = 1.0 if res else 0.0
    elif op == OP_AND or op == OP_OR:
        ba, bb = _binary(rv[a]), _binary(rv[b])
        res = (ba and bb) if op == OP_AND else (ba or bb)
        rv[dst] = 1.0 if res else 0.0
    elif op == OP_NOT:
        rv[dst] = 0.0 if _binary(rv[a]) else 1.0
    elif op == OP_IFTHEN:
        ga = b if _binary(rv[a]) else cc
        rv[dst] = rv[ga]
        rows = 1
    elif op == OP_SWITCH:
        j = int(rv[a] + 0.5)
        if j < 0 or j >= cc:
            raise ValueError("switch index selects a value outside the supplied values")
        ga = ipool[b + j]
        rv[dst] = rv[ga]
        rows = 1
    elif op == OP_INTERP1:
        x = rv[a]
        k = cc
        cnt = 0
        for j in range(k):
            if rv[ipool[b + 2 * j]] <= x:
                cnt += 1
        seg = min(max(cnt, 1), k - 1)
        x0, x1 = rv[ipool[b + 2 * (seg - 1)]], rv[ipool[b + 2 * seg]]
        y0, y1 = rv[ipool[b + 2 * (seg - 1) + 1]], rv[ipool[b + 2 * seg + 1]]
        span1 = x1 - x0 if x1 != x0 else 1.0
        t = (x - x0) / span1
        first, last = rv[ipool[b]], rv[ipool[b + 2 * (k - 1)]]
        if x <= first:
            y, slope = rv[ipool[b + 1]], 0.0
        elif x >= last:
            y, slope = rv[ipool[b + 2 * (k - 1) + 1]], 0.0
        else:
            y, slope = y0 + t * (y1 - y0), (y1 - y0) / span1
        rv[dst] = y
        rows, wa = 1, slope
    elif op == OP_TABLE_NET:
        for k in range(cc):
            xs[k] = rv[ipool[b + k]]
        rv[dst] = _table_net(pool, ipool, a, xs, ipool[a], parts, sc)
        rows = -1
        _chain_rows(rg, ipool, b, cc, dst, parts, ngrad)
    return rows, ga, gb, wa, wb


@njit(cache=True)
def eval_force_coefficients(
    code: IntArray,
    pool: FloatArray,
    ipool: IntArray,
    frame: int,
    term_scale: float,
    span: float,
    chord: float,
    uses_clsq: bool,
    alpha: float,
    beta: float,
    mach: float,
    tas: float,
    altitude: float,
    p: float,
    q: float,
    r: float,
    controls: FloatArray,
    others: FloatArray,
    rv: FloatArray,
    rg: FloatArray,
    var: FloatArray,
    sc: FloatArray,
    si: IntArray,
    out: FloatArray,
    ngrad: int = 4,
) -> None:
    """Body-axis force coefficient and its derivatives (as ``Vehicle.force_coefficients``).

    ``out`` (5, 3) receives ``c_body, d_alpha, d_beta, d_mach, d_tas``; ``rv``, ``rg``
    and ``var`` are the workspace of :meth:`AeroProgram.workspace`. ``sc[SC_IND:SC_IND + 5]``
    receives the induced-drag part of C_D and its four derivatives (``Vehicle``'s
    ``c_induced``, ``d_induced``). ``ngrad = 0``: the values only (the derivative rows of
    ``out`` and of the induced part are then not computed and meaningless).
    """
    # variables: value in column 0, gradient (alpha, beta, mach, tas) in columns 1-4
    var[:, :] = 0.0
    var[V_ALPHA, 0], var[V_ALPHA, 1] = alpha, 1.0
    var[V_BETA, 0], var[V_BETA, 2] = beta, 1.0
    var[V_MACH, 0], var[V_MACH, 3] = mach, 1.0
    var[V_TAS, 0], var[V_TAS, 4] = tas, 1.0
    var[V_QBAR, 0] = 1.0
    var[V_ALT, 0], var[V_P, 0], var[V_Q, 0], var[V_R, 0] = altitude, p, q, r
    safe_v = tas if tas != 0.0 else math.inf
    val = span / (2.0 * safe_v)
    var[V_BI2VEL, 0], var[V_BI2VEL, 4] = val, -val / safe_v
    val = chord / (2.0 * safe_v)
    var[V_CI2VEL, 0], var[V_CI2VEL, 4] = val, -val / safe_v
    ca, sa, cb, sb = math.cos(alpha), math.sin(alpha), math.cos(beta), math.sin(beta)
    var[V_UAERO, 0] = tas * ca * cb
    var[V_UAERO, 1], var[V_UAERO, 2], var[V_UAERO, 4] = -tas * sa * cb, -tas * ca * sb, ca * cb
    var[V_VAERO, 0] = tas * sb
    var[V_VAERO, 2], var[V_VAERO, 4] = tas * cb, sb
    var[V_WAERO, 0] = tas * sa * cb
    var[V_WAERO, 1], var[V_WAERO, 2], var[V_WAERO, 4] = tas * ca * cb, -tas * sa * sb, sa * cb
    nc = controls.shape[0]
    for k in range(nc):
        var[N_FIXED_VARS + k, 0] = controls[k]
    for k in range(others.shape[0]):
        var[N_FIXED_VARS + nc + k, 0] = others[k]
    c = sc[SC_C : SC_C + 3]
    g = sc[SC_G : SC_G + 12]  # (3, 4) row-major
    xs = sc[SC_XS : SC_XS + MAX_TABLE_DIM]
    parts = sc[SC_PARTS : SC_PARTS + MAX_TABLE_DIM]
    for j in range(15):
        sc[j] = 0.0
    for j in range(5):
        sc[SC_IND + j] = 0.0
    for i in range(code.shape[0]):
        op, dst, a, b, cc = code[i, 0], code[i, 1], code[i, 2], code[i, 3], code[i, 4]
        # dst's gradient row after the branch (one loop, not one per operator): rows = 0 (zero),
        # 1 (wa rg[ga]), 2 (wa rg[ga] + wb rg[gb]); -1: set in the branch
        rows, ga, gb, wa, wb = 0, a, b, 1.0, 1.0
        if op == OP_CONST:
            rv[dst] = pool[a]
        elif op == OP_VAR:
            s = pool[b]
            rv[dst] = var[a, 0] * s
            rows = -1
            for m in range(ngrad):
                rg[dst, m] = var[a, 1 + m] * s
        elif op == OP_MUL:
            v, w = rv[a], rv[b]
            rows, wa, wb = 2, w, v
            rv[dst] = v * w
        elif op == OP_SCALE:
            s = pool[b]
            rv[dst] = rv[a] * s
            rows, wa = 1, s
        elif op == OP_ADD:
            rv[dst] = rv[a] + rv[b]
            rows = 2
        elif op == OP_SUB:
            rv[dst] = rv[a] - rv[b]
            rows, wb = 2, -1.0
        elif op == OP_DIV:
            v, w = rv[a], rv[b]
            safe = w if w != 0.0 else 1.0
            rows, wa, wb = 2, 1.0 / safe, -v / safe**2
            rv[dst] = v / safe if w != 0.0 else math.inf
        elif op == OP_TABLE_LIN:
            for k in range(cc):
                xs[k] = rv[ipool[b + k]]
            rv[dst] = _table_linear(pool, ipool, a, xs, ipool[a], parts, sc, si)
            rows = -1
            _chain_rows(rg, ipool, b, cc, dst, parts, ngrad)
        elif op == OP_ACCUM:  # accumulations: no register written (dst is 0)
            rows = -1
            c[b] += rv[a]
            for m in range(ngrad):
                g[b * 4 + m] += rg[a, m]
        elif op == OP_ACCUM_IND:
            rows = -1
            sc[SC_IND] += rv[a]
            for m in range(ngrad):
                sc[SC_IND + 1 + m] += rg[a, m]
        elif op == OP_CLSQ:
            rows = -1
            cl = c[2] * term_scale
            var[V_CLSQ, 0] = cl * cl
            for m in range(ngrad):
                var[V_CLSQ, 1 + m] = 2.0 * cl * g[2 * 4 + m] * term_scale
        else:  # the other operators: compiled where a program uses them
            rows, ga, gb, wa, wb = call_as(
                _other_op, (op, dst, a, b, cc, pool, ipool, rv, rg, xs, parts, sc, ngrad), (0, 0, 0, 0.0, 0.0)
            )
        if rows == 0:
            for m in range(ngrad):
                rg[dst, m] = 0.0
        elif rows == 1:
            for m in range(ngrad):
                rg[dst, m] = rg[ga, m] * wa
        elif rows == 2:
            for m in range(ngrad):
                rg[dst, m] = rg[ga, m] * wa + rg[gb, m] * wb
    for j in range(3):
        c[j] *= term_scale
        for m in range(4):
            g[j * 4 + m] *= term_scale
    for j in range(5):
        sc[SC_IND + j] *= term_scale
    if frame == 0:  # body
        for j in range(3):
            out[0, j] = c[j]
            for m in range(4):
                out[1 + m, j] = g[j * 4 + m]
        return
    sign = (-1.0, 1.0, -1.0)
    for j in range(3):
        c[j] *= sign[j]
        for m in range(4):
            g[j * 4 + m] *= sign[j]
    if frame == 1:  # axial-normal
        for j in range(3):
            out[0, j] = c[j]
            for m in range(4):
                out[1 + m, j] = g[j * 4 + m]
        return
    if frame == 3:  # stability: no sideslip rotation
        cb, sb = 1.0, 0.0
    # T_body_from_wind applied to the coefficient and its four gradient columns
    for col in range(5):
        if col == 0:
            x, y, z = c[0], c[1], c[2]
        else:
            x, y, z = g[0 * 4 + col - 1], g[1 * 4 + col - 1], g[2 * 4 + col - 1]
        h = cb * x - sb * y
        out[col, 0] = ca * h - sa * z
        out[col, 1] = sb * x + cb * y
        out[col, 2] = sa * h + ca * z
    x, y, z = c[0], c[1], c[2]
    h = cb * x - sb * y
    out[1, 0] += -sa * h - ca * z
    out[1, 2] += ca * h - sa * z
    if frame == 2:
        dh = -sb * x - cb * y
        out[2, 0] += ca * dh
        out[2, 1] += cb * x - sb * y
        out[2, 2] += sa * dh
