"""Contact paths on the plane r(tau) = (x, y) in the fixed frame [m].

Every path exposes ``end`` (the parameter range is [0, end]) and ``jet(tau)`` of shape (4, n, 2).
For paths parametrised by arc length (``by_arc_length``) tau is s and ``end`` is the length;
the paper's slalom (5.6) keeps its own parameter tau, as in (5.9).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import make_interp_spline

from sphere_common.errors import PlanningError
from sphere_control.curves.jets import ArcLength, Stretch
from sphere_control.curves.piecewise import PiecewisePolynomial

Vec = NDArray[np.float64]


class PlanePath:
    """Base class: a C2 (or better) plane curve on [0, end]."""

    end: float
    by_arc_length: bool = True

    def jet(self, tau: ArrayLike) -> Vec:  # pragma: no cover - interface
        """(4, n, 2) jet of r at parameters tau."""
        raise NotImplementedError

    def point(self, tau: ArrayLike) -> Vec:
        """Points r(tau), shape (n, 2)."""
        return self.jet(tau)[0]

    @property
    def length(self) -> float:
        """Arc length [m]."""
        return self.end


class SubPath(Stretch, PlanePath):
    """The part [offset, offset + end] of an arc-length path, re-based to start at 0."""


@dataclass(frozen=True)
class StraightPath(PlanePath):
    """Segment from p0 to p1 by arc length."""

    p0: tuple[float, float]
    p1: tuple[float, float]
    end: float = field(init=False)

    def __post_init__(self) -> None:
        length = float(np.hypot(self.p1[0] - self.p0[0], self.p1[1] - self.p0[1]))
        if not length > 0.0:
            raise PlanningError('a straight segment needs two distinct points')
        object.__setattr__(self, 'end', length)

    def jet(self, tau: ArrayLike) -> Vec:
        tau = np.atleast_1d(np.asarray(tau, dtype=float))
        p0, p1 = np.asarray(self.p0), np.asarray(self.p1)
        t = (p1 - p0) / self.end
        out = np.zeros((4, tau.size, 2))
        out[0] = p0 + tau[:, None] * t
        out[1] = t
        return out


@dataclass(frozen=True)
class CirclePath(PlanePath):
    """Arc of a circle by arc length: r = c + rho (cos phi, sin phi), phi = phi0 + turn s / rho.

    The paper's (5.2), r = (-rho sin(s/rho), rho cos(s/rho)), is centre 0, phi0 = pi/2,
    turn = +1 (counter-clockwise).
    """

    radius: float
    end: float
    center: tuple[float, float] = (0.0, 0.0)
    phi0: float = np.pi / 2
    turn: float = 1.0

    def jet(self, tau: ArrayLike) -> Vec:
        s = np.atleast_1d(np.asarray(tau, dtype=float))
        rho, k = self.radius, self.turn / self.radius
        phi = self.phi0 + k * s
        c, sn = np.cos(phi), np.sin(phi)
        out = np.empty((4, s.size, 2))
        out[0] = np.asarray(self.center) + rho * np.stack([c, sn], 1)
        out[1] = rho * k * np.stack([-sn, c], 1)
        out[2] = rho * k ** 2 * np.stack([-c, -sn], 1)
        out[3] = rho * k ** 3 * np.stack([sn, -c], 1)
        return out


@dataclass(frozen=True)
class SlalomPath(PlanePath):
    """The paper's slalom (5.6): r(tau) = (-rho sin tau, nu tau), tau in [0, 2 pi N]."""

    rho: float = 2.0
    nu: float = 1.0
    periods: float = 2.0
    end: float = field(init=False)
    by_arc_length: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, 'end', 2 * np.pi * self.periods)

    def jet(self, tau: ArrayLike) -> Vec:
        tau = np.atleast_1d(np.asarray(tau, dtype=float))
        rho, nu = self.rho, self.nu
        s, c = np.sin(tau), np.cos(tau)
        zero = np.zeros_like(tau)
        return np.stack([np.stack([-rho * s, nu * tau], 1), np.stack([-rho * c, nu + zero], 1),
                         np.stack([rho * s, zero], 1), np.stack([rho * c, zero], 1)])

    def arc_length_jet(self, tau: ArrayLike) -> Vec:
        """Jet (s, s_tau, s_tautau, s_tautautau) of the arc length (5.7), shape (4, n)."""
        from scipy.special import ellipeinc
        tau = np.atleast_1d(np.asarray(tau, dtype=float))
        rho, nu = self.rho, self.nu
        a2 = nu ** 2 + rho ** 2
        s0 = np.sqrt(a2) * ellipeinc(tau, rho ** 2 / a2)
        s1 = np.sqrt(nu ** 2 + rho ** 2 * np.cos(tau) ** 2)
        s2 = -0.5 * rho ** 2 * np.sin(2 * tau) / s1
        s3 = (-rho ** 2 * np.cos(2 * tau) - s2 ** 2) / s1
        return np.stack([s0, s1, s2, s3])

    @property
    def length(self) -> float:
        return float(self.arc_length_jet(self.end)[0, 0])


class SplinePath(PlanePath):
    """C4 quintic interpolating spline through waypoints, reparametrised by arc length.

    The spline is built on the cumulative chord length u and then re-parametrised exactly by
    arc length s (see :class:`~sphere_control.curves.jets.ArcLength`), so ``jet`` returns true
    derivatives by arc length.

    :param points: (n, 2) waypoints, n >= 2, consecutive points distinct.
    """

    def __init__(self, points: ArrayLike) -> None:
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 2:
            raise PlanningError('a spline path needs at least two (x, y) points')
        chord = np.hypot(*np.diff(pts, axis=0).T)
        if np.any(chord <= 0.0):
            raise PlanningError('consecutive waypoints of a spline path must be distinct')
        u = np.concatenate([[0.0], np.cumsum(chord)])
        degree = min(5, pts.shape[0] - 1)
        self.degree = degree
        # (evaluated as power-basis pieces: a B-spline's cost per point grows with its knots)
        self._poly = PiecewisePolynomial.from_spline(make_interp_spline(u, pts, k=degree))
        self._arc = ArcLength(self._jet_u, u, tangent_u=self._poly.derivative1)
        self._arc.inverse = self._poly.inverse_arc_length(self._arc)
        self.end = self._arc.length
        self.points = pts

    def _jet_u(self, u: Vec) -> Vec:
        # (a spline of degree k < 3 has zero derivatives above k: three points, a parabola)
        return self._poly.jet(u)

    def jet(self, tau: ArrayLike) -> Vec:
        return self._arc.jet_s(tau)
