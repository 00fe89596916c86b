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

from dataclasses import dataclass
import threading
import time
from typing import Any, Sequence

import numpy as np
import rclpy.clock

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry, Path
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

from sphere_common import ros_diagnostics
from sphere_common.errors import SphereError
from sphere_common.node_main import run_node
from sphere_common.robot import robot_from_flat, RobotParams
from sphere_common.ros_params import declare_table, plain_value
from sphere_control import ros_conversions as conv
from sphere_common.rotations import parse_quaternion
from sphere_control.curves.waypoints import clean_points
from sphere_control.execution import Execution, Feedback, prepare
from sphere_control.feedback import Measurement
from sphere_control.maneuver import Plan
from sphere_control.plan_worker import PlanWorker
from sphere_control.planning import PlanOptions
from sphere_control.planner_params import check_planner, feedback_from, NODE_NAME
from sphere_control.planner_params import options_from
from sphere_control.planner_params import PLANNER_TABLE
from sphere_control.time_base import check_clock

DESCRIPTION = """\
Plan and execute rest-to-rest maneuvers of the Chaplygin sphere with three rotors from
nav_msgs/Path goals: the control law (4.7), spin in place (4.6), the algorithm of Sec. 4.2 and
the motor model. Streams rotor speeds and voltages, publishes the whole timed plan as a
JointTrajectory and reports on /diagnostics."""

#: Ball motion (|v| + |Omega| from odometry) below which the ball counts as at rest.
REST_MOTION = 1e-3
#: How long a preempting goal waits for the ball to come to rest after the stop ramp [s]
#: (the ramp itself is at most a few seconds, plus the time the ball takes to settle).
PREEMPT_REST_TIMEOUT = 13.0
#: Period of the odometry watchdog [s] (steady clock).
WATCHDOG_PERIOD = 0.1


@dataclass(frozen=True)
class OdomSample:
    """The latest odometry: contact point, orientation, motion, arrival (steady clock)."""

    xy: np.ndarray
    quat: np.ndarray
    motion: float
    received: float


class PlannerNode(Node):
    """Thin node around :class:`sphere_control.execution.Execution`.

    Planning runs on a :class:`sphere_control.plan_worker.PlanWorker` thread; its result wakes
    the executor through a guard condition, and the plan starts on the node clock when it is
    ready. The node clock follows the odometry's time base (:mod:`sphere_control.time_base`).
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.values = declare_table(self, PLANNER_TABLE, check_planner)
        self.add_post_set_parameters_callback(self.on_parameters_set)
        self.joints = list(self.values['joints'])
        self.execution = Execution()
        self.odom: OdomSample | None = None
        self.odom_meas: Measurement | None = None
        self.rotor_speeds: np.ndarray | None = None
        self.pending: conv.GoalPath | None = None
        self.started_wall = 0.0
        self.pending_since = 0.0
        self.clock_problem = ''
        self.clock_note = ''
        self.plan_publisher: threading.Thread | None = None
        self._ready: tuple[int, Any] | None = None
        self._ready_lock = threading.Lock()
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        # Publishers go without rclpy's default QoS-event handlers: each is one more entity in
        # every wait of the executor (a third of an idle planner's CPU); the subscriptions,
        # where an incompatible QoS would silently drop data, keep theirs.
        quiet = PublisherEventCallbacks(use_default_callbacks=False)
        self.speed_pub = self.create_publisher(Float64MultiArray,
                                               'rotor_speed_controller/commands', reliable,
                                               event_callbacks=quiet)
        self.volt_pub = self.create_publisher(Float64MultiArray,
                                              'rotor_voltage_controller/commands', reliable,
                                              event_callbacks=quiet)
        self.traj_pub = self.create_publisher(JointTrajectory,
                                              'rotor_trajectory_controller/joint_trajectory',
                                              reliable, event_callbacks=quiet)
        self.path_pub = self.create_publisher(Path, 'planned_path', latched,
                                              event_callbacks=quiet)
        self.trace_pub = self.create_publisher(MarkerArray, 'planned_ball_trace', latched,
                                               event_callbacks=quiet)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10,
                                              event_callbacks=quiet)
        # raw: a 100,000-pose Path read from its bytes costs milliseconds, not seconds
        self.create_subscription(Path, 'goal_path', self.on_goal_bytes, reliable, raw=True)
        self.create_subscription(Odometry, 'odom', self.on_odom, reliable)
        self.create_subscription(JointState, 'joint_states', self.on_joints, reliable)
        self.plan_ready = self.create_guard_condition(self.on_plan_ready)
        self.worker = PlanWorker(self._deliver)
        # The command tick runs only while there is something to command (a plan, a stop
        # ramp, a held goal, a goal waiting for rest or odometry): an idle planner costs
        # nothing but its subscriptions.
        self.tick_timer = self.create_timer(1.0 / self.values['command_rate_hz'], self.on_tick)
        self.tick_timer.cancel()
        self.create_timer(1.0, self.publish_diagnostics)
        # The odometry watchdog runs on the steady wall clock: on sim time a simulator that
        # stopped would also stop the node's clock, and nothing would notice.
        self.create_timer(WATCHDOG_PERIOD, self.check_odometry, clock=rclpy.clock.Clock(
            clock_type=rclpy.clock.ClockType.STEADY_TIME))

    def now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def param(self, name: str) -> Any:
        """A parameter's current value (the table's from a dict kept current on every set)."""
        if name in self.values:
            return self.values[name]
        return self.get_parameter(name).value

    def on_parameters_set(self, params: list[Parameter]) -> None:
        for p in params:
            if p.name in self.values:
                self.values[p.name] = plain_value(p.value)

    # -- inputs -------------------------------------------------------------------------------
    def on_odom(self, msg: Odometry) -> None:
        xy, q, motion = conv.odom_state(msg)
        stamp = conv.stamp_seconds(msg.header.stamp)
        self.odom = OdomSample(xy, q, motion, time.monotonic())
        self.odom_meas = conv.measurement(msg, np.zeros(3), self.now_s())
        if self.clock_problem or abs(self.now_s() - stamp) > self.param('clock_tolerance'):
            self.check_time_base(stamp)

    def check_time_base(self, stamp: float) -> None:
        """Follow the odometry's time base, or report the mismatch (ERROR on /diagnostics)."""
        use_sim = bool(self.param('use_sim_time'))
        verdict = check_clock(stamp, self.now_s(), time.time(), use_sim,
                              self.count_publishers('/clock'), self.param('clock_tolerance'),
                              self.param('follow_odometry_clock'))
        if verdict.action in ('follow_sim', 'follow_wall'):
            self.get_logger().warning(verdict.message)
            self.clock_note = verdict.message
            self.set_parameters([Parameter('use_sim_time', value=verdict.action == 'follow_sim')])
            self.pending_since = self.now_s()
            return
        if verdict.action == 'wait':
            return
        problem = verdict.message if verdict.action == 'mismatch' else ''
        changed = bool(problem) != bool(self.clock_problem)
        self.clock_problem = problem        # (the message's figures follow every odometry)
        if changed:
            if problem:
                self.get_logger().error(problem)
            else:
                self.get_logger().info('the planner clock and the odometry stamps agree')
            self.publish_diagnostics()

    def on_joints(self, msg: JointState) -> None:
        speeds = conv.rotor_speeds(msg, self.joints)
        if speeds is not None:
            self.rotor_speeds = speeds

    def measurement(self) -> Measurement | None:
        """The latest measured state for the closed loop (rotor speeds: joint_states, or the
        last command while none has arrived)."""
        if self.odom_meas is None:
            return None
        m = self.odom_meas
        speeds = self.rotor_speeds if self.rotor_speeds is not None else self.execution.last
        return Measurement(m.t, m.xy, m.quat, m.omega, speeds)

    def check_odometry(self) -> None:
        timeout = self.param('odom_timeout')
        if timeout <= 0 or not self.execution.moving or self.odom is None:
            return
        # Count from the later of the last odometry and the start of the execution.
        age = time.monotonic() - max(self.odom.received, self.started_wall)
        if age > timeout and self.execution.state == 'executing':
            self.pending = None
            self.execution.stop(self.now_s(), 'aborted',
                                f'aborted: no odometry for {age:.2f} s (odom_timeout '
                                f'{timeout:g} s); rotors ramped to zero')
            self.get_logger().error(self.execution.message)
            self.publish_diagnostics()

    # -- goals --------------------------------------------------------------------------------
    def on_goal_bytes(self, data: bytes) -> None:
        try:
            goal = conv.goal_from_cdr(data)
        except SphereError as exc:
            self.reject(str(exc))
            return
        self.on_goal(goal)

    def on_goal(self, msg: conv.GoalPath) -> None:
        if self.execution.moving:
            # Preempt (or cancel, for an empty path): stop smoothly, then plan from rest.
            empty = msg.size == 0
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

    def plan_goal(self, msg: conv.GoalPath) -> None:
        """Check a goal and hand it to the planning thread (a newer goal supersedes it)."""
        self.worker.cancel()
        try:
            values, robot, options, feedback = self.goal_settings()
            conv.check_goal(msg, values['frame_id'], values['max_waypoints'])
            pts, q_last = msg.points, msg.last_quat
            clean_points(pts)
            if values['final_orientation'] == 'path':
                parse_quaternion(q_last, 'final orientation (last pose)')
            if self.clock_problem:
                raise SphereError(self.clock_problem)
            if self.odom is None:
                # A valid goal that arrives before the first odometry waits for it.
                self.pending, self.pending_since = msg, self.now_s()
                self.execution.message = 'goal received: waiting for odometry on odom'
                self.tick_timer.reset()
                return
            if self.odom.motion > REST_MOTION:
                raise SphereError(f'the ball is moving (|v| + |Omega| = {self.odom.motion:.3g});'
                                  ' a plan starts at rest')
            qf = q_last if values['final_orientation'] == 'path' else None
            args = (pts, self.odom.xy, self.odom.quat, qf, robot, options, feedback)
        except (SphereError, ValueError) as exc:
            # ValueError: numerical input checks of numpy/scipy on a degenerate goal; the goal
            # is rejected and the node keeps serving.
            self.reject(str(exc))
            return
        self.execution.planning(f'planning a goal of {msg.size} poses')

        def job():
            start = time.perf_counter()
            prepared = prepare(*args)
            return prepared, feedback, values['trajectory_rate_hz'], time.perf_counter() - start
        self.worker.submit(job)
        self.publish_diagnostics()

    def goal_settings(self) -> tuple[dict[str, Any], RobotParams, PlanOptions,
                                     Feedback | None]:
        """What the next goal is planned with: the current parameter values, the robot, the
        plan options and the closed-loop settings (None in open loop)."""
        values = dict(self.values)
        return values, robot_from_flat(values), options_from(values), feedback_from(values)

    def reject(self, reason: str) -> None:
        self.execution.reject(reason)
        self.get_logger().error(f'goal rejected: {reason}')
        self.publish_diagnostics()

    def _deliver(self, token: int, result: Any) -> None:
        """Planning thread: keep the result and wake the executor."""
        with self._ready_lock:
            self._ready = (token, result)
        self.plan_ready.trigger()

    def on_plan_ready(self) -> None:
        """Executor thread: start the plan that is ready (now is its start time), send its
        first command at once, then publish the plan's messages from a helper thread."""
        with self._ready_lock:
            ready, self._ready = self._ready, None
        if ready is None or not self.worker.is_current(ready[0]) or self.execution.moving:
            return
        result = ready[1]
        if isinstance(result, (SphereError, ValueError)):
            self.reject(str(result))
            return
        if isinstance(result, Exception):
            self.reject(f'planning failed: {type(result).__name__}: {result}')
            return
        (plan, goal), feedback, trajectory_rate, planning_time = result
        if self.clock_problem:
            self.reject(self.clock_problem)
            return
        self.execution.begin(plan, goal, self.now_s(), feedback)
        self.started_wall = time.monotonic()
        self.tick_timer.reset()
        self.on_tick()
        self.get_logger().info(f'executing: {len(plan.phases)} phases, '
                               f'{plan.path_length:.3f} m in {plan.duration:.3f} s (planned '
                               f'in {planning_time * 1e3:.0f} ms)')
        self.publish_diagnostics()
        stamp = self.get_clock().now().to_msg()
        self.plan_publisher = threading.Thread(
            target=self.publish_plan, daemon=True,
            args=(plan, None if feedback else trajectory_rate, stamp))
        self.plan_publisher.start()

    def publish_plan(self, plan: Plan, trajectory_rate: float | None, stamp: Any) -> None:
        """Helper thread: the whole timed plan (open loop), the planned path and ball trace."""
        if trajectory_rate is not None:
            # (closed loop: the simulator must follow the stream, so no timed plan is sent)
            table = plan.sample(plan.times(1.0 / trajectory_rate))
            self.traj_pub.publish(conv.joint_trajectory(table, self.joints,
                                                        plan.robot.rotor_inertia, plan.robot.N))
        table = plan.sample(plan.times(1.0 / self.values['command_rate_hz']))
        frame = self.values['frame_id']
        self.path_pub.publish(conv.planned_path(table, frame, stamp))
        self.trace_pub.publish(conv.ball_trace(table, plan.robot.radius, stamp))

    # -- commands -----------------------------------------------------------------------------
    def on_tick(self) -> None:
        if self.execution.holding and self.odom is not None \
                and time.monotonic() - self.odom.received > max(self.param('odom_timeout'),
                                                                0.5):
            self.execution.holding = False      # no odometry: stop holding the goal
            self.get_logger().warning('odometry lost: no longer holding the ball at the goal')
        command = self.execution.command(self.now_s(), self.measurement())
        if self.pending is not None and self.execution.stopped:
            self.start_pending()
        if command is None:
            if self.pending is None and not self.execution.moving:
                self.tick_timer.cancel()
            return
        speeds, volts = command
        self.speed_pub.publish(conv.float_array(speeds))
        self.volt_pub.publish(conv.float_array(volts))
        if self.execution.just_finished():
            self.get_logger().info(f'goal {self.execution.state}')
            self.publish_diagnostics()

    def start_pending(self) -> None:
        """Plan the preempting goal once the ball is at rest."""
        if self.odom is not None and self.odom.motion <= REST_MOTION:
            msg, self.pending = self.pending, None
            self.plan_goal(msg)
        elif self.now_s() - self.pending_since > PREEMPT_REST_TIMEOUT:
            self.pending = None
            self.reject('no odometry received on odom' if self.odom is None else
                        'the ball did not come to rest after the preemption')

    def publish_diagnostics(self) -> None:
        ex = self.execution
        xy = self.odom.xy if self.odom is not None else None
        level = {'rejected': 'error', 'aborted': 'error'}.get(ex.state, 'ok')
        message = ex.message
        values = {'state': ex.state, 'progress': ex.progress(self.now_s()),
                  'plan_duration': ex.duration, 'distance_to_goal': ex.distance_to_goal(xy),
                  'mode': self.param('mode'), 'saturated': ex.saturated,
                  'voltage_saturated': ex.voltage_saturated, 'holding_goal': ex.holding,
                  'use_sim_time': bool(self.param('use_sim_time')),
                  'odometry_received': self.odom is not None}
        if self.clock_note:
            values['time_base'] = self.clock_note
        if (ex.saturated or ex.voltage_saturated) and level == 'ok':
            level = 'warn'
        if self.clock_problem:
            level, message = 'error', self.clock_problem
        status = ros_diagnostics.status(self.get_fully_qualified_name(), level, message,
                                        values)
        self.diag_pub.publish(ros_diagnostics.array(self.get_clock().now().to_msg(), [status]))

    def on_shutdown(self) -> None:
        """Last word to the rotors: stop."""
        self.speed_pub.publish(conv.float_array([0.0, 0.0, 0.0]))
        self.volt_pub.publish(conv.float_array([0.0, 0.0, 0.0]))

    def destroy_node(self) -> None:
        # no thread of ours may still use the node's publishers once they are destroyed
        self.worker.close()
        if self.plan_publisher is not None:
            self.plan_publisher.join(timeout=10.0)
        super().destroy_node()


def main(args: Sequence[str] | None = None) -> int:
    return run_node(PlannerNode, 'sphere_planner', DESCRIPTION, PLANNER_TABLE, args)
