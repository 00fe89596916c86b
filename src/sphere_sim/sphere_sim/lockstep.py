"""Lockstep with a streaming commander: sim time waits for the next command instead of running on.

Pure module. A simulator that owns sim time (``publish_clock``) and runs it at
``real_time_factor`` lets a commander that is starved of CPU send its command for sim time
``t`` when the ball is already at ``t + lateness``; an open-loop run then ends wherever the
machine's load put it. In lockstep (as Gazebo's and PX4's lockstep simulations do) sim time
moves in steps of ``period``: at the end of a step the simulator stops, publishes ``/clock``
there (and only there: an earlier clock could make the commander fire while sim time still
runs) and waits; a streamed command answers the newest published clock, and lets sim time
advance one ``period`` past it. A commander on sim time that streams once per ``period`` (the
planner at ``command_rate_hz``: period ``1 / command_rate_hz``) then fires at each stop and
its command takes effect at the sim time it was computed for, whatever the load: the run is
the same on any machine.

A commander that stops streaming (a planner that went idle between goals) would stop sim time
for good; after ``timeout`` seconds of wall time without a command the simulator runs free (at
``real_time_factor``, /clock at its own rate) until the next command, which re-engages the
lockstep. Sim time starts held at 0 (and again after a reset), waiting for the first command
as it waits for every other: a commander's first command, however late it comes, then takes
effect at the clock it answered (running free until then made an open-loop run start
wherever the commander's start-up latency put it).
"""

from __future__ import annotations

from dataclasses import dataclass

#: Sim time left before the lockstep's limit that counts as none [s] (round-off of t + period).
ROOM_SLACK = 1e-12


@dataclass
class Lockstep:
    """How far sim time may advance now; ``period`` 0 turns the lockstep off."""

    #: sim time allowed past the clock a command answered [s] (0: no lockstep)
    period: float
    #: wall time without a command after which sim time runs free until the next [s]
    timeout: float
    #: sim time up to which the simulation may advance (None: run free; 0 at the start)
    until: float | None = None
    #: sim time of the newest /clock published
    clock: float | None = None
    #: wall time at which sim time stopped at ``until`` (None: not stopped)
    stopped_since: float | None = None
    #: the timeout ran out: run free until the next command
    free: bool = False
    #: a command came since the start (or the last reset)
    commanded: bool = False

    def __post_init__(self) -> None:
        if self.until is None and self.period > 0.0:
            self.until = 0.0            # (held at the start)

    @property
    def active(self) -> bool:
        """In step with the commander (sim time moves only as far as commands allow)."""
        return self.period > 0.0 and self.until is not None and not self.free

    def published(self, t: float) -> None:
        """/clock was published at sim time ``t``."""
        self.clock = t

    def command(self, t: float) -> None:
        """Let sim time go one period past the newest clock: a command arrived at ``t``."""
        if self.period <= 0.0:
            return
        self.until = (self.clock if self.clock is not None else t) + self.period
        self.free, self.commanded = False, True
        self.stopped_since = None

    def reset(self) -> None:
        """Forget the commands and clocks, and hold sim time at 0 for the first command."""
        self.until = 0.0 if self.period > 0.0 else None
        self.clock, self.stopped_since, self.free, self.commanded = None, None, False, False

    def limit(self, t: float, step: float, wall: float) -> float:
        """Return how much of ``step`` sim time may advance from sim time ``t`` at ``wall``.

        ``t`` includes the integrator's carry (the part of a physics step not yet taken).
        Returns 0 while waiting at the limit for a command; ``step`` when free. A step that
        reaches the limit stops there (:attr:`waiting` from then on).
        """
        if not self.active:
            return step
        room = self.until - t
        if room > step + ROOM_SLACK:
            return step
        if room > ROOM_SLACK:
            self.stopped_since = wall
            return room
        if self.stopped_since is None:
            self.stopped_since = wall
        if wall - self.stopped_since >= self.timeout:
            self.free = True
            self.stopped_since = None
            return step
        return 0.0

    @property
    def held_at_start(self) -> bool:
        """Waiting at the start (or after a reset) for the first command."""
        return self.waiting and not self.commanded

    @property
    def waiting(self) -> bool:
        """Sim time is (or, after this step, will be) stopped at the limit for a command."""
        return self.active and self.stopped_since is not None
