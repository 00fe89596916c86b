"""Timing and stopping node processes (used by the benchmarks and the demo)."""

from __future__ import annotations

from contextlib import contextmanager
import os
from pathlib import Path
import signal
import statistics
import subprocess
import sys
import time
from typing import Callable, Iterator, Sequence

ROOT = Path(__file__).resolve().parents[3]
BIN = Path(sys.executable).parent


def timed(fn: Callable[[], object], repeats: int) -> tuple[float, object]:
    """Median wall time of ``repeats`` calls of fn, and the last result."""
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def stop_processes(procs: Sequence[subprocess.Popen], timeout: float = 20.0) -> None:
    """SIGINT every process still running (so nodes shut down cleanly), wait, kill the rest."""
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    for p in procs:
        try:
            p.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def planner_env(base: str | None,
                packages: Sequence[str] = ('sphere_control', 'sphere_common')) -> dict[str, str]:
    """Return the environment of a node running the planner of checkout ``base`` (None: ours).

    Only ``packages`` (the planner's by default) come from ``base``, put first on PYTHONPATH;
    the simulator, the harness and every judge stay this checkout's.
    """
    env = dict(os.environ)
    if base:
        srcs = [str(Path(base) / 'src' / name) for name in packages]
        env['PYTHONPATH'] = os.pathsep.join(srcs + [env.get('PYTHONPATH', '')])
    return env


def start_node(exe: str, *ros_args: str, config: str = 'config/sphere.yaml',
               base: str | None = None) -> subprocess.Popen:
    """Start a node executable of the venv with the repository's config, output discarded.

    ``base``: run the planner packages of that checkout instead (see planner_env).
    """
    return subprocess.Popen([str(BIN / exe), '--ros-args', '--params-file', str(ROOT / config),
                             *ros_args], cwd=ROOT, env=planner_env(base),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process so far [s] (Linux /proc)."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


@contextmanager
def isolated_domain() -> Iterator[int]:
    """Run a script's nodes in a free ROS_DOMAIN_ID with localhost discovery; yield the id."""
    import domain_coordinator
    with domain_coordinator.domain_id() as domain:
        os.environ['ROS_DOMAIN_ID'] = str(domain)
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        os.environ.pop('ROS_LOCALHOST_ONLY', None)
        yield domain


class ScriptNode:
    """A script's own node and executor (rclpy is initialised here, shut down by close)."""

    def __init__(self, name: str) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        rclpy.init()
        self.node = rclpy.create_node(name)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)

    def spin(self, seconds: float, until: Callable[[], bool] | None = None) -> bool:
        """Spin up to ``seconds``; True as soon as ``until()`` is (without it: True at the end)."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.002)
            if until is not None and until():
                return True
        return until is None

    def close(self) -> None:
        import rclpy
        self.node.destroy_node()
        rclpy.try_shutdown()
