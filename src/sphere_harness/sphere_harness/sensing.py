"""What the planner node receives from the simulator node, without the ROS graph (pure).

:class:`NodeSensors` is the simulator node's odometry and joint states and the planner node's
reading of them, for the pure harnesses (:mod:`sphere_harness.scenario_run`,
:mod:`sphere_harness.closed_loop`), from the same functions the nodes use:

- read every ``1 / rate`` seconds of sim time (on the harness's command grid), stamped with
  the time they were read: :func:`sphere_sim.sensors.read_odometry` with the position, angle
  and twist noise (seeded), the rotor speeds noiseless (as the simulator publishes them);
- delivered through the transport delays and their jitter
  (:class:`sphere_sim.delays.DelayLine`);
- odometry turned into the planner's :class:`sphere_control.feedback.Measurement` by
  :func:`sphere_control.feedback.measurement_from_odometry` from the covariances the simulator
  publishes (:func:`sphere_sim.sensors.covariance`), as the planner node does on arrival.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sphere_common.robot import RobotParams
from sphere_control.feedback import Measurement, measurement_from_odometry
from sphere_sim.delays import DelayLine
from sphere_sim.sensors import covariance, OdometryReading, read_odometry


class NodeSensors:
    """The odometry and joint states of ``robot`` (the true one), as the planner gets them.

    :param rate: publish rate [Hz]; :param dt: the harness's step (the command period) [s].
    :param std: odometry noise (position [m], angle [rad], twist) standard deviations.
    :param odom_delay, joint_states_delay, jitter: transport delays [s].
    :param rng: the noise and jitter generator (seeded by the caller).
    """

    def __init__(self, robot: RobotParams, rate: float, dt: float, rng: np.random.Generator,
                 std: tuple[float, float, float] = (0.0, 0.0, 0.0), odom_delay: float = 0.0,
                 joint_states_delay: float = 0.0, jitter: float = 0.0) -> None:
        self.robot, self.rng, self.std = robot, rng, tuple(float(s) for s in std)
        self.every = max(1, int(round(1.0 / rate / dt)))
        self.odom_line = DelayLine(odom_delay, jitter, rng)
        self.joint_line = DelayLine(joint_states_delay, jitter, rng)
        self.pose_covariance = covariance(self.std[0], self.std[1])
        self.twist_covariance = covariance(self.std[2], self.std[2])

    def read(self, k: int, t: float, y: Any) -> OdometryReading | None:
        """At step ``k`` (time ``t``, state ``y``): read and send when due; return the reading."""
        if k % self.every:
            return None
        reading = read_odometry(self.robot, y, self.rng, self.std)
        self.odom_line.push(t, (t, reading))
        self.joint_line.push(t, (t, np.array(y[12:15], dtype=float)))
        return reading

    def odometry(self, t: float) -> list[Measurement]:
        """Return the odometry that arrives by ``t``, as the planner reads it."""
        return [measurement_from_odometry(stamp, r.position, r.quat, r.velocity, r.omega,
                                          self.pose_covariance, self.twist_covariance, t, t)
                for stamp, r in self.odom_line.pop_due(t)]

    def joint_states(self, t: float) -> list[tuple[float, np.ndarray]]:
        """Return the (stamp, rotor speeds) that arrive by ``t``."""
        return list(self.joint_line.pop_due(t))
