"""ROS node ``sphere_sim``: the simulated ball on sim time.

Subscribes (relative names): ``rotor_speed_controller/commands`` and
``rotor_voltage_controller/commands`` (std_msgs/Float64MultiArray, ros2_control forward-command
convention, values in the order of ``joints``), ``rotor_trajectory_controller/joint_trajectory``
(trajectory_msgs/JointTrajectory). Publishes ``odom``, ``joint_states``, ``markers``,
``tf`` (``publish_tf``), ``tf_static`` and ``robot_description`` (latched), ``/clock`` (when
``publish_clock``) and ``/diagnostics``. Services ``~/reset``, ``~/pause``,
``~/resume`` (std_srvs/Trigger).
"""

from __future__ import annotations

import time
from typing import Any, Callable, Sequence

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
import numpy as np
import rclpy.clock
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger
from tf2_msgs.msg import TFMessage
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

from sphere_common import ros_diagnostics
from sphere_common.errors import SphereError
from sphere_common.node_main import run_node
from sphere_common.robot import robot_from_flat
from sphere_common.ros_params import declare_table
from sphere_common.urdf import robot_urdf
from sphere_sim import ros_conversions as conv
from sphere_sim.delays import DelayLine
from sphere_sim.dynamics import Floor, rotation
from sphere_sim.faults import parse_faults
from sphere_sim.lockstep import Lockstep
from sphere_sim.realtime import RealTimeSim, SimSettings
from sphere_sim.sensors import read_odometry
from sphere_sim.sim_params import check_sim, NODE_NAME, SIM_TABLE

DESCRIPTION = """\
Simulate the Chaplygin sphere with three rotors in real time (fixed-step RK4 of the full
dynamics (2.6)+(2.7)), on sim time it owns. Takes rotor-speed or voltage commands and timed
rotor trajectories; publishes odometry, joint states, markers, /clock and its health on
/diagnostics."""

WALL_TICK = 0.002
#: Round-off allowance of the publishing schedules [s]: sim time grows in physics steps, so
#: t + 1 / rate is met after exactly rate-many steps, not one step late.
SCHEDULE_SLACK = 1e-9
#: Wall time after which a lockstep that waits publishes its /clock again [s] (a subscriber on
#: best effort, as rclpy's clock and the planner's ticks are, may have lost it); held at the
#: start, the odometry and joint states too (a node that starts later has not heard them).
HELD_CLOCK_REPEAT = 0.1
#: Writable parameters held in the simulator's settings and floor (applied on set).
SETTINGS_PARAMS = {'command_timeout', 'stop_ramp_time', 'initial_x', 'initial_y',
                   'initial_orientation', 'pushes', 'rotor_faults'}
FLOOR_PARAMS = {'rolling_resistance', 'spin_resistance', 'bearing_friction'}


def settings_from(v: dict) -> SimSettings:
    """Return the real-time settings from parameter values."""
    return SimSettings(v['input'], v['stream_follow'], v['servo_time_constant'],
                       v['physics_rate_hz'], v['command_timeout'], v['stop_ramp_time'],
                       v['initial_x'], v['initial_y'], tuple(v['initial_orientation']),
                       tuple(v['pushes']), v['stepper'] == 'compiled', v['command_delay'],
                       v['delay_jitter'], v['delay_seed'],
                       parse_faults(v['rotor_faults']))


def floor_from(v: dict) -> Floor:
    """Return the floor's dissipation from parameter values."""
    return Floor(v['rolling_resistance'], v['spin_resistance'], v['bearing_friction'])


class SimNode(Node):
    """Thin node around :class:`sphere_sim.realtime.RealTimeSim`."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.values = declare_table(self, SIM_TABLE, check_sim)
        v = self.values
        self.robot = robot_from_flat(v)
        self.sim = RealTimeSim(self.robot, floor_from(v), settings_from(v))
        self.joints: Sequence[str] = list(v['joints'])
        self.rng = np.random.default_rng(v['noise_seed'])
        # the readings' transport delays (the commands' is the simulator's own)
        jitter = np.random.default_rng(v['delay_seed'] + 1)
        self.odom_line = DelayLine(v['odom_delay'], v['delay_jitter'], jitter)
        self.joint_line = DelayLine(v['joint_states_delay'], v['delay_jitter'], jitter)
        self.lockstep = Lockstep(v['lockstep_period'], v['lockstep_timeout'])
        self.paused = False
        self.problem = ''
        self.trail: list[tuple[float, float, float]] = []
        self.contact: list[np.ndarray] = []
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.odom_pub = self.create_publisher(Odometry, 'odom', reliable)
        # the exact state (no noise, no delay), for tests and studies that judge the robot
        self.truth_pub = self.create_publisher(Odometry, 'ground_truth', reliable)
        self.joint_pub = self.create_publisher(JointState, 'joint_states', 10)
        self.marker_pub = self.create_publisher(MarkerArray, 'markers', 1)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.clock_pub = self.create_publisher(Clock, '/clock', 10) if v['publish_clock'] \
            else None
        # tf as tf2 and robot_state_publisher have it: /tf reliable, depth 100; /tf_static and
        # robot_description latched. Relative names: /tf without a namespace, <ns>/tf with one
        # (as Nav2's multi-robot set-ups remap it)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.tf_pub = self.create_publisher(
            TFMessage, 'tf', QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)) \
            if v['publish_tf'] else None
        self.tf_static_pub = self.create_publisher(TFMessage, 'tf_static', latched)
        self.description_pub = self.create_publisher(String, 'robot_description', latched)
        self.description_pub.publish(String(data=robot_urdf(self.robot, self.joints,
                                                            v['base_frame'])))
        if len(v['map_to_odom']) == 3:
            x, y, yaw = v['map_to_odom']
            self.tf_static_pub.publish(TFMessage(transforms=[conv.planar_transform(
                v['map_frame'], v['odom_frame'], x, y, yaw, Time())]))
        # The planner publishes speeds, voltages and the timed plan, each only while someone
        # reads it; the simulator subscribes to the one its (read-only) input parameters name,
        # so the planner sends nothing else (the voltages' stream was a tenth of a held goal's
        # CPU in the planner and a message per tick to convert here).
        if v['input'] == 'voltage':
            self.create_subscription(Float64MultiArray, 'rotor_voltage_controller/commands',
                                     self.on_voltages, 10)
        elif v['speed_source'] == 'stream':
            self.create_subscription(Float64MultiArray, 'rotor_speed_controller/commands',
                                     self.on_speeds, 10)
        else:
            self.create_subscription(JointTrajectory,
                                     'rotor_trajectory_controller/joint_trajectory',
                                     self.on_trajectory, 10)
        self.create_service(Trigger, '~/reset', self.on_reset)
        self.create_service(Trigger, '~/pause', self.on_pause)
        self.create_service(Trigger, '~/resume', self.on_resume)
        self.next_publish = 0.0
        self.next_marker = 0.0
        self.next_diag = 0.0
        self.next_clock = 0.0
        self.clock_wall = 0.0          # wall time of the last /clock published
        self.state_wall = 0.0          # ... of the last odometry
        self.wall = time.monotonic()
        self.tick_sim = 0.0
        self.achieved = 0.0
        # Without /clock of its own the simulator is a robot on the node clock: it steps by
        # the node clock's progress and stamps with it (sim time 0 is the node clock at start).
        self.follow_clock = not v['publish_clock']
        self.node_clock_last = self.get_clock().now().nanoseconds
        self.stamp_offset = self.node_clock_last * 1e-9 if self.follow_clock else 0.0
        self.add_post_set_parameters_callback(self.on_parameters_set)
        # The stepping timer runs on the steady clock: on its own sim time (use_sim_time) a
        # timer on the node clock would wait for the /clock that only this timer publishes.
        self.create_timer(WALL_TICK, self.on_tick, clock=rclpy.clock.Clock(
            clock_type=rclpy.clock.ClockType.STEADY_TIME))

    def on_parameters_set(self, params: list[Parameter]) -> None:
        """Apply the writable parameters the simulator does not read on every use."""
        names = {p.name for p in params}
        v = {n: self.get_parameter(n).value for n in self.values}
        if names & SETTINGS_PARAMS or names & FLOOR_PARAMS:
            self.sim.update(settings_from(v), floor_from(v))
        if 'lockstep_timeout' in names:
            self.lockstep.timeout = v['lockstep_timeout']
        if 'noise_seed' in names:
            self.rng = np.random.default_rng(v['noise_seed'])

    # -- commands -----------------------------------------------------------------------------
    def _reject(self, exc: SphereError) -> None:
        self.problem = str(exc)
        self.get_logger().warn(f'command rejected: {exc}', throttle_duration_sec=1.0)

    def on_speeds(self, msg: Float64MultiArray) -> None:
        self._command(msg, self.robot.rotor_speed_limit, 'rotor speed', self.sim.command_speeds)

    def on_voltages(self, msg: Float64MultiArray) -> None:
        self._command(msg, self.robot.voltage_limit, 'voltage', self.sim.command_voltages)

    def _command(self, msg: Float64MultiArray, limit: float, what: str, apply) -> None:
        """Apply a streamed command within ``limit``, or reject it with the reason."""
        try:
            apply(conv.command_from_msg(msg.data, 3, limit, what))
        except SphereError as exc:
            self._reject(exc)
            return
        if self.lockstep.free:
            self.get_logger().info('lockstep: commands again; sim time waits for them')
        self.lockstep.command(self.sim.t)

    def on_trajectory(self, msg: JointTrajectory) -> None:
        try:
            t, w, dw = conv.trajectory_from_msg(msg.joint_names, self.joints, msg.points,
                                                self.robot.rotor_speed_limit)
            self.sim.command_trajectory(t, w, dw)
        except SphereError as exc:
            self._reject(exc)

    def on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Any:
        self.sim.reset()
        self.lockstep.reset()
        self.odom_line.clear()
        self.joint_line.clear()
        self.trail.clear()
        self.contact.clear()
        self.next_publish = self.next_marker = self.next_diag = self.next_clock = 0.0
        response.success, response.message = True, 'reset to the initial state'
        return response

    def on_pause(self, request: Trigger.Request, response: Trigger.Response) -> Any:
        self.paused = True
        response.success, response.message = True, 'paused'
        return response

    def on_resume(self, request: Trigger.Request, response: Trigger.Response) -> Any:
        self.paused = False
        self.wall = time.monotonic()
        response.success, response.message = True, 'resumed'
        return response

    # -- time ---------------------------------------------------------------------------------
    def on_tick(self) -> None:
        # Every tick advances the same sim time, so /clock moves in even steps and nodes on sim
        # time see regular ticks; when the machine cannot keep up, sim time runs slower than
        # real_time_factor asks (the achieved factor is on /diagnostics).
        now = time.monotonic()
        self.achieved = 0.9 * self.achieved + 0.1 * (self.tick_sim / max(now - self.wall, 1e-6))
        self.wall = now
        self.tick_sim = 0.0
        clock_ns = self.get_clock().now().nanoseconds
        elapsed = (clock_ns - self.node_clock_last) * 1e-9
        self.node_clock_last = clock_ns
        if not self.paused:
            if self.follow_clock:
                # (a clock that jumps back or far ahead is not followed into the past or
                # through a hole: at most 50 ms per tick)
                self.tick_sim = min(max(elapsed, 0.0), 0.05)
            else:
                self.tick_sim = WALL_TICK * self.get_parameter('real_time_factor').value
                self.tick_sim = self._lockstep_limit(now)
            try:
                self.sim.advance(self.tick_sim)
            except SphereError as exc:
                self.problem = f'{exc}; simulation reset'
                self.get_logger().error(self.problem)
                self.sim.reset()
        if self.follow_clock:
            # stamps are the node clock at the state's time (a tick longer than 50 ms, or a
            # pause, is skipped rather than replayed late)
            self.stamp_offset = clock_ns * 1e-9 - self.sim.carry - self.sim.t
        self.log_pushes()
        self.publish()

    def _lockstep_limit(self, wall: float) -> float:
        """Return the tick's sim time, held back by the lockstep (see sphere_sim.lockstep)."""
        was_free = self.lockstep.free
        step = self.lockstep.limit(self.sim.t + self.sim.carry, self.tick_sim, wall)
        if self.lockstep.free and not was_free:
            self.get_logger().info(
                f'lockstep: no command for {self.lockstep.timeout:g} s of wall time; sim time '
                'runs free until the next')
        return step

    def log_pushes(self) -> None:
        for t, jx, jy in self.sim.applied_pushes:
            self.get_logger().info(f'push applied at t = {t:.4f} s: impulse ({jx:.4g}, '
                                   f'{jy:.4g}) N s in {self.values["odom_frame"]}')
        self.sim.applied_pushes.clear()
        for t, fault in self.sim.applied_faults:
            self.get_logger().warn(f'rotor fault at t = {t:.4f} s: {fault.describe()}')
        self.sim.applied_faults.clear()

    def publish(self) -> None:
        t = self.sim.t + self.stamp_offset
        if self.lockstep.active:
            # in lockstep /clock is published where sim time stops, and only there (see
            # sphere_sim.lockstep): the commander fires at the time it waits at
            due = False
            held = self.lockstep.waiting and (
                self.lockstep.clock != self.sim.t
                or time.monotonic() - self.clock_wall > HELD_CLOCK_REPEAT)
        else:
            due, held = self.sim.t + SCHEDULE_SLACK >= self.next_clock, False
        if self.clock_pub is not None and (due or held):
            if due:
                self.next_clock = self.sim.t + 1.0 / self.get_parameter('clock_rate_hz').value
            self.lockstep.published(self.sim.t)
            self.clock_wall = time.monotonic()
            self.clock_pub.publish(Clock(clock=conv.stamp_from_seconds(t)))
        v = self.values
        again = self.lockstep.held_at_start and \
            time.monotonic() - self.state_wall > HELD_CLOCK_REPEAT
        if self.sim.t + SCHEDULE_SLACK >= self.next_publish or again:
            self.state_wall = time.monotonic()
            self.next_publish = self.sim.t + 1.0 / self.get_parameter('publish_rate_hz').value
            std = (self.get_parameter('odom_noise_position').value,
                   self.get_parameter('odom_noise_angle').value,
                   self.get_parameter('odom_noise_twist').value)
            reading = read_odometry(self.robot, self.sim.y, self.rng, std)
            self._send(self.odom_line, self.publish_odometry, conv.odometry_to_msg(
                reading, t, v['odom_frame'], v['base_frame']))
            if self.truth_pub.get_subscription_count():
                self.truth_pub.publish(conv.odometry_to_msg(
                    read_odometry(self.robot, self.sim.y), t, v['odom_frame'],
                    v['base_frame']))
            self._send(self.joint_line, self.publish_joints, conv.joint_state_to_msg(
                self.joints, self.sim.y, self.sim.motor_torque(), t))
            self.trail.append((self.sim.y[0], self.sim.y[1], 0.0))
            del self.trail[:-2000]
            # contact direction gamma in body axes: the trace the floor leaves on the shell
            self.contact.append(rotation(self.sim.y[2:6])[2].copy())
            del self.contact[:-2000]
        for line, publish in ((self.odom_line, self.publish_odometry),
                              (self.joint_line, self.publish_joints)):
            for msg in line.pop_due(self.sim.t):
                publish(msg)
        rate = self.get_parameter('marker_rate_hz').value
        if rate > 0 and self.sim.t + SCHEDULE_SLACK >= self.next_marker:
            self.next_marker = self.sim.t + 1.0 / rate
            rq = rotation(self.sim.y[2:6])
            centre = np.array([self.sim.y[0], self.sim.y[1], self.robot.radius])
            on_shell = centre + (-self.robot.radius * 1.01) * np.array(self.contact) @ rq.T \
                if self.contact else np.zeros((0, 3))
            self.marker_pub.publish(conv.markers_to_msg(
                self.robot, self.sim.y, np.array(self.trail), on_shell, t, v['odom_frame']))
        if self.sim.t + SCHEDULE_SLACK >= self.next_diag or self.problem:
            self.next_diag = self.sim.t + 1.0
            self.publish_diagnostics(t)

    def lockstep_state(self) -> str:
        """off, running free (the timeout ran out), or in step (held at the start too)."""
        if self.lockstep.period <= 0.0:
            return 'off'
        return 'in step' if self.lockstep.active else 'free'

    def _send(self, line: DelayLine, publish: Callable[[Any], None], msg: Any) -> None:
        """Publish a reading now, or hold it for its transport delay (sim time)."""
        if line.active:
            line.push(self.sim.t, msg)
        else:
            publish(msg)

    def publish_odometry(self, msg: Odometry) -> None:
        """Publish the odometry, and its pose on /tf (odom -> base_link, the same stamp)."""
        self.odom_pub.publish(msg)
        if self.tf_pub is not None:
            self.tf_pub.publish(TFMessage(transforms=[conv.odometry_transform(msg)]))

    def publish_joints(self, msg: JointState) -> None:
        """Publish the joint states, and the rotors' frames on /tf at their angles."""
        self.joint_pub.publish(msg)
        if self.tf_pub is not None:
            self.tf_pub.publish(TFMessage(transforms=conv.rotor_transforms(
                self.robot, msg, self.values['base_frame'])))

    def publish_diagnostics(self, t: float) -> None:
        health = self.sim.health()
        level, message = 'ok', 'simulating'
        if self.sim.stale:
            level, message = 'warn', 'rotor commands stale: rotors ramped to zero'
        if self.problem:
            level, message = 'warn', self.problem
            self.problem = ''
        if self.paused:
            message = 'paused'
        values = dict(health, sim_time=t, input=self.values['input'], stale=self.sim.stale,
                      achieved_real_time_factor=self.achieved, lockstep=self.lockstep_state(),
                      rotor_faults='; '.join(f.describe() for f in self.sim.active_faults)
                      or 'none')
        status = ros_diagnostics.status(self.get_fully_qualified_name(), level, message, values)
        self.diag_pub.publish(ros_diagnostics.array(conv.stamp_from_seconds(t), [status]))


def main(args: Sequence[str] | None = None) -> int:
    return run_node(SimNode, 'sphere_sim', DESCRIPTION, SIM_TABLE, args)
