"""Execution of a plan on a clock: the planner node's state machine (pure, no ROS).

States: ``idle``, ``executing``, ``succeeded``, ``rejected``, ``aborted``. While executing,
:meth:`Execution.command` gives the rotor speeds and voltages at the current time; after the
plan's end it gives zeros once and the state becomes ``succeeded``. A command that is not
finite or exceeds a limit is never returned: the execution aborts and commands zero.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sphere_common.robot import RobotParams
from sphere_control.maneuver import Plan
from sphere_control.planning import plan_waypoints, PlanOptions

Vec = NDArray[np.float64]

#: A goal whose first point is farther than this from the ball [m] gets the ball's position
#: prepended (the ball first rolls to the path); closer, the first point is the ball's.
START_SNAP = 1e-3
#: Relative slack on limits for round-off in the sampled commands.
LIMIT_SLACK = 1e-9


class Execution:
    """Plan execution state."""

    def __init__(self) -> None:
        self.state = 'idle'
        self.message = 'waiting for a goal on goal_path'
        self.plan: Plan | None = None
        self.t0 = 0.0
        self.goal = np.zeros(2)
        self._finished = False

    @property
    def duration(self) -> float:
        """Duration of the current plan [s] (0 without one)."""
        return self.plan.duration if self.plan is not None else 0.0

    def start(self, points: ArrayLike, xy: Vec, q0: Vec, qf: Vec | None, robot: RobotParams,
              options: PlanOptions, now: float) -> Plan:
        """Plan from the ball's state and start executing at ``now``."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        if pts.shape[0] >= 1 and np.all(np.isfinite(pts)):
            if np.linalg.norm(pts[0] - xy) > START_SNAP:
                pts = np.vstack([xy, pts])
            else:
                pts = np.vstack([xy, pts[1:]])
        plan = plan_waypoints(pts, robot, q0 / np.linalg.norm(q0), qf, options)
        self.plan, self.t0, self.goal = plan, now, pts[-1].copy()
        self.state = 'executing'
        self.message = (f'executing a {plan.path_length:.3f} m plan of {plan.duration:.3f} s')
        self._finished = False
        return plan

    def reject(self, reason: str) -> None:
        """A goal could not be planned; the previous plan, if any, is dropped."""
        self.plan = None
        self.state = 'rejected'
        self.message = f'goal rejected: {reason}'

    def command(self, now: float) -> tuple[Vec, Vec] | None:
        """(rotor speeds, voltages) to send now, or None when there is nothing to send."""
        if self.state != 'executing' or self.plan is None:
            return None
        t = now - self.t0
        if t >= self.plan.duration:
            self.state, self.message = 'succeeded', 'goal reached (open loop)'
            self._finished = True
            return np.zeros(3), np.zeros(3)
        tab = self.plan.sample(np.array([max(t, 0.0)]))
        w, u = tab.rotor_speed[0], tab.voltage[0]
        robot = self.plan.robot
        if not (np.all(np.isfinite(w)) and np.all(np.isfinite(u))) \
                or np.abs(w).max() > robot.rotor_speed_limit * (1 + LIMIT_SLACK) \
                or np.abs(u).max() > robot.voltage_limit * (1 + LIMIT_SLACK):
            self.state = 'aborted'
            self.message = 'aborted: the plan produced a command beyond the limits'
            self._finished = True
            return np.zeros(3), np.zeros(3)
        return w, u

    def just_finished(self) -> bool:
        """True once, right after the execution ended."""
        done, self._finished = self._finished, False
        return done

    def progress(self, now: float) -> float:
        """Fraction of the plan's time elapsed, in [0, 1]."""
        if self.plan is None:
            return 1.0 if self.state == 'succeeded' else 0.0
        return float(np.clip((now - self.t0) / self.plan.duration, 0.0, 1.0))

    def distance_to_goal(self, xy: Vec | None) -> float:
        """Distance from the ball to the goal's last point [m] (NaN when unknown)."""
        if xy is None or self.plan is None:
            return float('nan')
        return float(np.linalg.norm(np.asarray(xy) - self.goal))
