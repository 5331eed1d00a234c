"""A vehicle's aerodynamic database flattened into a numba-friendly program (Eq. 24-28).

:meth:`vairdata.aero.Vehicle.force_coefficients` walks the ADB's expression trees with
numpy arrays: general, but about a hundred microseconds per sample. For the compiled
filter the same trees are translated once, here, into a straight-line register
program (integer instruction rows plus a float pool holding the constants, the table
grids and the surrogate weights) that :func:`eval_force_coefficients` runs in nopython
mode with forward-mode derivatives with respect to ``(alpha, beta, mach, tas)``: the
chain rule of Eq. 26-28 node by node, exactly as :mod:`vairdata.aero.expr` does it.

Only the vehicle's public data are read (``terms``, ``functions``, ``tables`` with their
``GridTable`` and ``TanhNet``, reference lengths, ``force_frame``, ``term_scale``,
``control_names``, ``other_inputs``); :mod:`vairdata.aero` is not modified. The
representations ``table`` (clamped multilinear) and ``surrogate`` (tanh networks with
their PCHIP input normalisation) are supported; ``spline`` raises
:class:`NotImplementedError` (the caller then keeps the Python filter).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from vairdata.estimation import aero_eval as ev

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass
class AeroProgram:
    """The flattened ADB of one vehicle and representation (all arrays contiguous)."""

    code: IntArray  # (n_instr, 5)
    pool: FloatArray  # constants, grids, weights
    ipool: IntArray  # table metadata and argument lists
    n_reg: int
    n_vars: int
    control_names: tuple[str, ...]
    other_values: FloatArray  # defaults of the vehicle's other inputs (the filter never passes them)
    frame: int
    term_scale: float
    span_m: float
    chord_m: float
    representation: str
    uses_clsq: bool

    def workspace(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, NDArray[np.int64]]:
        """Preallocated register values and gradients, variables, float and int scratch."""
        return (
            np.zeros(self.n_reg),
            np.zeros((self.n_reg, 4)),
            np.zeros((self.n_vars, 5)),
            np.zeros(ev.N_SCRATCH),
            np.zeros(ev.MAX_TABLE_DIM, dtype=np.int64),
        )

    def compiled(self) -> Program:
        """The program as the compiled step reads it."""
        return Program(
            self.code, self.pool, self.ipool, self.frame, self.term_scale, self.span_m, self.chord_m,
            self.uses_clsq, self.other_values,
        )  # fmt: skip

    def work(self) -> AeroWork:
        """Preallocated scratch of one evaluation."""
        regs, grads, variables, scratch, iscratch = self.workspace()
        return AeroWork(
            regs, grads, variables, scratch, iscratch, np.zeros((5, 3)), np.zeros(3), np.zeros((3, 3))
        )


class Program(NamedTuple):
    """An :class:`AeroProgram`'s arrays and constants (a numba named tuple)."""

    code: IntArray
    pool: FloatArray
    ipool: IntArray
    frame: int
    term_scale: float
    span: float
    chord: float
    uses_clsq: bool
    others: FloatArray


class AeroWork(NamedTuple):
    """Scratch of :func:`~vairdata.estimation.measurements.specific_force.specific_force`."""

    regs: FloatArray  # register values
    grads: FloatArray  # their gradients in (alpha, beta, mach, tas)
    vars: FloatArray  # variable slots
    scratch: FloatArray  # float scratch (SC_* layout; the induced drag at SC_IND)
    iscratch: NDArray[np.int64]
    coef: FloatArray  # (5, 3) c_body, d_alpha, d_beta, d_mach, d_tas
    uvw: FloatArray  # (3,) body TAS
    J: FloatArray  # (3, 3) d (TAS, alpha, beta) / d (u, v, w)


class _Builder:
    def __init__(self, vehicle: Any, representation: str) -> None:
        self.v = vehicle
        self.rep = representation
        self.code: list[tuple[int, int, int, int, int]] = []
        self.pool: list[float] = []
        self.ipool: list[int] = []
        self.n_reg = 0
        self.memo: dict[str, int] = {}
        self.table_memo: dict[str, int] = {}  # table id -> ipool offset of its data
        self.vars: dict[str, int] = dict(ev._FIXED)
        for k, name in enumerate(vehicle.control_names):
            self.vars[f"ctrl:{name}"] = ev.N_FIXED_VARS + k
        self.n_ctrl = len(vehicle.control_names)
        for k, prop in enumerate(vehicle.other_inputs):
            self.vars[f"other:{prop}"] = ev.N_FIXED_VARS + self.n_ctrl + k

    def reg(self) -> int:
        self.n_reg += 1
        return self.n_reg - 1

    def const(self, x: float) -> int:
        self.pool.append(float(x))
        return len(self.pool) - 1

    def emit(self, op: int, a: int = 0, b: int = 0, c: int = 0) -> int:
        d = self.reg()
        self.code.append((op, d, a, b, c))
        return d

    def arglist(self, regs: list[int]) -> int:
        off = len(self.ipool)
        self.ipool.extend(regs)
        return off

    def node(self, node: Any) -> int:
        from vairdata.aero.expr import Const, FuncRef, Leaf, Op, TableRef

        if isinstance(node, Const):
            return self.emit(ev.OP_CONST, self.const(node.value))
        if isinstance(node, Leaf):
            if node.name not in self.vars:
                raise NotImplementedError(f"variable {node.name!r} not supported by the compiled filter")
            return self.emit(ev.OP_VAR, self.vars[node.name], self.const(node.scale))
        if isinstance(node, FuncRef):
            if node.name not in self.memo:
                self.memo[node.name] = self.node(self.v.functions[node.name])
            return self.memo[node.name]
        if isinstance(node, TableRef):
            return self.table(node.table)
        if isinstance(node, Op):
            return self.op(node)
        raise NotImplementedError(f"node {node!r}")

    def op(self, node: Any) -> int:
        from vairdata.aero.expr import Const

        name, args = node.op, node.args
        if name == "product":
            scalar = 1.0
            if isinstance(args[0], Const) and len(args) > 1:
                scalar, args = args[0].value, args[1:]
            r = self.node(args[0])
            for a in args[1:]:
                r = self.emit(ev.OP_MUL, r, self.node(a))
            if scalar != 1.0:
                r = self.emit(ev.OP_SCALE, r, self.const(scalar))
            return r
        if name in ("sum", "difference", "avg"):
            r = self.node(args[0])
            for a in args[1:]:
                r = self.emit(ev.OP_SUB if name == "difference" else ev.OP_ADD, r, self.node(a))
            if name == "avg":
                r = self.emit(ev.OP_SCALE, r, self.const(1.0 / len(args)))
            return r
        if name == "quotient":
            return self.emit(ev.OP_DIV, self.node(args[0]), self.node(args[1]))
        if name == "atan2":
            return self.emit(ev.OP_ATAN2, self.node(args[0]), self.node(args[1]))
        if name == "pow":
            return self.emit(ev.OP_POW, self.node(args[0]), self.node(args[1]))
        if name in ev.UNARY:
            return self.emit(ev.OP_UNARY, self.node(args[0]), ev.UNARY.index(name))
        if name in ("min", "max"):
            r = self.node(args[0])
            for a in args[1:]:
                r = self.emit(ev.OP_MIN if name == "min" else ev.OP_MAX, r, self.node(a))
            return r
        if name in ev.CMP:
            return self.emit(ev.OP_CMP, self.node(args[0]), self.node(args[1]), ev.CMP.index(name))
        if name in ("and", "or"):
            # a one-argument and/or is the argument's truth value: AND with itself
            r = self.node(args[0])
            r = self.emit(ev.OP_AND if name == "and" else ev.OP_OR, r, r)
            for a in args[1:]:
                r = self.emit(ev.OP_AND if name == "and" else ev.OP_OR, r, self.node(a))
            return r
        if name == "not":
            return self.emit(ev.OP_NOT, self.node(args[0]))
        if name == "ifthen":
            regs = [self.node(a) for a in args]
            return self.emit(ev.OP_IFTHEN, regs[0], regs[1], regs[2])
        if name == "switch":
            idx = self.node(args[0])
            choices = [self.node(a) for a in args[1:]]
            return self.emit(ev.OP_SWITCH, idx, self.arglist(choices), len(choices))
        if name == "interpolate1d":
            x = self.node(args[0])
            rest = [self.node(a) for a in args[1:]]
            return self.emit(ev.OP_INTERP1, x, self.arglist(rest), len(rest) // 2)
        raise NotImplementedError(f"operator {name!r} not supported by the compiled filter")

    def table(self, tid: str) -> int:
        entry = self.v.tables[tid]
        ins = [self.node(e) for e in entry.inputs]
        if tid not in self.table_memo:
            self.table_memo[tid] = self._table_data(tid)
        meta = self.table_memo[tid]
        return self.emit(
            ev.OP_TABLE_LIN if self.rep == "table" else ev.OP_TABLE_NET, meta, self.arglist(ins), len(ins)
        )

    def _table_data(self, tid: str) -> int:
        entry = self.v.tables[tid]
        grid = entry.grid
        d = grid.ndim
        if d > ev.MAX_TABLE_DIM:
            raise NotImplementedError(f"table {tid} has {d} inputs (limit {ev.MAX_TABLE_DIM})")
        if self.rep == "table":
            # ipool: d, values offset, then per dim (bp offset, size, stride)
            vals = np.ascontiguousarray(grid.values, dtype=float)
            voff = len(self.pool)
            self.pool.extend(vals.ravel().tolist())
            strides = [s // 8 for s in vals.strides]
            meta = [d, voff]
            for k, bp in enumerate(grid.breakpoints):
                off = len(self.pool)
                self.pool.extend(np.asarray(bp, dtype=float).tolist())
                meta += [off, int(bp.size), int(strides[k])]
            return self.arglist(meta)
        if self.rep == "surrogate":
            from scipy.interpolate import PchipInterpolator

            if entry.net is None:
                self.v.train_surrogates()
            net = entry.net
            H, dd = net.W1.shape
            # ipool: d, H, offsets of W1, b1, w2, (b2, out_scale, out_mean); per input: bp off, nbp, coef off
            w1 = len(self.pool)
            self.pool.extend(np.asarray(net.W1, dtype=float).ravel().tolist())
            b1 = len(self.pool)
            self.pool.extend(np.asarray(net.b1, dtype=float).tolist())
            w2 = len(self.pool)
            self.pool.extend(np.asarray(net.w2, dtype=float).tolist())
            sc = len(self.pool)
            self.pool.extend([float(net.b2), float(net.out_scale), float(net.out_mean)])
            meta = [dd, H, w1, b1, w2, sc]
            for bp in net.breakpoints:
                bp = np.asarray(bp, dtype=float)
                off = len(self.pool)
                self.pool.extend(bp.tolist())
                if bp.size < 2:
                    meta += [off, int(bp.size), 0]
                    continue
                # The same normalisation map as TanhNet: PCHIP through (bp_i, -1 + 2 i/(n-1)).
                if bp.size == 2:
                    c = np.array([[0.0], [0.0], [2.0 / (bp[1] - bp[0])], [-1.0]])
                else:
                    c = np.asarray(PchipInterpolator(bp, np.linspace(-1.0, 1.0, bp.size)).c)
                coff = len(self.pool)
                self.pool.extend(np.ascontiguousarray(c.T).ravel().tolist())  # per interval c3 c2 c1 c0
                meta += [off, int(bp.size), coff]
            return self.arglist(meta)
        raise NotImplementedError(
            f"representation {self.rep!r} not supported by the compiled filter (table|surrogate)"
        )


def compile_vehicle(vehicle: Any, representation: str = "table", induced: bool = True) -> AeroProgram:
    """Flatten a :class:`vairdata.aero.Vehicle`'s force model into an :class:`AeroProgram`.

    ``induced``: also accumulate the DRAG terms that read aero/cl-squared into the
    induced-drag slots (``SC_IND``), which the filter uses to let the lift error act on
    the induced drag (``FilterConfig.aero_error_induced_drag``).

    Raises
    ------
    NotImplementedError
        For a representation or an operator the compiled program does not implement.
    """
    if representation not in ("table", "surrogate"):
        raise NotImplementedError(f"representation {representation!r} not supported by the compiled filter")
    if vehicle.force_frame not in ev.FRAMES:
        raise NotImplementedError(f"force frame {vehicle.force_frame!r}")
    b = _Builder(vehicle, representation)
    uses_clsq = bool(vehicle.uses_cl_squared)
    for axis in (2, 0, 1):  # LIFT first: aero/cl-squared needs the total lift coefficient
        for t in vehicle.terms:
            if int(t["axis"]) != axis:
                continue
            from vairdata.aero.expr import FuncRef

            r = b.node(FuncRef(str(t["name"])))
            b.code.append((ev.OP_ACCUM, 0, r, axis, 0))
            if induced and str(t["name"]) in getattr(vehicle, "induced_drag_terms", ()):
                b.code.append((ev.OP_ACCUM_IND, 0, r, 0, 0))
        if axis == 2 and uses_clsq:
            b.code.append((ev.OP_CLSQ, 0, 0, 0, 0))
    code = np.array(b.code, dtype=np.int64).reshape(-1, 5)
    others = np.array([float(v) for v in vehicle.other_inputs.values()], dtype=float)
    return AeroProgram(
        code=code,
        pool=np.array(b.pool, dtype=float),
        ipool=np.array([*b.ipool, 0], dtype=np.int64),
        n_reg=max(b.n_reg, 1),
        n_vars=ev.N_FIXED_VARS + b.n_ctrl + others.size,
        control_names=tuple(vehicle.control_names),
        other_values=others,
        frame=ev.FRAMES[vehicle.force_frame],
        term_scale=float(vehicle.term_scale),
        span_m=float(vehicle.span_m),
        chord_m=float(vehicle.chord_m),
        representation=representation,
        uses_clsq=uses_clsq,
    )


def force_coefficients(prog: AeroProgram, *sample: Any) -> FloatArray:
    """Convenience wrapper (allocates): ``(5, 3)`` rows c_body, d_alpha, d_beta, d_mach, d_tas.

    ``sample``: alpha, beta, mach, tas, altitude, p, q, r (floats) and the controls (array, in
    ``prog.control_names`` order).
    """
    alpha, beta, mach, tas, altitude, p, q, r = (float(v) for v in sample[:8])
    c = prog.compiled()
    w = prog.work()
    ev.eval_force_coefficients(
        c.code, c.pool, c.ipool, c.frame, c.term_scale, c.span, c.chord, c.uses_clsq, alpha, beta, mach, tas,
        altitude, p, q, r, np.asarray(sample[8], dtype=float), c.others, w.regs, w.grads, w.vars, w.scratch,
        w.iscratch, w.coef,
    )  # fmt: skip
    return w.coef
