"""What the simulated robot's sensors report (pure, no ROS): odometry with optional noise.

The physics of a reading (the centre's velocity in body axes from the no-slip kinematics (2.7))
and the noise (drawn from the caller's generator) live here; the message conversion only copies
fields (:func:`sphere_sim.ros_conversions.odometry_to_msg`).
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
from numpy.typing import NDArray

from sphere_common.robot import RobotParams
from sphere_common.rotations import quat_multiply, rotvec_to_quat

Vec = NDArray[np.float64]


@dataclass(frozen=True)
class OdometryReading:
    """One odometry reading.

    :param position: the ball centre (x, y, R) in the fixed frame [m].
    :param quat: orientation (w, x, y, z), body -> fixed, unit.
    :param velocity: the centre's velocity in body axes [m/s].
    :param omega: the body angular velocity Omega in body axes [rad/s].
    :param std: the noise standard deviations (position [m], angle [rad], twist), 0: none.
    """

    position: Vec
    quat: Vec
    velocity: Vec
    omega: Vec
    std: tuple[float, float, float] = (0.0, 0.0, 0.0)


def read_odometry(robot: RobotParams, y: Vec, rng: np.random.Generator | None = None,
                  std: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> OdometryReading:
    """Return the odometry of state ``y``.

    With ``rng`` and a non-zero ``std``, noisy (a position offset in the floor plane, a small
    rotation, a twist offset), never touching the state.
    """
    x, y_, qw, qx, qy, qz, wx, wy, wz = (float(c) for c in y[0:9])
    norm = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    qw, qx, qy, qz = qw / norm, qx / norm, qy / norm, qz / norm
    # the centre's velocity without slip (2.1): V = -Omega x r, r = -R gamma, with gamma the
    # fixed vertical in body axes (the last row of Rq)
    gx, gy = 2.0 * (qx * qz - qw * qy), 2.0 * (qy * qz + qw * qx)
    gz = 1.0 - 2.0 * (qx * qx + qy * qy)
    r = robot.radius
    pos = np.array([x, y_, r])
    q = np.array([qw, qx, qy, qz])
    v_body = np.array([r * (wy * gz - wz * gy), r * (wz * gx - wx * gz), r * (wx * gy - wy * gx)])
    om = np.array([wx, wy, wz])
    if rng is not None and any(s > 0 for s in std):
        pos = pos + np.append(rng.normal(0, std[0], 2), 0.0)
        q = quat_multiply(rotvec_to_quat(rng.normal(0, std[1], 3)), q)
        twist = rng.normal(0, std[2], 6)
        v_body, om = v_body + twist[:3], om + twist[3:]
    return OdometryReading(pos, q, v_body, om, tuple(float(s) for s in std))


#: Variances published when no noise is simulated (small, non-zero, as consumers expect).
BASE_VARIANCE = 1e-9


def covariance(position_std: float, angle_std: float) -> list[float]:
    """6x6 row-major covariance of (x, y, z, roll, pitch, yaw) with the given std."""
    pos = max(position_std ** 2, BASE_VARIANCE)
    ang = max(angle_std ** 2, BASE_VARIANCE)
    return list(np.diag([pos, pos, pos, ang, ang, ang]).ravel())
