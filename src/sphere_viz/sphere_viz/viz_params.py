"""Parameter table of the live-view bridge ``sphere_bridge`` (pure).

The robot parameters (:data:`sphere_common.robot.ROBOT_TABLE`) give the scene the ball's radius,
the rotor axes and the limits the speed bars and the plots are drawn against; config/sphere.yaml
gives them to every node.
"""

from __future__ import annotations

from sphere_common.param_table import ParamSpec
from sphere_common.robot import ROBOT_TABLE
from sphere_log.log_params import topic_selection

NODE_NAME = 'sphere_bridge'

BRIDGE_TABLE: tuple[ParamSpec, ...] = ROBOT_TABLE + (
    ParamSpec('port', 8765, 'WebSocket port of the Foxglove server, 0 for any free one [-]',
              kind='integer', low=0, high=65535, read_only=True),
    ParamSpec('address', '0.0.0.0', 'address the server listens on (127.0.0.1: this machine '
              'only) [-]', kind='string', read_only=True),
    *topic_selection('relay'),
    ParamSpec('discovery_interval', 0.5, 'how often new and vanished topics are looked for [s]',
              low=0.01, read_only=True),
    ParamSpec('queue_depth', 100, 'ROS subscription history per relayed topic [-]',
              kind='integer', low=1, read_only=True),
    ParamSpec('batch_period', 0.01, 'shortest time between two takes of the ROS messages: they '
              'are relayed in batches, at most this late (less CPU per message) [s]', low=0.0,
              high=1.0, read_only=True),
    ParamSpec('message_backlog', 1024, 'messages queued per client before its oldest are '
              'dropped (a slow client) [-]', kind='integer', low=1, read_only=True),
    ParamSpec('priority', 'low', 'CPU priority of every thread of the bridge against the nodes '
              'it shows: low (nice 10: when the machine is busy the nodes get the CPU first) or '
              'normal (as started) [-]', kind='string', choices=('low', 'normal'),
              read_only=True),
    ParamSpec('scene_rate_hz', 20.0, 'rate of the ball, its transform and the plot channels '
              '[Hz]', low=0.5, high=200.0, read_only=True),
    ParamSpec('floor_rate_hz', 2.0, 'rate of the trace and planned path (sent when they '
              'changed) [Hz]', low=0.1, high=50.0, read_only=True),
    ParamSpec('trace_length', 5000, 'contact points kept in the drawn trace [-]',
              kind='integer', low=2, high=1000000, read_only=True),
)
