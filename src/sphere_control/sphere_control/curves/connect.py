"""Ball curves of a prescribed length between two contact points (Sec. 4.2, step 1).

A curve of length L between gamma0 and gamma_f exists only if L >= R theta, theta the angle
between them (Remark in Sec. 4.1). The construction here:

- L <= R (2 pi - theta): an arc of a circle through both points (constant geodesic curvature);
  the circle's radius is found by root finding on its length (short arcs from the great circle
  arc up to the smallest circle, then long arcs back to the great circle the long way round).
  gamma0 = gamma_f (theta = 0) gives a full circle through the point.
- longer: a great-circle arc wound round the ball, the short or the long way plus whole turns
  (the longest such span not above L / R), with a sinusoidal sideways excursion whose
  amplitude makes up the rest of the length exactly.

Each case has two mirror images; :func:`connecting_curves` returns all candidates and the
planner keeps the one that needs the least spinning at the ends.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import brentq

from sphere_common.errors import PlanningError
from sphere_control.curves.ball import BallCurve, CircleOnBall, perpendicular, WavyArc

Vec = NDArray[np.float64]

#: Relative tolerance on lengths; a path shorter than the geodesic by less is accepted.
LENGTH_TOL = 1e-9
#: Largest sideways excursion of a wavy arc [rad].
MAX_AMPLITUDE = 1.2


def _unit(v: ArrayLike) -> Vec:
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def geodesic_angle(a: ArrayLike, b: ArrayLike) -> float:
    """Angle between two unit vectors [rad], accurate for small and large angles."""
    a, b = _unit(a), _unit(b)
    return float(np.arctan2(np.linalg.norm(np.cross(a, b)), np.dot(a, b)))


def min_length(radius: float, gamma0: ArrayLike, gamma_f: ArrayLike) -> float:
    """Shortest path length that can bring the contact point from gamma0 to gamma_f [m]."""
    return radius * geodesic_angle(gamma0, gamma_f)


def _circle_arcs(g0: Vec, gf: Vec, theta: float, lam: float, radius: float,
                 hint: Vec) -> list[BallCurve]:
    """Circle arcs from g0 to gf of angular length lam (theta <= lam <= 2 pi - theta)."""
    length = lam * radius
    if theta < 1e-9:
        # Full circle through g0; its direction is free, take the hint.
        rho = float(np.arcsin(min(1.0, lam / (2 * np.pi))))
        d = _unit(hint - np.dot(hint, g0) * g0)
        return [CircleOnBall(g0, d, rho, radius, length),
                CircleOnBall(g0, d, np.pi - rho, radius, length)]
    if theta > np.pi - 1e-9:
        d = _unit(hint - np.dot(hint, g0) * g0)
        return [CircleOnBall(g0, d, np.pi / 2, radius, length)]
    mid = _unit(g0 + gf)
    normal = _unit(np.cross(g0, gf))

    def arc_length(xi: float) -> float:
        rho = _rho(xi)
        phi = 2 * np.arcsin(min(1.0, np.sin(theta / 2) / np.sin(rho)))
        return (phi if xi <= 1 else 2 * np.pi - phi) * np.sin(rho)

    def _rho(xi: float) -> float:
        lo, hi = theta / 2, np.pi / 2
        return hi - xi * (hi - lo) if xi <= 1 else lo + (xi - 1) * (hi - lo)

    if lam <= arc_length(0.0):
        xi = 0.0
    elif lam >= arc_length(2.0):
        xi = 2.0
    else:
        xi = brentq(lambda v: arc_length(v) - lam, 0.0, 2.0, xtol=1e-15, rtol=1e-15)
    rho = _rho(xi)
    # Pole on the bisecting great circle at angular distance rho from both points.
    cos_beta = np.clip(np.cos(rho) / np.cos(theta / 2), -1.0, 1.0)
    sin_beta = np.sqrt(max(0.0, 1 - cos_beta ** 2))
    out: list[BallCurve] = []
    for sb in (sin_beta, -sin_beta):
        pole = _unit(cos_beta * mid + sb * normal)
        tangent = _unit(np.cross(pole, g0))
        for rr, d in ((rho, tangent), (np.pi - rho, -tangent)):
            curve = CircleOnBall(g0, d, rr, radius, length)
            if np.linalg.norm(curve.jet(np.array([length]))[0, 0] - gf) < 1e-7:
                out.append(curve)
    return out


def _wavy_arcs(g0: Vec, gf: Vec, theta: float, lam: float, radius: float,
               hint: Vec) -> list[BallCurve]:
    """Wound great-circle arcs with a sideways wave, of angular length lam."""
    if 1e-9 < theta < np.pi - 1e-9:
        e2 = _unit(gf - np.dot(gf, g0) * g0)
    else:
        e2 = _unit(hint - np.dot(hint, g0) * g0)
    spans = []
    for k in range(int(lam // (2 * np.pi)) + 2):
        spans += [(theta + 2 * np.pi * k, e2), (2 * np.pi - theta + 2 * np.pi * k, -e2)]
    spans = [(sp, e) for sp, e in spans if 0 < sp <= lam * (1 + LENGTH_TOL)]
    span, e = max(spans, key=lambda item: item[0])
    bumps = max(2, int(np.ceil(2 * span / np.pi)))
    out: list[BallCurve] = []
    while not out:
        def excess(amp: float) -> float:
            return WavyArc(g0, e, span, amp, bumps, radius).end / radius - lam

        if excess(MAX_AMPLITUDE) < 0:
            bumps *= 2
            continue
        amp = 0.0 if excess(0.0) >= 0 else brentq(excess, 0.0, MAX_AMPLITUDE, xtol=1e-15,
                                                  rtol=1e-15)
        out = [WavyArc(g0, e, span, amp, bumps, radius),
               WavyArc(g0, e, span, -amp, bumps, radius)]
    return out


def connecting_curves(gamma0: ArrayLike, gamma_f: ArrayLike, length: float, radius: float,
                      hint: ArrayLike | None = None) -> list[BallCurve]:
    """Candidate C2 ball curves of trace length ``length`` from gamma0 to gamma_f.

    :param gamma0: start contact direction (unit, body axes).
    :param gamma_f: end contact direction.
    :param length: path length L [m].
    :param radius: R [m].
    :param hint: preferred start direction when the geometry leaves it free.
    :raises PlanningError: when L < R theta, naming the minimum length.
    """
    g0, gf = _unit(gamma0), _unit(gamma_f)
    theta = geodesic_angle(g0, gf)
    lam = length / radius
    if lam < theta * (1 - LENGTH_TOL):
        raise PlanningError(
            f'path length {length:.6g} m is too short for the required final orientation: the '
            f'contact point must travel {theta:.6g} rad on the ball, which needs at least '
            f'{min_length(radius, g0, gf):.6g} m of path')
    hint_v = perpendicular(g0) if hint is None else np.asarray(hint, dtype=float)
    if np.linalg.norm(hint_v - np.dot(hint_v, g0) * g0) < 1e-9:
        hint_v = perpendicular(g0)
    lam = max(lam, theta)
    if lam <= 2 * np.pi - theta:
        curves = _circle_arcs(g0, gf, theta, lam, radius, hint_v)
        if curves:
            return curves
    return _wavy_arcs(g0, gf, theta, lam, radius, hint_v)
