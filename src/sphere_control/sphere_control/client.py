"""A client of the planner's goals, named as Nav2's simple commander (``BasicNavigator``) is.

:class:`SphereCommander` sends a path through the planner's ``follow_path`` action (with or
without a required final orientation), keeps the latest feedback, cancels, and waits for the
result, with the names Nav2 users know, in this project's snake_case::

    rclpy.init()
    commander = SphereCommander()                 # its own node, or SphereCommander(node=...)
    commander.wait_until_ready()
    commander.follow_path([(0, 0), (0.5, 0.2)], orientation=(1, 0, 0, 0),
                          orientation_required=True)
    while not commander.is_task_complete():
        feedback = commander.get_feedback()       # FollowPath.Feedback or None
    if commander.get_result() == TaskResult.SUCCEEDED:
        print(commander.result.message)           # the FollowPath.Result
    commander.destroy()

Nav2's ``followPath``, ``isTaskComplete``, ``getFeedback``, ``getResult``, ``cancelTask`` and
``TaskResult`` are ``follow_path``, ``is_task_complete``, ``get_feedback``, ``get_result``,
``cancel_task`` and :class:`TaskResult` here; ``wait_for_result`` spins until the end.

:class:`StatusFollower` follows a goal sent on the ``goal_path`` topic in the planner's
``goal_status`` reports instead (by the goal's echoed header, then by its id).
"""

from __future__ import annotations

from enum import IntEnum
import time
from typing import Any, Callable, Sequence

from action_msgs.msg import GoalStatus as ActionStatus
from nav_msgs.msg import Path
import numpy as np
import rclpy
from rclpy.action import ActionClient
from rclpy.node import Node
from sphere_interfaces.action import FollowPath

from sphere_control.ros_conversions import goal_to_msg

#: How long one spin of :meth:`SphereCommander.is_task_complete` waits for work [s].
SPIN_PERIOD = 0.05


class TaskResult(IntEnum):
    """How the last task ended (Nav2's ``TaskResult``)."""

    UNKNOWN = 0
    SUCCEEDED = 1
    CANCELED = 2
    FAILED = 3


class SphereCommander:
    """Goals through ``<planner>/follow_path``; see the module's docstring.

    :param node: the node to use (a test's, a user's); None: one of its own,
        ``sphere_commander`` (rclpy must be initialised), destroyed by :meth:`destroy`.
    :param planner: the planner node's name, relative to the node's namespace.
    :param executor: spins the node while waiting (None: ``rclpy.spin_once`` on the node).
    :param on_feedback: called with each FollowPath.Feedback as it arrives.
    """

    def __init__(self, node: Node | None = None, planner: str = 'sphere_planner',
                 executor: Any = None,
                 on_feedback: Callable[[Any], None] | None = None) -> None:
        self._own_node = node is None
        self.node = rclpy.create_node('sphere_commander') if node is None else node
        self.executor = executor
        self.on_feedback = on_feedback
        self.action = ActionClient(self.node, FollowPath, f'{planner}/follow_path')
        self.handle: Any = None
        self.feedback: Any = None
        self.result: Any = None         # the last FollowPath.Result
        self.status = ActionStatus.STATUS_UNKNOWN
        self._result_future: Any = None

    # -- waiting ---------------------------------------------------------------------------
    def spin(self, timeout: float = SPIN_PERIOD) -> None:
        """Let the node's callbacks run for at most ``timeout`` [s]."""
        if self.executor is not None:
            self.executor.spin_once(timeout_sec=timeout)
        else:
            rclpy.spin_once(self.node, timeout_sec=timeout)

    def spin_until(self, predicate: Callable[[], bool], timeout: float | None) -> bool:
        """Spin until ``predicate()`` or ``timeout`` [s] (None: no limit); return the predicate."""
        deadline = np.inf if timeout is None else time.monotonic() + timeout
        while not predicate() and time.monotonic() < deadline:
            self.spin()
        return bool(predicate())

    def wait_until_ready(self, timeout: float | None = 10.0) -> bool:
        """Wait for the planner's action server (Nav2: ``waitUntilNav2Active``)."""
        return self.spin_until(self.action.server_is_ready, timeout)

    # -- the task --------------------------------------------------------------------------
    def follow_path(self, path: Path | Sequence[Sequence[float]],
                    orientation: Sequence[float] | None = None,
                    orientation_required: bool = False, frame: str = 'odom',
                    timeout: float | None = 10.0) -> bool:
        """Send a goal; return whether the planner accepted it (a rejection comes as its result).

        :param path: a nav_msgs/Path, or waypoints (n, 2) [m] in ``frame``.
        :param orientation: (w, x, y, z) of the last pose, for waypoints (default identity).
        :param orientation_required: the ball must end in the last pose's orientation.
        :param timeout: how long to wait for the planner's answer [s].
        """
        if not isinstance(path, Path):
            quat = (1.0, 0.0, 0.0, 0.0) if orientation is None else tuple(orientation)
            path = goal_to_msg(np.asarray(path, dtype=float), frame, quat)
        if path.header.stamp.sec == 0 and path.header.stamp.nanosec == 0:
            path.header.stamp = self.node.get_clock().now().to_msg()
        self.handle, self.feedback, self.result = None, None, None
        self.status, self._result_future = ActionStatus.STATUS_UNKNOWN, None
        sent = self.action.send_goal_async(
            FollowPath.Goal(path=path, orientation_required=bool(orientation_required)),
            feedback_callback=self._feedback)
        if not self.spin_until(sent.done, timeout):
            return False
        self.handle = sent.result()
        if not self.handle.accepted:
            return False
        self._result_future = self.handle.get_result_async()
        return True

    def is_task_complete(self) -> bool:
        """Spin once; True when the task has ended (or there is none)."""
        if self._result_future is None:
            return True
        if not self._result_future.done():
            self.spin()
        if not self._result_future.done():
            return False
        answer = self._result_future.result()
        self.status, self.result = answer.status, answer.result
        return True

    def wait_for_result(self, timeout: float | None = None) -> TaskResult:
        """Spin until the task ends (or ``timeout`` [s]); return :meth:`get_result`."""
        self.spin_until(self.is_task_complete, timeout)
        return self.get_result()

    def get_feedback(self) -> Any:
        """Return the latest FollowPath.Feedback of the task (None before the first)."""
        return self.feedback

    def get_result(self) -> TaskResult:
        """Return how the task ended (UNKNOWN while it runs)."""
        if self.result is None:
            return TaskResult.UNKNOWN
        if self.status == ActionStatus.STATUS_SUCCEEDED:
            return TaskResult.SUCCEEDED
        if self.status == ActionStatus.STATUS_CANCELED:
            return TaskResult.CANCELED
        return TaskResult.FAILED

    def cancel_task(self, timeout: float | None = 5.0) -> bool:
        """Ask the planner to cancel the task (it ramps the rotors to zero); True if it agreed."""
        if self.handle is None or self.is_task_complete():
            return False
        done = self.handle.cancel_goal_async()
        if not self.spin_until(done.done, timeout):
            return False
        return len(done.result().goals_canceling) > 0

    def destroy(self) -> None:
        """Destroy the action client (and the node, if it is the commander's own)."""
        self.action.destroy()
        if self._own_node:
            self.node.destroy_node()

    def _feedback(self, message: Any) -> None:
        self.feedback = message.feedback
        if self.on_feedback is not None:
            self.on_feedback(message.feedback)


class StatusFollower:
    """Finds one goal in a stream of GoalStatus reports and notices its end.

    The goal is recognised by its echoed header (stamp, frame_id); from then on its id is
    followed. ``end`` is the report that ended it: its own final report, or the first report
    about a newer goal (then its own final report was overwritten on the depth-1 topic).
    """

    def __init__(self, stamp: tuple[int, int], frame_id: str) -> None:
        self.stamp, self.frame_id = stamp, frame_id
        self.goal_id = 0
        self.end: Any = None

    def update(self, report: Any) -> Any:
        """Take one report; returns the ending report once there is one."""
        if self.end is not None:
            return self.end
        if not self.goal_id and (report.goal_stamp.sec, report.goal_stamp.nanosec) == \
                self.stamp and report.goal_frame_id == self.frame_id:
            self.goal_id = report.goal_id
        if self.goal_id and (report.goal_id == self.goal_id and not report.active
                             or report.goal_id > self.goal_id):
            self.end = report
        return self.end
