"""Planning off the executor thread (pure: threading only, no ROS).

A goal of 100,000 poses takes seconds to plan. Planned inside an executor callback, the node
would publish nothing, hold nothing and watch nothing meanwhile. :class:`PlanWorker` runs one
planning job at a time on its own thread; a newer job supersedes the one waiting or running (a
superseded job's result is never delivered), and each result is handed to ``deliver(token,
result)`` on the worker thread, where the node only stores it and wakes its executor.
"""

from __future__ import annotations

import threading
from typing import Any, Callable


class PlanWorker:
    """One background thread that runs the latest submitted job.

    :param deliver: called on the worker thread as ``deliver(token, result)``, where result is
        the job's return value or the exception it raised.
    :param name: the thread's name.
    """

    def __init__(self, deliver: Callable[[int, Any], None], name: str = 'plan_worker') -> None:
        self._deliver = deliver
        self._cond = threading.Condition()
        self._job: tuple[int, Callable[[], Any]] | None = None
        self._token = 0
        self._closed = False
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def submit(self, job: Callable[[], Any]) -> int:
        """Queue ``job`` (superseding any other); returns its token."""
        with self._cond:
            self._token += 1
            self._job = (self._token, job)
            self._cond.notify()
            return self._token

    def cancel(self) -> None:
        """Supersede whatever is waiting or running, without a new job."""
        with self._cond:
            self._token += 1
            self._job = None

    def is_current(self, token: int) -> bool:
        """Return True while ``token`` is the latest job (not superseded)."""
        with self._cond:
            return token == self._token

    def close(self, timeout: float = 5.0) -> None:
        """Stop the thread after the running job (its result is dropped)."""
        with self._cond:
            self._closed = True
            self._token += 1
            self._job = None
            self._cond.notify()
        self._thread.join(timeout)

    def _run(self) -> None:
        while True:
            with self._cond:
                while self._job is None and not self._closed:
                    self._cond.wait()
                if self._closed:
                    return
                token, job = self._job
                self._job = None
            try:
                result = job()
            except Exception as exc:  # noqa: B902 - a worker boundary: hand every failure on
                result = exc
            with self._cond:
                current = token == self._token and not self._closed
            if current:
                self._deliver(token, result)
