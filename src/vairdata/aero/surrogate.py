"""Tanh neural-network surrogates of ADB tables (paper Eq. 25-28).

Each table gets one network with one hidden layer of tanh neurons and a linear
output::

    c = w2 . tanh(W1 u + b1) + b2,     u_k = map_k(clip(x_k, lo_k, hi_k))

with inputs ``x`` in SI, ``map_k`` the monotone normalisation of input k onto [-1, 1]
(see :class:`TanhNet`) and the output rescaled by the table's mean and range. The
derivative with respect to input ``k`` is analytic (Eq. 28)::

    dc/dx_k = out_scale * sum_h w2_h (1 - tanh^2(z_h)) W1[h, k] * map_k'(x_k)

(zero outside the breakpoint range, where the input is clamped as JSBSim does).

Training is deterministic and well-posed (see :func:`train`): the network is fitted to
the table's own JSBSim (multilinear) interpolation sampled on a refined grid (each
breakpoint interval split in 6 or more, fewer for big tables), never to the breakpoints alone;
the neuron count is capped so that the weights never outnumber half the training
points; and each hidden weight is bounded (``W1 = c tanh(V)``) so that no tanh
transition is narrower than two training-grid spacings (an unbounded fit learnt
ridges between the training lines: 28 % of CLM's range off the table). A seeded
generator draws the hidden layer, the output layer is solved by linear least squares,
then Levenberg-Marquardt (``scipy.optimize.least_squares(method="lm")``, analytic
Jacobian) fits all weights. If a table does not reach the target with the requested
neurons, the count grows (8 -> 12 -> 16 -> 24 -> 32 by default, within the cap) and
the result says so.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass

import numpy as np

from vairdata.aero.tables import GridTable, grid_points, midpoints

Arr = np.ndarray


@dataclass
class TanhNet:
    """Weights and input normalisation of one surrogate.

    Input normalisation: each input is mapped to [-1, 1] by the monotone PCHIP curve
    through (breakpoint_i, -1 + 2 i / (n - 1)), so that the table's breakpoints are
    evenly spaced for the network (a transonic Mach cluster is as wide as a
    supersonic decade). The map is C1 with an exact derivative, so Eq. 28 holds with
    du/dx = map'(x).
    """

    W1: Arr  # (H, d)
    b1: Arr  # (H,)
    w2: Arr  # (H,)
    b2: float
    breakpoints: list[Arr]  # the table's breakpoints (clamp limits and normalisation)
    out_mean: float
    out_scale: float

    @property
    def neurons(self) -> int:
        return int(self.W1.shape[0])

    def __post_init__(self) -> None:
        self.lo = np.array([b[0] for b in self.breakpoints], dtype=float)
        self.hi = np.array([b[-1] for b in self.breakpoints], dtype=float)
        self._map_cache: list[tuple[Arr, Arr] | None] | None = None

    @property
    def _maps(self) -> list[tuple[Arr, Arr] | None]:
        """Each input's map as piecewise-cubic coefficients: u = c0 + t (c1 + t (c2 + t c3)),
        t = x - x_i; built at the first use (loading a vehicle does not need
        ``scipy.interpolate``, 0.3 s of import)."""
        if self._map_cache is None:
            from scipy.interpolate import PchipInterpolator

            maps: list[tuple[Arr, Arr] | None] = []
            for bp in self.breakpoints:
                if bp.size < 2:
                    maps.append(None)
                    continue
                target = np.linspace(-1.0, 1.0, bp.size)
                if bp.size == 2:
                    c = np.array([[0.0], [0.0], [2.0 / (bp[1] - bp[0])], [-1.0]])
                else:
                    c = np.asarray(PchipInterpolator(bp, target).c)  # (4, n-1), highest power first
                maps.append((np.asarray(bp, dtype=float), c))
            self._map_cache = maps
        return self._map_cache

    def normalise(self, xs: list[Arr]) -> tuple[Arr, Arr]:
        """Normalised inputs u (N, d) and du/dx (N, d) (zero where an input is clamped)."""
        n = xs[0].shape[0]
        d = len(xs)
        u = np.zeros((n, d))
        du = np.zeros((n, d))
        for k, (x, mp) in enumerate(zip(xs, self._maps, strict=True)):
            if mp is None:
                continue
            bp, c = mp
            xc = np.clip(x, bp[0], bp[-1])
            i = np.clip(np.searchsorted(bp, xc, side="right") - 1, 0, bp.size - 2)
            t = xc - bp[i]
            c3, c2, c1, c0 = c[0, i], c[1, i], c[2, i], c[3, i]
            u[:, k] = c0 + t * (c1 + t * (c2 + t * c3))
            slope = c1 + t * (2.0 * c2 + 3.0 * t * c3)
            du[:, k] = np.where((x > bp[0]) & (x < bp[-1]), slope, 0.0)
        return u, du

    def __call__(self, xs: list[Arr]) -> tuple[Arr, list[Arr]]:
        """Value (N,) and partial derivatives wrt each input (list of (N,))."""
        u, du_dx = self.normalise(xs)
        h = np.tanh(u @ self.W1.T + self.b1)
        value = (h @ self.w2 + self.b2) * self.out_scale + self.out_mean
        # d value / d u_k = sum_h w2_h (1 - h^2) W1[h, k]  (Eq. 28)
        du = ((1.0 - h * h) * self.w2) @ self.W1
        dx = du * du_dx * self.out_scale
        return value, [dx[:, k] for k in range(len(xs))]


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


def _fit_one(
    u: Arr,
    y: Arr,
    wts: Arr,
    H: int,
    rng: np.random.Generator,
    max_nfev: int,
    steepness: float,
    slope_max: Arr,
    warm: TanhNet | None = None,
    ridge: float = 1e-7,
) -> Arr:
    """One Levenberg-Marquardt fit; returns the packed weights (W1, b1, w2, b2).

    The hidden weights are fitted as ``W1 = slope_max * tanh(V)`` (``slope_max`` per
    input, broadcast over neurons): bounded, so a neuron cannot become a step between
    two training points.
    """
    d = u.shape[1]
    # Data-driven initial hidden layer: each neuron is a tanh ramp centred on a random
    # training point, along a random direction, with a random steepness between a
    # gentle slope and the local breakpoint spacing (so that sharp features such as
    # the transonic drag rise can be captured from the start). A warm start keeps the
    # neurons of a smaller network and adds new ones.
    direction = rng.normal(size=(H, d))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    steep = np.exp(rng.uniform(np.log(0.5), np.log(steepness), size=H))
    W1 = direction * steep[:, None]
    centres = u[rng.integers(0, u.shape[0], size=H)]
    b1 = -np.sum(W1 * centres, axis=1)
    if warm is not None:
        k = warm.neurons
        W1[:k], b1[:k] = warm.W1, warm.b1
    h = np.tanh(u @ W1.T + b1)
    A = np.hstack([h, np.ones((u.shape[0], 1))]) * wts[:, None]
    sol, *_ = np.linalg.lstsq(A, y * wts, rcond=None)
    W1 = np.clip(W1, -0.95 * slope_max, 0.95 * slope_max)
    theta0 = _pack(np.arctanh(W1 / slope_max), b1, sol[:H], float(sol[H]))

    # A small weight decay keeps the weights (and the network's slopes) moderate.
    decay = np.sqrt(ridge)

    def residual(theta: Arr) -> Arr:
        V_, b1_, w2_, b2_ = _unpack(theta, H, d)
        W1_ = slope_max * np.tanh(V_)
        r = (np.tanh(u @ W1_.T + b1_) @ w2_ + b2_ - y) * wts
        return np.concatenate([r, decay * theta[:-1]])

    def jac(theta: Arr) -> Arr:
        V_, b1_, w2_, _ = _unpack(theta, H, d)
        tv = np.tanh(V_)
        hh = np.tanh(u @ (slope_max * tv).T + b1_)
        s = (1.0 - hh * hh) * w2_  # (M, H)
        dW1 = s[:, :, None] * u[:, None, :] * (slope_max * (1.0 - tv * tv))[None, :, :]  # (M, H, d)
        J = np.hstack([dW1.reshape(u.shape[0], H * d), s, hh, np.ones((u.shape[0], 1))])
        reg = np.hstack([decay * np.eye(theta.size - 1), np.zeros((theta.size - 1, 1))])
        return np.vstack([J * wts[:, None], reg])

    method = "lm" if u.shape[0] + theta0.size - 1 >= theta0.size else "trf"
    from scipy.optimize import least_squares

    res = least_squares(residual, theta0, jac=jac, method=method, max_nfev=max_nfev, x_scale="jac")
    V, b1, w2, b2 = _unpack(np.asarray(res.x), H, d)
    return _pack(slope_max * np.tanh(V), b1, w2, b2)


def _refined(table: GridTable, r: int) -> list[Arr]:
    axes = []
    for bp in table.breakpoints:
        if bp.size == 1:
            axes.append(bp)
            continue
        pts = [bp[:-1] + (bp[1:] - bp[:-1]) * (j / r) for j in range(r)]
        axes.append(np.sort(np.concatenate([*pts, bp[-1:]])))
    return axes


def training_axes(table: GridTable, max_points: int = 2000, min_points: int = 0) -> list[Arr]:
    """Refined axes: each breakpoint interval split in ``r`` equal parts.

    ``r`` is the smallest of 6, 8, 10 ... 64 whose tensor grid has at least
    ``min_points`` points (small tables are refined more, so that the network's weights
    stay well below the training points), then lowered through 4, 2, 1 while the grid
    has more than ``max_points`` points (big tables). The grid holds the breakpoints
    and, for even ``r``, the cell midpoints.
    """

    def size(axes: list[Arr]) -> int:
        return int(np.prod([a.size for a in axes]))

    r = 6
    while size(_refined(table, r)) < min_points and r < 64 and size(_refined(table, r + 2)) <= max_points:
        r += 2
    for r_ in (r, 4, 2, 1):
        axes = _refined(table, r_)
        if size(axes) <= max_points or r_ == 1:
            return axes
    raise AssertionError("unreachable")  # pragma: no cover


def refinement(table: GridTable, axes: list[Arr]) -> int:
    """The interval split ``r`` of ``training_axes`` (1 for a table of single breakpoints)."""
    for bp, ax in zip(table.breakpoints, axes, strict=True):
        if bp.size > 1:
            return (ax.size - 1) // (bp.size - 1)
    return 1


def max_neurons(n_points: int, ndim: int, ratio: float = 0.5) -> int:
    """Largest H whose weights H (d + 2) + 1 are at most ``ratio`` times the training points."""
    return max(1, int((ratio * n_points - 1) // (ndim + 2)))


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


def dense_error(net: TanhNet, table: GridTable, n: int = 20000, seed: int = 0) -> tuple[float, float]:
    """(RMS, max) error / range at ``n`` uniform random points inside the table (between the grids)."""
    rng = np.random.default_rng(seed)
    pts = [rng.uniform(b[0], b[-1], n) if b.size > 1 else np.full(n, b[0]) for b in table.breakpoints]
    err = (net(pts)[0] - table.linear(pts)[0]) / (table.value_range or 1.0)
    return float(np.sqrt(np.mean(err**2))), float(np.max(np.abs(err)))


def train(
    table: GridTable,
    key: str,
    neurons: int = 8,
    target: float = 0.01,
    grow: tuple[int, ...] = (12, 16, 24, 32),
    restarts: int = 4,
    max_nfev: int = 1500,
    max_points: int = 2000,
) -> tuple[TanhNet, FitReport]:
    """Fit a deterministic tanh surrogate to ``table``.

    The problem is posed so that its answer is the table's own interpolation
    everywhere inside the breakpoint range, not only at the breakpoints:

    * training points: the table's clamped multilinear (JSBSim) interpolation on the
      grid of :func:`training_axes`: each interval split in ``r`` >= 6 parts, more for
      small tables so that the grid has twice as many points as the largest network
      of ``neurons``/``grow`` has weights, fewer for big tables (``max_points``);
      breakpoints and cell midpoints weighted 1, the points in between 0.35;
    * at most :func:`max_neurons` neurons: the H (d + 2) + 1 weights never exceed half
      the training points, whatever ``neurons`` and ``grow`` ask for;
    * bounded hidden weights: ``|W1[h, k]| <= r (n_k - 1) / 2`` for input k with n_k
      breakpoints (in normalised units the training spacing is 2 / (r (n_k - 1)), so a
      neuron's tanh transition, 2 / |W1|, spans at least two training spacings);
    * a generator seeded by ``key`` and the neuron count draws the starts.

    Parameters
    ----------
    table
        The exact table.
    key
        A name that seeds the generator (the same key gives the same network).
    neurons
        Hidden neurons to try first (8 as in the paper), capped by :func:`max_neurons`.
    target
        Target RMS error as a fraction of the table's range, at breakpoints and midpoints.
    grow
        Neuron counts tried in turn if the target is not reached (capped likewise).
    restarts
        Starts per neuron count (the best is kept; the first reaching the target stops).
    max_nfev
        Levenberg-Marquardt budget per start.
    max_points
        Largest training grid (see :func:`training_axes`).
    """
    bps = [np.asarray(b, dtype=float) for b in table.breakpoints]
    mean = float(np.mean(table.values))
    scale = table.value_range
    d = table.ndim
    if scale == 0.0:
        net = TanhNet(np.zeros((neurons, d)), np.zeros(neurons), np.zeros(neurons), 0.0, bps, mean, 1.0)
        return net, evaluate_fit(net, table)
    n_weights = max((neurons, *grow)) * (d + 2) + 1
    axes = training_axes(table, max_points=max_points, min_points=2 * n_weights)
    r = refinement(table, axes)
    pts = grid_points(axes)
    y_exact, _ = table.linear(pts)
    probe = TanhNet(np.zeros((1, d)), np.zeros(1), np.zeros(1), 0.0, bps, mean, scale)
    u, _ = probe.normalise(pts)
    y = (y_exact - mean) / scale
    # The target is measured at breakpoints and midpoints: weight those fully, the
    # other refined points (which keep the network on the linear interpolation in
    # between) less.
    on_grid = np.ones(u.shape[0], dtype=bool)
    for k, b in enumerate(table.breakpoints):
        if b.size > 1:
            knots = np.concatenate([b, midpoints(b)])
            on_grid &= np.isin(pts[k], knots)
    wts = np.where(on_grid, 1.0, 0.35)
    seed = zlib.crc32(key.encode("utf-8"))
    # steepest initial slope: one over the normalised breakpoint spacing
    steepness = max(2.0, max(0.5 * (b.size - 1) for b in bps))
    slope_max = np.array([max(0.5 * r * (b.size - 1), 1.0) for b in bps])
    steepness = min(
        steepness, 0.9 * min((c for c, b in zip(slope_max, bps, strict=True) if b.size > 1), default=2.0)
    )
    cap = max_neurons(u.shape[0], d)
    counts = sorted({min(h, cap) for h in (neurons, *[g for g in grow if g > neurons])})
    best: tuple[TanhNet, FitReport] | None = None
    for H in counts:
        for k in range(restarts):
            rng = np.random.default_rng([seed, H, k])
            warm = best[0] if (best is not None and k == 0 and best[0].neurons < H) else None
            theta = _fit_one(u, y, wts, H, rng, max_nfev, steepness, slope_max, warm)
            W1, b1, w2, b2 = _unpack(theta, H, d)
            net = TanhNet(W1.copy(), b1.copy(), w2.copy(), b2, bps, mean, scale)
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


class SurrogateBank:
    """All the surrogates of a vehicle evaluated together (one call per filter step).

    The networks of the tables are stacked block-diagonally: the normalised inputs
    of every (table, input) pair form one matrix U (N, M), the hidden layer is
    ``tanh(U @ W + b)`` with a block-sparse W (M, sum H), and the outputs and their
    partial derivatives (Eq. 28) follow from two more products. Same numbers as
    evaluating each :class:`TanhNet` alone, with a fixed, small number of numpy calls.
    """

    def __init__(self, nets: dict[str, TanhNet]) -> None:
        self.tables = list(nets)
        pairs: list[tuple[int, int]] = []  # (table index, input index)
        for t, net in enumerate(nets.values()):
            pairs.extend((t, k) for k in range(net.W1.shape[1]))
        self.pairs = pairs
        M = len(pairs)
        H = sum(n.neurons for n in nets.values())
        T = len(nets)
        K = max((b.size for n in nets.values() for b in n.breakpoints), default=2)
        self.bp = np.full((M, K), np.inf)
        self.lo = np.zeros(M)
        self.hi = np.zeros(M)
        self.coef = np.zeros((M, 4, max(K - 1, 1)))
        self.active = np.zeros(M, dtype=bool)
        self.W = np.zeros((M, H))
        self.b = np.zeros(H)
        self.W2 = np.zeros((H, T))
        self.b2 = np.zeros(T)
        self.scale = np.zeros(T)
        self.mean = np.zeros(T)
        h0 = 0
        m = 0
        for t, net in enumerate(nets.values()):
            hn = net.neurons
            for k, mp in enumerate(net._maps):
                bp = net.breakpoints[k]
                self.lo[m], self.hi[m] = bp[0], bp[-1]
                if mp is not None:
                    self.active[m] = True
                    self.bp[m, : bp.size] = bp
                    self.coef[m, :, : bp.size - 1] = mp[1]
                self.W[m, h0 : h0 + hn] = net.W1[:, k]
                m += 1
            self.b[h0 : h0 + hn] = net.b1
            self.W2[h0 : h0 + hn, t] = net.w2
            self.b2[t] = net.b2
            self.scale[t] = net.out_scale
            self.mean[t] = net.out_mean
            h0 += hn
        self.nseg = np.array([max(int(np.sum(np.isfinite(r))) - 1, 1) for r in self.bp])
        # d output_owner(m) / d u_m = sum_h G_nh W2[h, owner(m)] W[m, h] = (G @ WW)[n, m]
        self.owner = np.array([p[0] for p in pairs], dtype=int)
        self.WW = self.W2[:, self.owner] * self.W.T  # (H, M)

    def __call__(self, x: Arr) -> tuple[Arr, Arr]:
        """x (N, M) inputs per pair -> values (N, T), partials (N, M) of each pair's own table."""
        xc = np.clip(x, self.lo, self.hi)
        i = np.sum(xc[:, :, None] >= self.bp[None, :, :], axis=2) - 1
        i = np.clip(i, 0, self.nseg - 1)
        rows = np.arange(x.shape[1])[None, :]
        t = xc - self.bp[rows, i]
        c3, c2, c1, c0 = (self.coef[rows, j, i] for j in range(4))
        u = np.where(self.active, c0 + t * (c1 + t * (c2 + t * c3)), 0.0)
        dudx = np.where(self.active & (x > self.lo) & (x < self.hi), c1 + t * (2.0 * c2 + 3.0 * t * c3), 0.0)
        h = np.tanh(u @ self.W + self.b)
        values = (h @ self.W2 + self.b2) * self.scale + self.mean
        du = (1.0 - h * h) @ self.WW  # (N, M): each pair's own table only
        return values, du * dudx * self.scale[self.owner]
