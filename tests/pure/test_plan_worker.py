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


def test_the_spin_basis_cache_survives_concurrent_planning_and_sampling(sphere_robot):
    """Threads that fill, hit and evict the cache at once get the right basis, never an error.

    A small cache (4 entries) evicted on nearly every call, four threads, the interpreter
    switching threads every microsecond: the earlier module-level dict raised KeyError and
    'dictionary changed size during iteration' here. A command tick's one or two nodes are
    computed, not remembered, so they never evict the solver's entries.
    """
    import sys
    import numpy as np
    from sphere_control.curves.orientation import basis, BasisCache
    cache = BasisCache(size=4)
    pool = [np.linspace(0.0, 1.0, 20 + k) for k in range(12)]
    expected = {k: basis(u, 6, False, 2) for k, u in enumerate(pool)}
    errors = []

    def work(seed):
        rng = np.random.default_rng(seed)
        try:
            for _ in range(1500):
                k = int(rng.integers(len(pool)))
                got = cache.basis(pool[k], 6, False, 2)
                if not all(np.array_equal(a, b) for a, b in zip(got, expected[k])):
                    errors.append(f'wrong basis for node set {k}')
                cache.basis(np.array([rng.random()]), 6, False, 2)     # a tick's sample
        except Exception as exc:  # noqa: B902 - the test reports whatever a thread raised
            errors.append(repr(exc))
    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    try:
        threads = [threading.Thread(target=work, args=(seed,)) for seed in range(4)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    finally:
        sys.setswitchinterval(interval)
    assert not errors, errors[:3]
    assert len(cache) == 4
    before = len(cache)
    for _ in range(100):
        cache.basis(np.array([0.5, 0.25]), 6, False, 2)
    assert len(cache) == before     # small node arrays are not remembered


def test_planning_while_another_thread_samples_plans(sphere_robot):
    """A plan with a required orientation made while another thread samples such plans.

    As the plan worker and the executor's per-tick sampling do: the same plan as one made
    alone, and no error on either thread.
    """
    import numpy as np
    from sphere_control.planning import plan_waypoints
    path = np.array([[0.0, 0.0], [0.5, 0.2], [0.9, -0.1]])
    q0 = np.array([1.0, 0.0, 0.0, 0.0])
    qf = np.array([np.cos(0.4), 0.3 * np.sin(0.4), 0.0, np.sqrt(0.91) * np.sin(0.4)])
    alone = plan_waypoints(path, sphere_robot, q0, qf)
    other = plan_waypoints(path[::-1] * 0.8, sphere_robot, q0, qf)
    stop, errors = threading.Event(), []

    def sample():
        t = 0.0
        try:
            while not stop.is_set():
                other.sample(np.array([t % other.duration]))
                t += 0.01
        except Exception as exc:  # noqa: B902 - the test reports whatever the thread raised
            errors.append(repr(exc))
    sampler = threading.Thread(target=sample)
    sampler.start()
    try:
        again = plan_waypoints(path, sphere_robot, q0, qf)
    finally:
        stop.set()
        sampler.join()
    assert not errors, errors
    t = np.linspace(0.0, alone.duration, 200)
    np.testing.assert_array_equal(again.sample(t).quat, alone.sample(t).quat)
    np.testing.assert_array_equal(again.sample(t).position, alone.sample(t).position)
