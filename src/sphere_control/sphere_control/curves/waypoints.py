"""From waypoints (a ``nav_msgs/Path`` is a polyline) to plane path pieces.

- Duplicate consecutive points are dropped; collinear interior points of a straight run are
  merged into one segment.
- A vertex where the path turns by more than ``corner_angle`` is a corner: the ball stops
  there and spins in place, so a polyline is followed exactly.
- Between corners, three or more points become a quintic spline by arc length; two points a
  straight segment.

``mode``: ``auto`` (corners by angle), ``smooth`` (no corners: one spline through all points),
``corners`` (every vertex that turns is a corner: a pure polyline).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sphere_common.errors import PlanningError
from sphere_control.curves.plane import PlanePath, SplinePath, StraightPath

Vec = NDArray[np.float64]
PATH_MODES = ('auto', 'smooth', 'corners')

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
                 corner_angle: float = np.radians(30.0)) -> list[PlanePath]:
    """Plane path pieces between the corners of a waypoint list.

    :param points: (n, 2) waypoints [m].
    :param mode: one of :data:`PATH_MODES`.
    :param corner_angle: smallest turning angle that makes a corner in ``auto`` mode [rad].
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
    cut = np.concatenate([[0], np.flatnonzero(corner) + 1, [pts.shape[0] - 1]])
    pieces: list[PlanePath] = []
    for a, b in zip(cut[:-1], cut[1:]):
        run = pts[a:b + 1]
        if run.shape[0] == 2 or np.all(np.abs(turning_angles(run)) <= STRAIGHT_ANGLE):
            pieces.append(StraightPath(tuple(run[0]), tuple(run[-1])))
        else:
            pieces.append(SplinePath(run))
    return pieces
