"""Jets (a value and its first three derivatives) and reparametrisation by arc length.

A jet of a curve c at parameters u is an array ``J`` of shape (4, n, d): ``J[k]`` is the k-th
derivative d^k c / du^k. Composition with a scalar change of parameter u = u(s) follows the
Faa di Bruno formula to third order; :class:`ArcLength` computes u(s) for arc length s by
Gauss-Legendre quadrature and Newton's method, so derivatives by arc length are exact up to
round-off (no finite differences anywhere).
"""

from __future__ import annotations

from typing import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

Vec = NDArray[np.float64]
JetFn = Callable[[Vec], Vec]

GL_X, GL_W = np.polynomial.legendre.leggauss(8)
#: Newton iterations of the arc length's inverse, at most (two or three suffice).
NEWTON_ITERATIONS = 30


def compose(outer: Vec, inner: Vec) -> Vec:
    """Jet of c(u(s)) from the jet of c in u and the jet of the scalar u in s.

    :param outer: (4, n, d) derivatives of c with respect to u, at u(s).
    :param inner: (4, n) values u, u_s, u_ss, u_sss.
    :returns: (4, n, d) derivatives of c with respect to s.
    """
    u1, u2, u3 = inner[1][:, None], inner[2][:, None], inner[3][:, None]
    c1, c2, c3 = outer[1], outer[2], outer[3]
    return np.stack([outer[0], c1 * u1, c2 * u1 ** 2 + c1 * u2,
                     c3 * u1 ** 3 + 3 * c2 * u1 * u2 + c1 * u3])


def speed_jet(jet: Vec) -> tuple[Vec, Vec, Vec]:
    """Speed sigma = |c_u| and its first two derivatives in u, each of shape (n,)."""
    c1, c2, c3 = jet[1], jet[2], jet[3]
    sigma = np.linalg.norm(c1, axis=1)
    sigma1 = np.einsum('nd,nd->n', c1, c2) / sigma
    sigma2 = (np.einsum('nd,nd->n', c2, c2) + np.einsum('nd,nd->n', c1, c3)
              - sigma1 ** 2) / sigma
    return sigma, sigma1, sigma2


def inverse_speed_jet(u: Vec, jet: Vec) -> Vec:
    """Jet (u, u_s, u_ss, u_sss) of the inverse of the arc-length function s(u)."""
    sigma, sigma1, sigma2 = speed_jet(jet)
    return np.stack([u, 1.0 / sigma, -sigma1 / sigma ** 3,
                     (3 * sigma1 ** 2 - sigma * sigma2) / sigma ** 5])


class ArcLength:
    """Arc length of a parametric curve and its inverse.

    :param jet_u: function u -> (4, n, d) jet of the curve in its own parameter u.
    :param breaks: increasing parameter values from the start to the end of the curve, at least
        at every point where the curve is less smooth (spline knots); the speed must be smooth
        and nonzero between them.
    :param scale: the arc length is multiplied by this (use R to measure a unit-sphere curve
        by the length of the contact trace).
    :param tangent_u: optional u -> c_u (n, d), cheaper than the whole jet; it serves the
        quadrature and Newton's method.

    ``inverse``: an optional s -> u doing what :meth:`u_of_s` does, faster (a compiled one for
    a spline: :meth:`sphere_control.curves.piecewise.PiecewisePolynomial.inverse_arc_length`).
    """

    inverse: Callable[[Vec], Vec] | None = None

    def __init__(self, jet_u: JetFn, breaks: ArrayLike, scale: float = 1.0,
                 tangent_u: Callable[[Vec], Vec] | None = None) -> None:
        self.jet_u = jet_u
        self.tangent_u = tangent_u if tangent_u is not None else (lambda u: jet_u(u)[1])
        self.breaks = np.asarray(breaks, dtype=float)
        self.scale = float(scale)
        a, b = self.breaks[:-1], self.breaks[1:]
        self.cumulative = np.concatenate([[0.0], np.cumsum(self._integral(a, b))])
        self.length = float(self.cumulative[-1])

    def _speed(self, u: Vec) -> Vec:
        return self.scale * np.linalg.norm(self.tangent_u(u), axis=1)

    def _integral(self, a: Vec, b: Vec) -> Vec:
        """Gauss-Legendre integral of the speed over [a, b] element-wise."""
        half = 0.5 * (b - a)
        mid = 0.5 * (b + a)
        nodes = (mid[:, None] + half[:, None] * GL_X[None, :]).ravel()
        speed = self._speed(nodes).reshape(a.size, GL_X.size)
        return half * (speed @ GL_W)

    def s_of_u(self, u: ArrayLike) -> Vec:
        """Arc length from the start to parameter u."""
        u = np.atleast_1d(np.asarray(u, dtype=float))
        j = np.clip(np.searchsorted(self.breaks, u, side='right') - 1, 0, self.breaks.size - 2)
        return self.cumulative[j] + self._integral(self.breaks[j], u)

    def u_of_s(self, s: ArrayLike) -> Vec:
        """Parameter u at arc length s (Newton's method from a piecewise linear guess)."""
        if self.inverse is not None:
            return self.inverse(s)
        s = np.clip(np.atleast_1d(np.asarray(s, dtype=float)), 0.0, self.length)
        u = np.interp(s, self.cumulative, self.breaks)
        for _ in range(NEWTON_ITERATIONS):
            step = (self.s_of_u(u) - s) / self._speed(u)
            u = np.clip(u - step, self.breaks[0], self.breaks[-1])
            if np.max(np.abs(step), initial=0.0) <= 1e-15 * (1.0 + abs(self.breaks[-1])):
                break
        return u

    def jet_s(self, s: ArrayLike) -> Vec:
        """Jet of the curve by arc length s (derivatives d^k c / ds^k)."""
        u = self.u_of_s(s)
        jet = self.jet_u(u)
        inner = inverse_speed_jet(u, jet)
        inner[1:] /= self.scale ** np.arange(1, 4)[:, None]
        return compose(jet, inner)


class Stretch:
    """The part [offset, offset + end] of a curve with a ``jet``, re-based to start at 0.

    Mixed into a plane path (:class:`sphere_control.curves.plane.SubPath`) and a ball curve
    (:class:`sphere_control.maneuver.BallPiece`): the same re-basing of the parameter.
    """

    def __init__(self, curve, offset: float, end: float) -> None:
        self.curve, self.offset, self.end = curve, float(offset), float(end)

    def jet(self, tau: ArrayLike) -> Vec:
        return self.curve.jet(np.atleast_1d(np.asarray(tau, dtype=float)) + self.offset)
