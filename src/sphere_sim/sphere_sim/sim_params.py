"""Parameter table of the simulator (node ``sphere_sim`` and tool ``sphere_simulate``).

Pure module. The robot parameters are those of :data:`sphere_common.robot.ROBOT_TABLE`: give the
simulator a second parameter file to make its "true" robot differ from the planner's.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from sphere_common.errors import ParameterError, SphereError
from sphere_common.param_table import ParamSpec
from sphere_common.robot import robot_from_flat, ROBOT_TABLE
from sphere_common.rotations import parse_quaternion
from sphere_sim.dynamics import SERVO_TIME_CONSTANT
from sphere_sim.faults import parse_faults

NODE_NAME = 'sphere_sim'

SIM_TABLE: tuple[ParamSpec, ...] = ROBOT_TABLE + (
    ParamSpec('input', 'speed', 'what the rotors receive: speed (setpoints or timed plans) '
              'or voltage [-]', kind='string', choices=('speed', 'voltage'), read_only=True),
    ParamSpec('speed_source', 'stream', 'which speed commands drive the rotors: stream '
              '(Float64MultiArray setpoints) or trajectory (JointTrajectory plans); the other '
              'is ignored [-]', kind='string', choices=('stream', 'trajectory'), read_only=True),
    ParamSpec('stream_follow', 'ideal', 'streamed speed setpoints: ideal (step, momentum '
              'conserved) or servo (first order) [-]', kind='string',
              choices=('ideal', 'servo'), read_only=True),
    ParamSpec('servo_time_constant', SERVO_TIME_CONSTANT,
              'time constant of the rotor speed servo [s]', low=1e-5, high=10.0, read_only=True),
    ParamSpec('physics_rate_hz', 1000.0, 'fixed integration rate [Hz]', low=10.0,
              high=100000.0, read_only=True),
    ParamSpec('stepper', 'compiled', 'fixed-step RK4 between events: compiled (numba) or '
              'python (the reference; the servo always uses it) [-]', kind='string',
              choices=('compiled', 'python'), read_only=True),
    ParamSpec('publish_rate_hz', 50.0, 'rate of odom and joint_states [Hz]', low=0.1,
              high=10000.0),
    ParamSpec('marker_rate_hz', 5.0, 'rate of visualisation markers, 0 for none [Hz]',
              low=0.0, high=100.0),
    ParamSpec('real_time_factor', 1.0, 'simulated seconds per wall second (with '
              'publish_clock) [-]', low=0.01, high=1000.0),
    ParamSpec('clock_rate_hz', 100.0, 'rate of /clock in sim time (nodes on sim time see the '
              'clock move in these steps; each message costs every listener CPU) [Hz]',
              low=1.0, high=10000.0),
    ParamSpec('publish_clock', True, 'own sim time and publish /clock; false: follow the node '
              'clock (wall time, or /clock from elsewhere with use_sim_time) and stamp with '
              'it, like a robot [-]', kind='bool',
              read_only=True),
    ParamSpec('lockstep_period', 0.0, 'lockstep with the commander: sim time advances at '
              'most this far past the newest streamed command, then publishes /clock and '
              'waits for the next (the planner: 1 / command_rate_hz), so that a starved '
              'commander slows sim time instead of sending late; sim time starts held at 0 '
              'for the first command; 0 runs free (needs publish_clock and streamed '
              'commands) [s]', low=0.0, high=10.0, read_only=True),
    ParamSpec('lockstep_timeout', 1.0, 'wall time the lockstep waits for a command before sim '
              'time runs free until the next (a commander that stopped streaming) [s]',
              low=1e-3, high=3600.0),
    ParamSpec('command_timeout', 0.5, 'streamed commands older than this are stale; the '
              'rotors are then ramped to zero [s]', low=0.0),
    ParamSpec('stop_ramp_time', 1.0, 'time to ramp the rotors to zero on stale commands [s]',
              low=1e-3),
    ParamSpec('initial_x', 0.0, 'initial contact point x (a change applies at the next '
              '~/reset) [m]'),
    ParamSpec('initial_y', 0.0, 'initial contact point y (a change applies at the next '
              '~/reset) [m]'),
    ParamSpec('initial_orientation', (1.0, 0.0, 0.0, 0.0),
              'initial orientation quaternion w, x, y, z, body -> odom (a change applies at '
              'the next ~/reset) [-]',
              kind='double_array', length=4, low=-1.0, high=1.0),
    ParamSpec('rolling_resistance', 0.0, 'viscous rolling resistance torque coefficient '
              '[N m s]', low=0.0),
    ParamSpec('spin_resistance', 0.0, 'viscous spin resistance torque coefficient [N m s]',
              low=0.0),
    ParamSpec('bearing_friction', 0.0, 'rotor bearing viscous friction (voltage input) '
              '[N m s]', low=0.0),
    ParamSpec('odom_noise_position', 0.0, 'std of Gaussian noise on the odometry position [m]',
              low=0.0),
    ParamSpec('odom_noise_angle', 0.0, 'std of Gaussian noise on the odometry orientation, '
              'as a rotation angle [rad]', low=0.0),
    ParamSpec('odom_noise_twist', 0.0, 'std of Gaussian noise on the odometry twist '
              '[m/s and rad/s]', low=0.0),
    ParamSpec('noise_seed', 0, 'seed of the odometry noise generator (a set restarts the '
              'generator) [-]', kind='integer', low=0),
    ParamSpec('odom_delay', 0.0, 'transport delay of odom: a reading stamped t is published '
              'at sim time t + odom_delay (+ jitter) [s]', low=0.0, high=10.0,
              read_only=True),
    ParamSpec('joint_states_delay', 0.0, 'transport delay of joint_states, as odom_delay [s]',
              low=0.0, high=10.0, read_only=True),
    ParamSpec('command_delay', 0.0, 'delay before a streamed command (speeds or voltages) '
              'takes effect (+ jitter) [s]', low=0.0, high=10.0, read_only=True),
    ParamSpec('delay_jitter', 0.0, 'width of a uniform extra delay of each delayed message '
              '(order kept; with a delay of 0 the jitter alone delays) [s]', low=0.0,
              high=10.0, read_only=True),
    ParamSpec('delay_seed', 0, 'seed of the jitter generators [-]', kind='integer', low=0,
              read_only=True),
    ParamSpec('pushes', (), 'impulsive pushes as triples t, J_x, J_y (sim time [s], impulse '
              'in odom [N s]); set while running, it replaces the pushes still to come and '
              'those whose time has passed are applied at once [-]', kind='double_array'),
    ParamSpec('rotor_faults', (), 'rotor faults, one "ROTOR KIND TIME [VALUE]" each (rotor '
              '1..3 in joint order; stuck: its speed stays at VALUE rad/s, default 0; hold: '
              'it keeps its speed; free: no motor torque, bearing friction VALUE N m s); from '
              'sim time TIME on; set while running, it replaces the list (an unlisted rotor '
              'is repaired) [-]', kind='string_array'),
    ParamSpec('joints', ('rotor_1', 'rotor_2', 'rotor_3'),
              'rotor joint names, in the order of command arrays [-]', kind='string_array',
              length=3, read_only=True),
    ParamSpec('odom_frame', 'odom', 'fixed frame of the odometry [-]', kind='string',
              read_only=True),
    ParamSpec('base_frame', 'base_link', 'body frame of the shell [-]', kind='string',
              read_only=True),
    ParamSpec('publish_tf', True, 'publish odom_frame -> base_frame on /tf with each odometry '
              '(its stamp and pose) and base_frame -> each rotor joint with each joint state; '
              "false when the robot's own driver publishes /tf [-]", kind='bool',
              read_only=True),
    ParamSpec('map_to_odom', (), 'a static map_frame -> odom_frame transform on /tf_static '
              '(x, y, yaw: [m], [m], [rad]), for goals in map_frame; empty: none [-]',
              kind='double_array', read_only=True),
    ParamSpec('map_frame', 'map', 'parent frame of map_to_odom [-]', kind='string',
              read_only=True),
)


#: Shortest servo time constant, in physics steps, that the RK4 follows (it is stable for a
#: step up to 2.79 time constants; half a step leaves a margin and a first-order accuracy).
SERVO_STEPS_MIN = 0.5


def check_sim(values: Mapping[str, Any]) -> None:
    """Cross-parameter check of the simulator's values."""
    robot_from_flat(values)
    try:
        parse_quaternion(np.asarray(values.get('initial_orientation', (1, 0, 0, 0))),
                         'initial_orientation')
    except SphereError as exc:
        raise ParameterError(str(exc)) from exc
    servo = float(values.get('servo_time_constant', SERVO_TIME_CONSTANT))
    rate = float(values.get('physics_rate_hz', 1000.0))
    if values.get('stream_follow', 'ideal') == 'servo' and servo * rate < SERVO_STEPS_MIN:
        raise ParameterError(
            f'servo_time_constant {servo:g} s is shorter than {SERVO_STEPS_MIN:g} physics steps '
            f'({SERVO_STEPS_MIN / rate:g} s at physics_rate_hz {rate:g}): the RK4 step cannot '
            f'follow it (it diverges); raise physics_rate_hz to at least '
            f'{SERVO_STEPS_MIN / servo:.0f}, or use stream_follow ideal')
    if float(values.get('lockstep_period', 0.0)) > 0.0:
        if not values.get('publish_clock', True):
            raise ParameterError('lockstep_period needs publish_clock true: the simulator can '
                                 'only hold back a sim time it owns')
        if values.get('input', 'speed') == 'speed' and \
                values.get('speed_source', 'stream') != 'stream':
            raise ParameterError('lockstep_period needs streamed commands (speed_source '
                                 'stream, or input voltage): a timed plan is not streamed')
    map_to_odom = values.get('map_to_odom', ())
    if len(map_to_odom) not in (0, 3) or not np.all(np.isfinite(map_to_odom)):
        raise ParameterError(f'map_to_odom must be empty or x, y, yaw (finite), got '
                             f'{list(map_to_odom)!r}')
    try:
        parse_faults(values.get('rotor_faults', ()))
    except SphereError as exc:
        raise ParameterError(str(exc)) from exc
    pushes = values.get('pushes', ())
    if len(pushes) % 3:
        raise ParameterError('pushes must hold triples t, J_x, J_y')
