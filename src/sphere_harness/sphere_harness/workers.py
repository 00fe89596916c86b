"""A plan worker that runs its job when asked: the goal executor without threads (pure).

Tests, benchmarks and studies drive :class:`sphere_control.goal_executor.GoalExecutor` on a fake
clock with it: :meth:`FakeWorker.run` runs the latest job and returns ``(token, result)`` as
:class:`sphere_control.plan_worker.PlanWorker`'s thread would deliver it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable


@dataclass
class FakeWorker:
    """The :class:`sphere_control.goal_executor.Worker` protocol, run on the caller's thread."""

    jobs: list[tuple[int, Callable[[], Any]]] = field(default_factory=list)
    token: int = 0

    def submit(self, job: Callable[[], Any]) -> int:
        self.token += 1
        self.jobs = [(self.token, job)]
        return self.token

    def cancel(self) -> None:
        self.token += 1
        self.jobs = []

    def is_current(self, token: int) -> bool:
        return token == self.token

    def run(self) -> tuple[int, Any] | None:
        """Run the latest job: ``(token, result or the exception it raised)``, None if none."""
        if not self.jobs:
            return None
        token, job = self.jobs.pop()
        try:
            return token, job()
        except Exception as exc:  # noqa: B902 - as the thread does: hand every failure on
            return token, exc
