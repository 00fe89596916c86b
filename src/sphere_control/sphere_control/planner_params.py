"""Parameter table of the planner (node ``sphere_planner`` and tool ``sphere_plan``).

Pure module: the same table drives the ROS descriptors, the validation callback, ``--help``,
the README and the test that every ``config/*.yaml`` matches it.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from sphere_common.errors import ParameterError
from sphere_common.param_table import ParamSpec
from sphere_common.robot import robot_from_flat, ROBOT_TABLE
from sphere_control.curves.waypoints import CORNER_TOLERANCE, PATH_MODES
from sphere_control.motor import MOTOR_LAWS
from sphere_control.planning import BALL_CURVES, ORIENTATION_METHODS, PlanOptions
from sphere_control.timing import PROFILES

NODE_NAME = 'sphere_planner'

PLANNER_TABLE: tuple[ParamSpec, ...] = ROBOT_TABLE + (
    ParamSpec('final_orientation', 'free',
              'free: any final orientation; path: the last pose orientation is required [-]',
              kind='string', choices=('free', 'path')),
    ParamSpec('duration', 0.0, 'plan duration, 0 for the shortest feasible [s]', low=0.0),
    ParamSpec('ball_curve', 'no_spin',
              'ball curve for a free final orientation: no_spin (k_b = k_p) or great_circle '
              '[-]', kind='string', choices=BALL_CURVES),
    ParamSpec('path_mode', 'auto', 'auto: corners by angle (the ball stops and turns there); '
              'smooth: one spline; corners: polyline; rounded: the corners of auto cut within '
              'corner_tolerance, passed without stopping [-]', kind='string',
              choices=PATH_MODES),
    ParamSpec('corner_angle_deg', 30.0, 'turning angle that makes a corner in auto and rounded '
              'modes [deg]', low=1e-6, high=180.0),
    ParamSpec('corner_tolerance', CORNER_TOLERANCE, 'path mode rounded: how far the path may '
              'pass from a corner waypoint [m]', low=1e-6, high=10.0),
    ParamSpec('profile', 'topp', 'law of motion of each phase: topp (time-optimal under the '
              'limits) or a fixed shape, cycloidal or sin2 (the paper) [-]', kind='string',
              choices=PROFILES),
    ParamSpec('orientation_method', 'spread', 'how a required final orientation is reached: '
              'spread (a spin spread along the roll) or wound (a wound ball curve with spins '
              'in place, the earlier planner) [-]', kind='string',
              choices=ORIENTATION_METHODS),
    ParamSpec('motor_law', 'exact', "voltage law: exact (with i N Omega') or paper [-]",
              kind='string', choices=MOTOR_LAWS),
    ParamSpec('command_rate_hz', 100.0, 'rate of streamed rotor commands (fixed at start-up: '
              'the closed loop is tuned to its period) [Hz]', low=1.0, high=10000.0,
              read_only=True),
    ParamSpec('trajectory_rate_hz', 1000.0, 'sample rate of the published JointTrajectory '
              '(cubic Hermite between samples: 1 kHz keeps tracking error near 1e-9 of the '
              'path length) [Hz]', low=1.0, high=100000.0),
    ParamSpec('joints', ('rotor_1', 'rotor_2', 'rotor_3'),
              'rotor joint names, in the order of the command arrays [-]',
              kind='string_array', length=3, read_only=True),
    ParamSpec('frame_id', 'odom', 'fixed frame of goal paths and odometry [-]', kind='string',
              read_only=True),
    ParamSpec('follow_odometry_clock', True, 'switch use_sim_time to the time base the '
              'odometry is stamped in (/clock or wall time) when they disagree; false: refuse '
              'goals until they agree [-]', kind='bool'),
    ParamSpec('clock_tolerance', 1.0, 'largest difference between an odometry stamp and the '
              'node clock that counts as the same time base [s]', low=1e-3),
    ParamSpec('odom_timeout', 0.5, 'odometry older than this while executing aborts [s]',
              low=0.0),
    ParamSpec('max_waypoints', 100000, 'longest goal path accepted [-]', kind='integer',
              low=2, high=10000000),
    ParamSpec('mode', 'closed_loop', 'open_loop: stream the plan; closed_loop: track it from '
              'odometry and joint_states (the simulator must follow the stream) [-]',
              kind='string', choices=('open_loop', 'closed_loop')),
    ParamSpec('feedback.position_gain', 4.0, 'closed loop: contact-point error to rolling '
              'speed k_p [1/s]', low=0.0, high=1000.0),
    ParamSpec('feedback.integral_gain', 4.0, 'closed loop: integral gain k_i [1/s^2] (k_p^2 / '
              '4: critically damped)', low=0.0, high=1000.0),
    ParamSpec('feedback.heading_gain', 2.0, 'closed loop: heading error to spin rate k_psi '
              '[1/s]', low=0.0, high=1000.0),
    ParamSpec('feedback.max_correction', 0.3, 'closed loop: largest correction speed [m/s]',
              low=0.0),
    ParamSpec('feedback.orientation_gain', 2.0, 'closed loop, required final orientation: '
              'predicted final orientation error to spin rate k_o [1/s]', low=0.0, high=1000.0),
    ParamSpec('feedback.rotor_time_constant', 0.0, 'closed loop: time constant of the '
              "rotors' first-order speed servo as the user states it (0: the rotors follow a "
              'command at once); the commands lead by it, and by the estimate once there is '
              'one (see rotor_estimation) [s]', low=0.0, high=1.0),
    ParamSpec('feedback.rotor_delay', 0.0, 'closed loop: delay before a command reaches the '
              'rotors, as the user states it; the commands lead by it (and by the estimate) '
              '[s]', low=0.0, high=1.0),
    ParamSpec('feedback.inertia_tolerance', 0.03, 'closed loop: how far (a share of the '
              "config's values) the ball's inertia and m R^2 estimated from odometry and joint "
              'states (~/ball_estimate) may differ from robot.inertia and robot.mass before '
              "the log says so; the plans keep the config's [-]", low=0.0, high=1.0),
    ParamSpec('feedback.reserve', 0.2, 'closed loop: share of the rotor speed and voltage '
              'limits a plan leaves to the feedback, at least (a precise ball estimate and the '
              'floor may raise it for a goal, up to 0.5: sphere_control.reserve) [-]',
              low=0.0, high=0.9),
    ParamSpec('orientation_tolerance_deg', 0.5, 'closed loop, required final orientation: '
              'largest final orientation error; beyond it up to five corrections (a '
              'reorientation maneuver from the pose averaged at rest) follow [deg]',
              low=0.0, high=180.0),
    ParamSpec('settle_time', 3.0, 'closed loop: longest hold after the plan for the goal '
              'tolerance [s]', low=0.0),
    ParamSpec('goal_tolerance', 0.005, 'closed loop: distance to the goal that counts as '
              'reached [m]', low=1e-6),
    ParamSpec('goal_update', 'blend', 'a goal that arrives while a plan runs: blend (a path '
              'that keeps to the running plan within goal_update_tolerance and ends where it '
              'does continues it without slowing, as a controller re-sent its path expects; '
              'any other takes over the rolling ball at speed, planned from where the running '
              'plan has it 0.5-2 s later, or is planned from rest when it cannot) or stop '
              '(every goal stops the ball first) [-]', kind='string',
              choices=('blend', 'stop')),
    ParamSpec('goal_update_tolerance', 0.02, 'goal_update blend: how far a re-sent path may '
              'stray from the running plan and continue it [m]', low=1e-6),
    ParamSpec('lead_in', True, 'a goal from rest (free final orientation, profile topp) '
              "starts with a quick plan of its path's first stretch (at most 10 ball radii, "
              'on a coarse grid: the first command 10-40 ms after the goal), which the whole '
              'plan, planned meanwhile, takes over at speed; false: the whole plan first [-]',
              kind='bool'),
    ParamSpec('rotor_monitor', True, 'closed loop: watch each rotor against its commands '
              '(joint_states): '
              'one that does not follow (stuck, holding, free-running, lagging beyond every '
              'healthy response) is declared failed within 0.2 s of showing it, the running '
              'goal is aborted with the ball brought to rest, and goals from then on are '
              'driven with the other two (dead_rotor) [-]', kind='bool'),
    ParamSpec('rotor_fault_threshold', 10.0, 'rotor_monitor: the speed change no healthy '
              'rotor leaves unexplained within 0.1 s [rad/s]', low=0.1, high=1000.0),
    ParamSpec('dead_rotor', 0, 'the failed rotor (1..3, in joint order; 0: none): goals are '
              "then driven with the other two (to the path's end by straight rolls and "
              'spins in place, the path between not followed); set by the rotor monitor when '
              'it declares one; set 0 when it is repaired [-]', kind='integer', low=0,
              high=3),
)


def feedback_from(values: Mapping[str, Any]):
    """Closed-loop settings from planner values, or None in open loop."""
    from sphere_control.execution import Feedback
    from sphere_control.feedback import Gains
    if values.get('mode', 'closed_loop') != 'closed_loop':
        return None
    gains = Gains(position=float(values['feedback.position_gain']),
                  integral=float(values['feedback.integral_gain']),
                  heading=float(values['feedback.heading_gain']),
                  max_correction=float(values['feedback.max_correction']),
                  orientation=float(values.get('feedback.orientation_gain', 2.0)),
                  rotor_time_constant=float(values.get('feedback.rotor_time_constant', 0.0)),
                  rotor_delay=float(values.get('feedback.rotor_delay', 0.0)))
    return Feedback(gains, 1.0 / float(values['command_rate_hz']),
                    float(values['settle_time']), float(values['goal_tolerance']),
                    orientation_tolerance=float(np.radians(
                        values.get('orientation_tolerance_deg', 0.5))),
                    inertia_tolerance=float(values.get('feedback.inertia_tolerance', 0.03)),
                    reserve=float(values.get('feedback.reserve', 0.2)))


def options_from(values: Mapping[str, Any]) -> PlanOptions:
    """Return the PlanOptions of planner parameter values (defaults for missing ones)."""
    duration = float(values.get('duration', 0.0))
    return PlanOptions(ball_curve=values.get('ball_curve', 'no_spin'),
                       path_mode=values.get('path_mode', 'auto'),
                       corner_angle=float(np.radians(values.get('corner_angle_deg', 30.0))),
                       corner_tolerance=float(values.get('corner_tolerance',
                                                         CORNER_TOLERANCE)),
                       profile=values.get('profile', 'topp'),
                       orientation_method=values.get('orientation_method', 'spread'),
                       motor_law=values.get('motor_law', 'exact'),
                       duration=duration if duration > 0 else None)


def check_planner(values: Mapping[str, Any]) -> None:
    """Cross-parameter check: the robot must be valid and the options consistent."""
    robot_from_flat(values)
    try:
        options_from(values)
    except ValueError as exc:
        raise ParameterError(str(exc)) from exc
