"""The planner's time-base check: follow the odometry's clock, or say what is wrong."""

import pytest

from sphere_control.time_base import check_clock, TICK_SLACK_NS, TickSchedule

WALL = 1.8e9


@pytest.mark.parametrize('stamp, now, sim, publishers, follow, action', [
    (12.0, 12.01, True, 1, True, 'ok'),              # both on /clock
    (WALL - 0.02, WALL, False, 0, True, 'ok'),         # both on wall time (a robot)
    (0.0, WALL, False, 0, True, 'ok'),                 # unstamped odometry
    (12.0, WALL, False, 1, True, 'follow_sim'),        # config-only start beside the simulator
    (12.0, WALL, False, 1, False, 'mismatch'),         # ... with following turned off
    (WALL, 0.0, True, 0, True, 'follow_wall'),         # use_sim_time, but a robot on wall time
    (WALL, 0.0, True, 0, False, 'mismatch'),
    (12.0, 0.0, True, 1, True, 'wait'),                # /clock not received yet
    (12.0, WALL, False, 0, True, 'mismatch'),          # sim-time stamps, nobody publishes /clock
    (12.0, 500.0, True, 1, True, 'mismatch'),          # two different sim clocks
])
def test_verdicts(stamp, now, sim, publishers, follow, action):
    """Each start gives the verdict that makes the pair work, or a mismatch."""
    verdict = check_clock(stamp, now, WALL, sim, publishers, 1.0, follow)
    assert verdict.action == action, verdict


def test_mismatch_message_names_the_clocks_and_the_fix():
    """The refusal says both readings, the planner's time base and the parameter to set."""
    wall_planner = check_clock(12.0, WALL, WALL, False, 1, 1.0, False).message
    assert '12.000' in wall_planner and 'wall time' in wall_planner
    assert 'use_sim_time:=true' in wall_planner
    sim_planner = check_clock(WALL, 3.0, WALL, True, 1, 1.0, False).message
    assert 'use_sim_time:=false' in sim_planner
    nobody = check_clock(12.0, WALL, WALL, False, 0, 1.0, True).message
    assert 'publish_clock' in nobody


def test_tolerance_bounds_the_accepted_latency():
    """A stamp 0.5 s old is accepted with a 1 s tolerance and refused with 0.1 s."""
    assert check_clock(WALL - 0.5, WALL, WALL + 5, False, 0, 1.0, False).action == 'ok'
    assert check_clock(WALL - 0.5, WALL, WALL + 5, False, 0, 0.1, False).action == 'mismatch'


def test_ticks_follow_the_clock_messages_and_keep_their_phase():
    """Ticks at the first /clock at or past each period; a clock that does not move ticks once."""
    period = 10_000_000
    ticks = TickSchedule(period)
    assert not ticks.running and not ticks.due(5 * period)
    ticks.start(3_000_000)                      # next at 13 ms
    clocks = [4_000_000, 8_000_000, 12_000_000, 16_000_000, 20_000_000, 24_000_000,
              28_000_000, 32_000_000, 36_000_000]
    fired = [c for c in clocks if ticks.due(c)]
    assert fired == [16_000_000, 24_000_000, 36_000_000]     # at 13, 23, 33 ms, no drift
    assert ticks.next_ns == 43_000_000
    assert not ticks.due(36_000_000) and not ticks.due(36_000_000)   # a clock standing still
    assert ticks.due(100_000_000) and ticks.next_ns == 103_000_000   # skipped ticks not made up
    ticks.stop()
    assert not ticks.running and not ticks.due(200_000_000)


def test_a_lockstep_clock_a_nanosecond_early_is_the_tick():
    """A lockstep simulator stops at clock + period in float seconds: a rounding short counts."""
    period = 10_000_000
    ticks = TickSchedule(period)
    ticks.start(0)
    stop = 0.0
    for k in range(1, 1001):
        stop += 0.01                            # where the simulator stops, summed in floats
        assert ticks.due(round(stop * 1e9)), k
    assert not ticks.due(ticks.next_ns - TICK_SLACK_NS - 1)
    assert ticks.due(ticks.next_ns - TICK_SLACK_NS)


def test_a_clock_that_went_back_restarts_the_period():
    period = 10_000_000
    ticks = TickSchedule(period)
    ticks.start(5_000_000_000)
    assert not ticks.due(0)                     # a simulator reset to t = 0
    assert ticks.next_ns == period
    assert ticks.due(period)
