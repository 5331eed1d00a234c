"""Lookup tables of the ADB: exact (clamped multilinear, as JSBSim) and cubic splines.

A table is a regular grid: one strictly increasing breakpoint vector per input and
an n-D array of values. Both representations clamp the inputs to the breakpoint
range (JSBSim never extrapolates), so their derivatives are zero outside it.

The spline is a tensor product of 1-D piecewise-cubic Hermite interpolants (C1,
local three-point slopes, see ``_slope_matrix``). Such an interpolant is linear in
the data, so each axis is evaluated through its cardinal basis (the interpolant of
the identity matrix): value = sum_jk B_j(x1) C_k(x2) Y_jk, and the exact partial
derivative replaces one factor by its derivative basis.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.interpolate import CubicHermiteSpline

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
    _spline_basis: list[tuple[CubicHermiteSpline, Any] | None] | None = field(
        default=None, init=False, repr=False
    )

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
    def _basis(self) -> list[tuple[CubicHermiteSpline, Any] | None]:
        if self._spline_basis is None:
            basis: list[tuple[CubicHermiteSpline, Any] | None] = []
            for bp in self.breakpoints:
                if bp.size == 1:
                    basis.append(None)
                    continue
                cs = CubicHermiteSpline(bp, np.eye(bp.size), _slope_matrix(bp), axis=0)
                basis.append((cs, cs.derivative()))
            self._spline_basis = basis
        return self._spline_basis

    def spline(self, xs: list[Arr]) -> tuple[Arr, list[Arr]]:
        """Tensor-product cubic spline through the table values, and its exact partials."""
        n = xs[0].shape[0]
        b_val, b_der = [], []
        for x, bp, basis in zip(xs, self.breakpoints, self._basis(), strict=True):
            if basis is None:
                b_val.append(np.ones((n, 1)))
                b_der.append(np.zeros((n, 1)))
                continue
            xc, ins = _clamp(x, bp)
            b_val.append(basis[0](xc))
            b_der.append(basis[1](xc) * ins[:, None])
        value = _contract(self.values, b_val)
        partials = []
        for k in range(self.ndim):
            mats = list(b_val)
            mats[k] = b_der[k]
            partials.append(_contract(self.values, mats))
        return value, partials


def _slope_matrix(bp: Arr) -> Arr:
    """Node slopes as a linear map of the node values (three-point, non-uniform).

    Interior: d_i = (h_i s_{i-1} + h_{i-1} s_i) / (h_{i-1} + h_i) with s the secant
    slopes and h the intervals (exact for quadratics); ends: the end secant. Being
    linear in the data, the Hermite cubic keeps the cardinal-basis evaluation; being
    local, it does not ring across long table intervals as a global C2 spline does.
    """
    n = bp.size
    h = np.diff(bp)
    D = np.zeros((n, n))
    S = np.zeros((n - 1, n))  # secant slopes
    for i in range(n - 1):
        S[i, i], S[i, i + 1] = -1.0 / h[i], 1.0 / h[i]
    D[0] = S[0]
    D[-1] = S[-1]
    for i in range(1, n - 1):
        D[i] = (h[i] * S[i - 1] + h[i - 1] * S[i]) / (h[i - 1] + h[i])
    return D


def _contract(values: Arr, mats: list[Arr]) -> Arr:
    """sum over grid of values[j, k, ...] * mats[0][n, j] * mats[1][n, k] ..."""
    out = np.einsum("nj,j...->n...", mats[0], values)
    for m in mats[1:]:
        out = np.einsum("nj,nj...->n...", m, out)
    return out


def midpoints(bp: Arr) -> Arr:
    """Midpoints of consecutive breakpoints (the breakpoint itself for a single one)."""
    return bp if bp.size == 1 else 0.5 * (bp[1:] + bp[:-1])


def grid_points(axes: list[Arr]) -> list[Arr]:
    """Flattened tensor grid of the given axes, as one (M,) array per input."""
    mesh = np.meshgrid(*axes, indexing="ij")
    return [m.ravel() for m in mesh]
