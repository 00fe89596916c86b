"""The tracker's reference: the plan through exact samples on a grid and splines between them.

Against the exact plan (Plan.sample) at random plan times and at every phase boundary, for
free and required-orientation plans of generated paths (with corners and smooth): the
interpolation error is far below anything the odometry resolves. Also: the grid is built a
chunk at a time and bounded, and let go when the plan is over.
"""

import numpy as np
import pytest

from sphere_common.rotations import angle_between
from sphere_control.feedback import Gains, Tracker
from sphere_control.planning import plan_waypoints
from sphere_control.reference import DenseReference, KEPT
from sphere_harness.robots import load_robot
from sphere_harness.scenarios import generate

ROBOT = load_robot('sphere')


@pytest.mark.parametrize('index', [0, 1, 3])
@pytest.mark.parametrize('required', [False, True])
def test_the_reference_is_the_plan_to_far_below_the_odometry(index, required):
    s = generate(ROBOT, 31, index)
    plan = plan_waypoints(s.path_array, ROBOT, qf=np.array(s.orientation) if required
                          else None)
    ref = DenseReference(plan)
    rng = np.random.default_rng(index)
    t = np.concatenate([np.sort(rng.uniform(0.0, plan.duration, 300)), plan.starts,
                        plan.starts + 1e-9, [plan.duration, plan.duration + 1.0, -1.0]])
    exact = plan.sample(t)
    got = [ref.sample(np.array([x])) for x in t]      # one at a time, as the tracker asks
    position = max(np.linalg.norm(g.position[0] - exact.position[i]) for i, g in enumerate(got))
    angle = max(angle_between(g.quat[0], exact.quat[i]) for i, g in enumerate(got))
    omega = max(np.linalg.norm(g.omega[0] - exact.omega[i]) for i, g in enumerate(got))
    domega = max(np.linalg.norm(g.domega[0] - exact.domega[i]) for i, g in enumerate(got))
    assert position < 1e-9 and angle < 1e-8, (position, angle)
    assert omega < 1e-5 * np.abs(exact.omega).max(), omega
    assert domega < 1e-3 * np.abs(exact.domega).max(), domega
    assert all(g.quat[0, 0] >= 0.0 for g in got)
    # several rows at once: the same as one by one (but the first read, which is exact:
    # a plan's first command does not wait for a chunk of grid)
    many = ref.sample(t[:50])
    assert np.array_equal(many.position[1:], np.vstack([g.position for g in got[1:50]]))
    assert np.array_equal(got[0].position[0], exact.position[0])
    assert len(ref._chunks) <= KEPT


def test_a_tracker_reads_the_grid_and_lets_it_go_when_the_ball_is_held():
    s = generate(ROBOT, 31, 2)
    plan = plan_waypoints(s.path_array, ROBOT)
    tracker = Tracker(plan, 0.0, 0.01, Gains())
    for tau in np.arange(0.0, plan.duration, 0.01):
        tracker._sample(np.array([tau, tau + 0.005]))
    built = tracker.dense.evaluations
    # a chunk of 0.25 s at a time: a few exact evaluations per second of plan, not one per tick
    assert 0 < built <= 6 * plan.duration + 2 * len(plan.phases), built
    assert tracker.dense._chunks
    tracker.hold_still(True)
    assert not tracker.dense._chunks
