"""ROS node ``sphere_planner``: goal paths in, rotor commands out (open or closed loop).

Subscribes ``goal_path`` (nav_msgs/Path, reliable + volatile), ``odom`` (nav_msgs/Odometry) and,
for the closed loop, ``joint_states`` (rotor speeds, by the ``joints`` names).
On a goal it plans from the state odometry reports (the ball must be at rest) and executes the
plan on the node clock: rotor speeds on ``rotor_speed_controller/commands`` and voltages on
``rotor_voltage_controller/commands`` at ``command_rate_hz``; the whole plan once on
``rotor_trajectory_controller/joint_trajectory``; the planned contact path on ``planned_path``
(transient local). Status on ``/diagnostics``.
"""

from __future__ import annotations

import time
from typing import Any, Sequence

import numpy as np
import rclpy.clock

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from sensor_msgs.msg import JointState
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

from sphere_common import ros_diagnostics
from sphere_common.errors import SphereError
from sphere_common.node_main import run_node
from sphere_common.robot import robot_from_flat
from sphere_common.ros_params import declare_table
from sphere_control import ros_conversions as conv
from sphere_common.rotations import parse_quaternion
from sphere_control.curves.waypoints import clean_points
from sphere_control.execution import Execution
from sphere_control.feedback import Measurement
from sphere_control.planner_params import check_planner, feedback_from, NODE_NAME
from sphere_control.planner_params import options_from
from sphere_control.planner_params import PLANNER_TABLE

DESCRIPTION = """\
Plan and execute rest-to-rest maneuvers of the Chaplygin sphere with three rotors from
nav_msgs/Path goals: the control law (4.7), spin in place (4.6), the algorithm of Sec. 4.2 and
the motor model. Streams rotor speeds and voltages, publishes the whole timed plan as a
JointTrajectory and reports on /diagnostics."""

#: Ball motion (|v| + |Omega| from odometry) below which the ball counts as at rest.
REST_MOTION = 1e-3
#: How long a preempting goal waits for the ball to come to rest after the stop ramp [s].
REST_WAIT = 3.0


class PlannerNode(Node):
    """Thin node around :class:`sphere_control.execution.Execution`."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.values = declare_table(self, PLANNER_TABLE, check_planner)
        self.joints = list(self.values['joints'])
        self.execution = Execution()
        self.odom: tuple[np.ndarray, np.ndarray, float, float] | None = None
        self.odom_msg: Odometry | None = None
        self.rotor_speeds: np.ndarray | None = None
        self.pending: Path | None = None
        self.started_wall = 0.0
        self.pending_since = 0.0
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.speed_pub = self.create_publisher(Float64MultiArray,
                                               'rotor_speed_controller/commands', reliable)
        self.volt_pub = self.create_publisher(Float64MultiArray,
                                              'rotor_voltage_controller/commands', reliable)
        self.traj_pub = self.create_publisher(JointTrajectory,
                                              'rotor_trajectory_controller/joint_trajectory',
                                              reliable)
        self.path_pub = self.create_publisher(Path, 'planned_path', latched)
        self.trace_pub = self.create_publisher(MarkerArray, 'planned_ball_trace', latched)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(Path, 'goal_path', self.on_goal, reliable)
        self.create_subscription(Odometry, 'odom', self.on_odom, reliable)
        self.create_subscription(JointState, 'joint_states', self.on_joints, reliable)
        self.create_timer(1.0 / self.values['command_rate_hz'], self.on_tick)
        self.create_timer(1.0, self.publish_diagnostics)
        # The odometry watchdog runs on the steady wall clock: on sim time a simulator that
        # stopped would also stop the node's clock, and nothing would notice.
        self.create_timer(0.05, self.check_odometry, clock=rclpy.clock.Clock(
            clock_type=rclpy.clock.ClockType.STEADY_TIME))

    def now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def on_odom(self, msg: Odometry) -> None:
        xy, q, motion = conv.odom_state(msg)
        self.odom = (xy, q, motion, time.monotonic())
        self.odom_msg = msg

    def on_joints(self, msg: JointState) -> None:
        speeds = conv.rotor_speeds(msg, self.joints)
        if speeds is not None:
            self.rotor_speeds = speeds

    def measurement(self) -> Measurement | None:
        """The latest measured state for the closed loop (rotor speeds: joint_states, or the
        last command while none has arrived)."""
        if self.odom_msg is None:
            return None
        speeds = self.rotor_speeds if self.rotor_speeds is not None else self.execution.last
        return conv.measurement(self.odom_msg, speeds, self.now_s())

    def check_odometry(self) -> None:
        timeout = self.get_parameter('odom_timeout').value
        if timeout <= 0 or not self.execution.moving or self.odom is None:
            return
        # Time spent planning inside this node is not odometry loss: count from the later of
        # the last odometry and the start of the execution.
        age = time.monotonic() - max(self.odom[3], self.started_wall)
        if age > timeout and self.execution.state == 'executing':
            self.pending = None
            self.execution.stop(self.now_s(), 'aborted',
                                f'aborted: no odometry for {age:.2f} s (odom_timeout '
                                f'{timeout:g} s); rotors ramped to zero')
            self.get_logger().error(self.execution.message)
            self.publish_diagnostics()

    def on_goal(self, msg: Path) -> None:
        if self.execution.moving:
            # Preempt (or cancel, for an empty path): stop smoothly, then plan from rest.
            empty = len(msg.poses) == 0
            self.pending = None if empty else msg
            self.pending_since = self.now_s()
            if self.execution.ramp is None:
                self.execution.stop(self.now_s(), 'rejected' if empty else 'preempted',
                                    'goal cancelled by an empty path: ball brought to rest'
                                    if empty else 'preempted by a new goal: bringing the '
                                    'ball to rest first')
            self.get_logger().info(self.execution.message)
            return
        self.plan_goal(msg)

    def plan_goal(self, msg: Path) -> None:
        try:
            values = {n: self.get_parameter(n).value for n in self.values}
            pts, q_last = conv.path_points(msg, values['frame_id'], values['max_waypoints'])
            clean_points(pts)
            if values['final_orientation'] == 'path':
                parse_quaternion(q_last, 'final orientation (last pose)')
            if self.odom is None:
                # A valid goal that arrives before the first odometry waits for it.
                self.pending, self.pending_since = msg, self.now_s()
                self.execution.message = 'goal received: waiting for odometry on odom'
                return
            xy, q0, motion, _ = self.odom
            if motion > REST_MOTION:
                raise SphereError(f'the ball is moving (|v| + |Omega| = {motion:.3g}); a plan '
                                  'starts at rest')
            qf = q_last if values['final_orientation'] == 'path' else None
            feedback = feedback_from(values)
            plan = self.execution.start(pts, xy, q0, qf, robot_from_flat(values),
                                        options_from(values), self.now_s(), feedback)
        except (SphereError, ValueError) as exc:
            # ValueError: numerical input checks of numpy/scipy on a degenerate goal; the goal
            # is rejected and the node keeps serving.
            self.execution.reject(str(exc))
            self.get_logger().error(f'goal rejected: {exc}')
            self.publish_diagnostics()
            return
        if feedback is None:
            # (closed loop: the simulator must follow the stream, so no timed plan is sent)
            table = plan.sample(plan.times(1.0 / values['trajectory_rate_hz']))
            self.traj_pub.publish(conv.joint_trajectory(table, self.joints,
                                                        plan.robot.rotor_inertia, plan.robot.N))
        table = plan.sample(plan.times(1.0 / values['command_rate_hz']))
        self.path_pub.publish(conv.planned_path(table, values['frame_id'],
                                                self.get_clock().now().to_msg()))
        self.trace_pub.publish(conv.ball_trace(table, plan.robot.radius,
                                               self.get_clock().now().to_msg()))
        self.started_wall = time.monotonic()
        self.get_logger().info(f'executing: {len(plan.phases)} phases, '
                               f'{plan.path_length:.3f} m in {plan.duration:.3f} s')
        self.publish_diagnostics()

    def on_tick(self) -> None:
        if self.execution.holding and self.odom is not None \
                and time.monotonic() - self.odom[3] > max(self.values['odom_timeout'], 0.5):
            self.execution.holding = False      # no odometry: stop holding the goal
            self.get_logger().warning('odometry lost: no longer holding the ball at the goal')
        command = self.execution.command(self.now_s(), self.measurement())
        if self.pending is not None and self.execution.stopped:
            self.start_pending()
        if command is None:
            return
        speeds, volts = command
        self.speed_pub.publish(conv.float_array(speeds))
        self.volt_pub.publish(conv.float_array(volts))
        if self.execution.just_finished():
            self.get_logger().info(f'goal {self.execution.state}')
            self.publish_diagnostics()

    def start_pending(self) -> None:
        """Plan the preempting goal once the ball is at rest."""
        if self.odom is not None and self.odom[2] <= REST_MOTION:
            msg, self.pending = self.pending, None
            self.plan_goal(msg)
        elif self.now_s() - self.pending_since > REST_WAIT + 10.0:
            self.pending = None
            self.execution.reject('no odometry received on odom' if self.odom is None else
                                  'the ball did not come to rest after the preemption')
            self.publish_diagnostics()

    def publish_diagnostics(self) -> None:
        ex = self.execution
        xy = self.odom[0] if self.odom is not None else None
        level = {'rejected': 'error', 'aborted': 'error'}.get(ex.state, 'ok')
        values = {'state': ex.state, 'progress': ex.progress(self.now_s()),
                  'plan_duration': ex.duration, 'distance_to_goal': ex.distance_to_goal(xy),
                  'mode': self.get_parameter('mode').value, 'saturated': ex.saturated,
                  'holding_goal': ex.holding}
        if ex.saturated and level == 'ok':
            level = 'warn'
        status = ros_diagnostics.status(self.get_fully_qualified_name(), level, ex.message,
                                        values)
        self.diag_pub.publish(ros_diagnostics.array(self.get_clock().now().to_msg(), [status]))

    def on_shutdown(self) -> None:
        """Last word to the rotors: stop."""
        self.speed_pub.publish(conv.float_array([0.0, 0.0, 0.0]))
        self.volt_pub.publish(conv.float_array([0.0, 0.0, 0.0]))


def main(args: Sequence[str] | None = None) -> int:
    return run_node(PlannerNode, 'sphere_planner', DESCRIPTION, PLANNER_TABLE, args)
