"""When a goal counts as reached in orientation, and how often it is corrected (pure).

The closed loop steers the predicted final orientation while the ball rolls
(:meth:`sphere_control.feedback.Tracker._orientation_spin`), but part of an orientation error
cannot be undone by spinning along the rest of the path (on a straight path, the rotation
about the rolling axis), and rotor lag, a model error or a push late in the path leave some.
So when the plan is over and the ball held still at the goal, an orientation more than the
tolerance off (:data:`ORIENTATION_TOLERANCE`, the parameter ``orientation_tolerance_deg``) is
corrected by the final reorientation maneuver planned from the pose averaged at rest
(:mod:`sphere_control.reorientation`: roll, turn, roll back, turn; its size scales with the
error), and a position more than the goal tolerance off by a roll to the goal's point; at most
:data:`MAX_CORRECTIONS` times (docs/planning.md compares this with the corrective loops of
earlier versions).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sphere_common.rotations import angle_between

Vec = NDArray[np.float64]

#: Largest orientation error [rad] of a reached goal with a required orientation (the default
#: of the planner parameter orientation_tolerance_deg).
ORIENTATION_TOLERANCE = float(np.radians(0.5))
#: Corrections per goal at most.
MAX_CORRECTIONS = 5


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
