"""Transport delays: the delay line, and streamed commands that take effect late."""

import numpy as np
import pytest

from sphere_sim.delays import DelayLine
from sphere_sim.dynamics import Floor
from sphere_sim.realtime import RealTimeSim, SimSettings


def test_delay_line_delivers_after_delay_and_jitter_in_order():
    line = DelayLine(0.02, 0.01, np.random.default_rng(3))
    sent = np.cumsum(np.full(200, 0.002))          # faster than the jitter: order matters
    due = [line.push(t, k) for k, t in enumerate(sent)]
    assert np.all(np.diff(due) >= 0.0)
    extra = np.array(due) - sent - 0.02
    assert extra.min() >= 0.0 and extra.max() <= 0.01 + 1e-12
    assert extra.max() - extra.min() > 0.005        # (the jitter is drawn, not constant)
    assert line.pop_due(sent[0] + 0.0199) == []
    delivered = []
    for t in np.arange(0.0, 1.0, 0.001):
        now = line.pop_due(t)
        assert all(due[k] <= t + 1e-9 for k in now)
        delivered += now
    assert delivered == list(range(200)) and line.next_due() == np.inf
    exact = DelayLine(0.03, 0.0, np.random.default_rng(0))
    assert exact.push(1.0, 'a') == 1.03 and not DelayLine(0.0, 0.0, None).active
    with pytest.raises(ValueError):
        DelayLine(-0.01, 0.0, None)


@pytest.mark.parametrize('follow', ['ideal', 'servo'])
def test_a_delayed_command_stream_is_the_same_run_shifted(sphere_robot, follow):
    """Commands delayed by 13 physics steps: the run is the undelayed one 13 ms later.

    Both runs start at rest (nothing moves before the first command) and the dynamics do not
    depend on the time, so the delayed run's state at T + 0.013 is the other's at T, to the
    last digits; before the delay has passed the delayed rotors have not moved.
    """
    def make(delay):
        return RealTimeSim(sphere_robot, Floor(rolling_resistance=0.01), SimSettings(
            stream_follow=follow, command_timeout=0.0, command_delay=delay, compiled=False))
    now, late = make(0.0), make(0.013)
    commands = {10: [120.0, -40.0, 60.0], 57: [-30.0, 90.0, 10.0], 130: [0.0, 0.0, 0.0]}
    for sim in (now, late):
        for k in range(200):          # 200 ticks of 2 ms (the node's stepping)
            if k in commands:
                sim.command_speeds(commands[k])
            sim.advance(0.002)
            if sim is late and k == 10 + 5:
                assert np.all(sim.y[12:15] == 0.0) and np.all(sim.y[6:9] == 0.0)
    late.advance(0.013)
    np.testing.assert_allclose(late.y, now.y, rtol=0, atol=1e-12)
    assert abs(late.t - now.t - 0.013) < 1e-12


def _starved_commander(period: float, seconds: float, rng, stop_at: float = np.inf):
    """Drive the lockstep rule as the simulator node does, on a fake wall clock.

    Sim time advances 2 ms of sim per 2 ms wall tick (real_time_factor 1), held back by the
    lockstep; /clock goes out every 10 ms of sim time when free, where sim time stops in
    lockstep. The commander fires at once at the first clock, then on a 10 ms period (deadlines
    3 ms off the simulator's grid) at the first clock past its deadline, and answers 0-60 ms
    of wall time later (a starved process). Returns [(sim time the command was for, sim time
    it arrived)] and the wall time used.
    """
    from sphere_sim.lockstep import Lockstep
    lock = Lockstep(period, timeout=1.0)
    t, wall, tick, next_clock, deadline = 0.0, 0.0, 0.002, 0.0, -0.007
    sent, pending, arrivals = None, [], []
    while t < seconds:
        wall += tick
        for due, intended in list(pending):
            if due <= wall:
                pending.remove((due, intended))
                lock.command(t)
                arrivals.append((intended, t))
        t += lock.limit(t, tick, wall)
        if lock.active:
            publish = lock.waiting and sent != t
        else:
            publish = t + 1e-9 >= next_clock
            next_clock = t + 0.01 if publish else next_clock
        if publish:
            sent = t
            lock.published(t)
            if t + 1e-9 >= deadline and t < stop_at:         # the commander's timer fires
                deadline += 0.01 * np.floor((t - deadline) / 0.01 + 1.0 + 1e-9)
                pending.append((wall + rng.uniform(0.0, 0.06), t))
    return arrivals, wall


def test_lockstep_commands_arrive_at_their_sim_time_whatever_the_lateness():
    """In lockstep each command takes effect at the sim time it was computed for.

    However late in wall time it comes; running free, the same commander's commands land up to
    60 ms late in sim time (what made an open-loop run depend on the machine's load).
    """
    arrivals, wall = _starved_commander(0.01, 1.0, np.random.default_rng(5))
    # (sim time starts held at 0 for the first command: every one is on time, the first
    # included, one per 10 ms of sim time)
    late = np.array([a - i for i, a in arrivals])
    assert arrivals[0][0] == 0.0 and np.abs(late).max() < 1e-9, late
    steps = np.diff([i for i, _ in arrivals])
    assert len(arrivals) >= 99 and np.abs(steps - 0.01).max() < 1e-9, steps
    assert wall > 2.0                              # (sim time waited: slower than real time)
    free, _ = _starved_commander(0.0, 1.0, np.random.default_rng(5))
    assert max(a - i for i, a in free) > 0.03


def test_lockstep_runs_free_after_the_timeout_and_reengages():
    from sphere_sim.lockstep import Lockstep
    lock = Lockstep(0.01, timeout=0.5)
    assert lock.limit(0.0, 0.002, 0.0) == 0.0 and lock.waiting        # held at 0 for a command
    assert lock.limit(0.0, 0.002, 0.51) == 0.002 and lock.free        # none in 0.51 s: free
    lock.reset()
    assert lock.limit(0.0, 0.002, 1.0) == 0.0 and lock.waiting        # held again
    lock.published(0.0)
    lock.command(0.001)                        # answers the clock at 0: up to 0.01
    assert lock.limit(0.001, 0.002, 0.0) == 0.002 and not lock.waiting
    assert lock.limit(0.009, 0.002, 0.0) == pytest.approx(0.001) and lock.waiting
    assert lock.limit(0.01, 0.002, 0.1) == 0.0 and lock.waiting
    assert lock.limit(0.01, 0.002, 0.45) == 0.0                       # 0.45 s waited
    assert lock.limit(0.01, 0.002, 0.51) == 0.002 and lock.free       # 0.51 s: free
    assert lock.limit(5.0, 0.002, 0.7) == 0.002 and not lock.active
    lock.published(5.0)
    lock.command(5.002)                                               # in step again
    assert lock.active and lock.limit(5.002, 0.02, 0.8) == pytest.approx(0.008)
    lock.reset()
    assert lock.limit(0.0, 0.002, 0.9) == 0.0 and lock.waiting
    off = Lockstep(0.0, 1.0)
    assert not off.active and off.limit(0.0, 0.002, 0.0) == 0.002
