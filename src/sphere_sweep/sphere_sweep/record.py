"""One case recorded as a rosbag2 MCAP bag, as the nodes would have published it (pure).

:class:`CaseRecorder` is the ``observer`` of :func:`sphere_harness.scenario_run.run_scenario`:
it turns what the harness reads and sends into the messages of the node graph, serialised to
CDR from the installed message definitions (``mcap-ros2-support``'s encoder, no rclpy), and
:meth:`CaseRecorder.write` puts them in a bag (:class:`sphere_log.bag.writer.BagWriter`) that
``sphere_plot`` and any rosbag2 reader read:

- ``/odom`` (nav_msgs/Odometry): the odometry read at its stamp (noise included, as sent);
- ``/joint_states`` (sensor_msgs/JointState): the rotor speeds;
- ``/rotor_speed_controller/commands`` and ``/rotor_voltage_controller/commands``
  (std_msgs/Float64MultiArray): each command;
- ``/sphere_planner/planned_path`` (nav_msgs/Path): each plan's contact path, stamped per pose;
- ``/sphere_planner/goal_status`` (sphere_interfaces/GoalStatus): the goal's state changes.

Times are the case's sim time (the goal sent at 0); log time equals the stamp.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from sphere_log.bag import qos
from sphere_log.bag.writer import BagWriter, Topic
from sphere_log.schema import definition

ODOM, JOINTS = '/odom', '/joint_states'
SPEEDS, VOLTAGES = '/rotor_speed_controller/commands', '/rotor_voltage_controller/commands'
PLAN, STATUS = '/sphere_planner/planned_path', '/sphere_planner/goal_status'
TYPES = {ODOM: 'nav_msgs/msg/Odometry', JOINTS: 'sensor_msgs/msg/JointState',
         SPEEDS: 'std_msgs/msg/Float64MultiArray', VOLTAGES: 'std_msgs/msg/Float64MultiArray',
         PLAN: 'nav_msgs/msg/Path', STATUS: 'sphere_interfaces/msg/GoalStatus'}
LATCHED = (PLAN, STATUS)
#: Spacing of the planned path's poses [s].
PATH_STEP = 0.05


def _time(t: float) -> dict[str, int]:
    ns = int(round(t * 1e9))
    return {'sec': ns // 10**9, 'nanosec': ns % 10**9}


def _header(t: float, frame: str = 'odom') -> dict[str, Any]:
    return {'stamp': _time(t), 'frame_id': frame}


def _xyz(v) -> dict[str, float]:
    return {'x': float(v[0]), 'y': float(v[1]), 'z': float(v[2])}


def _quat(q) -> dict[str, float]:
    return {'w': float(q[0]), 'x': float(q[1]), 'y': float(q[2]), 'z': float(q[3])}


class CaseRecorder:
    """Collects a case's messages (call it as the run's observer), then writes the bag."""

    def __init__(self, joint_names: tuple[str, ...] = ('rotor_1', 'rotor_2', 'rotor_3')
                 ) -> None:
        from mcap_ros2._dynamic import serialize_dynamic
        self.joint_names = list(joint_names)
        self.schemas = {t: definition(t) for t in set(TYPES.values())}
        self._encode = {t: serialize_dynamic(t, text)[t] for t, text in self.schemas.items()}
        self.messages: list[tuple[str, float, bytes]] = []

    def _add(self, topic: str, t: float, message: dict[str, Any]) -> None:
        self.messages.append((topic, t, self._encode[TYPES[topic]](message)))

    def __call__(self, kind: str, t: float, value: Any) -> None:
        if kind == 'odom':
            self._add(ODOM, t, {
                'header': _header(t), 'child_frame_id': 'base_link',
                'pose': {'pose': {'position': _xyz(value.position),
                                  'orientation': _quat(value.quat)}},
                'twist': {'twist': {'linear': _xyz(value.velocity),
                                    'angular': _xyz(value.omega)}}})
        elif kind == 'joint_states':
            self._add(JOINTS, t, {'header': _header(t, ''), 'name': self.joint_names,
                                  'position': [], 'velocity': [float(w) for w in value],
                                  'effort': []})
        elif kind == 'command':
            speeds, voltages = value
            self._add(SPEEDS, t, {'data': [float(w) for w in speeds]})
            self._add(VOLTAGES, t, {'data': [float(u) for u in voltages]})
        elif kind == 'plan':
            plan, t0 = value.run.plan, value.run.t0
            times = plan.times(PATH_STEP)
            table = plan.sample(times)
            self._add(PLAN, t, {'header': _header(t), 'poses': [
                {'header': _header(t0 + float(s)),
                 'pose': {'position': _xyz((*p, 0.0)), 'orientation': _quat(q)}}
                for s, p, q in zip(times, table.position, table.quat)]})
        elif kind == 'status':
            record = value
            self._add(STATUS, t, {
                'header': _header(t), 'goal_id': int(record.goal_id),
                'goal_stamp': _time(0.0), 'goal_frame_id': record.path.frame_id,
                'source': record.source, 'state': record.state.value,
                'message': record.message, 'active': bool(record.active),
                'progress': 0.0, 'distance_to_goal': float('nan'),
                'plan_duration': float(record.plan_duration)})

    def write(self, path: str | Path) -> dict[str, Any]:
        """Write the bag directory ``path`` (it must not exist); return its metadata."""
        writer = BagWriter(path)
        for topic, type_name in TYPES.items():
            durability = 'transient_local' if topic in LATCHED else 'volatile'
            depth = 1 if topic in LATCHED else 10
            writer.add_topic(Topic(topic, type_name, self.schemas[type_name],
                                   qos.to_yaml([qos.profile(depth=depth,
                                                            durability=durability)])))
        for topic, t, data in sorted(self.messages, key=lambda m: m[1]):
            ns = int(round(t * 1e9))
            writer.write(topic, data, ns, ns)
        return writer.close()
