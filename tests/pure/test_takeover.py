"""Plans that take over a rolling ball (planning.plan_from_motion, speed_law's moving start).

The new plan starts where the running one has the ball: the same contact point, orientation,
Omega and rotor speeds (to round-off), and the simulator's integrator, driven by the running
plan up to the switch and by the new one from the state it reached, follows the new plan to
the goal. Paths and switch times are made up (none tuned).
"""

import numpy as np
import pytest

from sphere_common.errors import PlanningError
from sphere_control.curves.ball import NoSpinTrace
from sphere_control.curves.plane import StraightPath
from sphere_control.maneuver import RollPhase
from sphere_control.planning import plan_from_motion, plan_waypoints, PlanOptions
from sphere_control.speed_law import InfeasibleStart, loads, time_optimal
from sphere_control.timing import Profile
from sphere_sim.dynamics import rest_state
from sphere_sim.inputs import CallableSpeeds
from sphere_sim.integrators import integrate_adaptive, Model
from tests.pure.simhelp import ChebyshevSpeeds, quat_distance

RUNNING = np.array([[0.0, 0.0], [0.6, 0.1], [1.2, 0.0], [1.8, 0.3]])
Q_F = np.array([np.cos(0.5), 0.3 * np.sin(0.5), -0.4 * np.sin(0.5), np.sqrt(0.75) * np.sin(0.5)])


def test_a_law_from_a_moving_start(sphere_robot):
    """p(0) = 0, p'(0) = v0, p''(0) = 0, rest at the end, the limits held; too fast: refused."""
    eye = np.eye(3)
    phase = RollPhase(StraightPath((0.0, 0.0), (1.0, 0.0)),
                      NoSpinTrace(StraightPath((0.0, 0.0), (1.0, 0.0)), eye, 0.15),
                      Profile('cycloidal'))
    for v0 in (0.05, 0.3):
        timed, note = time_optimal(sphere_robot, phase, 'exact', start_speed=v0)
        law = timed.profile
        p, dp, ddp = law.law(np.array([0.0, timed.duration]), timed.duration, 1.0)
        np.testing.assert_allclose([p[0], dp[0], ddp[0]], [0.0, v0, 0.0], atol=1e-12)
        np.testing.assert_allclose([p[1], dp[1], ddp[1]], [1.0, 0.0, 0.0], atol=1e-12)
        _, load = loads(sphere_robot, phase, 'exact', law)
        assert load.max() <= 1.0 + 2e-3 and not note
        # p' is continuous from the start (no jump where the grid solution begins)
        t = np.linspace(0.0, 0.05, 501)
        assert np.abs(np.diff(law.law(t, timed.duration, 1.0)[1])).max() < 1e-2 * v0
    with pytest.raises(InfeasibleStart, match='cannot keep its limits'):
        time_optimal(sphere_robot, phase, 'exact', start_speed=5.0)


def chained(robot, running, switch, new):
    """Integrate the full dynamics: ``running`` from rest to ``switch``, then ``new``."""
    first = integrate_adaptive(Model(robot, mode='speed',
                                     speeds=CallableSpeeds(ChebyshevSpeeds(running))),
                               rest_state(0.0, 0.0, tuple(running.sample([0.0]).quat[0])),
                               np.linspace(0.0, switch, 401), rtol=1e-13, atol=1e-15)
    t = np.linspace(0.0, new.duration, 2001)
    then = integrate_adaptive(Model(robot, mode='speed',
                                    speeds=CallableSpeeds(ChebyshevSpeeds(new))),
                              first.y[-1], t, rtol=1e-13, atol=1e-15)
    return new.sample(t), then


@pytest.mark.parametrize('share, goal, qf, cruise', [
    (0.45, [[0.7, 0.06], [1.4, 0.25], [1.9, 0.7]], None, 0.0),
    (0.3, [[0.4, 0.05], [1.0, -0.2], [1.5, -0.1]], None, 0.0),
    (0.45, [[0.7, 0.06], [1.4, 0.25], [1.9, 0.7]], Q_F, 0.4)],
    ids=['left', 'right', 'orientation'])
def test_the_new_plan_continues_the_motion_and_the_dynamics_follow_it(sphere_robot, share,
                                                                      goal, qf, cruise):
    """Take over from the running plan at its rotors' speed limit (or at ``cruise`` [m/s]).

    (A required orientation's spin needs rotor speed of its own: that case cruises slower.)
    """
    running = plan_waypoints(RUNNING, sphere_robot.replace(speed_limit=cruise))
    running = type(running)(sphere_robot, running.phases, running.motor_law)
    switch = share * running.duration
    start = running.motion_at(switch)
    new = plan_from_motion(np.array(goal), sphere_robot, start, qf)
    assert new.phases[0].profile.start_speed == pytest.approx(np.hypot(*start.velocity))
    a, b = running.sample([switch]), new.sample([0.0])
    np.testing.assert_allclose(b.position, a.position, atol=1e-12)
    assert quat_distance(a.quat, b.quat)[0] < 1e-12
    np.testing.assert_allclose(b.omega, a.omega, atol=1e-9)
    np.testing.assert_allclose(b.rotor_speed, a.rotor_speed, atol=1e-9)    # no jump
    tab = new.sample(np.linspace(0.0, new.duration, 4001))
    assert np.abs(tab.rotor_speed).max() <= sphere_robot.rotor_speed_limit * (1 + 1e-2)
    assert np.abs(tab.voltage).max() <= sphere_robot.voltage_limit * (1 + 1e-2)
    np.testing.assert_allclose(tab.position[-1], goal[-1], atol=1e-9)
    planned, sim = chained(sphere_robot, running, switch, new)
    scale = new.path_length
    assert np.abs(sim.y[:, 0:2] - planned.position).max() < 1e-7 * scale
    assert quat_distance(sim.y[:, 2:6], planned.quat).max() < 1e-7 * scale / 0.15
    assert np.abs(sim.y[-1, 6:9]).max() < 1e-6               # at rest at the end
    if qf is not None:
        assert quat_distance(sim.y[-1:, 2:6], qf[None])[0] < 1e-6


def test_what_cannot_be_taken_over_says_why(sphere_robot):
    running = plan_waypoints(RUNNING, sphere_robot)
    start = running.motion_at(0.45 * running.duration)
    here = start.position
    with pytest.raises(PlanningError, match="degrees from the ball's motion"):
        plan_from_motion(np.array([here + [0.05, 0.0], here - [0.6, 0.0]]), sphere_robot, start)
    with pytest.raises(PlanningError, match='ends at or behind the ball'):
        plan_from_motion(np.array([here - [0.5, 0.0], here + [0.01, 0.0]]), sphere_robot, start)
    with pytest.raises(PlanningError, match='would have to stop first'):
        # a sharp turn just ahead of a ball at the rotors' speed limit
        plan_from_motion(np.array([here, here + [0.05, 0.0], here + [0.05, 0.6]]),
                         sphere_robot, start)
    with pytest.raises(PlanningError, match='time-optimal'):
        plan_from_motion(np.array([here, here + [1.0, 0.0]]), sphere_robot, start,
                         options=PlanOptions(profile='cycloidal'))
    spinning = type(start)(start.position, start.rotation, start.velocity, start.curvature, 1.0)
    with pytest.raises(PlanningError, match='spins'):
        plan_from_motion(np.array([here, here + [1.0, 0.0]]), sphere_robot, spinning)
