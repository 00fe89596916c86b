"""The planner's time-base check: follow the odometry's clock, or say what is wrong."""

import pytest

from sphere_control.time_base import check_clock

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
