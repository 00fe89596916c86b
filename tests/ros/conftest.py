"""ROS test isolation: a free ROS_DOMAIN_ID for this run, discovery on localhost only.

The variables are set when this module is imported, before any rclpy context exists, and are
inherited by every node process the tests start. Each test gets its own rclpy Context.
"""

import os
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import time

from diagnostic_msgs.msg import DiagnosticArray
import domain_coordinator
from nav_msgs.msg import Odometry, Path as PathMsg
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy

# rcl reads these when a context is initialised (not when rclpy is imported), and the node
# processes inherit them.
_DOMAIN = domain_coordinator.domain_id()
os.environ['ROS_DOMAIN_ID'] = str(_DOMAIN.__enter__())
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_LOCALHOST_ONLY', None)

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent


@pytest.fixture
def context():
    """Yield a fresh rclpy context, shut down after the test even when it fails."""
    ctx = Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)


@pytest.fixture
def executor(context):
    """Return a single-threaded executor on the test's context."""
    ex = SingleThreadedExecutor(context=context)
    yield ex
    ex.shutdown()


def spin_until(executor, predicate, timeout=20.0):
    """Spin until predicate() is true or the steady-clock deadline passes; returns the result."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        executor.spin_once(timeout_sec=0.02)
    return bool(predicate())


class NodeProcess:
    """A node executable run as a separate process with the repository's config."""

    def __init__(self, exe, *ros_args, params=('config/sphere.yaml',), extra=(),
                 sigint_ignored=False):
        cmd = [str(BIN / exe), *extra, '--ros-args']
        for p in params:
            cmd += ['--params-file', str(ROOT / p)]
        cmd += list(ros_args)
        # Output goes to a file, not a pipe: a pipe nobody reads fills up and blocks the node.
        self.log = tempfile.TemporaryFile(mode='w+')
        # sigint_ignored: started as a non-interactive shell starts a background job
        ignore = (lambda: signal.signal(signal.SIGINT, signal.SIG_IGN)) if sigint_ignored \
            else None
        self.proc = subprocess.Popen(cmd, cwd=ROOT, stdout=self.log, stderr=subprocess.STDOUT,
                                     text=True, preexec_fn=ignore)

    def output(self):
        # pread: the node writes through a descriptor that shares this file's offset, so a
        # seek here would make its next lines overwrite the start of the log
        fd = self.log.fileno()
        return os.pread(fd, os.fstat(fd).st_size, 0).decode('utf-8', errors='replace')

    def interrupt(self, timeout=60.0):
        """Send SIGINT and wait; return (exit code, output; -9 when it had to be killed).

        The wait is generous: a loaded machine may be slow to let the node finish what it is doing.
        """
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        try:
            self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        return self.proc.returncode, self.output()

    def kill(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        self.log.close()


@pytest.fixture
def processes():
    """Start node processes; all are killed at teardown if still running."""
    started = []

    def start(*args, **kwargs):
        p = NodeProcess(*args, **kwargs)
        started.append(p)
        return p

    yield start
    # SIGINT first, so that every node leaves the graph cleanly: a killed node stays in the
    # others' graph (and its readers matched to their writers) until its lease runs out, which
    # can disturb the next test in the same domain
    for p in started:
        if p.proc.poll() is None:
            p.proc.send_signal(signal.SIGINT)
    for p in started:
        try:
            p.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            pass
        p.kill()


def planner_values(diags):
    """Return the latest sphere_planner status values and message on /diagnostics."""
    for d in reversed(diags):
        for s in d.status:
            if s.name.endswith('sphere_planner'):
                return {k.key: k.value for k in s.values}, s.message
    return {}, ''


def set_remote_parameters(node, executor, target, values, timeout=30.0):
    """Set parameters of another node (fully qualified name ``target``) and wait for the answer.

    Returns the SetParametersResult list.
    """
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    client = AsyncParameterClient(node, target)
    assert spin_until(executor, lambda: client.services_are_ready(), timeout=timeout), target
    future = client.set_parameters([Parameter(k, value=v) for k, v in values.items()])
    assert spin_until(executor, future.done, timeout=timeout), target
    return future.result().results


def run_goal(context, executor, processes, goal, quat=None, ns='', sim_args=(),
             planner_args=(), rtf=4.0, sim_params=('config/sphere.yaml',), goal_at=0.0,
             planner_sim_time=True, planner_heard=True, frame='odom'):
    """Start a simulator and a planner, wait until they are ready, publish the goal.

    The simulator gets the parameter files sim_params, the planner the namespace ns (with
    use_sim_time:=true unless planner_sim_time is false, as a user who forgets it starts it). Waits
    for both, for the simulator's clock to reach goal_at [s] and for the planner to have heard the
    odometry (on its /diagnostics; planner_heard false: only that it subscribes to goal_path, as
    a simulator in lockstep holds sim time, and with it the planner's 1 Hz diagnostics, until the
    first command: the goal then waits in the planner for odometry).
    """
    remap = ['-r', f'__ns:={ns}'] if ns else []
    if 'speed_source:=trajectory' in sim_args:
        # the simulator follows the timed plan, which only the open loop publishes
        planner_args = ('-p', 'mode:=open_loop', *planner_args)
    sim = processes('sphere_sim', *remap, '-p', f'real_time_factor:={rtf}', *sim_args,
                    params=sim_params)
    sim_time = ('-p', 'use_sim_time:=true') if planner_sim_time else ()
    planner = processes('sphere_planner', *remap, *sim_time, *planner_args)
    node = rclpy.create_node('tester', namespace=ns or '/', context=context)
    executor.add_node(node)
    diags, odoms = [], []
    node.create_subscription(DiagnosticArray, '/diagnostics', diags.append, 100)
    node.create_subscription(Odometry, 'odom', odoms.append,
                             QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    pub = node.create_publisher(PathMsg, 'goal_path',
                                QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
    assert spin_until(executor, lambda: pub.get_subscription_count() > 0 and odoms
                      and stamp_s(odoms[-1]) >= goal_at
                      and (not planner_heard
                           or planner_values(diags)[0].get('odometry_received') == 'True'),
                      timeout=60), (sim.interrupt()[1], planner.interrupt()[1])
    from sphere_control.goal_node import make_path
    msg = make_path(goal, frame)
    if quat is not None:
        o = msg.poses[-1].pose.orientation
        o.w, o.x, o.y, o.z = quat
    pub.publish(msg)
    return node, pub, diags, odoms, (sim, planner)


def stamp_s(msg):
    """Header stamp of a message [s]."""
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
