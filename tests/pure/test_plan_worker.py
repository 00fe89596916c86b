"""Planning off the executor thread: the latest job wins, results arrive on the worker."""

import threading

from sphere_control.plan_worker import PlanWorker


class Inbox:
    def __init__(self):
        self.items, self.event = [], threading.Event()

    def __call__(self, token, result):
        self.items.append((token, result, threading.current_thread().name))
        self.event.set()


def test_result_is_delivered_on_the_worker_thread():
    """A job's return value reaches deliver() with its token, on the worker thread."""
    inbox = Inbox()
    worker = PlanWorker(inbox)
    try:
        token = worker.submit(lambda: 42)
        assert inbox.event.wait(10)
        assert inbox.items == [(token, 42, 'plan_worker')]
    finally:
        worker.close()


def test_newer_job_supersedes_the_running_one():
    """A job submitted while another runs: only the newer job's result is delivered."""
    inbox = Inbox()
    worker = PlanWorker(inbox)
    started, release = threading.Event(), threading.Event()

    def slow():
        started.set()
        release.wait(10)
        return 'old'
    try:
        worker.submit(slow)
        assert started.wait(10)
        newer = worker.submit(lambda: 'new')
        assert not worker.is_current(newer - 1) and worker.is_current(newer)
        release.set()
        assert inbox.event.wait(10)
        worker.close()
        assert [(t, r) for t, r, _ in inbox.items] == [(newer, 'new')]
    finally:
        release.set()
        worker.close()


def test_exception_is_delivered_not_raised_and_cancel_drops_results():
    """A failing job hands its exception on; a cancelled job delivers nothing."""
    inbox = Inbox()
    worker = PlanWorker(inbox)
    try:
        worker.submit(lambda: 1 / 0)
        assert inbox.event.wait(10)
        assert isinstance(inbox.items[0][1], ZeroDivisionError)
        gate = threading.Event()
        inbox.event.clear()
        worker.submit(lambda: gate.wait(10) and 'cancelled')
        worker.cancel()
        gate.set()
        last = worker.submit(lambda: 'after')
        assert inbox.event.wait(10)
        assert [(t, r) for t, r, _ in inbox.items[1:]] == [(last, 'after')]
    finally:
        worker.close()
