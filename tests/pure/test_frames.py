"""Goals in other frames: the latest /tf and /tf_static transforms, composed (frames module).

Checked against transforms written as 4x4 matrices here (not the module's quaternion
composition), and through the goal executor: a goal in ``map`` is planned at the transformed
point, a goal in an unknown frame is rejected with the frame's name.
"""

import numpy as np
import pytest

from sphere_common.errors import PlanningError
from sphere_control.frames import TransformTree
from sphere_control.goal_executor import GoalPath, GoalState, Phase, TRANSFORM_TIMEOUT
from tests.pure.test_goal_executor import Harness, Q0


def _matrix(t, q):
    """4x4 homogeneous matrix of translation t and unit quaternion q (w, x, y, z)."""
    w, x, y, z = q
    rot = np.array([[w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)],
                    [2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)],
                    [2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z]])
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = rot, t
    return out


def _random_pose(rng):
    q = rng.normal(size=4)
    return rng.normal(size=3), q / np.linalg.norm(q)


def test_chains_compose_up_and_down_the_tree():
    """Chains map -> odom -> base_link and map -> dock -> tag: any frame in any other."""
    rng = np.random.default_rng(11)
    tree = TransformTree()
    edges = {('map', 'odom'): _random_pose(rng), ('odom', 'base_link'): _random_pose(rng),
             ('map', 'dock'): _random_pose(rng), ('dock', 'tag'): _random_pose(rng)}
    for (parent, child), (t, q) in edges.items():
        tree.put(parent, child, t, q * 3.0)             # (a quaternion off unit is normalised)
    m = {child: _matrix(*pose) for (_, child), pose in edges.items()}
    in_map = {'map': np.eye(4), 'odom': m['odom'], 'base_link': m['odom'] @ m['base_link'],
              'dock': m['dock'], 'tag': m['dock'] @ m['tag']}
    for target in in_map:
        for source in in_map:
            got = tree.lookup(target, source)
            want = np.linalg.inv(in_map[target]) @ in_map[source]
            np.testing.assert_allclose(_matrix(got.t, got.q), want, atol=1e-12)


def test_a_missing_or_bad_transform_is_named():
    tree = TransformTree()
    tree.put('odom', 'base_link', (0, 0, 0.15), (1, 0, 0, 0))
    with pytest.raises(PlanningError, match="no transform from frame 'map' to 'odom'.*"
                       'frames known: base_link, odom'):
        tree.lookup('odom', 'map')
    with pytest.raises(PlanningError, match='not a finite transform'):
        tree.put('map', 'odom', (np.nan, 0, 0), (1, 0, 0, 0))
    with pytest.raises(PlanningError, match='loop'):
        tree.put('base_link', 'odom', (0, 0, 0), (1, 0, 0, 0))


def test_a_goal_turns_with_its_frame_on_the_floor():
    tree = TransformTree()
    yaw = 0.7
    tree.put('map', 'odom', (2.0, -1.0, 0.0), (np.cos(-yaw / 2), 0, 0, np.sin(-yaw / 2)))
    goal = GoalPath('map', np.array([[2.0, -1.0], [3.0, -1.0]]), Q0, (3, 4))
    moved = tree.goal_in(goal, 'odom')
    assert (moved.frame_id, moved.given_frame, moved.stamp) == ('odom', 'map', (3, 4))
    np.testing.assert_allclose(moved.points, [[0.0, 0.0], [np.cos(yaw), np.sin(yaw)]],
                               atol=1e-12)
    np.testing.assert_allclose(moved.last_quat, [np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)],
                               atol=1e-12)
    tilted = TransformTree()
    tilted.put('map', 'odom', (0, 0, 0), (np.cos(0.01), np.sin(0.01), 0, 0))
    with pytest.raises(PlanningError, match="frame 'map' is tilted"):
        tilted.goal_in(goal, 'odom')


def test_the_executor_plans_a_map_goal_in_odom_or_waits_for_its_transform(sphere_robot):
    h = Harness(sphere_robot)
    h.ex.frames = TransformTree()
    h.ex.frames.put('map', 'odom', (1.0, 0.5, 0.0), (1, 0, 0, 0))
    h.odom()
    goal = h.goal([[1.0, 0.5], [1.3, 0.5]], frame='map')
    assert goal.state == GoalState.PLANNING, goal.message
    np.testing.assert_allclose(goal.point, [0.3, 0.0], atol=1e-12)
    assert goal.path.given_frame == 'map'
    # a goal sent before its transform waits for it, then is planned in odom; one whose
    # transform never comes is rejected after TRANSFORM_TIMEOUT
    early = h.goal([[2.0, 2.0], [2.2, 2.0]], frame='dock')
    assert (early.state, early.phase) == (GoalState.WAITING, Phase.TRANSFORM), early.message
    h.tick()
    h.ex.frames.put('map', 'dock', (1.0, 2.0, 0.0), (1, 0, 0, 0))
    h.tick()
    assert early.state == GoalState.PLANNING, early.message
    np.testing.assert_allclose(early.point, [2.2, 3.5], atol=1e-12)     # dock, map, odom
    never = h.goal([[0.0, 0.0], [0.1, 0.0]], frame='shelf')
    assert never.phase == Phase.TRANSFORM
    while never.active and h.now < TRANSFORM_TIMEOUT + 1.0:
        h.tick()
    assert never.state == GoalState.REJECTED and "'shelf'" in never.message
    alone = Harness(sphere_robot)                       # (no tf at all: the executor alone)
    alone.odom()
    assert 'no tf is known' in alone.goal([[0.0, 0.0], [0.1, 0.0]], frame='map').message
