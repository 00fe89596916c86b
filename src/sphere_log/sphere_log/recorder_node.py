"""ROS node ``sphere_recorder`` (recording arrives with issue 6; see placeholder.py)."""

from __future__ import annotations

from typing import Sequence

from sphere_common.node_main import run_node
from sphere_log.log_params import RECORDER_TABLE
from sphere_log.placeholder import NotYetNode

DESCRIPTION = """\
Record topics into a rosbag2-compatible MCAP bag. NOT YET IMPLEMENTED: this version starts,
declares its parameters and reports on /diagnostics that it records nothing."""


def main(args: Sequence[str] | None = None) -> int:
    return run_node(lambda: NotYetNode('sphere_recorder', RECORDER_TABLE,
                                       'sphere_recorder does not record yet (issue 6): '
                                       'nothing is written'),
                    'sphere_recorder', DESCRIPTION, RECORDER_TABLE, args)
