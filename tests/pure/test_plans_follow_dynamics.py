"""Plans executed by the simulator's independent integrator of (2.6)+(2.7) stay on the plan.

The integrator receives only the rotor speeds (and their derivatives) that the plan commands;
it knows nothing of the curves or of (4.7). Each case checks the contact point and the
orientation along the whole plan, that the ball ends at rest, and that the momentum about the
contact point stays zero.
"""

import numpy as np
import pytest

from sphere_control.planning import plan_example, plan_waypoints, PlanOptions
from tests.pure.simhelp import quat_distance, simulate_plan

LISSAJOUS = np.stack([np.cos(np.linspace(0, 2 * np.pi, 60)) - 1.0,
                      0.5 * np.sin(np.linspace(0, 4 * np.pi, 60))], 1)
SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.0, 0.0]])
Q_FINAL = np.array([np.cos(0.4), 0.6 * np.sin(0.4), 0.0, 0.8 * np.sin(0.4)])
#: the fixed-shape law (the time-optimal one is checked below, at its own accuracy)
FIXED = PlanOptions(profile='cycloidal')


def skewed_axes(robot):
    """Return the same robot with non-orthogonal rotor axes."""
    axes = np.array([[1.0, 0.0, 0.0], [0.6, 0.8, 0.0], [0.3, 0.3, np.sqrt(1 - 0.18)]])
    return robot.replace(rotor_axes=tuple(map(tuple, axes)))


def check(plan, tol_rel=1e-8, robot=None, samples=2001, rtol=1e-13):
    tab, traj, moment = simulate_plan(plan, robot, samples=samples, rtol=rtol)
    scale = plan.path_length
    pos_err = np.abs(traj.y[:, 0:2] - tab.position).max()
    ang_err = quat_distance(traj.y[:, 2:6], tab.quat).max()
    assert pos_err < tol_rel * scale, pos_err
    assert ang_err < tol_rel * scale / plan.robot.radius, ang_err
    assert np.abs(traj.y[-1, 6:9]).max() < 1e-6, 'ball not at rest at the end'
    assert np.abs(moment).max() < 1e-7 * np.abs(tab.momentum).max()
    return tab, traj


@pytest.mark.parametrize('name', ['circle', 'slalom'])
def test_paper_examples_follow_dynamics(paper_robot, name):
    """Sec. 5.1 and 5.2: the simulated contact point traces the circle and the sinusoid."""
    check(plan_example(name, paper_robot))


@pytest.mark.parametrize('ball_curve', ['no_spin', 'great_circle'])
def test_smooth_path_follows_dynamics(sphere_robot, ball_curve):
    """A dense smooth path with k_b = k_p (no spin, k_b != 0) and with a great circle."""
    check(plan_waypoints(LISSAJOUS, sphere_robot,
                         options=PlanOptions(ball_curve=ball_curve, profile='cycloidal')))


def test_polyline_with_corners_follows_dynamics(sphere_robot):
    """A square: straight rolls and spins in place at the corners, followed exactly."""
    tab, traj = check(plan_waypoints(SQUARE, sphere_robot, options=FIXED))
    for corner in SQUARE[1:-1]:
        assert np.min(np.linalg.norm(traj.y[:, 0:2] - corner, axis=1)) < 1e-8 * 4.0


@pytest.mark.parametrize('method', ['spread', 'wound'])
def test_required_final_orientation_is_reached(sphere_robot, method):
    """Problem (3.2): with a required final orientation the ball ends in it.

    spread: one roll with the spin spread along it (no spin phase); wound: the earlier planner,
    a wound ball curve with a spin at the end.
    """
    plan = plan_waypoints(LISSAJOUS, sphere_robot, qf=Q_FINAL,
                          options=PlanOptions(profile='cycloidal', orientation_method=method))
    kinds = [p.kind for p in plan.phases]
    assert kinds == ['roll'] if method == 'spread' else kinds[-1] == 'spin_end'
    assert not plan.notes
    tab, traj = check(plan)
    assert quat_distance(traj.y[-1:, 2:6], Q_FINAL[None])[0] < 1e-7
    np.testing.assert_allclose(traj.y[-1, 0:2], LISSAJOUS[-1], atol=1e-8 * plan.path_length)


def test_required_orientation_long_path_uses_wavy_curve(sphere_robot):
    """A path longer than R (2 pi - theta) needs a wound curve on the ball; still exact."""
    pts = np.stack([np.linspace(0, 2.0, 40), 0.2 * np.sin(np.linspace(0, 2.0, 40))], 1)
    plan = plan_waypoints(pts, sphere_robot, qf=Q_FINAL,
                          options=PlanOptions(profile='cycloidal', orientation_method='wound'))
    assert plan.path_length > 2 * np.pi * sphere_robot.radius
    tab, traj = check(plan)
    assert quat_distance(traj.y[-1:, 2:6], Q_FINAL[None])[0] < 1e-7


def test_non_orthogonal_rotor_axes(sphere_robot):
    """Rotor speeds by N^-T with skewed axes still produce the planned motion."""
    robot = skewed_axes(sphere_robot)
    check(plan_waypoints(SQUARE[:3], robot, qf=Q_FINAL, options=FIXED))


@pytest.mark.parametrize('qf', [None, Q_FINAL], ids=['free', 'required'])
def test_time_optimal_plan_follows_dynamics(sphere_robot, qf):
    """A time-optimal plan (the default law), free and with a spin spread along the roll.

    Its law is the phase-plane solution smoothed by an exact convolution (C4 in time), which
    the simulator's adaptive integrator follows along the whole plan to 1e-8 of the path
    length (the fixed shapes: 1e-9 here).
    """
    plan = plan_waypoints(SQUARE[:2], sphere_robot, qf=qf)
    assert all(p.profile.name == 'topp' for p in plan.phases)
    check(plan, tol_rel=1e-8, rtol=1e-12)


def test_a_barely_long_enough_path_falls_back_and_says_so(sphere_robot):
    """A straight path 2 % longer than R theta, the contact point to move sideways.

    No spin spread reaches it; the plan is the earlier wound curve with spins in place, ends in
    the required orientation, and its one note says so (the node logs it and shows it on
    /diagnostics).
    """
    q = np.array([np.cos(0.75), np.sin(0.75), 0.0, 0.0])        # 1.5 rad about x
    length = 1.02 * 1.5 * sphere_robot.radius
    plan = plan_waypoints([[0.0, 0.0], [length, 0.0]], sphere_robot, qf=q, options=FIXED)
    assert len(plan.notes) == 1 and 'wound ball curve' in plan.notes[0]
    assert quat_distance(plan.sample([plan.duration]).quat, q[None])[0] < 1e-9
    check(plan)
