"""Run a study's cases on Dask distributed (or serially), writing rows as they finish.

By default an embedded ``LocalCluster`` (one single-threaded worker process per core: the
cases are CPU-bound Python, so processes, not threads); ``scheduler`` runs the same study on
an existing cluster (``dask scheduler`` and ``dask worker`` processes on any machines that
have this package). Each (case, setting) is one task: the worker rebuilds the case from the
study and its index (nothing but the small study travels), runs it and returns its row.

- A worker that dies (killed, out of memory, its machine gone) loses no case: the scheduler
  runs the tasks it held again on the other workers (Dask's own recovery; a task that kills
  :data:`ALLOWED_FAILURES` workers becomes an error row).
- A case that raises is an error row (:func:`sphere_sweep.study.run_case`).
- Rows are written in batches (every :data:`BATCH_SECONDS` or :data:`BATCH_ROWS` rows) by
  :class:`sphere_sweep.store.Results`; an interrupt (Ctrl-C, SIGTERM) writes the rows that
  have come in and stops; ``resume`` runs only the pairs without a row.
- :class:`Progress`: cases done, rate, time left, failures so far, on one line of stderr.
"""

from __future__ import annotations

from dataclasses import dataclass
import importlib
import logging
import math
import os
import signal
import sys
import time
from typing import Any, Callable, TextIO

from sphere_common.errors import ParameterError
from sphere_sweep.store import Results
from sphere_sweep.study import row_head, Study

#: Rows are written at least this often [s] and at most this many at once.
BATCH_SECONDS, BATCH_ROWS = 2.0, 50
#: A task whose workers died this many times is given up (an error row).
ALLOWED_FAILURES = 3
#: The case function's default (``module:function``, called as f(study, case, setting)).
DEFAULT_RUNNER = 'sphere_sweep.study:run_case'


def resolve(runner: str) -> Callable[..., dict[str, Any]]:
    """Import ``module:function``."""
    module, _, name = runner.partition(':')
    if not module or not name:
        raise ParameterError(f'--runner must be module:function, got {runner!r}')
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as exc:
        raise ParameterError(f'--runner {runner}: {exc}') from None


def run_pair(study: Study, case: int, setting: int, runner: str = DEFAULT_RUNNER
             ) -> dict[str, Any]:
    """One task: the row of (case, setting), by the case function ``runner``."""
    return resolve(runner)(study, case, setting)


def error_row(study: Study, case: int, setting: int, text: str) -> dict[str, Any]:
    """Return the row of a task that failed outside the case function's own guard."""
    return {**row_head(study, case, setting, text), 'state': 'error', 'wall': math.nan}


class Progress:
    """One status line: done/total, rate, time left, failures (rewritten on a terminal).

    Not on a terminal (a log file, CI), a line is printed every ``every`` seconds instead.
    """

    def __init__(self, total: int, done: int = 0, stream: TextIO | None = None,
                 every: float = 10.0) -> None:
        self.total, self.start_done, self.done = total, done, done
        self.failed = self.errors = 0
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, 'isatty', lambda: False)())
        self.every = every
        self.t0 = time.monotonic()
        self._last = -math.inf
        self._shown = -1      # the count the last printed line showed

    def add(self, row: dict[str, Any]) -> None:
        self.done += 1
        if row.get('error'):
            self.errors += 1
        elif not row.get('passed'):
            self.failed += 1
        self.show()

    def line(self) -> str:
        elapsed = time.monotonic() - self.t0
        ran = self.done - self.start_done
        rate = ran / elapsed if elapsed > 0 else 0.0
        left = (self.total - self.done) / rate if rate > 0 else math.inf
        width = 30
        filled = int(width * self.done / max(1, self.total))
        eta = _clock(left) if math.isfinite(left) else '?'
        return (f'[{"#" * filled}{"." * (width - filled)}] {self.done}/{self.total} cases, '
                f'{rate:.2f}/s, {_clock(elapsed)} elapsed, {eta} left, '
                f'{self.failed} failed, {self.errors} errors')

    def show(self, final: bool = False) -> None:
        now = time.monotonic()
        if self.tty:
            self.stream.write('\r' + self.line() + ('\n' if final else ''))
            self.stream.flush()
        elif (final and self._shown != self.done) or now - self._last >= self.every:
            self.stream.write(self.line() + '\n')
            self.stream.flush()
            self._last, self._shown = now, self.done


def _clock(seconds: float) -> str:
    seconds = int(round(seconds))
    return f'{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}' if seconds >= 3600 \
        else f'{seconds // 60}:{seconds % 60:02d}'


@dataclass
class Outcome:
    """What a call of :func:`run_study` did."""

    ran: int                #: rows written by this call
    skipped: int            #: pairs already in the results (resume)
    interrupted: bool
    wall: float             #: [s]
    workers: int            #: workers (0: serial, in this process)


def run_study(study: Study, out: str, workers: int | None = None,
              scheduler: str | None = None, resume: bool = False, limit: int | None = None,
              runner: str = DEFAULT_RUNNER, progress: Progress | bool = True) -> Outcome:
    """Run ``study``'s pairs that have no row in ``out`` yet; see the module docstring.

    :param workers: LocalCluster workers (None: one per core); 0 runs serially, here.
    :param scheduler: address of an existing Dask scheduler (then ``workers`` is unused).
    :param limit: run at most this many pairs (the first ones without a row).
    :param runner: the case function, ``module:function`` (see :func:`run_pair`).
    """
    resolve(runner)     # fail before starting anything
    results = Results(out, study, resume)
    done = results.done()
    pending = [p for p in study.pairs() if p not in done]
    if limit is not None:
        pending = pending[:max(0, int(limit))]
    bar = progress if isinstance(progress, Progress) else Progress(
        len(done) + len(pending), len(done), stream=None if progress else open(os.devnull, 'w'))
    started = time.monotonic()
    buffer: list[dict[str, Any]] = []
    last_write = time.monotonic()
    written = 0

    def take(row: dict[str, Any]) -> None:
        nonlocal last_write, written
        buffer.append(row)
        bar.add(row)
        if len(buffer) >= BATCH_ROWS or time.monotonic() - last_write >= BATCH_SECONDS:
            written += len(buffer)
            results.write(buffer)
            buffer.clear()
            last_write = time.monotonic()

    interrupted = False
    previous = signal.getsignal(signal.SIGTERM)
    try:
        signal.signal(signal.SIGTERM, _interrupt)
    except ValueError:      # not the main thread: Ctrl-C only
        previous = None
    n_workers = 0
    try:
        if workers == 0 and scheduler is None:
            for case, setting in pending:
                take(run_pair(study, case, setting, runner))
        else:
            n_workers = _run_dask(study, pending, workers, scheduler, runner, take)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if buffer:
            written += len(buffer)
            results.write(buffer)
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
        bar.show(final=True)
    return Outcome(written, len(done), interrupted, time.monotonic() - started, n_workers)


def _interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


def _run_dask(study: Study, pending: list[tuple[int, int]], workers: int | None,
              scheduler: str | None, runner: str, take: Callable[[dict[str, Any]], None]
              ) -> int:
    """Run the pairs as Dask tasks; return the number of workers the cluster had."""
    from distributed import as_completed
    client, cluster = _client(workers, scheduler)
    futures: list = []
    try:
        client.wait_for_workers(1, timeout=120)
        n = len(client.scheduler_info(n_workers=-1)['workers'])
        token = f'{os.getpid()}-{time.time_ns()}'
        # (the study goes to the cluster once; every task refers to it)
        shared = client.scatter(study, broadcast=True)
        futures = [client.submit(run_pair, shared, case, setting, runner, pure=False,
                                 key=f'sphere-sweep-{study.digest}-{case}-{setting}-{token}')
                   for case, setting in pending]
        pairs = {f.key: p for f, p in zip(futures, pending)}
        for future in as_completed(futures):
            case, setting = pairs[future.key]
            try:
                row = future.result()
            except Exception as exc:        # the task itself failed (e.g. KilledWorker)
                row = error_row(study, case, setting, f'{type(exc).__name__}: {exc}')
            future.release()
            take(row)
        return n
    finally:
        for future in futures:
            future.cancel()
        client.close()
        if cluster is not None:
            cluster.close()


def _client(workers: int | None, scheduler: str | None):
    """Return a Dask client of the given scheduler, or of a new LocalCluster (and it)."""
    import dask
    from distributed import Client, LocalCluster
    # (the nanny's default MALLOC_TRIM_THRESHOLD_ fixes glibc's mmap threshold: every array
    # of 128 KiB or more, the planner's 2,000-sample phase checks among them, was then mapped
    # and unmapped anew, about 18,000 page faults and a few per cent of a case's time; the
    # workers' statistical profiler, for a dashboard there is none of, took the GIL from the
    # case 100 times a second; the cases are alike and queued on the scheduler, which need
    # not rebalance them every 100 ms on the cores they run on; every process's event loop
    # woke every 20 ms to check its own health, the system monitor every 0.5 s and the memory
    # monitor every 0.1 s: each wake-up takes the GIL from the case, and together they made a
    # case 6-8 % slower in a worker than in a plain process (measured: 40 cases, 79.1 s of
    # case time on two workers against 73.6 s with the intervals below, 71.6 s serially);
    # spilling to disk and pausing are for workers that hold data, and these hold one case)
    dask.config.set({'distributed.scheduler.allowed-failures': ALLOWED_FAILURES,
                     'distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_': None,
                     'distributed.worker.profile.enabled': False,
                     'distributed.scheduler.work-stealing': False,
                     'distributed.admin.tick.interval': '1s',
                     'distributed.admin.system-monitor.interval': '5s',
                     'distributed.worker.memory.monitor-interval': '5s',
                     'distributed.worker.memory.target': False,
                     'distributed.worker.memory.spill': False,
                     'distributed.worker.memory.pause': False})
    if scheduler is not None:
        return Client(scheduler, timeout='30s'), None
    n = workers if workers is not None else (os.cpu_count() or 1)
    if n < 1:
        raise ParameterError(f'--workers must be at least 1 with Dask (0: serial), got {n}')
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                           dashboard_address=None, silence_logs=logging.ERROR)
    return Client(cluster), cluster
