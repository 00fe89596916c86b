"""Corners rounded within a tolerance: one plane path the ball follows without stopping.

Path mode ``rounded`` (:func:`sphere_control.curves.waypoints.split_pieces`): where ``auto``
stops the ball at a corner (a vertex turning by more than the corner angle) to spin it in
place, ``rounded`` cuts the corner. The pieces on both sides (segments or splines by arc
length) are cut at the distance a before and after the corner, and the gap is bridged by the
quintic Hermite curve c(u), u in [0, 1], that matches position, tangent and curvature of both
pieces at the cuts:

    c(0) = r_in(L_in - a),  c'(0) = l t_in,   c''(0) = l^2 kappa_in,
    c(1) = r_out(a),        c'(1) = l t_out,  c''(1) = l^2 kappa_out,

with t the unit tangent, kappa = r_ss the curvature vector and l the chord between the cuts.
The joined path is C2 by arc length (curvature continuous), so the law (4.7) gives continuous
rotor speeds and, through K', voltages without jumps at the joins. The cut a is the largest
(bisection) that keeps the blend within ``tolerance`` of the corner waypoint, at most
:data:`RUN_SHARE` of each neighbouring piece and short of its nearest other waypoint (the
waypoints between corners are passed exactly, the corners within the tolerance, the first and
last exactly).

Corners that turn by more than :data:`MAX_TURN` (nearly back on themselves) are not rounded:
the ball stops there as in ``auto`` mode.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sphere_common.errors import PlanningError
from sphere_common.polyline import nearest_segments
from sphere_control.curves.jets import ArcLength
from sphere_control.curves.piecewise import PiecewisePolynomial
from sphere_control.curves.plane import PlanePath, SplinePath, SubPath

Vec = NDArray[np.float64]

#: Largest turning angle a corner is rounded at [rad]; beyond it the ball stops and turns.
MAX_TURN = float(np.radians(150.0))
#: A cut takes at most this share of each piece it cuts (two cuts leave a tenth of it) [-].
RUN_SHARE = 0.45
#: ... and stops this share short of the piece's nearest other waypoint [-].
WAYPOINT_SHARE = 0.9
#: Bisection steps for the cut (the cut is found to 2^-BISECTIONS of its largest value).
BISECTIONS = 30
#: Samples of a blend (evenly in its own parameter u) when its distance to the corner is
#: measured: the polyline through them is farther from the corner than the curve by their
#: sagitta, below 1e-7 of the blend's length, so the tolerance holds.
DISTANCE_SAMPLES = 1001
#: Arc-length intervals of a blend (its speed is smooth; 8 Gauss points each).
BLEND_INTERVALS = 16


def hermite_coefficients(start: ArrayLike, end_jet: ArrayLike) -> Vec:
    """Return the monomial coefficients (6, 2) of the blend c(u) between two end jets.

    With v = l t, a = l^2 kappa at each end, C_0 = p0, C_1 = v0, C_2 = a0 / 2 and, for
    r = p1 - p0 - v0 - a0 / 2, s = v1 - v0 - a0, w = a1 - a0 (the conditions at u = 1):
    C_3 = 10 r - 4 s + w / 2, C_4 = -15 r + 7 s - w, C_5 = 6 r - 3 s + w / 2.
    """
    p0, t0, k0 = np.asarray(start, dtype=float)
    p1, t1, k1 = np.asarray(end_jet, dtype=float)
    scale = float(np.hypot(*(p1 - p0)))
    if not scale > 0.0:
        raise PlanningError('a corner blend needs two distinct ends')
    v0, a0, v1, a1 = scale * t0, scale ** 2 * k0, scale * t1, scale ** 2 * k1
    r = p1 - p0 - v0 - 0.5 * a0
    s = v1 - v0 - a0
    w = a1 - a0
    return np.array([p0, v0, 0.5 * a0, 10 * r - 4 * s + 0.5 * w, -15 * r + 7 * s - w,
                     6 * r - 3 * s + 0.5 * w])


#: u^j at the blend's distance samples (DISTANCE_SAMPLES, 6)
_U_POWERS = np.linspace(0.0, 1.0, DISTANCE_SAMPLES)[:, None] ** np.arange(6)[None, :]


class HermiteBlend(PlanePath):
    """The quintic Hermite curve between two end jets (module doc), by arc length.

    :param start: (3, 2) position, unit tangent and curvature vector r_ss at the start.
    :param end_jet: the same at the end.
    """

    def __init__(self, start: ArrayLike, end_jet: ArrayLike) -> None:
        #: monomial coefficients C_0 .. C_5 (6, 2) of c(u)
        self.coef = hermite_coefficients(start, end_jet)
        # (compiled: its value, derivatives and arc-length inverse)
        self._poly = PiecewisePolynomial.from_monomials(self.coef)
        self._arc = ArcLength(self._poly.jet, np.linspace(0.0, 1.0, BLEND_INTERVALS + 1),
                              tangent_u=self._poly.derivative1)
        self._arc.inverse = self._poly.inverse_arc_length(self._arc)
        self.end = self._arc.length

    def jet(self, tau: ArrayLike) -> Vec:
        return self._arc.jet_s(tau)


class CompositePath(PlanePath):
    """Arc-length paths joined end to end (each starting where the one before ends)."""

    def __init__(self, parts: list[PlanePath]) -> None:
        if not parts:
            raise PlanningError('a composite path needs at least one part')
        self.parts = list(parts)
        ends = np.array([p.end for p in self.parts])
        self.offsets = np.concatenate([[0.0], np.cumsum(ends)])
        self.end = float(self.offsets[-1])
        #: where the parts join (r_sss jumps there): integrators along the path step to them
        self.breaks = self.offsets[1:-1]

    def jet(self, tau: ArrayLike) -> Vec:
        s = np.clip(np.atleast_1d(np.asarray(tau, dtype=float)), 0.0, self.end)
        which = np.clip(np.searchsorted(self.offsets, s, side='right') - 1, 0,
                        len(self.parts) - 1)
        out = np.empty((4, s.size, 2))
        for k in np.unique(which):
            mask = which == k
            out[:, mask] = self.parts[k].jet(s[mask] - self.offsets[k])
        return out


def _jet3(path: PlanePath, s: float) -> Vec:
    """Position, unit tangent and curvature vector of an arc-length path at s (3, 2)."""
    return path.jet(np.array([s]))[:3, 0]


def _waypoint_arcs(path: PlanePath) -> Vec:
    """Arc lengths of a piece's waypoints (a spline's knots; a segment's two ends)."""
    if isinstance(path, SplinePath):
        return np.asarray(path._arc.cumulative, dtype=float)
    return np.array([0.0, path.end])


def _ends(incoming: PlanePath, outgoing: PlanePath, a: float) -> tuple[Vec, Vec]:
    return _jet3(incoming, incoming.end - a), _jet3(outgoing, a)


def corner_cut(incoming: PlanePath, outgoing: PlanePath, corner: ArrayLike, tolerance: float
               ) -> tuple[float, HermiteBlend]:
    """Return the cut a and the blend of one corner (module doc).

    :param incoming: the piece that ends at the corner; :param outgoing: the one that starts.
    :param corner: the corner waypoint (2,) [m].
    :param tolerance: largest distance of the blend from the corner [m].
    """
    arcs_in, arcs_out = _waypoint_arcs(incoming), _waypoint_arcs(outgoing)
    room_in = min(RUN_SHARE * incoming.end, WAYPOINT_SHARE * (incoming.end - arcs_in[-2]))
    room_out = min(RUN_SHARE * outgoing.end, WAYPOINT_SHARE * arcs_out[1])
    largest = max(0.0, min(room_in, room_out))
    corner = np.asarray(corner, dtype=float)

    def gap(a: float) -> float:
        pts = _U_POWERS @ hermite_coefficients(*_ends(incoming, outgoing, a))
        return float(nearest_segments(corner, pts)[1][0])

    if gap(largest) <= tolerance:
        cut = largest
    else:
        lo, hi = 0.0, largest
        for _ in range(BISECTIONS):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if gap(mid) <= tolerance else (lo, mid)
        cut = lo
    if not cut > 0.0:
        raise PlanningError(f'the corner at ({corner[0]:.4g}, {corner[1]:.4g}) cannot be '
                            f'rounded within {tolerance:g} m')
    return cut, HermiteBlend(*_ends(incoming, outgoing, cut))


def join_rounded(pieces: list[PlanePath], corners: Vec, tolerance: float) -> PlanePath:
    """Return the pieces joined into one path, each corner between two cut and blended.

    :param pieces: arc-length pieces, piece k ending where piece k + 1 starts, at corners[k].
    :param corners: (len(pieces) - 1, 2) the corner waypoints.
    """
    if len(pieces) == 1:
        return pieces[0]
    cuts, blends = [0.0], []
    for k in range(len(pieces) - 1):
        a, blend = corner_cut(pieces[k], pieces[k + 1], corners[k], tolerance)
        cuts.append(a)
        blends.append(blend)
    cuts.append(0.0)
    parts: list[PlanePath] = []
    for k, piece in enumerate(pieces):
        start, stop = cuts[k], piece.end - cuts[k + 1]
        parts.append(piece if start == 0.0 and stop == piece.end
                     else SubPath(piece, start, stop - start))
        if k < len(blends):
            parts.append(blends[k])
    return CompositePath(parts)
