"""Timing and stopping node processes (used by the benchmarks and the demo)."""

from __future__ import annotations

import signal
import statistics
import subprocess
import time
from typing import Callable, Sequence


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
