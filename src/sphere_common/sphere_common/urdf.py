"""The robot model: a URDF of the ball and its three rotors, from the robot's parameters (pure).

Generated, never written by hand: the shell (radius R, mass m, the shell's inertia
I - i N^T N) is the link ``base_frame`` at the ball's centre (where the odometry puts
``base_link``, REP 105); each rotor k is a link named after its joint, on a continuous joint
about its configured axis n_k (the rows of N), its frame at :data:`ROTOR_OFFSET` R along n_k
so that the three discs can be told apart. Six coloured dots on the shell (red, green, blue
on +x, +y, +z of the body; dark on the opposite side) show the ball roll and spin; a notch on
each rotor's rim shows it turn.

:func:`rotor_transform` is the pose of a rotor's frame in the body frame at a rotor angle: what
the simulator publishes on /tf for ``base_frame -> joint`` (the joint's origin, then the
rotation by the angle about n_k, as robot_state_publisher composes a continuous joint).
"""

from __future__ import annotations

from typing import Sequence
from xml.sax.saxutils import quoteattr

import numpy as np

from sphere_common.robot import RobotParams
from sphere_common.rotations import rotvec_to_quat

#: Distance of a rotor's frame from the ball's centre along its axis, as a fraction of R.
ROTOR_OFFSET = 0.45
#: Rotor disc radius and thickness, as fractions of R (drawing only).
ROTOR_RADIUS, ROTOR_LENGTH = 0.22, 0.05
#: Dot radius on the shell, as a fraction of R.
DOT_RADIUS = 0.12
#: Dots on the shell: body direction, material.
DOTS = (((1, 0, 0), 'red'), ((0, 1, 0), 'green'), ((0, 0, 1), 'blue'),
        ((-1, 0, 0), 'dark_red'), ((0, -1, 0), 'dark_green'), ((0, 0, -1), 'dark_blue'))
MATERIALS = {'shell': (0.85, 0.85, 0.9, 0.35), 'rotor': (0.25, 0.25, 0.28, 1.0),
             'notch': (1.0, 0.8, 0.1, 1.0), 'red': (0.9, 0.1, 0.1, 1.0),
             'green': (0.1, 0.75, 0.1, 1.0), 'blue': (0.1, 0.2, 0.9, 1.0),
             'dark_red': (0.4, 0.05, 0.05, 1.0), 'dark_green': (0.05, 0.3, 0.05, 1.0),
             'dark_blue': (0.05, 0.08, 0.4, 1.0)}


def rpy_of_z_to(n: Sequence[float]) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw of a rotation that takes the z axis to the unit vector ``n``.

    R = Rz(yaw) Ry(pitch) (roll 0) maps e_z to (cos yaw sin pitch, sin yaw sin pitch, cos
    pitch): a cylinder, whose axis is its frame's z, then lies along n.
    """
    x, y, z = (float(v) for v in n)
    return 0.0, float(np.arctan2(np.hypot(x, y), z)), float(np.arctan2(y, x))


def rotor_origin(robot: RobotParams, k: int) -> np.ndarray:
    """Return the origin of rotor k's frame in the body frame [m]."""
    return ROTOR_OFFSET * robot.radius * robot.N[k]


def rotor_transform(robot: RobotParams, k: int, angle: float) -> tuple[np.ndarray, np.ndarray]:
    """Return (translation [m], unit quaternion w, x, y, z) of rotor k's frame in the body frame.

    :param angle: the rotor's angle about n_k [rad] (joint_states position).
    """
    return rotor_origin(robot, k), rotvec_to_quat(float(angle) * robot.N[k])


def _f(v: float) -> str:
    return repr(float(v))


def _vec(values: Sequence[float]) -> str:
    return ' '.join(_f(v) for v in values)


def _visual(geometry: str, material: str, xyz: Sequence[float] = (0, 0, 0),
            rpy: Sequence[float] = (0, 0, 0)) -> str:
    return (f'    <visual>\n      <origin xyz="{_vec(xyz)}" rpy="{_vec(rpy)}"/>\n'
            f'      <geometry>{geometry}</geometry>\n'
            f'      <material name="{material}"/>\n    </visual>\n')


def _inertial(mass: float, inertia: np.ndarray) -> str:
    i = inertia
    return (f'    <inertial>\n      <origin xyz="0 0 0" rpy="0 0 0"/>\n'
            f'      <mass value="{_f(mass)}"/>\n'
            f'      <inertia ixx="{_f(i[0, 0])}" ixy="{_f(i[0, 1])}" ixz="{_f(i[0, 2])}" '
            f'iyy="{_f(i[1, 1])}" iyz="{_f(i[1, 2])}" izz="{_f(i[2, 2])}"/>\n    </inertial>\n')


def robot_urdf(robot: RobotParams, joints: Sequence[str], base_frame: str = 'base_link',
               name: str = 'sphere') -> str:
    """Return the URDF (XML text) of ``robot``.

    :param joints: the three rotor joints' names (also their links' and frames' names).
    :param base_frame: the shell's link (the odometry's child frame).
    :param name: the robot's name.
    """
    if len(joints) != 3 or len(set(joints)) != 3 or base_frame in joints:
        raise ValueError(f'three distinct rotor joint names other than {base_frame!r} are '
                         f'needed, got {list(joints)!r}')
    R, N, i = robot.radius, robot.N, robot.rotor_inertia
    out = [f'<?xml version="1.0"?>\n<robot name={quoteattr(name)}>\n']
    out += [f'  <material name="{m}"><color rgba="{_vec(c)}"/></material>\n'
            for m, c in MATERIALS.items()]
    shell = robot.I - i * N.T @ N
    out.append(f'  <link name={quoteattr(base_frame)}>\n')
    out.append(_visual(f'<sphere radius="{_f(R)}"/>', 'shell'))
    for direction, material in DOTS:
        out.append(_visual(f'<sphere radius="{_f(DOT_RADIUS * R)}"/>', material,
                           xyz=np.asarray(direction, dtype=float) * R))
    out.append(f'    <collision>\n      <geometry><sphere radius="{_f(R)}"/></geometry>\n'
               f'    </collision>\n')
    out.append(_inertial(robot.mass, shell))
    out.append('  </link>\n')
    disc = f'<cylinder radius="{_f(ROTOR_RADIUS * R)}" length="{_f(ROTOR_LENGTH * R)}"/>'
    notch = f'<box size="{_vec([0.06 * R, 0.06 * R, 1.6 * ROTOR_LENGTH * R])}"/>'
    for k, joint in enumerate(joints):
        n = N[k]
        rpy = rpy_of_z_to(n)
        # a direction across the axis for the notch on the rim
        across = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
        across /= np.linalg.norm(across)
        # a thin disc about its axis: i; across: i / 2 (the model knows only i)
        axes = np.stack([across, np.cross(n, across), n])
        inertia = axes.T @ np.diag([i / 2, i / 2, i]) @ axes
        out.append(f'  <link name={quoteattr(joint)}>\n')
        out.append(_visual(disc, 'rotor', rpy=rpy))
        out.append(_visual(notch, 'notch', xyz=across * ROTOR_RADIUS * R, rpy=rpy))
        out.append(_inertial(1e-6 * robot.mass, inertia))
        out.append('  </link>\n')
        out.append(f'  <joint name={quoteattr(joint)} type="continuous">\n'
                   f'    <parent link={quoteattr(base_frame)}/>\n'
                   f'    <child link={quoteattr(joint)}/>\n'
                   f'    <origin xyz="{_vec(rotor_origin(robot, k))}" rpy="0 0 0"/>\n'
                   f'    <axis xyz="{_vec(n)}"/>\n  </joint>\n')
    out.append('</robot>\n')
    return ''.join(out)
