"""Which clock the odometry is stamped in, and whether the planner's clock agrees (pure).

The planner executes plans on its node clock and compares it with odometry stamps (the closed
loop's measurement times, the at-rest check of a fresh odometry). Started without
``use_sim_time`` beside a simulator that owns sim time, its clock reads wall time (about 1.8e9 s)
while the odometry says a few seconds: every comparison is off by decades. :func:`check_clock`
tells the node what to do about it:

- ``ok``: the stamp is within ``tolerance`` of the node clock (or carries no stamp);
- ``follow_sim``: the node is on wall time, the stamp is not, and someone publishes /clock:
  switch the node to sim time (``use_sim_time:=true``);
- ``follow_wall``: the node is on sim time but the stamp is wall time (a robot or a simulator
  on wall time): switch it to wall time;
- ``wait``: the node is on sim time and has not received /clock yet, but /clock has a publisher;
- ``mismatch``: none of these; goals are refused with :attr:`ClockVerdict.message`.
"""

from __future__ import annotations

from dataclasses import dataclass

VERDICTS = ('ok', 'follow_sim', 'follow_wall', 'wait', 'mismatch')


@dataclass(frozen=True)
class ClockVerdict:
    """What to do about the node clock; ``message`` says why in one line."""

    action: str
    message: str = ''


def check_clock(stamp: float, now: float, wall: float, use_sim_time: bool,
                clock_publishers: int, tolerance: float, follow: bool) -> ClockVerdict:
    """Compare an odometry stamp with the planner's clock.

    :param stamp: the odometry's header stamp [s] (0: unstamped, always accepted).
    :param now: the node clock [s] (0 on sim time before the first /clock).
    :param wall: the system (wall) clock [s].
    :param use_sim_time: whether the node follows /clock.
    :param clock_publishers: how many publishers /clock has in the graph.
    :param tolerance: largest accepted |now - stamp| [s] (latency and clock steps).
    :param follow: whether the node may switch its own time base to the odometry's.
    :returns: the verdict.
    """
    if stamp == 0.0 or abs(now - stamp) <= tolerance:
        return ClockVerdict('ok')
    base = 'sim time (/clock)' if use_sim_time else 'wall time'
    looks_wall = abs(wall - stamp) <= tolerance
    if use_sim_time and now == 0.0 and clock_publishers > 0 and not looks_wall:
        return ClockVerdict('wait', 'waiting for the first /clock message')
    text = (f'clock mismatch: odometry is stamped {stamp:.3f} s but the planner runs on {base} '
            f'and reads {now:.3f} s')
    if follow and not use_sim_time and clock_publishers > 0 and not looks_wall:
        return ClockVerdict('follow_sim', f'{text}; /clock is published, so the planner now '
                            'follows it (start it with -p use_sim_time:=true to say so)')
    if follow and use_sim_time and looks_wall:
        return ClockVerdict('follow_wall', f'{text}; the odometry is on wall time, so the '
                            'planner now follows wall time (start it with '
                            '-p use_sim_time:=false to say so)')
    if looks_wall:
        fix = 'start the planner with -p use_sim_time:=false'
    elif clock_publishers > 0:
        fix = 'start the planner with -p use_sim_time:=true'
    else:
        fix = ('the odometry is in neither wall time nor a published /clock: publish /clock '
               '(simulator parameter publish_clock:=true) or stamp odometry with wall time')
    return ClockVerdict('mismatch', f'{text}; goals are refused until the clocks agree: {fix}')
