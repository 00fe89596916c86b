"""Transport delays with jitter, as a real robot's bus makes them (pure).

A :class:`DelayLine` holds items (messages, commands) sent at time t and delivers each at
t + delay + u, u uniform in [0, jitter], in the order they were sent (a later item never
overtakes an earlier one: its delivery is at least the one before it). The simulator uses one
per delayed stream: odometry and joint states out, streamed commands in.
"""

from __future__ import annotations

from collections import deque
import math
from typing import Any

import numpy as np

#: Round-off allowance of a delivery time on the simulator's step grid [s].
DUE_SLACK = 1e-9


class DelayLine:
    """Items delivered after a delay with jitter, order kept.

    :param delay: the fixed part of the delay [s], >= 0.
    :param jitter: width of the uniform extra delay [s], >= 0.
    :param rng: the jitter's generator (seeded by the caller: runs are reproducible).
    """

    def __init__(self, delay: float, jitter: float, rng: np.random.Generator) -> None:
        if not (math.isfinite(delay) and math.isfinite(jitter)) or delay < 0 or jitter < 0:
            raise ValueError(f'delay and jitter must be finite and >= 0, got {delay}, {jitter}')
        self.delay, self.jitter, self.rng = float(delay), float(jitter), rng
        self.queue: deque[tuple[float, Any]] = deque()
        self._last_due = -math.inf

    @property
    def active(self) -> bool:
        """Whether items are held at all (no delay and no jitter: delivered at once)."""
        return self.delay > 0.0 or self.jitter > 0.0

    def push(self, t: float, item: Any) -> float:
        """Send ``item`` at time ``t`` [s]; return when it is delivered."""
        extra = self.rng.uniform(0.0, self.jitter) if self.jitter > 0.0 else 0.0
        due = max(t + self.delay + extra, self._last_due)
        self._last_due = due
        self.queue.append((due, item))
        return due

    def next_due(self) -> float:
        """Delivery time of the oldest item held, inf if none [s]."""
        return self.queue[0][0] if self.queue else math.inf

    def pop_due(self, t: float) -> list[Any]:
        """Remove and return the items delivered by time ``t``, oldest first."""
        out = []
        while self.queue and self.queue[0][0] <= t + DUE_SLACK:
            out.append(self.queue.popleft()[1])
        return out

    def clear(self) -> None:
        self.queue.clear()
        self._last_due = -math.inf
