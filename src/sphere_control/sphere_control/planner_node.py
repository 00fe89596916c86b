"""ROS node ``sphere_planner``: goal paths in, rotor commands out (open or closed loop).

Subscribes ``goal_path`` (nav_msgs/Path, reliable + volatile), ``odom`` (nav_msgs/Odometry) and,
for the closed loop, ``joint_states`` (rotor speeds, by the ``joints`` names).
On a goal it plans from the state odometry reports (the ball must be at rest) and executes the
plan on the node clock: rotor speeds on ``rotor_speed_controller/commands`` and voltages on
``rotor_voltage_controller/commands`` at ``command_rate_hz``; the whole plan once on
``rotor_trajectory_controller/joint_trajectory``; the planned contact path on ``planned_path``
(transient local). Status on ``/diagnostics`` and, per goal (with its id), on
``~/goal_status`` (sphere_interfaces/GoalStatus, reliable, transient local, depth 1). Goals also
come through the action ``~/follow_path`` (sphere_interfaces/action/FollowPath), with the same
semantics as the topic: see :mod:`sphere_control.goal_executor`.
"""

from __future__ import annotations

import threading
import time
from typing import Any, Sequence

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry, Path
import numpy as np
from rclpy.action import ActionServer, CancelResponse, GoalResponse
import rclpy.clock
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from sphere_interfaces.action import FollowPath
from sphere_interfaces.msg import GoalStatus
from std_msgs.msg import Float64MultiArray
from tf2_msgs.msg import TFMessage
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

from sphere_common import ros_diagnostics
from sphere_common.cdr import clock_ns
from sphere_common.errors import PlanningError, SphereError
from sphere_common.node_main import run_node
from sphere_common.robot import robot_from_flat
from sphere_common.ros_params import declare_table, plain_value
from sphere_control import ros_conversions as conv
from sphere_control.frames import TransformTree
from sphere_control.goal_executor import GoalEnded, GoalExecutor, GoalRecord, GoalSettings
from sphere_control.goal_executor import GoalState, Log, PlanStarted, RotorFailed
from sphere_control.goal_executor import StatusChanged
from sphere_control.maneuver import Plan
from sphere_control.plan_worker import PlanWorker
from sphere_control.planner_params import check_planner, feedback_from, NODE_NAME
from sphere_control.planner_params import options_from
from sphere_control.planner_params import PLANNER_TABLE
from sphere_control.planning import warm_up
from sphere_control.time_base import check_clock, TickSchedule

DESCRIPTION = """\
Plan and execute rest-to-rest maneuvers of the Chaplygin sphere with three rotors from
nav_msgs/Path goals: the control law (4.7), spin in place (4.6), the algorithm of Sec. 4.2 and
the motor model. Streams rotor speeds and voltages, publishes the whole timed plan as a
JointTrajectory and reports on /diagnostics."""

#: Period of the odometry watchdog [s] (steady clock).
WATCHDOG_PERIOD = 0.1
#: Action feedback while executing [Hz] (and at each change of the goal's state).
FEEDBACK_RATE = 5.0


class PlannerNode(Node):
    """Thin node around :class:`sphere_control.goal_executor.GoalExecutor`.

    It converts messages, calls the executor, publishes the commands a tick returns and turns the
    executor's events into log lines, statuses and action results.

    Planning runs on a :class:`sphere_control.plan_worker.PlanWorker` thread; its result is
    handed to the executor's thread as a task (``executor.create_task``), and the plan starts on
    the node clock when it is ready. The node clock follows the odometry's time base
    (:mod:`sphere_control.time_base`).
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.values = declare_table(self, PLANNER_TABLE, check_planner)
        self.add_post_set_parameters_callback(self.on_parameters_set)
        self.joints = list(self.values['joints'])
        self.clock_note = ''
        self._ready: tuple[int, Any] | None = None
        self._ready_lock = threading.Lock()
        #: goal id -> (action goal handle, future of the goal's end)
        self.action_goals: dict[int, tuple[Any, Future]] = {}
        self._ticks = 0
        self._feedback_every = max(1, round(self.values['command_rate_hz'] / FEEDBACK_RATE))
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
        self.status_pub = self.create_publisher(GoalStatus, '~/goal_status', latched,
                                                event_callbacks=quiet)
        self.worker = PlanWorker(self._deliver)
        # the compiled kernels, before the first goal needs them (its result is nobody's):
        # /diagnostics says planner_warm once a job has run (a goal sent before waits for it)
        robot = robot_from_flat(dict(self.values))
        self.warmed = False
        self.warm_token = self.worker.submit(lambda: warm_up(robot))
        # One thread publishes the plans' messages, in the order the plans started (a newer
        # plan's messages supersede an older one's still waiting), off the executor thread.
        self.plan_publisher = PlanWorker(self._published, name='plan_publisher')
        # what the config gets wrong (rotor lag and delay, the ball's inertia), estimated off
        # the executor thread
        self.estimator = PlanWorker(self._estimated, name='estimator')
        self._estimate_lock = threading.Lock()
        self._estimate: Any = None
        self.estimate_pub = self.create_publisher(DiagnosticArray, '~/rotor_estimate', latched,
                                                  event_callbacks=quiet)
        self.ball_estimate_pub = self.create_publisher(DiagnosticArray, '~/ball_estimate',
                                                       latched, event_callbacks=quiet)
        self.goals = GoalExecutor(self.worker, self.goal_settings)
        # goals in other frames: the latest transforms on tf and tf_static (relative names, as
        # the simulator's), composed when a goal arrives (sphere_control.frames)
        self.goals.frames = TransformTree()
        # raw: a 100,000-pose Path read from its bytes costs milliseconds, not seconds. The
        # subscriptions report an incompatible QoS (which would silently drop their data), and
        # nothing else: each event handler is one more entity in every wait of the executor

        def qos_events() -> SubscriptionEventCallbacks:
            return SubscriptionEventCallbacks(incompatible_qos=self.on_incompatible_qos,
                                              use_default_callbacks=False)
        self.create_subscription(Path, 'goal_path', self.on_goal_bytes, reliable, raw=True,
                                 event_callbacks=qos_events())
        self.create_subscription(Odometry, 'odom', self.on_odom, reliable, raw=True,
                                 event_callbacks=qos_events())
        self.create_subscription(JointState, 'joint_states', self.on_joints, reliable,
                                 raw=True, event_callbacks=qos_events())
        # tf_static always (latched, rare); tf from the first goal in another frame on (the
        # simulator's tf, 100 messages a second, was a third of a held goal's CPU here)
        self.tf_sub = None
        self.tf_events = qos_events
        self.create_subscription(TFMessage, 'tf_static', self.on_tf,
                                 QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                                            durability=DurabilityPolicy.TRANSIENT_LOCAL),
                                 event_callbacks=qos_events())
        self.action_server = ActionServer(
            self, FollowPath, '~/follow_path', execute_callback=self.execute_action,
            goal_callback=lambda request: GoalResponse.ACCEPT,
            cancel_callback=self.cancel_action)
        # The command tick runs only while there is something to command (a plan, a stop
        # ramp, a held goal, a goal waiting for rest or odometry): an idle planner costs
        # nothing but its subscriptions. On wall time a timer on the steady clock ticks; on
        # sim time the /clock messages do (time_base.TickSchedule: a timer on the sim-time node
        # clock fires again and again while the clock stands still, as a simulator in lockstep
        # holds it until the next command).
        period = 1.0 / self.values['command_rate_hz']
        self.tick_timer = self.create_timer(period, self.on_tick, clock=rclpy.clock.Clock(
            clock_type=rclpy.clock.ClockType.STEADY_TIME))
        self.tick_timer.cancel()
        self.sim_ticks = TickSchedule(int(round(period * 1e9)))
        # best effort, as rclpy's own /clock subscription: it hears a publisher of either kind
        clock_qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
        self.on_sim_time = bool(self.get_parameter('use_sim_time').value)
        self.create_subscription(Clock, '/clock', self.on_clock, clock_qos, raw=True,
                                 event_callbacks=qos_events())
        self.create_timer(1.0, self.on_status_timer)
        # The odometry watchdog runs on the steady wall clock: on sim time a simulator that
        # stopped would also stop the node's clock, and nothing would notice.
        self.create_timer(WATCHDOG_PERIOD, self.check_odometry, clock=rclpy.clock.Clock(
            clock_type=rclpy.clock.ClockType.STEADY_TIME))
        self.publish_status(None)       # (latched: a client learns the planner is there)
        self.apply_rotor_settings()
        self.publish_diagnostics()

    def now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def param(self, name: str) -> Any:
        """Return a parameter's current value.

        The table's value, from a dict kept current on every set.
        """
        if name in self.values:
            return self.values[name]
        return self.get_parameter(name).value

    def apply_rotor_settings(self) -> None:
        """Give the goal executor the rotor monitor's settings and the dead rotor."""
        goals = self.goals
        goals.monitor_enabled = bool(self.values['rotor_monitor'])
        goals.monitor.threshold = float(self.values['rotor_fault_threshold'])
        dead = int(self.values['dead_rotor'])
        rotor = dead - 1 if dead else None
        if rotor != goals.dead_rotor:
            goals.set_dead_rotor(rotor, self.now_s(), '' if rotor is None
                                 else f'rotor {dead} stated failed (dead_rotor)')
            self.handle_events()

    def on_parameters_set(self, params: list[Parameter]) -> None:
        rotors = False
        for p in params:
            if p.name in self.values:
                self.values[p.name] = plain_value(p.value)
                rotors |= p.name in ('rotor_monitor', 'rotor_fault_threshold', 'dead_rotor')
            elif p.name == 'use_sim_time' and bool(p.value) != self.on_sim_time:
                self.on_sim_time = bool(p.value)
                if self.ticking:
                    self.start_ticks()      # (on the other time base's ticks)
        if rotors:
            self.apply_rotor_settings()

    # -- the command tick ---------------------------------------------------------------------
    @property
    def ticking(self) -> bool:
        """Whether the command tick runs (on the /clock schedule or the steady timer)."""
        return self.sim_ticks.running or not self.tick_timer.is_canceled()

    def start_ticks(self) -> None:
        """Start ticking every command period, one period from now (a tick now is the caller's)."""
        if self.on_sim_time:
            self.tick_timer.cancel()
            self.sim_ticks.start(self.get_clock().now().nanoseconds)
        else:
            self.sim_ticks.stop()
            self.tick_timer.reset()

    def stop_ticks(self) -> None:
        self.tick_timer.cancel()
        self.sim_ticks.stop()

    def on_clock(self, data: bytes) -> None:
        """Tick on sim time when a /clock message brings the tick's time.

        (The node clock may not have taken this message yet: rclpy's own /clock subscription
        can run after this one; the later of the two is now.)
        """
        if not self.sim_ticks.running:      # (it runs only while ticking on sim time)
            return
        clock = clock_ns(bytes(data))
        if clock is None:
            return
        now_ns = max(clock, self.get_clock().now().nanoseconds)
        if self.sim_ticks.due(now_ns):
            self.on_tick(now_ns * 1e-9)

    def on_incompatible_qos(self, event: Any) -> None:
        """Say that a publisher's QoS keeps its messages from a subscription (as rclpy would)."""
        self.get_logger().warning(f'a publisher with an incompatible QoS cannot reach this node '
                                  f'(policy {event.last_policy_kind}); its messages are lost')

    def goal_settings(self) -> GoalSettings:
        """Return what the next goal is checked and planned with: the current parameter values."""
        values = dict(self.values)
        return GoalSettings(robot_from_flat(values), options_from(values),
                            feedback_from(values), values['frame_id'],
                            int(values['max_waypoints']),
                            values['final_orientation'] == 'path',
                            float(values['trajectory_rate_hz']), values['goal_update'],
                            float(values['goal_update_tolerance']), bool(values['lead_in']))

    # -- inputs -------------------------------------------------------------------------------
    def on_odom(self, data: bytes) -> None:
        now = self.now_s()
        try:
            sample, stamp = conv.odometry_from_cdr(data, time.monotonic(), now)
        except PlanningError as exc:
            self.get_logger().error(f'odometry dropped: {exc}', throttle_duration_sec=1.0)
            return
        first = self.goals.odom is None
        self.goals.on_odometry(sample, now)
        if first:
            self.handle_events()            # (a goal that waited for it is planned)
            self.publish_diagnostics()      # (odometry_received: a client may wait for it)
        if self.goals.clock_problem or abs(now - stamp) > self.param('clock_tolerance'):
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
            self.goals.clock_changed(self.now_s())
            return
        if verdict.action == 'wait':
            return
        problem = verdict.message if verdict.action == 'mismatch' else ''
        changed = bool(problem) != bool(self.goals.clock_problem)
        self.goals.set_clock_problem(problem)   # (the message's figures follow every odometry)
        if changed:
            if problem:
                self.get_logger().error(problem)
            else:
                self.get_logger().info('the planner clock and the odometry stamps agree')
            self.publish_diagnostics()

    def on_joints(self, data: bytes) -> None:
        try:
            speeds = conv.rotor_speeds_from_cdr(data, self.joints)
        except PlanningError as exc:
            self.get_logger().error(f'joint_states dropped: {exc}', throttle_duration_sec=1.0)
            return
        if speeds is not None:
            stamp = conv.stamp_from_cdr(data)
            self.goals.on_rotor_speeds(speeds, stamp if stamp > 0 else self.now_s())

    def read_tf_for(self, goal: conv.GoalPath) -> None:
        """Subscribe to tf at the first goal in a frame other than the odometry's.

        (A transform only tf has, a localisation's map -> odom, then arrives while the goal
        waits for it.)
        """
        if self.tf_sub is None and goal.frame_id and goal.frame_id != self.values['frame_id']:
            self.tf_sub = self.create_subscription(
                TFMessage, 'tf', self.on_tf,
                QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE),
                event_callbacks=self.tf_events())

    def on_tf(self, msg: TFMessage) -> None:
        """Keep the latest transform of each frame for goals in other frames."""
        for tf in msg.transforms:
            p, q = tf.transform.translation, tf.transform.rotation
            try:
                self.goals.frames.put(tf.header.frame_id, tf.child_frame_id, (p.x, p.y, p.z),
                                      (q.w, q.x, q.y, q.z))
            except PlanningError as exc:
                self.get_logger().error(str(exc), throttle_duration_sec=5.0)

    def check_odometry(self) -> None:
        self.goals.watchdog(self.now_s(), time.monotonic(), self.param('odom_timeout'))
        self.handle_events()

    # -- goals --------------------------------------------------------------------------------
    def on_goal_bytes(self, data: bytes) -> None:
        try:
            goal = conv.goal_from_cdr(data)
        except SphereError as exc:
            self.goals.on_unreadable_goal(str(exc))
            self.handle_events()
            return
        self.on_goal(goal)

    def on_goal(self, goal: conv.GoalPath, source: str = 'topic',
                orientation_required: bool | None = None) -> GoalRecord:
        self.read_tf_for(goal)
        record = self.goals.on_goal(goal, self.now_s(), source, orientation_required)
        self.handle_events()
        return record

    async def execute_action(self, goal_handle: Any) -> FollowPath.Result:
        """Return a FollowPath goal: the same goal executor as the topic.

        The coroutine waits (on a future, without blocking the executor) for the goal's end.
        """
        request = goal_handle.request
        done = Future()
        path = conv.goal_from_msg(request.path)
        self.read_tf_for(path)
        record = self.goals.on_goal(path, self.now_s(), 'action',
                                    bool(request.orientation_required))
        self.action_goals[record.goal_id] = (goal_handle, done)
        self.handle_events()
        await done
        self.action_goals.pop(record.goal_id, None)
        if record.state == GoalState.SUCCEEDED:
            goal_handle.succeed()
        elif record.state == GoalState.CANCELED and goal_handle.is_cancel_requested:
            goal_handle.canceled()
        else:
            goal_handle.abort()
        return conv.follow_path_result_to_msg(record, FollowPath.Result())

    def cancel_action(self, goal_handle: Any) -> CancelResponse:
        for goal_id, (handle, _) in self.action_goals.items():
            if handle is goal_handle:
                ok = self.goals.cancel(goal_id, self.now_s(), 'goal canceled by the client')
                self.handle_events()
                return CancelResponse.ACCEPT if ok else CancelResponse.REJECT
        return CancelResponse.REJECT

    def _deliver(self, token: int, result: Any) -> None:
        """Planning thread: keep the result and hand the start to the executor's thread."""
        self.warmed = True
        if token == self.warm_token:
            return
        with self._ready_lock:
            self._ready = (token, result)
        executor = self.executor
        if executor is not None:        # (a node driven by hand calls on_plan_ready itself)
            executor.create_task(self.on_plan_ready)

    def _estimated(self, token: int, result: Any) -> None:
        """Estimator thread: keep the result and hand it to the executor's thread."""
        with self._estimate_lock:
            self._estimate = result
        executor = self.executor
        if executor is not None:
            executor.create_task(self.on_estimate_ready)

    def on_estimate_ready(self) -> None:
        """Take the estimates (executor thread); publish each when it is used."""
        with self._estimate_lock:
            result, self._estimate = self._estimate, None
        before = self.goals.rotor_estimate, self.goals.ball_estimate
        self.goals.on_estimates(result)
        if self.goals.rotor_estimate is not before[0]:
            self.publish_estimate()
        if self.goals.ball_estimate is not before[1]:
            self.publish_ball_estimate()
        self.handle_events()

    def publish_estimate(self) -> None:
        """~/rotor_estimate: the estimate in use, with its standard deviations and the config's."""
        est = self.goals.rotor_estimate
        if est is None:
            return
        values = {'time_constant': est.time_constant, 'time_constant_sigma':
                  est.time_constant_sigma, 'delay': est.delay, 'delay_sigma': est.delay_sigma,
                  'residual': est.residual, 'samples': est.samples,
                  'stated_time_constant': self.param('feedback.rotor_time_constant'),
                  'stated_delay': self.param('feedback.rotor_delay')}
        status = ros_diagnostics.status(f'{self.get_fully_qualified_name()}/rotor_response',
                                        'ok', 'rotor lag and delay estimated from joint '
                                        'states [s]', values)
        self.estimate_pub.publish(ros_diagnostics.array(self.get_clock().now().to_msg(),
                                                        [status]))

    def publish_ball_estimate(self) -> None:
        """~/ball_estimate: the ball's latest inertia, m R^2, floor and momentum, with sigmas.

        (The plans keep the config's inertia; the floor raises their reserve.)
        """
        est = self.goals.ball_estimate
        if est is None:
            return
        robot = robot_from_flat(dict(self.values))
        values: dict[str, Any] = {}
        for k in range(3):
            values[f'inertia_{k + 1}'] = float(est.inertia[k])
            values[f'inertia_{k + 1}_sigma'] = float(est.inertia_sigma[k])
        values.update({'m_r2': est.d, 'm_r2_sigma': est.d_sigma,
                       'mass': est.d / robot.radius ** 2,
                       'rolling_resistance': float(est.floor[0]),
                       'rolling_resistance_sigma': float(est.floor_sigma[0]),
                       'spin_resistance': float(est.floor[1]),
                       'spin_resistance_sigma': float(est.floor_sigma[1])})
        for k, axis in enumerate('xyz'):
            values[f'momentum_{axis}'] = float(est.momentum[k])
            values[f'momentum_{axis}_sigma'] = float(est.momentum_sigma[k])
        values.update({'residual': est.residual, 'samples': est.samples,
                       'stated_inertia': ', '.join(f'{v:g}' for v in robot.inertia),
                       'stated_mass': robot.mass})
        status = ros_diagnostics.status(f'{self.get_fully_qualified_name()}/ball_inertia',
                                        'ok', "the ball's inertia [kg m^2], m R^2 [kg m^2], "
                                        'floor [N m s] and momentum about the contact point '
                                        '[kg m^2/s] estimated from odometry and joint states',
                                        values)
        self.ball_estimate_pub.publish(ros_diagnostics.array(
            self.get_clock().now().to_msg(), [status]))

    def on_plan_ready(self) -> None:
        """Start the plan that is ready and send its first command at once (executor thread).

        Now is the plan's start time.
        """
        with self._ready_lock:
            ready, self._ready = self._ready, None
        if ready is None:
            return
        self.goals.on_plan_ready(ready[0], ready[1], self.now_s(), time.monotonic())
        self.handle_events()

    def handle_events(self) -> None:
        """Turn the executor's events into log lines, statuses, plan messages and action results.

        Run the command tick while it has work.
        """
        status_changed = False
        for event in self.goals.events():
            if isinstance(event, Log):
                self.log(event)
            elif isinstance(event, StatusChanged):
                status_changed = True
                self.publish_status(event.record)
            elif isinstance(event, PlanStarted):
                self.start_plan(event)
            elif isinstance(event, GoalEnded):
                entry = self.action_goals.get(event.record.goal_id)
                if entry is not None and not entry[1].done():
                    entry[1].set_result(True)
            elif isinstance(event, RotorFailed):
                # (the parameter says which rotor is dead; setting it 0 repairs it)
                status_changed = True
                self.values['dead_rotor'] = event.failure.rotor + 1
                self.set_parameters([Parameter('dead_rotor',
                                               value=event.failure.rotor + 1)])
        if status_changed:
            self.publish_diagnostics()
        if self.goals.needs_tick and not self.ticking:
            self.start_ticks()

    def log(self, event: Log) -> None:
        # (one call site per severity: rclpy refuses a severity change at one call site)
        if event.level == 'error':
            self.get_logger().error(event.text)
        elif event.level == 'warning':
            self.get_logger().warning(event.text)
        else:
            self.get_logger().info(event.text)

    def start_plan(self, event: PlanStarted) -> None:
        """Send a started plan's first command at once, then its messages from the publisher.

        What the messages need of the parameters is read here, on the executor thread.
        """
        self.start_ticks()
        self.on_tick()
        start_ns = int(round(event.run.t0 * 1e9))   # the plan's t = 0
        plan, rate = event.run.plan, event.trajectory_rate
        period, frame = 1.0 / self.values['command_rate_hz'], self.values['frame_id']
        prefix = event.prefix
        self.plan_publisher.submit(lambda: self.publish_plan(plan, rate, period, frame,
                                                             start_ns, prefix))

    def _published(self, token: int, result: Any) -> None:
        """Log a plan's messages that could not be published (publisher thread)."""
        if isinstance(result, Exception):
            self.get_logger().error(f'planned_path not published: {type(result).__name__}: '
                                    f'{result}')

    def publish_plan(self, plan: Plan, trajectory_rate: float | None, period: float,
                     frame: str, start_ns: int,
                     prefix: tuple[Plan, float, float, float] | None = None) -> None:
        """Publish the timed plan (open loop), the planned path and ball trace (publisher thread).

        :param period: the planned path's sampling [s]; :param frame: its frame.
        :param prefix: for a plan that takes over at a switch: the running plan, its plan time
            now and at the switch, the node time now; the planned path starts with that
            stretch (see PlanStarted).
        """
        if trajectory_rate is not None:
            # (closed loop: the simulator must follow the stream, so no timed plan is sent)
            table = plan.sample(plan.times(1.0 / trajectory_rate))
            self.traj_pub.publish(conv.joint_trajectory_to_msg(
                table, self.joints, plan.robot.rotor_inertia, plan.robot.N))
        table = plan.sample(plan.times(period))
        before = None
        if prefix is not None and prefix[2] > prefix[1]:
            running, now_t, at, now = prefix
            zero_ns = int(round((now - now_t) * 1e9))
            # (stamped as if its clock ran at the node's rate: what would come at or after
            # this plan's start, where a slowed clock puts the switch later, is left out)
            tp = np.arange(now_t, at, period)
            tp = tp[zero_ns + np.round(tp * 1e9) < start_ns]
            if tp.size:
                before = (running.sample(tp), zero_ns)
        self.path_pub.publish(conv.planned_path_to_msg(table, frame, start_ns, before))
        self.trace_pub.publish(conv.ball_trace_to_msg(table, plan.robot.radius,
                                                      conv.stamp_from_ns(start_ns)))

    # -- commands -----------------------------------------------------------------------------
    def on_tick(self, now: float | None = None) -> None:
        """One command period: the executor's command out, its events handled.

        :param now: the node clock [s] (None: read it).
        """
        if now is None:
            now = self.now_s()
        command = self.goals.tick(now, time.monotonic(), self.param('odom_timeout'))
        if command is not None:
            speeds, volts = command
            # (as serialized bytes: the message's conversion was a third of a tick; a command
            # stream nobody reads is not sent: the simulator reads one of the two)
            for pub, values in ((self.speed_pub, speeds), (self.volt_pub, volts)):
                if pub.get_subscription_count():
                    pub.publish(conv.command_cdr(values))
        self._ticks += 1
        if self._ticks % self._feedback_every == 0:
            self.publish_feedback()
        self.handle_events()
        if not self.goals.needs_tick:
            self.stop_ticks()

    # -- status -------------------------------------------------------------------------------
    def publish_feedback(self) -> None:
        record = self.goals.current
        if record is None or not record.active or record.goal_id not in self.action_goals:
            return
        handle = self.action_goals[record.goal_id][0]
        if handle.is_active:
            handle.publish_feedback(conv.follow_path_feedback_to_msg(
                record, self.goals.progress(record, self.now_s()),
                self.goals.distance_to_goal(record), self.goals.tracking_error(self.now_s()),
                FollowPath.Feedback()))

    def publish_status(self, record: GoalRecord | None) -> None:
        """One report on ~/goal_status about ``record``."""
        now = self.now_s()
        self.status_pub.publish(conv.goal_status_to_msg(
            record, self.goals.progress(record, now), self.goals.distance_to_goal(record),
            self.get_clock().now().to_msg(), GoalStatus()))
        if record is not None and record.goal_id in self.action_goals:
            self.publish_feedback()

    def on_status_timer(self) -> None:
        """1 Hz: /diagnostics, ~/goal_status while a goal is active, a rotor estimate if due."""
        job = self.goals.estimation_job(self.now_s())
        if job is not None:
            self.estimator.submit(job)
        record = self.goals.reported
        if record is not None and record.active:
            self.publish_status(record)
        self.publish_diagnostics()

    def publish_diagnostics(self) -> None:
        goals = self.goals
        record = goals.reported
        saturated, voltage_saturated = goals.saturation()
        state = record.state if record is not None else GoalState.IDLE
        message = record.message if record is not None else 'waiting for a goal on goal_path'
        level = {GoalState.REJECTED: 'error', GoalState.ABORTED: 'error'}.get(state, 'ok')
        values = {'state': str(state), 'goal_id': record.goal_id if record else 0,
                  'progress': goals.progress(record, self.now_s()),
                  'plan_duration': record.plan_duration if record else 0.0,
                  'distance_to_goal': goals.distance_to_goal(record),
                  'mode': self.param('mode'), 'saturated': saturated,
                  'voltage_saturated': voltage_saturated, 'holding_goal': goals.holding,
                  'use_sim_time': bool(self.param('use_sim_time')),
                  'odometry_received': goals.odom is not None, 'planner_warm': self.warmed}
        est = goals.rotor_estimate
        if est is not None:
            values['rotor_time_constant_estimate'] = est.time_constant
            values['rotor_time_constant_sigma'] = est.time_constant_sigma
            values['rotor_delay_estimate'] = est.delay
            values['rotor_delay_sigma'] = est.delay_sigma
        ball = goals.ball_estimate
        if ball is not None:
            values['inertia_estimate'] = ', '.join(f'{v:.5g}' for v in ball.inertia)
            values['inertia_sigma'] = ', '.join(f'{v:.2g}' for v in ball.inertia_sigma)
            values['m_r2_estimate'] = ball.d
            values['m_r2_sigma'] = ball.d_sigma
        if self.clock_note:
            values['time_base'] = self.clock_note
        if record is not None and record.notes:
            values['plan_notes'] = '; '.join(record.notes)
        if (saturated or voltage_saturated or values.get('plan_notes')) and level == 'ok':
            level = 'warn'
        if goals.dead_rotor is not None:
            failure = goals.rotor_failure
            values['dead_rotor'] = goals.dead_rotor + 1
            values['rotor_failure'] = failure.describe() if failure is not None \
                else f'rotor {goals.dead_rotor + 1} stated failed (dead_rotor)'
            level = 'error'
            message = f'{message} [two-rotor mode: rotor {goals.dead_rotor + 1} failed]'
        else:
            values['dead_rotor'] = 0
        if goals.clock_problem:
            level, message = 'error', goals.clock_problem
        status = ros_diagnostics.status(self.get_fully_qualified_name(), level, message,
                                        values)
        self.diag_pub.publish(ros_diagnostics.array(self.get_clock().now().to_msg(), [status]))

    def on_shutdown(self) -> None:
        """Last word to the rotors: stop."""
        self.speed_pub.publish(conv.command_to_msg([0.0, 0.0, 0.0]))
        self.volt_pub.publish(conv.command_to_msg([0.0, 0.0, 0.0]))

    def destroy_node(self) -> None:
        # no thread of ours may still use the node's publishers once they are destroyed
        self.worker.close()
        self.estimator.close()
        self.plan_publisher.close(timeout=10.0)
        self.action_server.destroy()
        super().destroy_node()


def main(args: Sequence[str] | None = None) -> int:
    return run_node(PlannerNode, 'sphere_planner', DESCRIPTION, PLANNER_TABLE, args)
