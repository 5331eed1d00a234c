"""Lookup tables of the ADB: exact (clamped multilinear, as JSBSim) and cubic splines.

A table is a regular grid: one strictly increasing breakpoint vector per input and
an n-D array of values. Both representations clamp the inputs to the breakpoint
range (JSBSim never extrapolates), so their derivatives are zero outside it.

The spline is a tensor-product piecewise-cubic Hermite interpolant: at every grid
node the value and, along each axis, the PCHIP slope of the grid line through it
(Fritsch-Carlson: monotone data stay monotone, no overshoot along grid lines), with
zero cross derivatives. It interpolates the table at the breakpoints, is C1, and its
partial derivatives are exact (the derivatives of the Hermite basis).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

Arr = np.ndarray


def _clamp(x: Arr, bp: Arr) -> tuple[Arr, Arr]:
    """Clamped input and a mask of samples strictly inside the range."""
    inside = (x > bp[0]) & (x < bp[-1])
    return np.clip(x, bp[0], bp[-1]), inside


@dataclass
class GridTable:
    """A lookup table on a regular grid.

    Parameters
    ----------
    breakpoints
        One strictly increasing 1-D array per input (SI units).
    values
        Array of shape ``tuple(len(b) for b in breakpoints)``.
    """

    breakpoints: list[Arr]
    values: Arr
    _slopes: list[Arr | None] | None = field(default=None, init=False, repr=False)

    @property
    def ndim(self) -> int:
        return len(self.breakpoints)

    @property
    def value_range(self) -> float:
        return float(np.max(self.values) - np.min(self.values))

    # --- exact --------------------------------------------------------------------------
    def linear(self, xs: list[Arr]) -> tuple[Arr, list[Arr]]:
        """Clamped multilinear interpolation (JSBSim ``FGTable``) and its partials."""
        n = xs[0].shape[0]
        idx, frac, inv_h, inside = [], [], [], []
        for x, bp in zip(xs, self.breakpoints, strict=True):
            if bp.size == 1:
                idx.append(np.zeros(n, dtype=int))
                frac.append(np.zeros(n))
                inv_h.append(np.zeros(n))
                inside.append(np.zeros(n, dtype=bool))
                continue
            xc, ins = _clamp(x, bp)
            i = np.clip(np.searchsorted(bp, xc, side="right") - 1, 0, bp.size - 2)
            h = bp[i + 1] - bp[i]
            idx.append(i)
            frac.append((xc - bp[i]) / h)
            inv_h.append(1.0 / h)
            inside.append(ins)
        d = self.ndim
        value = np.zeros(n)
        partials = [np.zeros(n) for _ in range(d)]
        for corner in range(1 << d):
            weight = np.ones(n)
            index = []
            bits = [(corner >> k) & 1 for k in range(d)]
            for k in range(d):
                if self.breakpoints[k].size == 1:
                    index.append(idx[k])
                    continue
                index.append(idx[k] + bits[k])
            corner_vals = self.values[tuple(index)]
            factors = []
            for k in range(d):
                if self.breakpoints[k].size == 1:
                    factors.append(np.ones(n) if bits[k] == 0 else np.zeros(n))
                else:
                    factors.append(frac[k] if bits[k] else 1.0 - frac[k])
            for k in range(d):
                weight = weight * factors[k]
            value += weight * corner_vals
            for k in range(d):
                if self.breakpoints[k].size == 1:
                    continue
                dk = (1.0 if bits[k] else -1.0) * inv_h[k]
                w = np.ones(n) * dk
                for j in range(d):
                    if j != k:
                        w = w * factors[j]
                partials[k] += w * corner_vals
        partials = [np.where(inside[k], partials[k], 0.0) for k in range(d)]
        return value, partials

    # --- spline -------------------------------------------------------------------------
    def _node_slopes(self) -> list[Arr | None]:
        if self._slopes is None:
            from scipy.interpolate import PchipInterpolator  # 0.3 s of import: only where used

            self._slopes = [
                None
                if bp.size == 1
                else np.asarray(PchipInterpolator(bp, self.values, axis=k).derivative()(bp))
                if bp.size > 2
                else np.repeat(np.diff(self.values, axis=k) / (bp[1] - bp[0]), 2, axis=k)
                for k, bp in enumerate(self.breakpoints)
            ]
        return self._slopes

    def spline(self, xs: list[Arr]) -> tuple[Arr, list[Arr]]:
        """Piecewise-cubic Hermite (PCHIP node slopes) interpolant and its exact partials."""
        n = xs[0].shape[0]
        d = self.ndim
        slopes = self._node_slopes()
        idx, hv, hd, dhv, dhd = [], [], [], [], []
        for x, bp in zip(xs, self.breakpoints, strict=True):
            if bp.size == 1:
                z, o = np.zeros(n), np.ones(n)
                idx.append(np.zeros(n, dtype=int))
                hv.append((o, z))
                hd.append((z, z))
                dhv.append((z, z))
                dhd.append((z, z))
                continue
            xc, ins = _clamp(x, bp)
            i = np.clip(np.searchsorted(bp, xc, side="right") - 1, 0, bp.size - 2)
            h = bp[i + 1] - bp[i]
            t = (xc - bp[i]) / h
            t2, t3 = t * t, t * t * t
            idx.append(i)
            hv.append((2 * t3 - 3 * t2 + 1, -2 * t3 + 3 * t2))
            hd.append((h * (t3 - 2 * t2 + t), h * (t3 - t2)))
            m = ins / h  # d t / d x, zero where clamped
            dhv.append(((6 * t2 - 6 * t) * m, (-6 * t2 + 6 * t) * m))
            dhd.append((h * (3 * t2 - 4 * t + 1) * m, h * (3 * t2 - 2 * t) * m))
        value = np.zeros(n)
        partials = [np.zeros(n) for _ in range(d)]
        for corner in range(1 << d):
            bits = [(corner >> k) & 1 for k in range(d)]
            index = tuple(idx[k] + (bits[k] if self.breakpoints[k].size > 1 else 0) for k in range(d))
            if any(self.breakpoints[k].size == 1 and bits[k] for k in range(d)):
                continue
            f0 = self.values[index]
            fk = [None if (sk := slopes[k]) is None else sk[index] for k in range(d)]
            # terms: value basis on every axis (f0), or the slope of axis k on axis k
            for m in range(-1, d):
                if m >= 0 and fk[m] is None:
                    continue
                coef = f0 if m < 0 else fk[m]
                assert coef is not None
                bases = [hd[k][bits[k]] if k == m else hv[k][bits[k]] for k in range(d)]
                dbases = [dhd[k][bits[k]] if k == m else dhv[k][bits[k]] for k in range(d)]
                prod = np.ones(n)
                for b in bases:
                    prod = prod * b
                value += coef * prod
                for q in range(d):
                    w = dbases[q]
                    for k in range(d):
                        if k != q:
                            w = w * bases[k]
                    partials[q] += coef * w
        return value, partials


def midpoints(bp: Arr) -> Arr:
    """Midpoints of consecutive breakpoints (the breakpoint itself for a single one)."""
    return bp if bp.size == 1 else 0.5 * (bp[1:] + bp[:-1])


def grid_points(axes: list[Arr]) -> list[Arr]:
    """Flattened tensor grid of the given axes, as one (M,) array per input."""
    mesh = np.meshgrid(*axes, indexing="ij")
    return [m.ravel() for m in mesh]
