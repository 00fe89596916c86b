"""A node that holds its parameter table and says on /diagnostics what it cannot do yet.

The recorder and the replay are issue 6; until then their executables start, declare their
parameters, answer ``--help`` and report, every second, that they do not record or play.
"""

from __future__ import annotations

from typing import Any, Sequence

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node

from sphere_common import ros_diagnostics
from sphere_common.param_table import ParamSpec
from sphere_common.ros_params import declare_table


class NotYetNode(Node):
    """Declares ``table`` and reports ``missing`` as an error status once a second."""

    def __init__(self, name: str, table: Sequence[ParamSpec], missing: str,
                 **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        self.values = declare_table(self, table)
        self.missing = missing
        self.pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.get_logger().error(missing)
        self.create_timer(1.0, self.report)

    def report(self) -> None:
        status = ros_diagnostics.status(self.get_fully_qualified_name(), 'error', self.missing,
                                        {'state': 'not implemented'})
        self.pub.publish(ros_diagnostics.array(self.get_clock().now().to_msg(), [status]))
