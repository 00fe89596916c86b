"""Contact traces on the ball: gamma(tau), the upward vertical in body axes.

The contact point on the shell is -R gamma (docs/model.md); a ball curve of the same parameter as
the plane path must have |d(-R gamma)/ds| = 1 by arc length s (Proposition 3: both traces have
the same length). Every curve exposes ``end`` and ``jet(tau)`` of shape (4, n, 3).

Curves offered:

- :class:`CircleOnBall`: a circle of angular radius rho (rho = pi/2: a great circle, the
  paper's (5.1)/(5.3)); constant geodesic curvature k_b = cot(rho) / R.
- :class:`WavyArc`: a great-circle arc, wound ``wraps`` extra times, with a sinusoidal
  sideways excursion, for long paths between two given contact points.
- :class:`NoSpinTrace`: the trace a rubber ball leaves when it rolls along a plane path with no
  spin about the vertical (k_b = k_p), integrated by a fourth-order Magnus method.
- :class:`SpinTrace`: the same rolling with a prescribed spin about the vertical spread along
  the path (k_b = k_p + delta), for a required final orientation
  (:mod:`sphere_control.curves.orientation`).
- :class:`ReparamBall`: a ball curve by arc length composed with s(tau), as (5.9) needs.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sphere_common.rotations import cross, quat_multiply, quat_to_matrix, rotvec_to_quat
from sphere_control.curves.jets import ArcLength, compose
from sphere_control.curves.plane import PlanePath

Vec = NDArray[np.float64]
_Z = np.array([0.0, 0.0, 1.0])


def _unit(v: ArrayLike) -> Vec:
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def perpendicular(v: ArrayLike) -> Vec:
    """Return a unit vector perpendicular to v (a deterministic choice)."""
    v = _unit(v)
    trial = np.eye(3)[int(np.argmin(np.abs(v)))]
    return _unit(trial - np.dot(trial, v) * v)


class BallCurve:
    """Base class of ball curves; ``end`` is the parameter range, as for the plane path."""

    end: float

    def jet(self, tau: ArrayLike) -> Vec:  # pragma: no cover - interface
        """(4, n, 3) jet of gamma at parameters tau."""
        raise NotImplementedError


class CircleOnBall(BallCurve):
    """Circle on the unit sphere traversed by arc length of the contact trace.

    gamma(s) = cos(rho) p + sin(rho) (cos(phi) a + sin(phi) b), phi = s / (R sin rho), where
    the pole p, and a, b = p x a, are orthonormal.

    :param start: gamma at s = 0.
    :param direction: unit tangent of gamma at s = 0 (perpendicular to ``start``).
    :param rho: angular radius in (0, pi/2] [rad]; pi/2 gives the great circle through start
        along direction. The circle bends to the left of ``direction`` seen from outside the
        ball (around ``start x direction`` rotated towards the pole).
    :param radius: ball radius R [m].
    :param end: arc length of the trace [m].
    """

    def __init__(self, start: ArrayLike, direction: ArrayLike, rho: float, radius: float,
                 end: float) -> None:
        g0 = _unit(start)
        d = _unit(np.asarray(direction, float) - np.dot(direction, g0) * g0)
        n = cross(g0, d)
        self.pole = _unit(np.cos(rho) * g0 + np.sin(rho) * n)
        self.rho = float(rho)
        a = _unit(g0 - np.cos(rho) * self.pole)
        b = cross(self.pole, a)
        if np.dot(b, d) < 0:
            b = -b
        self.a, self.b = a, b
        self.radius = float(radius)
        self.end = float(end)

    def jet(self, tau: ArrayLike) -> Vec:
        s = np.atleast_1d(np.asarray(tau, dtype=float))
        rs = self.radius * np.sin(self.rho)
        phi = s / rs
        c, sn = np.cos(phi), np.sin(phi)
        k = np.sin(self.rho)
        out = np.empty((4, s.size, 3))
        out[0] = np.cos(self.rho) * self.pole + k * (np.outer(c, self.a) + np.outer(sn, self.b))
        out[1] = k / rs * (np.outer(-sn, self.a) + np.outer(c, self.b))
        out[2] = k / rs ** 2 * (np.outer(-c, self.a) + np.outer(-sn, self.b))
        out[3] = k / rs ** 3 * (np.outer(sn, self.a) + np.outer(-c, self.b))
        return out


def great_circle(start: ArrayLike, direction: ArrayLike, radius: float,
                 end: float) -> CircleOnBall:
    """Return the great circle through ``start`` along ``direction`` (the paper's (5.1))."""
    return CircleOnBall(start, direction, np.pi / 2, radius, end)


class WavyArc(BallCurve):
    """Great-circle arc with a sinusoidal sideways excursion, by arc length of the trace.

    c(u) = cos(h) g(u) + sin(h) e3, g(u) = cos(u) e1 + sin(u) e2,
    h(u) = amplitude sin(bumps pi u / span), u in [0, span]; span = angle + 2 pi wraps.
    At u = 0 the curve is at e1 and at u = span at cos(span) e1 + sin(span) e2.

    :param e1: start point; :param e2: unit, perpendicular to e1, towards the end point.
    """

    def __init__(self, e1: ArrayLike, e2: ArrayLike, span: float, amplitude: float,
                 bumps: int, radius: float) -> None:
        self.e1, self.e2 = _unit(e1), _unit(e2)
        self.e3 = cross(self.e1, self.e2)
        self.span, self.amplitude, self.bumps = float(span), float(amplitude), int(bumps)
        breaks = np.linspace(0.0, self.span, 8 * self.bumps + 8)
        self._arc = ArcLength(self._jet_u, breaks, scale=radius)
        self.end = self._arc.length

    def _jet_u(self, u: Vec) -> Vec:
        u = np.atleast_1d(u)
        w = self.bumps * np.pi / self.span
        a = self.amplitude
        h = [a * np.sin(w * u), a * w * np.cos(w * u), -a * w ** 2 * np.sin(w * u),
             -a * w ** 3 * np.cos(w * u)]
        sh, ch = np.sin(h[0]), np.cos(h[0])
        h1, h2, h3 = h[1], h[2], h[3]
        cos_j = [ch, -sh * h1, -ch * h1 ** 2 - sh * h2,
                 sh * h1 ** 3 - 3 * ch * h1 * h2 - sh * h3]
        sin_j = [sh, ch * h1, -sh * h1 ** 2 + ch * h2,
                 -ch * h1 ** 3 - 3 * sh * h1 * h2 + ch * h3]
        g = [np.outer(np.cos(u + k * np.pi / 2), self.e1)
             + np.outer(np.sin(u + k * np.pi / 2), self.e2) for k in range(4)]
        binom = ((1,), (1, 1), (1, 2, 1), (1, 3, 3, 1))
        out = np.empty((4, u.size, 3))
        for k in range(4):
            out[k] = sin_j[k][:, None] * self.e3
            for j, coef in enumerate(binom[k]):
                out[k] += coef * cos_j[j][:, None] * g[k - j]
        return out

    def jet(self, tau: ArrayLike) -> Vec:
        return self._arc.jet_s(tau)


class NoSpinTrace(BallCurve):
    """Trace of rolling without spin about the vertical along a plane path (k_b = k_p).

    The ball's rotation Rq (body -> fixed) obeys dRq/dtau = [w]x Rq with the fixed-frame rate
    w = z x r_tau / R (rolling without slip, Omega_gamma = 0). It is integrated on a fine grid by
    the fourth-order Magnus method with two Gauss points; the interval rotations are chained by
    a parallel prefix product, and any tau in between is reached by one more Magnus step.
    Then gamma = Rq^T z and, with omega = Rq^T w (body rate per unit tau),
    gamma_tau = gamma x omega, omega_tau = Rq^T w_tau, omega_tautau = Rq^T w_tautau - omega x
    omega_tau, from which the higher derivatives of gamma follow.

    :param path: the plane path.
    :param rq0: initial rotation body -> fixed (3, 3).
    :param radius: ball radius R [m].
    :param step: largest Magnus step in tau (default R / 100); the path's ``breaks`` (if it
        has them) are knots too.
    """

    _G = np.sqrt(3.0) / 6.0

    def __init__(self, path: PlanePath, rq0: ArrayLike, radius: float,
                 step: float | None = None) -> None:
        self.path = path
        self.radius = float(radius)
        self.rq0 = np.asarray(rq0, dtype=float)
        self.end = path.end
        h_max = step if step is not None else radius / 100.0
        n = max(1, int(np.ceil(path.end / h_max)))
        self.knots = np.linspace(0.0, path.end, n + 1)
        # no Magnus step across a point where the path is less smooth (a rounded corner's
        # joins: r_sss jumps there, and a step across it would lose the method's order)
        joins = np.asarray(getattr(path, 'breaks', ()), dtype=float)
        if joins.size:
            self.knots = np.union1d(self.knots, joins[(joins > 0.0) & (joins < path.end)])
        q = self._step_quats(self.knots[:-1], self.knots[1:])
        prefix = np.concatenate([[[1.0, 0.0, 0.0, 0.0]], q])
        d = 1
        while d < prefix.shape[0]:
            prefix[d:] = quat_multiply(prefix[d:], prefix[:-d].copy())
            d *= 2
        self.knot_quats = prefix / np.linalg.norm(prefix, axis=1, keepdims=True)

    def _w(self, tau: Vec) -> Vec:
        r1 = self.path.jet(tau)[1]
        return np.stack([-r1[:, 1], r1[:, 0], np.zeros(tau.size)], 1) / self.radius

    def _step_quats(self, a: Vec, b: Vec) -> Vec:
        """Quaternions of the Magnus-4 rotation over [a, b] element-wise."""
        h = b - a
        t1 = a + (0.5 - self._G) * h
        t2 = a + (0.5 + self._G) * h
        w = self._w(np.concatenate([t1, t2]))
        w1, w2 = w[:a.size], w[a.size:]
        theta = 0.5 * h[:, None] * (w1 + w2) + (np.sqrt(3.0) / 12.0) * (h ** 2)[:, None] \
            * cross(w2, w1)
        return rotvec_to_quat(theta)

    def rotation(self, tau: ArrayLike) -> Vec:
        """Rq(tau), body -> fixed, shape (n, 3, 3)."""
        tau = np.clip(np.atleast_1d(np.asarray(tau, dtype=float)), 0.0, self.end)
        j = np.clip(np.searchsorted(self.knots, tau, side='right') - 1, 0, self.knots.size - 2)
        q = quat_multiply(self._step_quats(self.knots[j], tau), self.knot_quats[j])
        return quat_to_matrix(q) @ self.rq0

    def jet(self, tau: ArrayLike, path_jet: Vec | None = None) -> Vec:
        """Jet of gamma at tau; ``path_jet``: the path's jet at tau, if the caller has it."""
        tau = np.atleast_1d(np.asarray(tau, dtype=float))
        rq = self.rotation(tau)
        r = self.path.jet(tau) if path_jet is None else path_jet
        rt = np.swapaxes(rq, 1, 2)

        def body(v2: Vec) -> Vec:
            v = np.stack([-v2[:, 1], v2[:, 0], np.zeros(tau.size)], 1) / self.radius
            return np.einsum('nij,nj->ni', rt, v)

        om, om1 = body(r[1]), body(r[2])
        om2 = body(r[3]) - cross(om, om1)
        g0 = rt[:, :, 2]
        g1 = cross(g0, om)
        g2 = cross(g1, om) + cross(g0, om1)
        g3 = cross(g2, om) + 2 * cross(g1, om1) + cross(g0, om2)
        return np.stack([g0, g1, g2, g3])


class ReparamBall(BallCurve):
    """A ball curve by arc length s, evaluated at s(tau) for a path with its own parameter.

    :param by_s: ball curve whose parameter is the arc length of the trace.
    :param path: plane path providing ``arc_length_jet(tau)`` (e.g. the slalom (5.7)).
    """

    def __init__(self, by_s: BallCurve, path: PlanePath) -> None:
        self.by_s = by_s
        self.path = path
        self.end = path.end

    def jet(self, tau: ArrayLike) -> Vec:
        inner = self.path.arc_length_jet(tau)  # type: ignore[attr-defined]
        return compose(self.by_s.jet(inner[0]), inner)


class SpinTrace(NoSpinTrace):
    """Trace of rolling along a plane path with a prescribed spin about the vertical.

    The fixed-frame rate per unit tau is w = z x r_tau / R + sigma(tau) z: rolling without slip
    plus a spin density sigma [rad/m] (the ball turns by sigma dtau about the vertical while it
    rolls dtau). The spin about the vertical is then Omega_gamma = s' sigma, i.e. the trace's
    geodesic curvature is k_b = k_p - sigma (the issue's delta = -sigma). Integrated and
    differentiated as :class:`NoSpinTrace`, with w_tau and w_tautau gaining sigma' z and
    sigma'' z; sigma smooth gives a C-infinity trace on each piece.

    :param spin: sigma as a function of the global path parameter, returning (sigma, sigma',
        sigma'') at the given parameters
        (:class:`sphere_control.curves.orientation.SpinDensity`).
    :param offset: global parameter of this piece's tau = 0 (pieces of one path share sigma).
    """

    def __init__(self, path: PlanePath, rq0: ArrayLike, radius: float, spin,
                 offset: float = 0.0, step: float | None = None) -> None:
        self.spin, self.offset = spin, float(offset)
        super().__init__(path, rq0, radius, step)

    def _w(self, tau: Vec) -> Vec:
        w = super()._w(tau)
        w[:, 2] += self.spin(tau + self.offset, 0)[0]
        return w

    def jet(self, tau: ArrayLike, path_jet: Vec | None = None) -> Vec:
        """Jet of gamma at tau; ``path_jet``: the path's jet at tau, if the caller has it."""
        tau = np.atleast_1d(np.asarray(tau, dtype=float))
        rq = self.rotation(tau)
        r = self.path.jet(tau) if path_jet is None else path_jet
        rt = np.swapaxes(rq, 1, 2)
        sig = self.spin(tau + self.offset)

        def body(v2: Vec, vz: Vec) -> Vec:
            v = np.stack([-v2[:, 1] / self.radius, v2[:, 0] / self.radius, vz], 1)
            return np.einsum('nij,nj->ni', rt, v)

        om, om1 = body(r[1], sig[0]), body(r[2], sig[1])
        om2 = body(r[3], sig[2]) - cross(om, om1)
        g0 = rt[:, :, 2]
        g1 = cross(g0, om)
        g2 = cross(g1, om) + cross(g0, om1)
        g3 = cross(g2, om) + 2 * cross(g1, om1) + cross(g0, om2)
        return np.stack([g0, g1, g2, g3])
