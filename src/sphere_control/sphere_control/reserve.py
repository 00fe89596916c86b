"""The share of the rotor limits a closed-loop plan leaves free for the feedback (pure).

A closed-loop plan is made for limits (1 - r) times the robot's (:func:`planning_robot` in
:mod:`sphere_control.execution`); the tracker commands K = M - A(gamma) Omega_d
(:mod:`sphere_control.feedback`) within the real ones, and where that is not enough it slows
the plan (path-velocity control) before it clips. What the feedback adds to the plan's K, as a
share of the rotors' capacity:

- **Model error**: started from rest with no floor torque, M stays 0 and K = -A(gamma) Omega:
  an inertia (or m R^2) off by a share e changes the K the plan's Omega needs by about e of the
  plan's K, i.e. e (1 - r) of the capacity. e is what a precise estimate
  (:class:`sphere_control.estimation.BallInertia`) says the config is off by, plus three of its
  standard deviations.
- **Floor**: a rolling resistance c_roll takes momentum out of the ball at c_roll |Omega|; the
  tracker, which measures M, puts the loss into the rotors, which end holding it. Over a path
  of length L the ball turns by L / R, so by the middle of the path (where a rest-to-rest plan
  needs its largest K) the rotors hold about c_roll L / (2 R); a spin resistance adds c_spin
  times half the spin, at most pi / 2 for the spin of a required orientation. Both from the
  estimate's floor plus two standard deviations.
- **Feedback**: the corrections of tracking errors and the odometry's noise, FEEDBACK_SHARE.

The capacity is the largest |K| the rotors reach in every direction at the speed limit,
i omega_max / max_k |row k of N^-T| (the ball inscribed in the parallelepiped N^T [-1, 1]^3;
i omega_max for orthonormal axes). So r (1 + e) >= e + f + FEEDBACK_SHARE; the reserve is that
bound, at most RESERVE_MAX (beyond it the plans would crawl: path-velocity control takes the
rest) and never less than the configured one (which holds until there is evidence: an estimate
that is wrong low must not take away headroom).

Measured (pure harness, the product's goal executor against the simulator): on the 40 generated
scenarios of seed 2024 (floors up to 0.01 N m s) it raised the reserve in 14 and changed
nothing that counts (40 of 40 passed either way, no rotor speed clipped, voltages clipped in
195 commands against 191, before the tracker slowed for the voltages too); on a 2 m path
with a corner and a required orientation on a floor of 0.03 N m s (50 %) the plan is slowed
along its path in 215 commands instead of 588, nothing clipped in either (path-velocity
control keeps the rotor speeds and the voltages within their limits), for 11.4 s instead of
10.4 s (tests/pure/test_reserve.py). A floor
that takes more momentum over the path than the rotors hold (c_roll L / R above the capacity)
cannot be driven through by any reserve: the planner warns.
"""

from __future__ import annotations

import math

import numpy as np

from sphere_common.robot import RobotParams
from sphere_control.estimation import BallInertia

#: Share of the capacity kept for the corrections of tracking errors and odometry noise.
FEEDBACK_SHARE = 0.05
#: Largest reserve [-].
RESERVE_MAX = 0.5
#: Standard deviations added to the estimated floor and inertia error.
FLOOR_SIGMAS = 2.0
INERTIA_SIGMAS = 3.0
#: Spin a reserve allows for at the middle of a path with a required orientation [rad].
HALF_SPIN = 0.5 * math.pi


def rotor_capacity(robot: RobotParams) -> float:
    """Return the largest |K| the rotors reach in every direction [kg m^2/s]."""
    rows = np.linalg.inv(np.asarray(robot.rotor_axes, dtype=float).T)
    return robot.rotor_inertia * robot.rotor_speed_limit / float(
        np.linalg.norm(rows, axis=1).max())


def model_share(robot: RobotParams, estimate: BallInertia) -> float:
    """Return the share e the config's inertia and m R^2 are off by, by the estimate."""
    stated = np.append(np.asarray(robot.inertia, dtype=float), robot.D)
    est = np.append(estimate.inertia, estimate.d)
    sigma = np.append(estimate.inertia_sigma, estimate.d_sigma)
    return float(np.max((np.abs(est - stated) + INERTIA_SIGMAS * sigma) / np.abs(stated)))


def rolling_drain(estimate: BallInertia, path_length: float, radius: float) -> float:
    """Return c_roll L / R: the most momentum the estimated rolling resistance takes over a path.

    [kg m^2/s]; equal to it on a straight path.
    """
    return float(estimate.floor[0] * path_length / radius)


def floor_share(robot: RobotParams, estimate: BallInertia, path_length: float,
                spin: bool) -> float:
    """Return the share f of the capacity the floor's drain fills by the middle of a path."""
    c_roll, c_spin = np.maximum(estimate.floor + FLOOR_SIGMAS * estimate.floor_sigma, 0.0)
    drained = c_roll * 0.5 * path_length / robot.radius + (c_spin * HALF_SPIN if spin else 0.0)
    return float(drained / rotor_capacity(robot))


def feedback_reserve(configured: float, robot: RobotParams, estimate: BallInertia | None,
                     path_length: float, spin: bool = False) -> float:
    """Return the reserve of a closed-loop plan of ``path_length`` [m] (module docstring).

    ``configured``: the reserve without evidence; ``estimate``: a precise ball estimate, or
    None; ``spin``: the goal requires a final orientation.
    """
    if estimate is None:
        return configured
    e = model_share(robot, estimate)
    f = floor_share(robot, estimate, path_length, spin)
    return float(max(configured, min(RESERVE_MAX, (e + f + FEEDBACK_SHARE) / (1.0 + e))))
