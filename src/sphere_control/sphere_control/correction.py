"""Corrective maneuver: a closed-loop goal with a required orientation that ends off it.

The closed loop steers the predicted final orientation while the ball rolls
(:meth:`sphere_control.feedback.Tracker._orientation_spin`), but part of an orientation error
cannot be undone by spinning along the rest of the path (on a straight path, the rotation
about the rolling axis), and a model error or a push late in the path leaves some. So when the
plan is over and the ball at rest at the goal, an orientation more than the tolerance off
(:data:`ORIENTATION_TOLERANCE`, the parameter ``orientation_tolerance_deg``) is corrected by a
short rest-to-rest maneuver planned from the measured state: the ball rolls once round a
circle of :data:`LOOP_RADII` ball radii through the goal (continuing the direction it arrived
in) with the spin spread along the roll (:mod:`sphere_control.curves.orientation`) that ends it
in the required orientation, and the closed loop tracks it; at most :data:`MAX_CORRECTIONS`
times. The loop needs that much free floor round the goal.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sphere_common.errors import PlanningError
from sphere_common.rotations import angle_between

Vec = NDArray[np.float64]

#: Largest orientation error [rad] of a reached goal with a required orientation (the default
#: of the planner parameter orientation_tolerance_deg).
ORIENTATION_TOLERANCE = float(np.radians(0.5))
#: Corrective maneuvers per goal at most.
MAX_CORRECTIONS = 3
#: Radius of the corrective loop, in ball radii.
LOOP_RADII = 1.0
#: Waypoints of the loop.
LOOP_POINTS = 48


def orientation_error(q: ArrayLike, q_required: ArrayLike) -> float:
    """Return the angle [rad] between a measured and the required orientation."""
    return angle_between(q_required, q)


def orientation_reached(error: float, uncertainty: float, tolerance: float) -> bool:
    """Say whether a measured final orientation error counts as within the tolerance.

    ``uncertainty`` is the rms error of the measurement (of the pose averaged at rest,
    :attr:`sphere_control.feedback.RestAverage.angle_uncertainty`): the error must be within
    the tolerance with two of them to spare, so that the true error is within it too.
    """
    return error + 2.0 * uncertainty <= tolerance


def loop_path(goal: ArrayLike, direction: ArrayLike, ball_radius: float) -> Vec:
    """Return waypoints (n, 2) once round a circle through ``goal``, leaving along ``direction``.

    The circle (radius LOOP_RADII R) lies to the left of ``direction``; the first and the last
    point are the goal.

    :raises PlanningError: when ``direction`` is zero or not finite.
    """
    goal = np.asarray(goal, dtype=float)
    d = np.asarray(direction, dtype=float)
    norm = float(np.hypot(*d))
    if not norm > 0 or not np.isfinite(norm):
        raise PlanningError(f'a corrective loop needs a direction to leave in, got {d}')
    d = d / norm
    left = np.array([-d[1], d[0]])
    rho = LOOP_RADII * ball_radius
    centre = goal + rho * left
    a = np.linspace(0.0, 2 * np.pi, LOOP_POINTS + 1)
    start = np.arctan2(-left[1], -left[0])
    pts = centre + rho * np.stack([np.cos(start + a), np.sin(start + a)], 1)
    pts[0] = pts[-1] = goal
    return pts
