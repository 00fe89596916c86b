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

On sim time the planner's command ticks follow the ``/clock`` messages (:class:`TickSchedule`),
not a timer on the node clock.
"""

from __future__ import annotations

from dataclasses import dataclass

VERDICTS = ('ok', 'follow_sim', 'follow_wall', 'wait', 'mismatch')

#: A clock this close before a tick's time counts as at it [ns]: a simulator in lockstep stops
#: (and publishes /clock) at its last clock + one period, summed in float seconds, which can
#: land a nanosecond before the tick's time summed in integer nanoseconds.
TICK_SLACK_NS = 1000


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


@dataclass
class TickSchedule:
    """Ticks every ``period_ns`` of a clock that moves only when a message moves it (/clock).

    rclpy's EventsExecutor calls a timer on a sim-time node clock again and again while the
    clock stands still past the timer's time (measured: tens of thousands of calls a second at
    one /clock value), and a lockstep simulator stands its clock still until the next command.
    The planner on sim time therefore ticks from the /clock messages themselves: a tick is due
    at the first clock at or past its time (:data:`TICK_SLACK_NS`); ticks a jump of the clock
    stepped over are not made up, and the phase is kept (as rcl's timers do); a clock that went
    back (a simulator reset) starts the period again from there. ``next_ns`` None: stopped.
    """

    #: the tick period [ns]
    period_ns: int
    #: clock of the next tick [ns] (None: not ticking)
    next_ns: int | None = None

    @property
    def running(self) -> bool:
        return self.next_ns is not None

    def start(self, now_ns: int) -> None:
        """Tick one period after ``now_ns``, and every period from there."""
        self.next_ns = now_ns + self.period_ns

    def stop(self) -> None:
        self.next_ns = None

    def due(self, now_ns: int) -> bool:
        """Whether the clock ``now_ns`` (a new /clock) brings a tick; moves the schedule on."""
        if self.next_ns is None:
            return False
        if now_ns + TICK_SLACK_NS < self.next_ns:
            if self.next_ns - now_ns > self.period_ns + TICK_SLACK_NS:     # the clock went back
                self.next_ns = now_ns + self.period_ns
            return False
        passed = now_ns + TICK_SLACK_NS - self.next_ns
        self.next_ns += (passed // self.period_ns + 1) * self.period_ns
        return True
