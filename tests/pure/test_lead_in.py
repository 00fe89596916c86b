"""A goal from rest starts with a lead-in; the rest of its plan takes over (issue 26, latency).

planning.plan_lead_in plans the first stretch of the path quickly; plan_continuation plans the
rest from where the lead-in has the ball rolling, on the same path, and plan_rest from rest at
the lead-in's end when it cannot take over at speed. Each is checked against the simulator's
integrator (which shares no code with the planner): driven by the lead-in up to the switch and
by the rest from the state it reached, the ball follows the plans to the goal and ends at rest.
The executor on the fake clock: the first plan is the lead-in, the rest takes over, the goal
ends as the whole plan's does; a path re-sent meanwhile continues it. Paths are made up.
"""

from dataclasses import replace

import numpy as np
import pytest

from sphere_common.errors import PlanningError
from sphere_common.rotations import quat_to_matrix
from sphere_control.planning import LEAD_IN_RADII, plan_continuation, plan_lead_in
from sphere_control.planning import plan_rest, plan_waypoints
from sphere_harness.scenario_run import run_scenario
from sphere_harness.scenarios import generate
from tests.pure.simhelp import quat_distance
from tests.pure.test_takeover import chained

#: a 1,000-pose wavy path (one spline piece, 2.6 m) and a polyline whose first leg is short
WAVY = np.column_stack([np.linspace(0.0, 2.2, 1000),
                        0.3 * np.sin(np.linspace(0.0, 2.2, 1000) * 2.1)])
BENT = np.array([[0.0, 0.0], [0.25, 0.05], [0.3, 0.7], [1.0, 0.9]])


def _limits_hold(robot, plan, slack=1e-2):
    tab = plan.sample(np.linspace(0.0, plan.duration, 4001))
    assert np.abs(tab.rotor_speed).max() <= robot.rotor_speed_limit * (1 + slack)
    assert np.abs(tab.voltage).max() <= robot.voltage_limit * (1 + slack)
    return tab


def test_a_lead_in_is_the_start_of_the_whole_plan(sphere_robot):
    """The same path and rotation over its stretch; at rest at both ends; within the limits."""
    lead = plan_lead_in(WAVY, sphere_robot)
    whole = plan_waypoints(WAVY, sphere_robot)
    assert lead.path_length == pytest.approx(LEAD_IN_RADII * sphere_robot.radius, rel=1e-9)
    tab = _limits_hold(sphere_robot, lead)
    assert np.abs(tab.rotor_speed[[0, -1]]).max() < 1e-9
    # where the whole plan has the ball at the same distance along the path, the lead-in has
    # it at the same point with the same rotation
    s = np.linspace(0.0, lead.path_length, 7)
    path = whole.phases[0].path
    mine = lead.phases[0]
    np.testing.assert_allclose(mine.path.jet(s)[0], path.jet(s)[0], atol=1e-12)
    np.testing.assert_allclose(mine.ball.rotation(s), whole.phases[0].ball.rotation(s),
                               atol=1e-9)
    # a short path is a lead-in of its own: the whole of it
    short = plan_lead_in(np.array([[0.0, 0.0], [0.4, 0.1]]), sphere_robot)
    assert short.path_length == pytest.approx(np.hypot(0.4, 0.1), rel=1e-9)


@pytest.mark.parametrize('switch', [0.5, 1.2])
def test_the_rest_takes_over_at_speed_and_the_dynamics_follow(sphere_robot, switch):
    lead = plan_lead_in(WAVY, sphere_robot)
    start = lead.motion_at(switch)
    rest = plan_continuation(WAVY, sphere_robot, start, start.along)
    a, b = lead.sample([switch]), rest.sample([0.0])
    np.testing.assert_allclose(b.position, a.position, atol=1e-12)
    assert quat_distance(a.quat, b.quat)[0] < 1e-12
    np.testing.assert_allclose(b.omega, a.omega, atol=1e-9)
    np.testing.assert_allclose(b.rotor_speed, a.rotor_speed, atol=1e-9)     # no jump
    tab = _limits_hold(sphere_robot, rest)
    np.testing.assert_allclose(tab.position[-1], WAVY[-1], atol=1e-9)
    # as quick as the whole plan (the lead-in's coarse grid costs a per cent at most)
    whole = plan_waypoints(WAVY, sphere_robot)
    assert switch + rest.duration <= 1.01 * whole.duration
    planned, sim = chained(sphere_robot, lead, switch, rest)
    assert np.abs(sim.y[:, 0:2] - planned.position).max() < 1e-7 * rest.path_length
    assert quat_distance(sim.y[:, 2:6], planned.quat).max() < 1e-6
    assert np.abs(sim.y[-1, 6:9]).max() < 1e-6               # at rest at the end


def test_the_rest_from_a_corner_turns_there_as_the_whole_plan(sphere_robot):
    """A first leg shorter than the lead-in: the lead-in ends at the corner, the rest from rest."""
    lead = plan_lead_in(BENT, sphere_robot)
    assert lead.path_length == pytest.approx(np.hypot(0.25, 0.05), rel=1e-9)
    end = lead.sample([lead.duration])
    rest = plan_rest(BENT, sphere_robot, quat_to_matrix(end.quat[0]), lead.path_length)
    whole = plan_waypoints(BENT, sphere_robot)
    assert [p.kind for p in rest.phases] == [p.kind for p in whole.phases[1:]]
    assert lead.duration + rest.duration == pytest.approx(whole.duration, rel=2e-2)
    np.testing.assert_allclose(rest.sample([0.0]).position[0], BENT[1], atol=1e-12)
    planned, sim = chained(sphere_robot, lead, lead.duration, rest)
    assert np.abs(sim.y[:, 0:2] - planned.position).max() < 1e-7 * whole.path_length
    np.testing.assert_allclose(sim.y[-1, 0:2], BENT[-1], atol=1e-6)
    # the rest of a lead-in that stopped part-way along its first piece rolls on along it
    middle = plan_rest(WAVY, sphere_robot, quat_to_matrix(
        plan_lead_in(WAVY, sphere_robot).sample([0.0]).quat[0]), 0.0)
    assert middle.path_length == pytest.approx(plan_waypoints(WAVY, sphere_robot).path_length)
    with pytest.raises(PlanningError, match='end of the path'):
        plan_rest(np.array([[0.0, 0.0], [0.4, 0.1]]), sphere_robot, np.eye(3),
                  np.hypot(0.4, 0.1))
    with pytest.raises(PlanningError, match='at its end'):
        plan_continuation(BENT, sphere_robot, lead.motion_at(0.5), lead.path_length)


@pytest.mark.parametrize('seed, index', [(313, 0), (313, 1), (909, 2)])
def test_goals_with_a_lead_in_end_as_without(sphere_robot, seed, index):
    """Generated robots, floors and paths (none tuned): the same outcome, time and error."""
    scenario = generate(sphere_robot, seed, index)
    results = [run_scenario(scenario, sphere_robot, planner={'final_orientation': 'free',
                                                             'lead_in': lead})
               for lead in (True, False)]
    with_lead, without = results
    assert with_lead.state == without.state == 'succeeded'
    assert abs(with_lead.time_to_end - without.time_to_end) <= 0.02 * without.time_to_end
    # (these robots' noise, lag and floors leave about a millimetre either way)
    assert with_lead.position_error < without.position_error + 5e-4
    log = '\n'.join(with_lead.log)
    assert 'executing a lead-in' in log and 'takes over from the lead-in' in log
    assert 'lead-in' not in '\n'.join(without.log)


def test_a_path_re_sent_during_the_lead_in_continues_it(sphere_robot):
    """Nav2-style updates every 0.5 s from the first: none stops the ball."""
    scenario = generate(sphere_robot, 515, 3)
    u = np.linspace(0.0, 1.0, 61)
    path = tuple(map(tuple, np.column_stack([2.5 * u, 0.3 * np.sin(2 * np.pi * u)])))
    scenario = replace(scenario, path=path, push_impulse=(0.0, 0.0), corners=False)
    once = run_scenario(scenario, sphere_robot, planner={'final_orientation': 'free'})
    resent = run_scenario(scenario, sphere_robot, planner={'final_orientation': 'free'},
                          resend=0.5)
    alone = run_scenario(scenario, sphere_robot, planner={'final_orientation': 'free',
                                                          'lead_in': False}, resend=0.5)
    assert resent.state == 'succeeded'
    assert resent.position_error < alone.position_error + 5e-4
    assert resent.continued == resent.updates > 5
    assert resent.time_to_end <= 1.05 * once.time_to_end
