"""The final reorientation maneuver (sphere_control.reorientation): exact, small, and physical."""

import math

import numpy as np
import pytest

from sphere_common.rotations import angle_between, quat_multiply, quat_to_matrix, rot_z
from sphere_common.rotations import rotvec_to_quat
from sphere_control.planning import PlanOptions
from sphere_control.reorientation import decompose, plan_reorientation, rot_about
from sphere_control.reorientation import turn_angle, zxz_angles
from tests.pure.simhelp import quat_distance, simulate_plan


def _random_rotations(n, seed, scale=None):
    rng = np.random.default_rng(seed)
    if scale is None:           # uniform on SO(3)
        q = rng.normal(size=(n, 4))
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        return [quat_to_matrix(x) for x in q]
    return [quat_to_matrix(rotvec_to_quat(rng.normal(0.0, scale, 3))) for _ in range(n)]


@pytest.mark.parametrize('scale', [None, 0.01, 1e-5])
def test_the_four_phases_compose_to_any_correction(scale):
    """R_z(psi) R_a(-alpha) R_z(phi) R_a(alpha) is the correction, for every rotation."""
    for c in _random_rotations(400, 8, scale):
        eta, alpha, psi, phi = decompose(c)
        a = np.array([math.cos(eta), math.sin(eta), 0.0])
        m = rot_z(psi) @ rot_about(a, -alpha) @ rot_z(phi) @ rot_about(a, alpha)
        np.testing.assert_allclose(m, c, atol=1e-12)
        # the tilt: sin(theta / 2) = sin(alpha) sin(phi / 2)
        theta = zxz_angles(c)[1]
        assert math.sin(theta / 2) == pytest.approx(math.sin(alpha) * math.sin(phi / 2),
                                                    abs=1e-12)
        assert theta <= phi + 1e-9 and phi <= math.pi


def test_zxz_angles_round_trip():
    for m in _random_rotations(300, 2):
        a, b, c = zxz_angles(m)
        rx = rot_about(np.array([1.0, 0.0, 0.0]), b)
        np.testing.assert_allclose(rot_z(a) @ rx @ rot_z(c), m, atol=1e-12)
    np.testing.assert_allclose(rot_z(zxz_angles(rot_z(0.7))[0]), rot_z(0.7), atol=1e-15)


def test_the_spin_grows_like_the_square_root_of_the_tilt():
    """Small corrections are small maneuvers: phi = sqrt(2 theta), rolls ~ R sqrt(theta / 2)."""
    for theta in (1e-4, 1e-3, 1e-2, 0.1):
        assert turn_angle(theta) == pytest.approx(math.sqrt(2 * theta))
    assert 3.0 <= turn_angle(3.0) <= math.pi and turn_angle(3.1416) == math.pi


@pytest.mark.parametrize('degrees', [0.6, 4.0, 25.0, 170.0])
def test_the_plan_ends_in_the_required_pose_and_the_dynamics_follow_it(sphere_robot, degrees):
    """Planned from a ball 0.7 mm off the goal: rolls to the point and into the orientation.

    The plan ends at the goal's point in the required orientation to round-off, its excursion
    scales with the error, and the full ball-and-rotor dynamics (an adaptive integrator that
    shares no code with the planner) driven by its rotor speeds end there too.
    """
    rng = np.random.default_rng(int(degrees * 10))
    q_m = rng.normal(size=4)
    q_m /= np.linalg.norm(q_m)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    q_f = quat_multiply(rotvec_to_quat(math.radians(degrees) * axis), q_m)
    point = np.array([0.4, -0.2])
    start = point + [0.0005, -0.0005]
    plan = plan_reorientation(start, q_m, point, q_f, sphere_robot, PlanOptions())
    end = plan.sample(np.array([plan.duration]))
    assert angle_between(end.quat[0], q_f) < 1e-10
    assert np.linalg.norm(end.position[0] - point) < 1e-12
    tab = plan.sample(plan.times(0.005))
    excursion = np.linalg.norm(tab.position - point, axis=1).max()
    tilt = zxz_angles(quat_to_matrix(q_f) @ quat_to_matrix(q_m).T)[1]
    # two rolls of alpha R out and back (alpha from the tilt), the 0.7 mm approach
    assert excursion <= sphere_robot.radius * max(tilt, math.sqrt(tilt)) + 1e-3
    tab, traj, _ = simulate_plan(plan, samples=801, rtol=1e-11)
    assert np.linalg.norm(traj.y[-1, 0:2] - point) < 1e-7
    assert quat_distance(traj.y[-1:, 2:6], q_f[None])[0] < 1e-7
    assert np.abs(traj.y[-1, 6:9]).max() < 1e-6        # at rest


def test_a_heading_error_alone_is_a_spin_in_place(sphere_robot):
    q_m = np.array([1.0, 0.0, 0.0, 0.0])
    q_f = rotvec_to_quat(np.array([0.0, 0.0, 0.3]))
    plan = plan_reorientation([0.0, 0.0], q_m, [0.0, 0.0], q_f, sphere_robot, PlanOptions())
    assert [p.kind for p in plan.phases] == ['spin_end']
    assert np.abs(plan.sample(plan.times(0.01)).position).max() == 0.0


def test_a_minimum_duration_slows_the_same_maneuver(sphere_robot):
    q_m = np.array([1.0, 0.0, 0.0, 0.0])
    q_f = rotvec_to_quat(np.array([0.02, -0.01, 0.05]))
    fast = plan_reorientation([0.0, 0.0], q_m, [0.0, 0.0], q_f, sphere_robot, PlanOptions())
    slow = plan_reorientation([0.0, 0.0], q_m, [0.0, 0.0], q_f, sphere_robot, PlanOptions(),
                              min_duration=3 * fast.duration)
    assert slow.duration == pytest.approx(3 * fast.duration)
    np.testing.assert_allclose(slow.sample(np.array([slow.duration])).quat,
                               fast.sample(np.array([fast.duration])).quat, atol=1e-12)
