"""Table representations against independent references (scipy)."""

from __future__ import annotations

import numpy as np
from scipy.interpolate import PchipInterpolator, RegularGridInterpolator

from vairdata.aero.tables import GridTable, grid_points


def _table(rng: np.random.Generator, shape: tuple[int, ...]) -> GridTable:
    bps = [np.sort(rng.uniform(-3, 3, n)) for n in shape]
    return GridTable(bps, rng.normal(size=shape))


def test_linear_matches_scipy_with_clamping(rng: np.random.Generator) -> None:
    for shape in [(7,), (5, 4), (4, 3, 5)]:
        t = _table(rng, shape)
        xs = [rng.uniform(-4, 4, 500) for _ in shape]
        ref = RegularGridInterpolator(t.breakpoints, t.values, method="linear")
        clamped = np.stack([np.clip(x, b[0], b[-1]) for x, b in zip(xs, t.breakpoints, strict=True)], 1)
        v, _ = t.linear(xs)
        np.testing.assert_allclose(v, ref(clamped), rtol=1e-12, atol=1e-12)


def test_spline_interpolates_and_is_pchip_along_grid_lines(rng: np.random.Generator) -> None:
    t = _table(rng, (6, 5))
    pts = grid_points(t.breakpoints)
    np.testing.assert_allclose(t.spline(pts)[0], t.values.ravel(), atol=1e-12)
    # along the grid line x2 = bp2[j], the spline is the 1-D PCHIP of that column
    j = 2
    x1 = rng.uniform(t.breakpoints[0][0], t.breakpoints[0][-1], 300)
    v, (d1, _) = t.spline([x1, np.full(300, t.breakpoints[1][j])])
    ref = PchipInterpolator(t.breakpoints[0], t.values[:, j])
    np.testing.assert_allclose(v, ref(x1), atol=1e-12)
    np.testing.assert_allclose(d1, ref.derivative()(x1), atol=1e-10)


def test_partials_against_central_differences(rng: np.random.Generator) -> None:
    t = _table(rng, (5, 6, 4))
    xs = [rng.uniform(b[0] + 1e-3, b[-1] - 1e-3, 200) for b in t.breakpoints]
    for method in (t.spline, t.linear):
        _, parts = method(xs)
        for k in range(3):
            h = 1e-7
            xp = [x + (h if i == k else 0) for i, x in enumerate(xs)]
            xm = [x - (h if i == k else 0) for i, x in enumerate(xs)]
            fd = (method(xp)[0] - method(xm)[0]) / (2 * h)
            ok = np.isfinite(fd)
            if method == t.linear:  # piecewise linear: skip samples straddling a breakpoint
                ok &= ~np.any(np.abs(xs[k][:, None] - t.breakpoints[k][None, :]) < 1e-6, axis=1)
            np.testing.assert_allclose(parts[k][ok], fd[ok], rtol=1e-5, atol=1e-6)


def test_outside_the_range_is_clamped_with_zero_slope() -> None:
    t = GridTable([np.array([0.0, 1.0, 2.0])], np.array([0.0, 1.0, 4.0]))
    for method in (t.linear, t.spline):
        v, (d,) = method([np.array([-1.0, 3.0])])
        np.testing.assert_allclose(v, [0.0, 4.0])
        np.testing.assert_allclose(d, [0.0, 0.0])
