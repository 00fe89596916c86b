"""ROS node ``sphere_planner``: goal paths in, rotor commands out (open loop).

Subscribes ``goal_path`` (nav_msgs/Path, reliable + volatile) and ``odom`` (nav_msgs/Odometry).
On a goal it plans from the state odometry reports (the ball must be at rest) and executes the
plan on the node clock: rotor speeds on ``rotor_speed_controller/commands`` and voltages on
``rotor_voltage_controller/commands`` at ``command_rate_hz``; the whole plan once on
``rotor_trajectory_controller/joint_trajectory``; the planned contact path on ``planned_path``
(transient local). Status on ``/diagnostics``.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from sphere_common import ros_diagnostics
from sphere_common.errors import SphereError
from sphere_common.node_main import run_node
from sphere_common.robot import robot_from_flat
from sphere_common.ros_params import declare_table
from sphere_control import ros_conversions as conv
from sphere_control.execution import Execution
from sphere_control.planner_params import check_planner, NODE_NAME, options_from
from sphere_control.planner_params import PLANNER_TABLE

DESCRIPTION = """\
Plan and execute rest-to-rest maneuvers of the Chaplygin sphere with three rotors from
nav_msgs/Path goals: the control law (4.7), spin in place (4.6), the algorithm of Sec. 4.2 and
the motor model. Streams rotor speeds and voltages, publishes the whole timed plan as a
JointTrajectory and reports on /diagnostics."""

#: Ball motion (|v| + |Omega| from odometry) below which the ball counts as at rest.
REST_MOTION = 1e-3


class PlannerNode(Node):
    """Thin node around :class:`sphere_control.execution.Execution`."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.values = declare_table(self, PLANNER_TABLE, check_planner)
        self.joints = list(self.values['joints'])
        self.execution = Execution()
        self.odom: tuple[np.ndarray, np.ndarray, float, float] | None = None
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
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(Path, 'goal_path', self.on_goal, reliable)
        self.create_subscription(Odometry, 'odom', self.on_odom, reliable)
        self.create_timer(1.0 / self.values['command_rate_hz'], self.on_tick)
        self.create_timer(1.0, self.publish_diagnostics)

    def now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def on_odom(self, msg: Odometry) -> None:
        xy, q, motion = conv.odom_state(msg)
        self.odom = (xy, q, motion, self.now_s())

    def on_goal(self, msg: Path) -> None:
        try:
            values = {n: self.get_parameter(n).value for n in self.values}
            pts, q_last = conv.path_points(msg, values['frame_id'], values['max_waypoints'])
            if self.odom is None:
                raise SphereError('no odometry received yet on odom: cannot plan from an '
                                  'unknown state')
            xy, q0, motion, _ = self.odom
            if motion > REST_MOTION:
                raise SphereError(f'the ball is moving (|v| + |Omega| = {motion:.3g}); a plan '
                                  'starts at rest')
            qf = q_last if values['final_orientation'] == 'path' else None
            plan = self.execution.start(pts, xy, q0, qf, robot_from_flat(values),
                                        options_from(values), self.now_s())
        except SphereError as exc:
            self.execution.reject(str(exc))
            self.get_logger().error(f'goal rejected: {exc}')
            self.publish_diagnostics()
            return
        table = plan.sample(plan.times(1.0 / values['command_rate_hz']))
        self.traj_pub.publish(conv.joint_trajectory(table, self.joints, plan.robot.rotor_inertia,
                                                    plan.robot.N))
        self.path_pub.publish(conv.planned_path(table, values['frame_id'],
                                                self.get_clock().now().to_msg()))
        self.get_logger().info(f'executing: {len(plan.phases)} phases, '
                               f'{plan.path_length:.3f} m in {plan.duration:.3f} s')
        self.publish_diagnostics()

    def on_tick(self) -> None:
        command = self.execution.command(self.now_s())
        if command is None:
            return
        speeds, volts = command
        self.speed_pub.publish(conv.float_array(speeds))
        self.volt_pub.publish(conv.float_array(volts))
        if self.execution.just_finished():
            self.get_logger().info(f'goal {self.execution.state}')
            self.publish_diagnostics()

    def publish_diagnostics(self) -> None:
        ex = self.execution
        xy = self.odom[0] if self.odom is not None else None
        level = {'rejected': 'error', 'aborted': 'error'}.get(ex.state, 'ok')
        values = {'state': ex.state, 'progress': ex.progress(self.now_s()),
                  'plan_duration': ex.duration, 'distance_to_goal': ex.distance_to_goal(xy)}
        status = ros_diagnostics.status(self.get_fully_qualified_name(), level, ex.message,
                                        values)
        self.diag_pub.publish(ros_diagnostics.array(self.get_clock().now().to_msg(), [status]))

    def on_shutdown(self) -> None:
        """Last word to the rotors: stop."""
        self.speed_pub.publish(conv.float_array([0.0, 0.0, 0.0]))
        self.volt_pub.publish(conv.float_array([0.0, 0.0, 0.0]))


def main(args: Sequence[str] | None = None) -> int:
    return run_node(PlannerNode, 'sphere_planner', DESCRIPTION, PLANNER_TABLE, args)
