"""Random scenarios around the config robot: robots, floors, sensors, pushes, paths, orientations.

Pure and seeded: scenario ``k`` of seed ``s`` is the same on every machine (numpy's PCG64 with
``SeedSequence((s, k))``), so a case is reproducible from its seed and index alone. What is
drawn (uniform unless said), around a nominal robot (the planner's, config/sphere.yaml):

- the true robot: each principal moment of inertia +-10 %, the mass +-10 %, each rotor axis
  turned up to 5 degrees about a random direction perpendicular to it;
- the rotors: a first-order servo of 0-50 ms behind a command delay of 0-20 ms (a servo under
  1 ms, the simulator's step, is ideal rotors);
- the sensors: odometry and joint states delayed 0-30 ms each, odometry noise up to 1 mm and
  0.3 degree (rotor encoders noiseless), the delays' jitter up to 5 ms;
- the floor: rolling resistance 0-0.01 N m s, spin resistance 0-0.001 N m s;
- one push: an impulse of 0.02-0.2 N s in a random direction, 1 s to 1 s + 2 s/m x the path's
  length after the goal is sent (mostly during the path, sometimes while the ball is held);
- the path from the ball's start (the origin), 0.5-2 m long in a random direction: half with
  corners (2-4 straight pieces, turns of 45-150 degrees), half smooth (a curve whose heading
  turns less than 30 degrees between its 40 points, so the planner sees no corner);
- the required final orientation: uniform on SO(3) (a uniform unit quaternion);
- the odometry and joint-states rate: 50 Hz (a study may draw it from a range).

The issue-24 ranges are the defaults of :class:`Ranges`; a study (:mod:`sphere_sweep.study`)
may give its own. A range that is a single value draws nothing, so the cases of the defaults
stay the same when a new quantity is added (drawn last).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sphere_common.robot import RobotParams
from sphere_common.rotations import quat_to_matrix, rotvec_to_quat

Vec = NDArray[np.float64]

#: A drawn servo faster than this [s] (the simulator's 1 ms step) is simulated as ideal rotors.
SERVO_IDEAL = 0.001


@dataclass(frozen=True)
class Ranges:
    """Half-widths and upper bounds of what is drawn (SI units, angles in radians)."""

    inertia: float = 0.10                 #: relative, per principal moment
    mass: float = 0.10                    #: relative
    axis_angle: float = math.radians(5.0)
    servo: float = 0.050                  #: largest servo time constant [s]
    command_delay: float = 0.020          #: [s]
    odom_delay: float = 0.030             #: [s]
    joint_states_delay: float = 0.030     #: [s]
    jitter: float = 0.005                 #: [s]
    rolling_resistance: float = 0.01      #: [N m s]
    spin_resistance: float = 0.001        #: [N m s]
    noise_position: float = 0.001         #: [m]
    noise_angle: float = math.radians(0.3)
    push: tuple[float, float] = (0.02, 0.2)     #: impulse magnitude [N s]
    length: tuple[float, float] = (0.5, 2.0)    #: path length [m]
    corner_share: float = 0.5
    publish_rate: tuple[float, float] = (50.0, 50.0)    #: odometry and joint states [Hz]


@dataclass(frozen=True)
class Scenario:
    """One generated case: the true robot and its world, and the goal.

    ``robot`` is what the simulator runs; the planner keeps its own (nominal) parameters.
    """

    seed: int
    index: int
    robot: RobotParams
    servo_time_constant: float        #: [s]; 0: the rotors follow each setpoint at once
    command_delay: float              #: [s]
    odom_delay: float                 #: [s]
    joint_states_delay: float         #: [s]
    delay_jitter: float               #: [s]
    rolling_resistance: float         #: [N m s]
    spin_resistance: float            #: [N m s]
    odom_noise_position: float        #: [m]
    odom_noise_angle: float           #: [rad]
    push_after: float                 #: push time after the goal is sent [s]
    push_impulse: tuple[float, float]  #: [N s] in the odometry frame
    corners: bool
    path: tuple[tuple[float, float], ...]
    orientation: tuple[float, float, float, float]   #: required final (w, x, y, z)
    publish_rate: float = 50.0        #: odometry and joint states [Hz]

    @property
    def path_array(self) -> Vec:
        return np.array(self.path, dtype=float)

    @property
    def length(self) -> float:
        return float(np.sum(np.linalg.norm(np.diff(self.path_array, axis=0), axis=1)))

    def sim_parameters(self, goal_sent: float) -> dict[str, Any]:
        """Return the simulator's parameters for this case (``goal_sent``: the goal's sim time).

        The robot's ``robot.*`` values, the servo, delays, floor, noise (seeded by the case)
        and the push at ``goal_sent + push_after``.
        """
        r = self.robot
        out: dict[str, Any] = {
            'robot.radius': r.radius, 'robot.mass': r.mass, 'robot.inertia': list(r.inertia),
            'robot.rotor_inertia': r.rotor_inertia,
            'robot.rotor_axes': [float(c) for n in r.rotor_axes for c in n],
            'robot.rotor_speed_limit': r.rotor_speed_limit,
            'robot.voltage_limit': r.voltage_limit, 'robot.c_u': r.c_u, 'robot.c_v': r.c_v,
            'stream_follow': 'servo' if self.servo_time_constant > 0 else 'ideal',
            'command_delay': self.command_delay, 'odom_delay': self.odom_delay,
            'joint_states_delay': self.joint_states_delay, 'delay_jitter': self.delay_jitter,
            'rolling_resistance': self.rolling_resistance,
            'spin_resistance': self.spin_resistance,
            'odom_noise_position': self.odom_noise_position,
            'odom_noise_angle': self.odom_noise_angle,
            'noise_seed': self.index + 1, 'delay_seed': self.index + 1,
            'publish_rate_hz': self.publish_rate,
            'pushes': [goal_sent + self.push_after, *self.push_impulse]}
        if self.servo_time_constant > 0:
            out['servo_time_constant'] = self.servo_time_constant
        return out

    def summary(self) -> dict[str, Any]:
        """Flat, JSON-friendly description (one row of a study's table)."""
        d = asdict(self)
        robot = d.pop('robot')
        d.pop('path')
        d.update({'mass': robot['mass'], 'inertia': list(robot['inertia']),
                  'length': self.length, 'waypoints': len(self.path)})
        return d


def _turned(n: Vec, angle: float, rng: np.random.Generator) -> Vec:
    """``n`` turned by ``angle`` about a random direction perpendicular to it."""
    a = rng.normal(size=3)
    a -= n * (a @ n)
    a /= np.linalg.norm(a)
    return quat_to_matrix(rotvec_to_quat(angle * a)) @ n


def _corner_path(length: float, rng: np.random.Generator) -> Vec:
    pieces = int(rng.integers(2, 5))
    share = rng.dirichlet(np.full(pieces, 2.0))
    share = 0.15 / pieces + (1.0 - 0.15) * share          # no piece shorter than 5 %
    heading = rng.uniform(-math.pi, math.pi)
    points = [np.zeros(2)]
    for k, s in enumerate(share):
        if k:
            heading += rng.choice([-1.0, 1.0]) * rng.uniform(math.radians(45), math.radians(150))
        points.append(points[-1] + s * length * np.array([math.cos(heading), math.sin(heading)]))
    return np.array(points)


def _smooth_path(length: float, rng: np.random.Generator, points: int = 40) -> Vec:
    # heading(s) = h0 + a s + b sin(2 pi f s / L + phi): at most 25 degrees between points
    h0 = rng.uniform(-math.pi, math.pi)
    total = rng.uniform(-math.pi, math.pi)                 # net turn over the path
    wiggle, f, phi = rng.uniform(0.0, 1.0), rng.uniform(0.5, 2.0), rng.uniform(0, 2 * math.pi)
    s = np.linspace(0.0, 1.0, points)
    heading = h0 + total * s + wiggle * np.sin(2 * math.pi * f * s + phi)
    step = np.abs(np.diff(heading)).max()
    limit = math.radians(25.0)
    if step > limit:
        heading = h0 + (heading - h0) * (limit / step)
    ds = length / (points - 1)
    d = np.column_stack([np.cos(heading[:-1]), np.sin(heading[:-1])]) * ds
    return np.vstack([np.zeros(2), np.cumsum(d, axis=0)])


def uniform_quaternion(rng: np.random.Generator) -> Vec:
    """Return a unit quaternion (w >= 0) of a rotation uniform on SO(3)."""
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def generate(nominal: RobotParams, seed: int, index: int,
             ranges: Ranges = Ranges()) -> Scenario:
    """Scenario ``index`` of the study seeded ``seed`` (pure: the same on every machine)."""
    rng = np.random.default_rng(np.random.SeedSequence((int(seed), int(index))))
    g = ranges
    inertia = tuple(float(i * (1.0 + rng.uniform(-g.inertia, g.inertia)))
                    for i in nominal.inertia)
    mass = float(nominal.mass * (1.0 + rng.uniform(-g.mass, g.mass)))
    axes = tuple(tuple(float(c) for c in _turned(
        np.asarray(n, dtype=float), rng.uniform(0.0, g.axis_angle), rng))
        for n in nominal.rotor_axes)
    robot = replace(nominal, inertia=inertia, mass=mass, rotor_axes=axes)
    servo = float(rng.uniform(0.0, g.servo))
    if servo < SERVO_IDEAL:
        servo = 0.0     # faster than the simulator's step: ideal rotors (it would diverge)
    delays = [float(rng.uniform(0.0, x)) for x in (g.command_delay, g.odom_delay,
                                                   g.joint_states_delay, g.jitter)]
    floor = (float(rng.uniform(0.0, g.rolling_resistance)),
             float(rng.uniform(0.0, g.spin_resistance)))
    noise = (float(rng.uniform(0.0, g.noise_position)), float(rng.uniform(0.0, g.noise_angle)))
    length = float(rng.uniform(*g.length))
    corners = bool(rng.random() < g.corner_share)
    path = _corner_path(length, rng) if corners else _smooth_path(length, rng)
    direction = rng.uniform(-math.pi, math.pi)
    impulse = rng.uniform(*g.push) * np.array([math.cos(direction), math.sin(direction)])
    push_after = float(rng.uniform(1.0, 1.0 + 2.0 * length))
    q = uniform_quaternion(rng)
    low, high = g.publish_rate
    rate = float(rng.uniform(low, high)) if high > low else float(low)
    return Scenario(int(seed), int(index), robot, servo, *delays, *floor, *noise, push_after,
                    (float(impulse[0]), float(impulse[1])), corners,
                    tuple((float(x), float(y)) for x, y in path),
                    tuple(float(c) for c in q), rate)


def generate_many(nominal: RobotParams, seed: int, count: int,
                  ranges: Ranges = Ranges()) -> list[Scenario]:
    return [generate(nominal, seed, k, ranges) for k in range(count)]
