"""ROS node ``sphere_replay`` (replay arrives with issue 6; see placeholder.py)."""

from __future__ import annotations

from typing import Sequence

from sphere_common.node_main import run_node
from sphere_log.log_params import REPLAY_TABLE
from sphere_log.placeholder import NotYetNode

DESCRIPTION = """\
Replay a rosbag2 MCAP bag with its original timing. NOT YET IMPLEMENTED: this version starts,
declares its parameters and reports on /diagnostics that it plays nothing."""


def main(args: Sequence[str] | None = None) -> int:
    return run_node(lambda: NotYetNode('sphere_replay', REPLAY_TABLE,
                                       'sphere_replay does not play bags yet (issue 6)'),
                    'sphere_replay', DESCRIPTION, REPLAY_TABLE, args)
