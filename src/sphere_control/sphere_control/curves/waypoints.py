"""From waypoints (a ``nav_msgs/Path`` is a polyline) to plane path pieces.

- Duplicate consecutive points are dropped; collinear interior points of a straight run are
  merged into one segment.
- A vertex where the path turns by more than ``corner_angle`` is a corner: the ball stops
  there and spins in place, so a polyline is followed exactly.
- Between corners, three or more points become a quintic spline by arc length; two points a
  straight segment.

``mode``: ``auto`` (corners by angle), ``smooth`` (no corners: one spline through all points),
``corners`` (every vertex that turns is a corner: a pure polyline), ``rounded`` (the corners
of ``auto`` cut within a tolerance by curvature-continuous blends, so that the ball passes
them without stopping: :mod:`sphere_control.curves.rounding`; a corner that turns nearly back
on itself still stops the ball).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from sphere_common.errors import PlanningError
from sphere_control.curves.plane import PlanePath, SplinePath, StraightPath
from sphere_control.curves.rounding import join_rounded, MAX_TURN

Vec = NDArray[np.float64]
PATH_MODES = ('auto', 'smooth', 'corners', 'rounded')
#: How far a rounded corner may pass from its waypoint, by default [m].
CORNER_TOLERANCE = 0.01

#: Turning angles below this [rad] count as straight (collinear points).
STRAIGHT_ANGLE = 1e-9


def clean_points(points: ArrayLike) -> Vec:
    """Validate waypoints and drop consecutive duplicates.

    :raises PlanningError: on a wrong shape, NaN or infinite coordinates, or fewer than two
        distinct points.
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise PlanningError(f'waypoints must be (x, y) pairs, got an array of shape {pts.shape}')
    if pts.shape[0] == 0:
        raise PlanningError('the path is empty')
    if not np.all(np.isfinite(pts)):
        bad = int(np.argwhere(~np.isfinite(pts))[0, 0])
        raise PlanningError(f'waypoint {bad} has a NaN or infinite coordinate')
    if pts.shape[0] == 1:
        raise PlanningError('the path has a single point; it needs at least two')
    scale = max(1.0, float(np.max(np.abs(pts))))
    step = np.hypot(*np.diff(pts, axis=0).T)
    keep = np.concatenate([[True], step > 1e-12 * scale])
    pts = pts[keep]
    if pts.shape[0] < 2:
        raise PlanningError('all waypoints of the path are the same point')
    return pts


def turning_angles(pts: Vec) -> Vec:
    """Signed turning angle at each interior vertex [rad], in (-pi, pi]."""
    d = np.diff(pts, axis=0)
    heading = np.arctan2(d[:, 1], d[:, 0])
    turn = np.diff(heading)
    return np.pi - np.mod(np.pi - turn, 2 * np.pi)


def split_pieces(points: ArrayLike, mode: str = 'auto',
                 corner_angle: float = np.radians(30.0),
                 corner_tolerance: float = CORNER_TOLERANCE) -> list[PlanePath]:
    """Plane path pieces between the corners of a waypoint list.

    :param points: (n, 2) waypoints [m].
    :param mode: one of :data:`PATH_MODES`.
    :param corner_angle: smallest turning angle that makes a corner in ``auto`` and ``rounded``
        modes [rad].
    :param corner_tolerance: in ``rounded`` mode, how far the path may pass from a corner
        waypoint [m].
    :raises PlanningError: on invalid points or mode.
    """
    if mode not in PATH_MODES:
        raise PlanningError(f'path mode {mode!r} is not one of {", ".join(PATH_MODES)}')
    pts = clean_points(points)
    turn = np.abs(turning_angles(pts))
    if mode == 'smooth':
        corner = np.zeros(turn.size, dtype=bool)
        if np.any(turn > np.pi - 1e-6):
            raise PlanningError('the path reverses on itself (a U-turn); a smooth curve cannot '
                                'follow it: use path mode auto or corners')
    elif mode == 'corners':
        corner = turn > STRAIGHT_ANGLE
    else:
        corner = turn > corner_angle
    if mode == 'rounded' and not corner_tolerance > 0.0:
        raise PlanningError(f'corner_tolerance must be positive, got {corner_tolerance!r}')
    cut = np.concatenate([[0], np.flatnonzero(corner) + 1, [pts.shape[0] - 1]])
    pieces: list[PlanePath] = []
    for a, b in zip(cut[:-1], cut[1:]):
        run = pts[a:b + 1]
        if run.shape[0] == 2 or np.all(np.abs(turning_angles(run)) <= STRAIGHT_ANGLE):
            pieces.append(StraightPath(tuple(run[0]), tuple(run[-1])))
        else:
            pieces.append(SplinePath(run))
    if mode != 'rounded' or len(pieces) == 1:
        return pieces
    # join the pieces between the corners that are too sharp to round
    at = np.flatnonzero(corner) + 1                      # the corners' waypoint indices
    hard = [k for k, i in enumerate(at) if turn[i - 1] > MAX_TURN]
    out: list[PlanePath] = []
    for lo, hi in zip([0] + [k + 1 for k in hard], hard + [len(pieces) - 1]):
        out.append(join_rounded(pieces[lo:hi + 1], pts[at[lo:hi]], corner_tolerance))
    return out


def resample(polyline: ArrayLike, spacing: float) -> Vec:
    """Return the polyline's vertices and points between them at most ``spacing`` apart (m, 2)."""
    pts = np.asarray(polyline, dtype=float).reshape(-1, 2)
    if len(pts) < 2:
        return pts.copy()
    seg = np.diff(pts, axis=0)
    count = np.maximum(1, np.ceil(np.hypot(seg[:, 0], seg[:, 1]) / spacing).astype(int))
    # each segment's own points (its start included, its end the next one's start)
    start = np.repeat(np.arange(len(seg)), count)
    first = np.repeat(np.cumsum(count) - count, count)
    frac = (np.arange(start.size) - first) / count[start]
    return np.vstack([pts[start] + frac[:, None] * seg[start], pts[-1:]])


def trace(points: ArrayLike, mode: str, corner_angle: float, spacing: float,
          corner_tolerance: float = CORNER_TOLERANCE) -> Vec:
    """Return the contact path the planner makes of the waypoints, at most ``spacing`` apart.

    The pieces of :func:`split_pieces` (corners, splines, segments) sampled by arc length.
    """
    out = []
    for piece in split_pieces(points, mode, corner_angle, corner_tolerance):
        n = max(1, int(np.ceil(piece.end / spacing)))
        out.append(piece.point(np.linspace(0.0, piece.end, n + 1)))
    return np.vstack(out)


def polyline_gaps(points: ArrayLike, polyline: ArrayLike, spacing: float) -> Vec:
    """Return each point's distance to the polyline [m], to within ``spacing`` / 2 (above).

    The polyline is resampled at ``spacing`` (:func:`resample`) and each point's nearest
    sample found by a k-d tree: any number of points and vertices at one tree's cost.
    """
    dense = resample(polyline, spacing)
    return cKDTree(dense).query(np.asarray(points, dtype=float).reshape(-1, 2))[0]
