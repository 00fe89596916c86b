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
