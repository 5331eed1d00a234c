"""Expression trees of the aerodynamic database, evaluated with analytic derivatives.

A coefficient term (paper Eq. 24) is a small expression: products of constants,
state variables (alpha, a deflection, a non-dimensional rate ...) and lookup tables
over named breakpoints. JSBSim writes the same thing as ``<function>`` elements;
this module holds the imported form, independent of XML, with

* ``Const``, ``Leaf`` (a state-derived variable times a unit scale), ``FuncRef``
  (another named function), ``Op`` (an operator) and ``TableRef`` nodes;
* JSON serialisation (stored in the ADB NetCDF file);
* vectorised forward-mode evaluation: every node returns its value (N,) and its
  gradient (N, 4) with respect to the state inputs ``GRAD_NAMES`` (alpha, beta,
  mach, tas), or ``None`` where the gradient is identically zero. This is the
  chain rule of Eq. 26-28 applied node by node.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

GRAD_NAMES = ("alpha", "beta", "mach", "tas")
"""Order of the gradient columns."""

Arr = np.ndarray
Val = tuple[Arr, Arr | None]


class Node:
    """Base class of expression nodes."""

    def to_json(self) -> Any:  # pragma: no cover - abstract
        raise NotImplementedError


@dataclass(frozen=True)
class Const(Node):
    """A number."""

    value: float

    def to_json(self) -> Any:
        return self.value


@dataclass(frozen=True)
class Leaf(Node):
    """``scale * variable`` where ``variable`` is a state-derived quantity in SI units."""

    name: str
    scale: float = 1.0

    def to_json(self) -> Any:
        return {"var": self.name, "scale": self.scale} if self.scale != 1.0 else {"var": self.name}


@dataclass(frozen=True)
class FuncRef(Node):
    """The value of another named function of the database."""

    name: str

    def to_json(self) -> Any:
        return {"ref": self.name}


@dataclass(frozen=True)
class TableRef(Node):
    """A lookup table of the database (by id); its inputs are expressions."""

    table: str

    def to_json(self) -> Any:
        return {"table": self.table}


@dataclass(frozen=True)
class Op(Node):
    """An operator applied to arguments."""

    op: str
    args: tuple[Node, ...]

    def to_json(self) -> Any:
        return {"op": self.op, "args": [a.to_json() for a in self.args]}


def from_json(obj: Any) -> Node:
    """Inverse of ``Node.to_json``."""
    if isinstance(obj, int | float):
        return Const(float(obj))
    if "var" in obj:
        return Leaf(obj["var"], float(obj.get("scale", 1.0)))
    if "ref" in obj:
        return FuncRef(obj["ref"])
    if "table" in obj:
        return TableRef(obj["table"])
    return Op(obj["op"], tuple(from_json(a) for a in obj["args"]))


# Operators: arity check (min, max args; None = unbounded).
OPERATORS: dict[str, tuple[int, int | None]] = {
    "product": (1, None), "sum": (1, None), "difference": (1, None), "quotient": (2, 2),
    "pow": (2, 2), "sqrt": (1, 1), "abs": (1, 1), "sign": (1, 1), "sin": (1, 1), "cos": (1, 1),
    "tan": (1, 1), "asin": (1, 1), "acos": (1, 1), "atan": (1, 1), "atan2": (2, 2), "exp": (1, 1),
    "ln": (1, 1), "log10": (1, 1), "log2": (1, 1), "toradians": (1, 1), "todegrees": (1, 1),
    "min": (1, None), "max": (1, None), "avg": (1, None), "lt": (2, 2), "le": (2, 2), "gt": (2, 2),
    "ge": (2, 2), "eq": (2, 2), "nq": (2, 2), "and": (1, None), "or": (1, None), "not": (1, 1),
    "ifthen": (3, 3), "switch": (2, None), "interpolate1d": (5, None), "integer": (1, 1),
    "fraction": (1, 1), "floor": (1, 1), "ceil": (1, 1), "square": (1, 1),
}  # fmt: skip


class TableEvaluator(Protocol):
    """What a table representation must offer: values and partials wrt each input."""

    def __call__(self, table: str, inputs: list[Arr]) -> tuple[Arr, list[Arr]]: ...


class Context:
    """Everything one evaluation needs.

    Parameters
    ----------
    variables
        Leaf values: name -> (value (N,), gradient (N, 4) or None).
    functions
        Named functions of the database (for ``FuncRef``).
    table_inputs
        Table id -> list of input expressions.
    table_eval
        Evaluates a table representation (exact, surrogate or spline).
    """

    def __init__(
        self,
        variables: Mapping[str, Val],
        functions: Mapping[str, Node],
        table_inputs: Mapping[str, tuple[Node, ...]],
        table_eval: TableEvaluator,
        n: int,
        with_grad: bool = True,
    ) -> None:
        self.variables = variables
        self.functions = functions
        self.table_inputs = table_inputs
        self.table_eval = table_eval
        self.n = n
        self.with_grad = with_grad
        self.memo: dict[str, Val] = {}
        self._active: set[str] = set()

    def const(self, x: float) -> Val:
        return np.full(self.n, x), None


def _add(a: Arr | None, b: Arr | None) -> Arr | None:
    if a is None:
        return b
    if b is None:
        return a
    return a + b


def _scale(g: Arr | None, s: Arr | float) -> Arr | None:
    if g is None:
        return None
    if isinstance(s, np.ndarray):
        return g * s[:, None]
    return g * s


def evaluate(node: Node, ctx: Context) -> Val:
    """Value and gradient of ``node`` (see the module docstring)."""
    if isinstance(node, Const):
        return ctx.const(node.value)
    if isinstance(node, Leaf):
        try:
            v, g = ctx.variables[node.name]
        except KeyError as exc:  # pragma: no cover - the importer guarantees the variables
            raise KeyError(f"variable {node.name!r} not provided") from exc
        if node.scale != 1.0:
            return v * node.scale, _scale(g, node.scale)
        return v, g
    if isinstance(node, FuncRef):
        if node.name in ctx.memo:
            return ctx.memo[node.name]
        if node.name in ctx._active:
            raise ValueError(f"function {node.name!r} refers to itself")
        ctx._active.add(node.name)
        out = evaluate(ctx.functions[node.name], ctx)
        ctx._active.discard(node.name)
        ctx.memo[node.name] = out
        return out
    if isinstance(node, TableRef):
        ins = [evaluate(e, ctx) for e in ctx.table_inputs[node.table]]
        value, partials = ctx.table_eval(node.table, [v for v, _ in ins])
        grad: Arr | None = None
        if ctx.with_grad:
            for (_, g), d in zip(ins, partials, strict=True):
                grad = _add(grad, _scale(g, d))
        return value, grad
    if isinstance(node, Op):
        return _OPS[node.op](node, ctx)
    raise TypeError(f"unknown node {node!r}")  # pragma: no cover


def _args(node: Op, ctx: Context) -> list[Val]:
    return [evaluate(a, ctx) for a in node.args]


def _product(node: Op, ctx: Context) -> Val:
    args = node.args
    scalar = 1.0
    if isinstance(args[0], Const) and len(args) > 1:  # simplify() puts the constant first
        scalar, args = args[0].value, args[1:]
    v, g = evaluate(args[0], ctx)
    for a in args[1:]:
        w, h = evaluate(a, ctx)
        g = _add(_scale(g, w), _scale(h, v)) if ctx.with_grad else None
        v = v * w
    if scalar != 1.0:
        return v * scalar, _scale(g, scalar)
    return v, g


def _sum(node: Op, ctx: Context) -> Val:
    vals = _args(node, ctx)
    v, g = vals[0]
    for w, h in vals[1:]:
        v = v + w
        g = _add(g, h)
    return v, g


def _difference(node: Op, ctx: Context) -> Val:
    vals = _args(node, ctx)
    v, g = vals[0]
    for w, h in vals[1:]:
        v = v - w
        g = _add(g, _scale(h, -1.0))
    return v, g


def _quotient(node: Op, ctx: Context) -> Val:
    (v, g), (w, h) = _args(node, ctx)
    ok = w != 0.0
    safe = np.where(ok, w, 1.0)
    out = np.where(ok, v / safe, math.inf)  # JSBSim returns HUGE_VAL on a zero denominator
    grad = _add(_scale(g, 1.0 / safe), _scale(h, -v / safe**2))
    return out, grad


def _pow(node: Op, ctx: Context) -> Val:
    (a, ga), (b, gb) = _args(node, ctx)
    with np.errstate(all="ignore"):
        out = np.power(a, b)
        grad = _scale(ga, b * np.power(a, b - 1.0))
        if gb is not None:
            grad = _add(grad, _scale(gb, out * np.log(np.where(a > 0, a, 1.0))))
    return out, grad


def _unary(f: Callable[[Arr], Arr], df: Callable[[Arr, Arr], Arr] | None) -> Callable[[Op, Context], Val]:
    def run(node: Op, ctx: Context) -> Val:
        ((x, g),) = _args(node, ctx)
        with np.errstate(all="ignore"):
            y = f(x)
            grad = None if (df is None or g is None) else _scale(g, df(x, y))
        return y, grad

    return run


def _log(base: float) -> Callable[[Arr], Arr]:
    def f(x: Arr) -> Arr:
        # JSBSim: -HUGE_VAL for a non-positive argument.
        return np.where(x > 0.0, np.log(np.where(x > 0, x, 1.0)) / math.log(base), -math.inf)

    return f


def _sign(x: Arr) -> Arr:
    return np.where(x < 0.0, -1.0, 1.0)  # JSBSim: 0 counts as positive


def _select(vals: list[Val], idx: Arr) -> Val:
    v = np.choose(idx, [a for a, _ in vals])
    gs = [g for _, g in vals]
    if all(g is None for g in gs):
        return v, None
    n = v.shape[0]
    stack = np.stack([np.zeros((n, len(GRAD_NAMES))) if g is None else g for g in gs])
    return v, stack[idx, np.arange(n)]


def _minmax(fn: Callable[..., Arr]) -> Callable[[Op, Context], Val]:
    def run(node: Op, ctx: Context) -> Val:
        vals = _args(node, ctx)
        idx = fn(np.stack([a for a, _ in vals]), axis=0)
        return _select(vals, idx)

    return run


def _avg(node: Op, ctx: Context) -> Val:
    v, g = _sum(node, ctx)
    k = len(node.args)
    return v / k, _scale(g, 1.0 / k)


def _compare(fn: Callable[[Arr, Arr], Arr]) -> Callable[[Op, Context], Val]:
    def run(node: Op, ctx: Context) -> Val:
        (a, _), (b, _) = _args(node, ctx)
        return fn(a, b).astype(float), None

    return run


def _binary_flag(x: Arr) -> Arr:
    return np.abs(x) >= 1e-9  # JSBSim GetBinary: |x| < 1e-9 is false


def _and(node: Op, ctx: Context) -> Val:
    vals = _args(node, ctx)
    flag = np.logical_and.reduce([_binary_flag(a) for a, _ in vals])
    return flag.astype(float), None


def _or(node: Op, ctx: Context) -> Val:
    vals = _args(node, ctx)
    flag = np.logical_or.reduce([_binary_flag(a) for a, _ in vals])
    return flag.astype(float), None


def _not(node: Op, ctx: Context) -> Val:
    ((a, _),) = _args(node, ctx)
    return (~_binary_flag(a)).astype(float), None


def _ifthen(node: Op, ctx: Context) -> Val:
    (c, _), yes, no = _args(node, ctx)
    idx = np.where(_binary_flag(c), 0, 1)
    return _select([yes, no], idx)


def _switch(node: Op, ctx: Context) -> Val:
    vals = _args(node, ctx)
    idx = (vals[0][0] + 0.5).astype(int)
    choices = vals[1:]
    if np.any((idx < 0) | (idx >= len(choices))):
        raise ValueError("switch index selects a value outside the supplied values")
    return _select(choices, idx)


def _interpolate1d(node: Op, ctx: Context) -> Val:
    vals = _args(node, ctx)
    (x, gx), rest = vals[0], vals[1:]
    xs = np.stack([a for a, _ in rest[0::2]])
    ys = np.stack([a for a, _ in rest[1::2]])
    n = x.shape[0]
    k = xs.shape[0]
    # index of the segment: count of breakpoints below x, clamped to [1, k-1]
    seg = np.clip(np.sum(xs <= x[None, :], axis=0), 1, k - 1)
    cols = np.arange(n)
    x0, x1 = xs[seg - 1, cols], xs[seg, cols]
    y0, y1 = ys[seg - 1, cols], ys[seg, cols]
    span = np.where(x1 != x0, x1 - x0, 1.0)
    t = (x - x0) / span
    below, above = x <= xs[0], x >= xs[-1]
    y = np.where(below, ys[0], np.where(above, ys[-1], y0 + t * (y1 - y0)))
    slope = np.where(below | above, 0.0, (y1 - y0) / span)
    return y, _scale(gx, slope)


_OPS: dict[str, Callable[[Op, Context], Val]] = {
    "product": _product,
    "sum": _sum,
    "difference": _difference,
    "quotient": _quotient,
    "pow": _pow,
    "sqrt": _unary(np.sqrt, lambda x, y: 0.5 / y),
    "abs": _unary(np.abs, lambda x, y: _sign(x)),
    "sign": _unary(_sign, None),
    "sin": _unary(np.sin, lambda x, y: np.cos(x)),
    "cos": _unary(np.cos, lambda x, y: -np.sin(x)),
    "tan": _unary(np.tan, lambda x, y: 1.0 + y * y),
    "asin": _unary(np.arcsin, lambda x, y: 1.0 / np.sqrt(1.0 - x * x)),
    "acos": _unary(np.arccos, lambda x, y: -1.0 / np.sqrt(1.0 - x * x)),
    "atan": _unary(np.arctan, lambda x, y: 1.0 / (1.0 + x * x)),
    "exp": _unary(np.exp, lambda x, y: y),
    "ln": _unary(_log(math.e), lambda x, y: 1.0 / x),
    "log10": _unary(_log(10.0), lambda x, y: 1.0 / (x * math.log(10.0))),
    "log2": _unary(_log(2.0), lambda x, y: 1.0 / (x * math.log(2.0))),
    "toradians": _unary(lambda x: x * (math.pi / 180.0), lambda x, y: np.full_like(x, math.pi / 180.0)),
    "todegrees": _unary(lambda x: x * (180.0 / math.pi), lambda x, y: np.full_like(x, 180.0 / math.pi)),
    "square": _unary(lambda x: x * x, lambda x, y: 2.0 * x),
    "integer": _unary(np.trunc, None),
    "floor": _unary(np.floor, None),
    "ceil": _unary(np.ceil, None),
    "fraction": _unary(lambda x: x - np.trunc(x), lambda x, y: np.ones_like(x)),
    "min": _minmax(np.argmin),
    "max": _minmax(np.argmax),
    "avg": _avg,
    "lt": _compare(np.less),
    "le": _compare(np.less_equal),
    "gt": _compare(np.greater),
    "ge": _compare(np.greater_equal),
    "eq": _compare(np.equal),
    "nq": _compare(np.not_equal),
    "and": _and,
    "or": _or,
    "not": _not,
    "ifthen": _ifthen,
    "switch": _switch,
    "interpolate1d": _interpolate1d,
}


def _atan2(node: Op, ctx: Context) -> Val:
    (y, gy), (x, gx) = _args(node, ctx)
    r2 = x * x + y * y
    r2 = np.where(r2 > 0, r2, 1.0)
    return np.arctan2(y, x), _add(_scale(gy, x / r2), _scale(gx, -y / r2))


_OPS["atan2"] = _atan2


def simplify(node: Node, unit_leaves: frozenset[str] = frozenset()) -> Node:
    """An equivalent, cheaper expression: leaves in ``unit_leaves`` become 1, the constants
    of a product are folded into one leading factor, nested products are flattened."""
    if isinstance(node, Leaf) and node.name in unit_leaves:
        return Const(node.scale)
    if not isinstance(node, Op):
        return node
    args = tuple(simplify(a, unit_leaves) for a in node.args)
    if node.op == "product":
        flat: list[Node] = []
        for a in args:
            if isinstance(a, Op) and a.op == "product":
                flat.extend(a.args)
            else:
                flat.append(a)
        c = 1.0
        rest = []
        for a in flat:
            if isinstance(a, Const):
                c *= a.value
            else:
                rest.append(a)
        if not rest or c == 0.0:
            return Const(c)
        return Op("product", (Const(c), *rest)) if c != 1.0 else Op("product", tuple(rest))
    return Op(node.op, args)


def qbar_degree(node: Node, functions: Mapping[str, Node], qbar_leaves: frozenset[str]) -> int:
    """Degree of homogeneity of ``node`` in the dynamic pressure.

    A force term must be exactly proportional to qbar (degree 1) for the force
    coefficient (Eq. 13) to be independent of it.

    Raises
    ------
    ValueError
        If the expression is not homogeneous in qbar.
    """
    if isinstance(node, Const | TableRef):
        return 0
    if isinstance(node, Leaf):
        return 1 if node.name in qbar_leaves else 0
    if isinstance(node, FuncRef):
        return qbar_degree(functions[node.name], functions, qbar_leaves)
    assert isinstance(node, Op)
    degs = [qbar_degree(a, functions, qbar_leaves) for a in node.args]
    if node.op == "product":
        return sum(degs)
    if node.op == "quotient":
        return degs[0] - degs[1]
    if node.op in ("sum", "difference", "min", "max", "avg"):
        nonzero = {
            d for d, a in zip(degs, node.args, strict=True) if not (isinstance(a, Const) and a.value == 0)
        }
        if len(nonzero) > 1:
            raise ValueError(f"'{node.op}' mixes terms of different powers of qbar")
        return nonzero.pop() if nonzero else 0
    if node.op == "ifthen":
        if degs[0] != 0 or degs[1] != degs[2]:
            raise ValueError("'ifthen' branches have different powers of qbar")
        return degs[1]
    if node.op == "pow" and isinstance(node.args[1], Const) and degs[1] == 0:
        return (
            int(degs[0] * node.args[1].value)
            if degs[0] * node.args[1].value == int(degs[0] * node.args[1].value)
            else _nonlinear(node)
        )
    if node.op == "square":
        return 2 * degs[0]
    if node.op in ("toradians", "todegrees"):
        return degs[0]
    if any(degs):
        return _nonlinear(node)
    return 0


def _nonlinear(node: Op) -> int:
    raise ValueError(f"qbar enters '{node.op}' non-linearly")


def walk(node: Node, functions: Mapping[str, Node] | None = None) -> list[Node]:
    """All nodes below ``node`` (following function references once if given)."""
    out: list[Node] = []
    seen: set[str] = set()
    stack = [node]
    while stack:
        n = stack.pop()
        out.append(n)
        if isinstance(n, Op):
            stack.extend(n.args)
        elif isinstance(n, FuncRef) and functions is not None and n.name not in seen:
            seen.add(n.name)
            stack.append(functions[n.name])
    return out


MAX_DEPTH = 100
"""Deepest nesting of an ADB expression, counted through function references and table
inputs (JSBSim aircraft need about ten levels; evaluating deeper would exhaust Python's
stack)."""


class GraphError(ValueError):
    """A function graph that cannot be evaluated: a cycle, too deep, or a missing function."""

    def __init__(self, function: str, message: str) -> None:
        super().__init__(f"function {function!r}: {message}")
        self.function = function


def _children(node: Node, table_inputs: Mapping[str, tuple[Node, ...]]) -> tuple[Node, ...]:
    if isinstance(node, Op):
        return node.args
    if isinstance(node, TableRef):
        return tuple(table_inputs.get(node.table, ()))
    return ()


def check_graph(
    functions: Mapping[str, Node],
    table_inputs: Mapping[str, tuple[Node, ...]],
    max_depth: int = MAX_DEPTH,
) -> dict[str, int]:
    """Depth of every function; refuse cycles, missing functions and deep nesting.

    The walk is iterative, so a hostile graph cannot exhaust the stack while it is checked.

    Returns
    -------
    dict
        Function name -> nesting depth (a constant is 1).

    Raises
    ------
    GraphError
        A function refers to itself (directly or through others), to a function that
        does not exist, or nests deeper than ``max_depth``; ``function`` names it.
    """

    def refs(name: str) -> list[tuple[str, int]]:
        """(referenced function, depth of the reference inside ``name``'s expression)."""
        out = []
        stack: list[tuple[Node, int]] = [(functions[name], 1)]
        while stack:
            node, d = stack.pop()
            if d > max_depth:
                raise GraphError(name, f"nested deeper than {max_depth} levels")
            if isinstance(node, FuncRef):
                if node.name not in functions:
                    raise GraphError(name, f"refers to {node.name!r}, which is not defined")
                out.append((node.name, d))
            stack.extend((c, d + 1) for c in _children(node, table_inputs))
        return out

    def own_depth(name: str) -> int:
        best = 0
        stack: list[tuple[Node, int]] = [(functions[name], 1)]
        while stack:
            node, d = stack.pop()
            if isinstance(node, FuncRef):
                d = d + depth[node.name]  # the reference is a level (a call) of its own
            best = max(best, d)
            stack.extend((c, d + 1) for c in _children(node, table_inputs))
        return best

    depth: dict[str, int] = {}
    edges: dict[str, list[tuple[str, int]]] = {}
    for start in functions:
        if start in depth:
            continue
        path: list[str] = [start]
        on_path = {start}
        edges[start] = refs(start)
        cursor = [0]
        while path:
            name = path[-1]
            i = cursor[-1]
            if i < len(edges[name]):
                cursor[-1] += 1
                nxt = edges[name][i][0]
                if nxt in on_path:
                    cycle = " -> ".join([*path[path.index(nxt):], nxt])
                    raise GraphError(nxt, f"refers to itself ({cycle})")
                if nxt not in depth:
                    if nxt not in edges:
                        edges[nxt] = refs(nxt)
                    path.append(nxt)
                    on_path.add(nxt)
                    cursor.append(0)
                continue
            depth[name] = own_depth(name)
            if depth[name] > max_depth:
                raise GraphError(name, f"nested deeper than {max_depth} levels (through what it reads)")
            path.pop()
            cursor.pop()
            on_path.discard(name)
    return depth
