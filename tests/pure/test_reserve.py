"""The feedback's reserve (sphere_control.reserve).

The rotors' capacity, the rule, and the floor's drain it budgets for, against the simulator's
independent integrator.
"""

import dataclasses
import re

import numpy as np
import pytest

from sphere_control.estimation import BallInertia
from sphere_control.reserve import feedback_reserve, FEEDBACK_SHARE, floor_share
from sphere_control.reserve import RESERVE_MAX, rotor_capacity
from sphere_harness.scenario_run import run_scenario
from sphere_harness.scenarios import Scenario


def _estimate(robot, floor=(0.0, 0.0), scale=1.0, sigma=0.0):
    inertia = np.asarray(robot.inertia) * scale
    return BallInertia(inertia, robot.D, np.zeros(3), np.asarray(floor, float),
                       sigma * inertia, sigma * robot.D, np.zeros(3), np.zeros(2), 0.0, 500)


def test_capacity_is_the_ball_inscribed_in_the_rotors_reach(sphere_robot):
    """The capacity is i omega_max for orthonormal axes.

    For skewed ones, the smallest |K| on the boundary of N^T [-1, 1]^3 (searched over 20,000
    directions) equals it.
    """
    robot = sphere_robot
    assert rotor_capacity(robot) == pytest.approx(robot.rotor_inertia * robot.rotor_speed_limit)
    skew = dataclasses.replace(robot, rotor_axes=((1.0, 0.0, 0.0), (0.6, 0.8, 0.0),
                                                  (0.0, 0.6, 0.8)))
    n = np.asarray(skew.rotor_axes)
    u = np.random.default_rng(1).normal(size=(20000, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    # along u the rotors reach s u while every |omega_k| <= omega_max: omega = N^-T K / i
    reach = skew.rotor_inertia * skew.rotor_speed_limit / np.abs(
        u @ np.linalg.inv(n)).max(axis=1)
    cap = rotor_capacity(skew)
    assert cap < rotor_capacity(robot) and reach.min() >= cap * (1 - 1e-12)
    assert reach.min() == pytest.approx(cap, rel=2e-3)


def test_the_rule_only_raises_the_configured_reserve_on_evidence(sphere_robot):
    robot = sphere_robot
    assert feedback_reserve(0.2, robot, None, 2.0) == 0.2              # no evidence
    assert feedback_reserve(0.2, robot, _estimate(robot), 2.0) == 0.2  # nothing to cover
    # a floor of 0.01 N m s over 2 m: c L / (2 R) of the capacity, with the feedback's share
    est = _estimate(robot, floor=(0.01, 0.0))
    f = 0.01 * 1.0 / robot.radius / rotor_capacity(robot)
    assert floor_share(robot, est, 2.0, False) == pytest.approx(f)
    assert feedback_reserve(0.2, robot, est, 2.0) == pytest.approx(f + FEEDBACK_SHARE)
    # an inertia 10 % off (known to 1 %): e = 0.1 + 3 sigma
    off = _estimate(robot, floor=(0.01, 0.0), scale=1.1, sigma=0.01 / 1.1)
    e = 0.1 + 0.03
    assert feedback_reserve(0.2, robot, off, 2.0) == pytest.approx(
        (e + f + FEEDBACK_SHARE) / (1 + e))
    assert feedback_reserve(0.2, robot, _estimate(robot, floor=(1.0, 0.0)), 2.0) == RESERVE_MAX
    assert feedback_reserve(0.6, robot, est, 2.0) == 0.6               # never below the config


def test_the_floor_leaves_the_budgeted_momentum_in_the_rotors(sphere_robot):
    """The floor term's model, by the simulator.

    A closed-loop goal of 1.2 m on a floor of 0.01 N m s ends with the ball at rest and the
    rotors holding the momentum the floor took, c_roll L / R (half of it by the path's middle,
    what the reserve budgets for).
    """
    robot = sphere_robot
    c_roll, length = 0.01, 1.2
    path = ((0.0, 0.0), (length, 0.0))
    case = Scenario(0, 0, robot, 0.0, 0.0, 0.0, 0.0, 0.0, c_roll, 0.0, 0.0, 0.0, 1e9,
                    (0.0, 0.0), False, path, (1.0, 0.0, 0.0, 0.0))
    result = run_scenario(case, robot)
    assert result.state == 'succeeded', result.message
    assert result.rotor_momentum == pytest.approx(c_roll * length / robot.radius, rel=0.05)


def test_on_a_heavy_floor_the_raised_reserve_slows_and_clips_less(sphere_robot):
    """Evidence for the rule: a heavy floor, known, gets the reserve it needs.

    2 m with a corner and a required orientation on a floor of 0.03 N m s (three times the
    scenarios' largest). With the floor known the plan keeps half the limits free: the tracker
    slows it along the path in well under half the commands it slows the fixed 20 % plan
    (215 against 588), neither has a voltage or rotor speed clipped (path-velocity control
    keeps both within their limits), and both goals succeed.
    """
    robot = sphere_robot
    c = 0.03
    path = ((0.0, 0.0), (1.2, 0.0), (1.2, 0.8))
    q = (np.cos(1.0), 0.0, 0.6 * np.sin(1.0), 0.8 * np.sin(1.0))
    case = Scenario(0, 0, robot, 0.0, 0.0, 0.0, 0.0, 0.0, c, 0.0, 0.0, 0.0, 1e9, (0.0, 0.0),
                    True, path, q)
    known = _estimate(robot, floor=(c, 0.0), sigma=0.002)
    fixed, raised = run_scenario(case, robot), run_scenario(case, robot, known_ball=known)
    assert fixed.passed and raised.passed, (fixed.message, raised.message)
    assert any('50 % of the rotor limits free' in line for line in raised.log)

    def slowed(result):
        found = re.search(r'slowed down along the path in (\d+) commands', result.message)
        return int(found.group(1)) if found else 0
    assert 0 < slowed(raised) < 0.5 * slowed(fixed), (raised.message, fixed.message)
    assert raised.voltage_saturated == fixed.voltage_saturated == 0
    assert raised.saturated == fixed.saturated == 0


def test_a_floor_beyond_the_rotors_is_said_before_the_plan(sphere_robot):
    """A floor that takes more momentum than the rotors hold is said before the plan.

    0.06 N m s over 2 m takes up to 0.8 kg m^2/s; the rotors hold 0.31: the planner warns (no
    reserve helps: in the harness both plans end aborted).
    """
    from sphere_control.execution import Feedback
    from sphere_control.feedback import Gains
    from sphere_control.goal_executor import Log
    from tests.pure.test_goal_executor import Harness
    h = Harness(sphere_robot, feedback=Feedback(Gains(), 0.01))
    h.ex.ball_estimate = _estimate(sphere_robot, floor=(0.06, 0.0), sigma=0.002)
    h.odom()
    h.goal([[0.0, 0.0], [2.0, 0.0]])
    text = ' '.join(e.text for e in h.events if isinstance(e, Log))
    assert 'takes up to 0.8 kg m^2/s' in text and 'hold at most 0.314' in text, text
    h.ex.ball_estimate = _estimate(sphere_robot, floor=(0.01, 0.0), sigma=0.002)
    h.events.clear()
    h.goal([[0.0, 0.0], [2.0, 0.0]])
    assert not any('may be missed' in e.text for e in h.events if isinstance(e, Log))
