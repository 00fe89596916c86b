"""The Jazzy ``main()`` every node shares: help text, init, spin, safe shutdown.

SIGINT and SIGTERM end the spin here (rclpy's own signal handler is turned off), so a node's
``on_shutdown()`` still runs with a live context and can publish its last, safe command (zero
rotor speeds) before the node is destroyed. While the node spins, a signal only sets a flag the
spin loop checks between callbacks: an exception raised wherever the main thread happens to be
would cut a callback in half (seen: the recorder's chunk flush, interrupted after the chunk's
bytes were taken and before they were written, left a bag whose index named 221 messages and
whose data held none). A second signal while spinning, or one during start-up, raises
KeyboardInterrupt (a way out of a callback that hangs); signals during ``on_shutdown()`` are
noted and nothing more, so that the last command and the bag's summary are written whole.

Every node spins on rclpy's ``EventsExecutor`` (C++, event queue): the Python
``SingleThreadedExecutor`` rebuilds its wait set from every entity (subscriptions, timers,
parameter services, the action server's parts) on each wake-up, hundreds of times a second at
100 Hz, which was half of a holding planner's CPU and of the simulator's. Work handed over from
another thread goes through ``executor.create_task`` (thread-safe in both executors), not a
guard condition, which the EventsExecutor of Jazzy does not take.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
from typing import Callable, Mapping, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
from rclpy.utilities import remove_ros_args

from sphere_common.errors import SphereError
from sphere_common.param_table import ParamSpec


#: What rclpy says when a take cannot convert the message it received.
TAKE_FAILURE = 'Unable to convert call argument'
#: Largest ROS_DOMAIN_ID: DDS derives UDP ports 7400 + 250 id + offsets, past 65535 beyond it.
MAX_DOMAIN_ID = 232


def check_domain_id(environ: Mapping[str, str]) -> None:
    """Check ROS_DOMAIN_ID as DDS needs it, so that a node says why it cannot start.

    (Fast DDS's own words are only "Calculated port number is too high".)

    :raises SphereError: when it is set but not an integer in 0-232.
    """
    text = environ.get('ROS_DOMAIN_ID', '').strip()
    if not text:
        return
    try:
        value = int(text)
    except ValueError:
        value = -1
    if not 0 <= value <= MAX_DOMAIN_ID:
        raise SphereError(f'ROS_DOMAIN_ID={text!r} cannot be used: it must be an integer '
                          f'0-{MAX_DOMAIN_ID} (DDS derives its UDP ports 7400 + 250 x the id '
                          '+ offsets from it, and they pass 65535 beyond 232)')


def help_parser(prog: str, description: str,
                table: Sequence[ParamSpec] = ()) -> argparse.ArgumentParser:
    """Argument parser whose ``--help`` lists the node's ROS parameters."""
    lines = ['ROS parameters (set with --ros-args -p name:=value or --params-file FILE):']
    for spec in table:
        default = list(spec.default) if isinstance(spec.default, tuple) else spec.default
        extra = f' {spec.range_text}' if spec.range_text else ''
        lines.append(f'  {spec.name} = {default!r}{extra}\n      {spec.description}')
    return argparse.ArgumentParser(prog=prog, description=description,
                                   epilog='\n'.join(lines),
                                   formatter_class=argparse.RawDescriptionHelpFormatter)


#: Set by SIGINT/SIGTERM: the spin loop ends when it sees it (between callbacks), also when a
#: KeyboardInterrupt raised at start-up is swallowed by library code it lands in (seen under
#: load during the first numba compile).
_stop_requested = threading.Event()
#: Longest time [s] the spin loop leaves to the executor before it looks at the stop flag,
#: the node's ``finished`` and the context.
SPIN_SLICE = 0.1
#: What a signal does now: 'raise' (before run_node), 'flag' (starting and spinning: a
#: second signal raises), 'ignore' (shutting down).
_signal_mode = 'raise'


#: Completed by a signal while spinning: the executor returns after the callback it runs.
_stop_future: Future | None = None


def _on_signal(signum: int, frame: object) -> None:
    """SIGINT/SIGTERM handler (main thread, between two bytecodes of whatever runs there)."""
    again = _stop_requested.is_set()
    _stop_requested.set()
    if _stop_future is not None and not _stop_future.done():
        _stop_future.set_result(signum)
    if _signal_mode == 'raise' or (_signal_mode == 'flag' and again):
        raise KeyboardInterrupt


def run_node(factory: Callable[[], Node], prog: str, description: str,
             table: Sequence[ParamSpec] = (), argv: Sequence[str] | None = None,
             parser: argparse.ArgumentParser | None = None) -> int:
    """Parse ``--help``, start rclpy, spin the node, shut down safely.

    :param factory: builds the node (after ``rclpy.init``).
    :param prog: executable name for the help text.
    :param description: one paragraph saying what the node does.
    :param table: the node's parameter table, listed by ``--help``.
    :param argv: command line, ``sys.argv`` by default.
    :param parser: the executable's own argument parser (non-ROS arguments), if it has any.
        A node whose ``finished`` attribute becomes true ends the spin (a replay that is done).
    :returns: process exit code (0 on a clean shutdown, 2 on invalid start-up parameters).
    """
    args = list(sys.argv if argv is None else argv)
    (parser or help_parser(prog, description, table)).parse_args(remove_ros_args(args)[1:])
    try:
        check_domain_id(os.environ)
    except SphereError as exc:
        print(f'{prog}: error: {exc}', file=sys.stderr)
        return 2
    global _signal_mode, _stop_future
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    _stop_requested.clear()
    # a first signal while the node is built only flags the stop: the node is finished, then
    # shut down as from the spin (its on_shutdown stops the threads it started). Raised in
    # the middle of its constructor, it left a half-built recorder whose reader thread was
    # still waiting in the middleware at exit: the process aborted ("terminate called
    # without an active exception"), seen under load. A second signal still interrupts.
    _signal_mode = 'flag'
    signal.signal(signal.SIGTERM, _on_signal)
    # explicitly, too: a process started in the background by a non-interactive shell
    # inherits SIGINT ignored, and Python then installs no handler of its own
    signal.signal(signal.SIGINT, _on_signal)
    node = None
    code = 0
    try:
        node = factory()
        executor = EventsExecutor()
        executor.add_node(node)
        if _stop_requested.is_set():    # a signal during start-up (or swallowed by a library)
            raise KeyboardInterrupt
        # The executor runs callbacks until a signal completes the stop future (it returns
        # after the callback that was running) or for SPIN_SLICE: then the loop looks at the
        # node's ``finished`` and the context (one look per event was a tenth of the holding
        # planner's CPU). Waking up regularly also handles a signal that arrives while the
        # executor waits (Python runs its handler only when the wait returns).
        _stop_future = Future()
        while rclpy.ok() and not getattr(node, 'finished', False) \
                and not _stop_requested.is_set():
            try:
                executor.spin_until_future_complete(_stop_future, timeout_sec=SPIN_SLICE)
            except RuntimeError as exc:
                # rclpy's take of a (large, raw) message can fail to hand the bytes over
                # ("Unable to convert call argument"; seen once in many runs with 7 MB goal
                # paths arriving back to back): that message is lost, the node goes on
                if TAKE_FAILURE not in str(exc):
                    raise
                node.get_logger().error(f'a message could not be taken from the middleware '
                                        f'and was dropped: {exc}')
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except SphereError as exc:
        print(f'{prog}: {exc}', file=sys.stderr)
        code = 2
    finally:
        _signal_mode = 'ignore'
        _stop_future = None
        if node is not None:
            on_shutdown = getattr(node, 'on_shutdown', None)
            if on_shutdown is not None and rclpy.ok():
                on_shutdown()
            node.destroy_node()
        rclpy.try_shutdown()
    return code
