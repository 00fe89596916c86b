"""Piecewise polynomials evaluated with their derivatives in one compiled pass (pure; numba).

A spline through n waypoints is evaluated a few thousand times per plan, at points in any order
(quadrature nodes, Newton iterates, Magnus Gauss points). A B-spline evaluator finds each
point's knot interval by walking from the previous point's, so its cost per point grows with the
number of knots: through 1,000 waypoints a point cost ~0.2 us, through 10,000 ~1.5 us, and
planning a 1,000-pose goal spent half its time there. :class:`PiecewisePolynomial` holds the
same spline as power-basis coefficients per knot interval (its Taylor coefficients at the
interval's midpoint: the same polynomials, to round-off), finds the interval from a table of
equal cells (a bisection only within a cell) and evaluates the value and the first three
derivatives by one Horner recursion (synthetic division): 20-100 ns per point. The inverse of
the arc length (Newton's method on a Gauss-Legendre quadrature, as
:class:`sphere_control.curves.jets.ArcLength` does it) is compiled too: ~1 us per point
against ~3 us.
"""

from __future__ import annotations

import math
from typing import Callable

from numba import njit
import numpy as np
from numpy.typing import NDArray

from sphere_control.curves.jets import GL_W, GL_X, NEWTON_ITERATIONS

Vec = NDArray[np.float64]


@njit(cache=True)
def _interval(x: Vec, lut: Vec, v: float) -> int:
    """Return i with x[i] <= v < x[i + 1], clipped to the first and last interval.

    ``lut[k]`` is the interval of the k-th of lut.size - 1 equal cells of [x[0], x[-1]]: the
    search bisects only between the intervals of v's cell and the next (one step or none for
    nearly even breakpoints).
    """
    last = x.size - 2
    if v <= x[1]:
        return 0
    if v >= x[last]:
        return last
    cells = lut.size - 1
    k = int((v - x[0]) / (x[-1] - x[0]) * cells)
    k = min(max(k, 0), cells - 1)
    lo, hi = int(lut[k]), min(int(lut[k + 1]) + 1, last + 1)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if x[mid] <= v:
            lo = mid
        else:
            hi = mid
    return lo


@njit(cache=True)
def _jet(x: Vec, lut: Vec, mid: Vec, c: Vec, u: Vec, orders: int) -> Vec:
    """Return derivatives 0..orders-1 at u: (orders, n, d); c is (k + 1, m, d), highest first."""
    k1, _, d = c.shape
    out = np.empty((orders, u.size, d))
    for n in range(u.size):
        i = _interval(x, lut, u[n])
        h = u[n] - mid[i]
        for j in range(d):
            p0 = c[0, i, j]
            p1 = 0.0
            p2 = 0.0
            p3 = 0.0
            for r in range(1, k1):
                p3 = p3 * h + p2
                p2 = p2 * h + p1
                p1 = p1 * h + p0
                p0 = p0 * h + c[r, i, j]
            out[0, n, j] = p0
            if orders > 1:
                out[1, n, j] = p1
            if orders > 2:
                out[2, n, j] = 2.0 * p2
            if orders > 3:
                out[3, n, j] = 6.0 * p3
    return out


class PiecewisePolynomial:
    """Polynomial pieces on breakpoints x; value and derivatives to third order.

    :param x: increasing breakpoints (m + 1,).
    :param c: (k + 1, m, d) each piece's Taylor coefficients about its interval's midpoint
        (the powers stay below half its length: less cancellation than from an end),
        highest power first.

    Outside its breakpoints it continues its first or last piece (as a B-spline does).
    """

    def __init__(self, x: Vec, c: Vec) -> None:
        self.x = np.ascontiguousarray(x, dtype=float)
        self.mid = np.ascontiguousarray(0.5 * (self.x[:-1] + self.x[1:]))
        self.c = np.ascontiguousarray(c, dtype=float)
        pieces = self.mid.size
        cells = np.linspace(self.x[0], self.x[-1], 2 * pieces + 1)
        self.lut = np.clip(np.searchsorted(self.x, cells, side='right') - 1, 0, pieces - 1
                           ).astype(np.int64)

    @classmethod
    def from_spline(cls, spline) -> 'PiecewisePolynomial':
        """Return the pieces of a scipy ``BSpline`` (its knot intervals)."""
        k = int(spline.k)
        x = np.unique(np.asarray(spline.t, dtype=float))   # (end knots repeat k + 1 times)
        mid = 0.5 * (x[:-1] + x[1:])
        c = np.stack([spline(mid, k - r) / math.factorial(k - r) for r in range(k + 1)])
        return cls(x, c.reshape(k + 1, mid.size, -1))

    @classmethod
    def from_monomials(cls, coef: Vec, lo: float = 0.0, hi: float = 1.0
                       ) -> 'PiecewisePolynomial':
        """Return one piece on [lo, hi]: sum_j coef[j] u^j, coef (k + 1, d) lowest first."""
        coef = np.asarray(coef, dtype=float)
        k, mid = coef.shape[0] - 1, 0.5 * (lo + hi)
        taylor = np.empty((k + 1, 1, coef.shape[1]))
        for d in range(coef.shape[1]):
            poly = np.polynomial.Polynomial(coef[:, d])
            for m in range(k + 1):
                taylor[k - m, 0, d] = poly.deriv(m)(mid) / math.factorial(m)
        return cls(np.array([lo, hi]), taylor)

    def jet(self, u: Vec, orders: int = 4) -> Vec:
        """(orders, n, d): the value and derivatives 1..orders-1 at u."""
        u = np.ascontiguousarray(np.atleast_1d(u), dtype=float)
        return _jet(self.x, self.lut, self.mid, self.c, u, orders)

    def derivative1(self, u: Vec) -> Vec:
        """(n, d) first derivative at u."""
        return self.jet(u, 2)[1]

    def inverse_arc_length(self, arc) -> Callable[[Vec], Vec]:
        """Return s -> u for an :class:`sphere_control.curves.jets.ArcLength` of this spline.

        The same Newton iteration as ``arc.u_of_s`` (the same guess, quadrature and stopping
        rule, so the same u to round-off), compiled end to end.
        """
        tol = 1e-15 * (1.0 + abs(float(arc.breaks[-1])))

        def inverse(s: Vec) -> Vec:
            u = np.ascontiguousarray(np.atleast_1d(s), dtype=float)
            return _inverse_arc(self.x, self.lut, self.mid, self.c, arc.breaks,
                                arc.cumulative, u, GL_X, GL_W, tol, NEWTON_ITERATIONS)
        return inverse


@njit(cache=True)
def _speed_at(x: Vec, lut: Vec, mid: Vec, c: Vec, u: float) -> float:
    """|p'(u)| of a plane (or any dimension) piecewise polynomial."""
    k1, _, d = c.shape
    i = _interval(x, lut, u)
    h = u - mid[i]
    total = 0.0
    for j in range(d):
        p0 = c[0, i, j]
        p1 = 0.0
        for r in range(1, k1):
            p1 = p1 * h + p0
            p0 = p0 * h + c[r, i, j]
        total += p1 * p1
    return math.sqrt(total)


@njit(cache=True)
def _arc_from(x: Vec, lut: Vec, mid: Vec, c: Vec, a: float, b: float, glx: Vec, glw: Vec
              ) -> float:
    """Gauss-Legendre integral of the speed over [a, b]."""
    half = 0.5 * (b - a)
    centre = 0.5 * (b + a)
    total = 0.0
    for q in range(glx.size):
        total += glw[q] * _speed_at(x, lut, mid, c, centre + half * glx[q])
    return half * total


@njit(cache=True)
def _inverse_arc(x: Vec, lut: Vec, mid: Vec, c: Vec, breaks: Vec, cumulative: Vec, s: Vec,
                 glx: Vec, glw: Vec, tol: float, iterations: int) -> Vec:
    """u(s) by Newton's method on s(u).

    The guess is the cubic Hermite interpolant of u(s) on the arc-length interval of s (u and
    du/ds = 1 / |p'| at its ends); each iteration takes s(u) = cumulative[j] + the integral of
    the speed from breaks[j] (Gauss-Legendre, as :class:`sphere_control.curves.jets.ArcLength`
    does). It stops when a step is at most ``tol``.
    """
    out = np.empty(s.size)
    last = breaks.size - 2
    for n in range(s.size):
        target = min(max(s[n], 0.0), cumulative[-1])
        j = np.searchsorted(cumulative, target, side='right') - 1
        j = min(max(j, 0), last)
        span = cumulative[j + 1] - cumulative[j]
        du = breaks[j + 1] - breaks[j]
        if span > 0:
            w = (target - cumulative[j]) / span
            m0 = span / _speed_at(x, lut, mid, c, breaks[j]) / du
            m1 = span / _speed_at(x, lut, mid, c, breaks[j + 1]) / du
            h01 = w * w * (3.0 - 2.0 * w)
            u = breaks[j] + du * (h01 + m0 * w * (1.0 - w) ** 2 - m1 * w * w * (1.0 - w))
            u = min(max(u, breaks[j]), breaks[j + 1])
        else:
            u = breaks[j]
        for _ in range(iterations):
            j = np.searchsorted(breaks, u, side='right') - 1
            j = min(max(j, 0), last)
            value = cumulative[j] + _arc_from(x, lut, mid, c, breaks[j], u, glx, glw)
            step = (value - target) / _speed_at(x, lut, mid, c, u)
            u = min(max(u - step, breaks[0]), breaks[-1])
            if abs(step) <= tol:
                out[n] = u
                break
        else:
            out[n] = u
    return out
