"""Tanh neural-network surrogates of ADB tables (paper Eq. 25-28).

Each table gets one network with one hidden layer of tanh neurons and a linear
output::

    c = w2 . tanh(W1 u + b1) + b2,     u = (clip(x, lo, hi) - centre) / half_range

with inputs ``x`` in SI and the output rescaled by the table's mean and range. The
derivative with respect to input ``k`` is analytic (Eq. 28)::

    dc/dx_k = out_scale * sum_h w2_h (1 - tanh^2(z_h)) W1[h, k] / half_range_k

(zero outside the breakpoint range, where the input is clamped as JSBSim does).

Training is deterministic: a seeded generator draws the hidden layer, the output
layer is solved by linear least squares, then Levenberg-Marquardt
(``scipy.optimize.least_squares(method="lm")``, analytic Jacobian) fits all weights
to the table sampled on a refined grid (breakpoints, midpoints and in between).
If a table does not reach the target with the requested neurons, the neuron count
grows (8 -> 12 -> 16 -> 24 -> 32 by default) and the result says so.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from vairdata.aero.tables import GridTable, grid_points, midpoints

Arr = np.ndarray


@dataclass
class TanhNet:
    """Weights and normalisation of one surrogate."""

    W1: Arr  # (H, d)
    b1: Arr  # (H,)
    w2: Arr  # (H,)
    b2: float
    lo: Arr  # (d,) clamp limits = breakpoint range
    hi: Arr
    out_mean: float
    out_scale: float

    @property
    def neurons(self) -> int:
        return int(self.W1.shape[0])

    def __post_init__(self) -> None:
        self.centre = 0.5 * (self.lo + self.hi)
        half = 0.5 * (self.hi - self.lo)
        self.half = np.where(half > 0, half, 1.0)

    def __call__(self, xs: list[Arr]) -> tuple[Arr, list[Arr]]:
        """Value (N,) and partial derivatives wrt each input (list of (N,))."""
        x = np.stack(xs, axis=1)
        xc = np.clip(x, self.lo, self.hi)
        inside = (x > self.lo) & (x < self.hi)
        u = (xc - self.centre) / self.half
        h = np.tanh(u @ self.W1.T + self.b1)
        value = (h @ self.w2 + self.b2) * self.out_scale + self.out_mean
        # d value / d u_k = sum_h w2_h (1 - h^2) W1[h, k]
        du = ((1.0 - h * h) * self.w2) @ self.W1
        dx = du * (self.out_scale / self.half) * inside
        return value, [dx[:, k] for k in range(x.shape[1])]


@dataclass
class FitReport:
    """How well a surrogate reproduces its table."""

    neurons: int
    rms_breakpoints: float  # RMS error / table range at the breakpoints
    rms_midpoints: float  # RMS error / table range at the cell midpoints
    max_breakpoints: float  # max |error| / table range at the breakpoints
    max_midpoints: float
    grew: bool  # True if more neurons than requested were needed

    @property
    def worst_rms(self) -> float:
        return max(self.rms_breakpoints, self.rms_midpoints)


def _pack(W1: Arr, b1: Arr, w2: Arr, b2: float) -> Arr:
    return np.concatenate([W1.ravel(), b1, w2, [b2]])


def _unpack(theta: Arr, H: int, d: int) -> tuple[Arr, Arr, Arr, float]:
    W1 = theta[: H * d].reshape(H, d)
    b1 = theta[H * d : H * d + H]
    w2 = theta[H * d + H : H * d + 2 * H]
    return W1, b1, w2, float(theta[-1])


def _fit_one(u: Arr, y: Arr, H: int, rng: np.random.Generator, max_nfev: int) -> tuple[Arr, float]:
    d = u.shape[1]
    W1 = rng.normal(0.0, 2.0, size=(H, d))
    b1 = rng.uniform(-2.0, 2.0, size=H)
    h = np.tanh(u @ W1.T + b1)
    A = np.hstack([h, np.ones((u.shape[0], 1))])
    sol, *_ = np.linalg.lstsq(A, y, rcond=None)
    theta0 = _pack(W1, b1, sol[:H], float(sol[H]))

    def residual(theta: Arr) -> Arr:
        W1_, b1_, w2_, b2_ = _unpack(theta, H, d)
        return np.tanh(u @ W1_.T + b1_) @ w2_ + b2_ - y

    def jac(theta: Arr) -> Arr:
        W1_, b1_, w2_, _ = _unpack(theta, H, d)
        hh = np.tanh(u @ W1_.T + b1_)
        s = (1.0 - hh * hh) * w2_  # (M, H)
        dW1 = s[:, :, None] * u[:, None, :]  # (M, H, d)
        return np.hstack([dW1.reshape(u.shape[0], H * d), s, hh, np.ones((u.shape[0], 1))])

    method = "lm" if u.shape[0] >= theta0.size else "trf"
    res = least_squares(residual, theta0, jac=jac, method=method, max_nfev=max_nfev, x_scale="jac")
    return res.x, float(np.sqrt(np.mean(res.fun**2)))


def training_axes(table: GridTable, max_points: int = 6000) -> list[Arr]:
    """Refined axes: each breakpoint interval split in ``r`` parts (r = 4, fewer for big tables)."""
    for r in (4, 3, 2, 1):
        axes = []
        for bp in table.breakpoints:
            if bp.size == 1:
                axes.append(bp)
                continue
            pts = [bp[:-1] + (bp[1:] - bp[:-1]) * (j / r) for j in range(r)]
            axes.append(np.sort(np.concatenate([*pts, bp[-1:]])))
        if int(np.prod([a.size for a in axes])) <= max_points or r == 1:
            return axes
    raise AssertionError("unreachable")  # pragma: no cover


def evaluate_fit(net: TanhNet, table: GridTable, grew: bool = False) -> FitReport:
    """Errors of ``net`` relative to the table's range at breakpoints and midpoints."""
    rng_ = table.value_range or 1.0
    out = []
    for axes in (table.breakpoints, [midpoints(b) for b in table.breakpoints]):
        pts = grid_points(axes)
        exact, _ = table.linear(pts)
        approx, _ = net(pts)
        err = (approx - exact) / rng_
        out.append((float(np.sqrt(np.mean(err**2))), float(np.max(np.abs(err)))))
    return FitReport(net.neurons, out[0][0], out[1][0], out[0][1], out[1][1], grew)


def train(
    table: GridTable,
    key: str,
    neurons: int = 8,
    target: float = 0.01,
    grow: tuple[int, ...] = (12, 16, 24, 32),
    restarts: int = 3,
    max_nfev: int = 400,
) -> tuple[TanhNet, FitReport]:
    """Fit a deterministic tanh surrogate to ``table``.

    Parameters
    ----------
    table
        The exact table.
    key
        A name that seeds the generator (the same key gives the same network).
    neurons
        Hidden neurons to try first (8 as in the paper).
    target
        Target RMS error as a fraction of the table's range, at breakpoints and midpoints.
    grow
        Neuron counts tried in turn if the target is not reached.
    """
    lo = np.array([b[0] for b in table.breakpoints], dtype=float)
    hi = np.array([b[-1] for b in table.breakpoints], dtype=float)
    mean = float(np.mean(table.values))
    scale = table.value_range
    d = table.ndim
    if scale == 0.0:
        net = TanhNet(np.zeros((neurons, d)), np.zeros(neurons), np.zeros(neurons), 0.0, lo, hi, mean, 1.0)
        return net, evaluate_fit(net, table)
    axes = training_axes(table)
    pts = grid_points(axes)
    y_exact, _ = table.linear(pts)
    probe = TanhNet(np.zeros((1, d)), np.zeros(1), np.zeros(1), 0.0, lo, hi, mean, scale)
    u = (np.stack(pts, axis=1) - probe.centre) / probe.half
    y = (y_exact - mean) / scale
    seed = zlib.crc32(key.encode("utf-8"))
    best: tuple[TanhNet, FitReport] | None = None
    for H in (neurons, *[g for g in grow if g > neurons]):
        for k in range(restarts):
            rng = np.random.default_rng([seed, H, k])
            theta, _ = _fit_one(u, y, H, rng, max_nfev)
            W1, b1, w2, b2 = _unpack(theta, H, d)
            net = TanhNet(W1.copy(), b1.copy(), w2.copy(), b2, lo, hi, mean, scale)
            rep = evaluate_fit(net, table, grew=H > neurons)
            if best is None or rep.worst_rms < best[1].worst_rms:
                best = (net, rep)
            if rep.worst_rms <= target:
                break
        assert best is not None
        if best[1].worst_rms <= target:
            break
    assert best is not None
    return best
