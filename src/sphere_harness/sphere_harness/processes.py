"""Timing and stopping node processes (used by the benchmarks and the demo)."""

from __future__ import annotations

import os
from pathlib import Path
import signal
import statistics
import subprocess
import sys
import time
from typing import Callable, Sequence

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


def start_node(exe: str, *ros_args: str, config: str = 'config/sphere.yaml') -> subprocess.Popen:
    """Start a node executable of the venv with the repository's config, output discarded."""
    return subprocess.Popen([str(BIN / exe), '--ros-args', '--params-file', str(ROOT / config),
                             *ros_args], cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process so far [s] (Linux /proc)."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')
