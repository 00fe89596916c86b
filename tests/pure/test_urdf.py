"""The robot model: the URDF generated from the robot's parameters, read by an independent parser.

yourdfpy (PyPI) parses the text and computes the rotor frames by its own forward kinematics;
they must equal what the simulator publishes on /tf (``urdf.rotor_transform``) and the
configured rotor axes.
"""

import io

import numpy as np
import pytest

from sphere_common.robot import RobotParams
from sphere_common.rotations import quat_to_matrix
from sphere_common.urdf import robot_urdf, rotor_transform, rpy_of_z_to

yourdfpy = pytest.importorskip('yourdfpy', reason='the URDF parser (make venv installs it)')
JOINTS = ['rotor_1', 'rotor_2', 'rotor_3']


def _turned_robot():
    """Rotor axes a few degrees off the body axes (as a built robot's are)."""
    axes = np.array([[1.0, 0.05, -0.02], [0.03, 1.0, 0.04], [-0.04, 0.02, 1.0]])
    axes /= np.linalg.norm(axes, axis=1)[:, None]
    return RobotParams(radius=0.11, mass=1.9, inertia=(0.0118, 0.0131, 0.0152),
                       rotor_inertia=1.2e-4, rotor_axes=tuple(map(tuple, axes)))


def _origin(rpy):
    from lxml import etree
    return etree.fromstring(f'<origin xyz="0 0 0" rpy="{rpy}"/>')


def _load(text):
    return yourdfpy.URDF.load(io.StringIO(text), build_scene_graph=True, load_meshes=False)


@pytest.mark.parametrize('robot', ['config', 'turned'])
def test_the_urdf_has_the_configs_rotor_axes_and_the_published_frames(robot, sphere_robot):
    robot = sphere_robot if robot == 'config' else _turned_robot()
    model = _load(robot_urdf(robot, JOINTS))
    assert [j.name for j in model.robot.joints] == JOINTS
    for k, joint in enumerate(model.robot.joints):
        assert joint.type == 'continuous' and joint.parent == 'base_link'
        np.testing.assert_allclose(joint.axis, robot.N[k], rtol=0, atol=1e-15)
    rng = np.random.default_rng(3)
    for _ in range(5):
        angles = rng.uniform(-2000.0, 2000.0, 3)       # (rotor angles grow without bound)
        model.update_cfg(dict(zip(JOINTS, angles)))
        for k, name in enumerate(JOINTS):
            frame = model.get_transform(name, 'base_link')
            t, q = rotor_transform(robot, k, angles[k])
            np.testing.assert_allclose(frame[:3, 3], t, rtol=0, atol=1e-15)
            np.testing.assert_allclose(frame[:3, :3], quat_to_matrix(q), rtol=0, atol=1e-12)
            # the rotor turns about its own axis: n_k is fixed by its frame's rotation
            np.testing.assert_allclose(frame[:3, :3] @ robot.N[k], robot.N[k], atol=1e-12)


def test_the_shell_carries_the_mass_and_the_inertia_the_rotors_leave(sphere_robot):
    model = _load(robot_urdf(sphere_robot, JOINTS))
    shell = model.link_map['base_link']
    assert shell.inertial.mass == pytest.approx(sphere_robot.mass, rel=1e-15)
    i, N = sphere_robot.rotor_inertia, sphere_robot.N
    np.testing.assert_allclose(shell.inertial.inertia, sphere_robot.I - i * N.T @ N,
                               rtol=1e-15, atol=1e-18)
    assert shell.visuals[0].geometry.sphere.radius == sphere_robot.radius
    assert len(shell.visuals) == 7                      # the shell and six dots
    for k, name in enumerate(JOINTS):
        disc = model.link_map[name].visuals[0]
        # the disc's axis (its origin's z) lies along n_k
        np.testing.assert_allclose(disc.origin[:3, 2], sphere_robot.N[k], atol=1e-12)


def test_rpy_takes_z_to_any_direction():
    rng = np.random.default_rng(8)
    for n in list(rng.normal(size=(50, 3))) + [np.array([0, 0, 1.0]), np.array([0, 0, -1.0])]:
        n = n / np.linalg.norm(n)
        rpy = ' '.join(repr(a) for a in rpy_of_z_to(n))
        # (the parser's convention for an origin's rpy)
        frame = yourdfpy.URDF._parse_origin(_origin(rpy))
        np.testing.assert_allclose(frame[:3, :3] @ [0.0, 0.0, 1.0], n, atol=1e-12)


def test_bad_joint_names_are_refused(sphere_robot):
    for joints in (['a', 'b'], ['a', 'a', 'b'], ['base_link', 'b', 'c']):
        with pytest.raises(ValueError, match='three distinct rotor joint names'):
            robot_urdf(sphere_robot, joints)
