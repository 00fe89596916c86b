"""The recorder's receive path without ROS: the reader loop, its pending batches, drop counting.

The recorder node subscribes raw and gives this module three functions: ``wait`` (block until
a subscription has data, or a timeout), ``take`` (everything queued on one subscription) and
``write`` (one topic's batch into the bag, called with the writer's lock held). The loop here
decides when to write: taking never waits for the lock, so while the executor thread flushes
a chunk (zstd releases the GIL) the loop keeps taking into ``pending`` and writes it all, in
arrival order per topic, as soon as the lock is free. At stop, what is pending is written
(waiting for the lock this time): nothing taken is dropped.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
import threading
import time
from typing import Any, Callable, Iterable, Sequence

#: one taken message: (serialized data, received ns, source ns, publication sequence number)
Taken = tuple[bytes, int, int, int]

#: wait timeouts [s]: idle, and while a batch waits for the writer's lock
IDLE_WAIT = 0.05
PENDING_WAIT = 0.001


@dataclass
class DropCounter:
    """Messages lost between a single publisher and the recorder.

    The middleware numbers a publisher's messages 1, 2, 3, ...; a gap between consecutive
    numbers received is that many messages dropped (queue overflow). Number 0 means "unknown"
    and is skipped. With several publishers the numbers interleave, so the recorder counts only
    topics with one publisher.
    """

    last: int | None = None
    drops: int = 0

    def count(self, sequences: Iterable[int]) -> int:
        """Count the gaps in ``sequences`` (after the last one seen); return the new drops."""
        new = 0
        last = self.last
        for seq in sequences:
            if not seq:
                continue
            if last is not None and seq > last + 1:
                new += seq - last - 1
            last = seq
        self.last = last
        self.drops += new
        return new


def bag_items(batch: Sequence[Taken], now_ns: int) -> list[tuple[bytes, int, int]]:
    """Return (data, log time, publish time) of taken messages.

    Log time is the receive time and publish time the sender's timestamp; a middleware that gives
    neither gets ``now_ns`` for it.
    """
    return [(data, received or now_ns, source or now_ns) for data, received, source, _ in batch]


@dataclass
class ReceiveLoop:
    """The reader thread's loop over the recorded subscriptions.

    ``sources()`` returns the subscriptions to read now (empty: nothing to do yet);
    ``wait(sources, timeout)`` blocks until one has data or ``timeout`` [s] passed;
    ``take(source)`` returns its queued messages; ``write(source, batch)`` writes one
    subscription's batch and is called only with ``lock`` held; ``name(source)`` keys the
    pending batches (one per topic, kept in arrival order).
    """

    lock: Any
    sources: Callable[[], Sequence[Any]]
    wait: Callable[[Sequence[Any], float], None]
    take: Callable[[Any], list[Taken]]
    write: Callable[[Any, list[Taken]], None]
    name: Callable[[Any], str]
    stop: threading.Event = field(default_factory=threading.Event)
    pending: dict[str, tuple[Any, list[Taken]]] = field(default_factory=dict)
    #: shortest time between two takes [s]: 0 takes at once; more lets messages gather in the
    #: subscriptions' queues and be taken in fewer, larger batches (less CPU per message)
    min_period: float = 0.0
    clock: Callable[[], float] = time.monotonic
    pause: Callable[[float], object] | None = None     #: default: ``stop.wait``
    last_take: float = -math.inf

    def step(self) -> None:
        """Wait once, take from every subscription, and write if the lock is free."""
        sources = self.sources()
        if not sources:
            self.stop.wait(IDLE_WAIT)
            return
        self.wait(sources, PENDING_WAIT if self.pending else IDLE_WAIT)
        early = self.last_take + self.min_period - self.clock()
        if early > 0:
            (self.pause or self.stop.wait)(early)
        self.last_take = self.clock()
        for source in sources:
            batch = self.take(source)
            if batch:
                self.pending.setdefault(self.name(source), (source, []))[1].extend(batch)
        if self.pending and self.lock.acquire(blocking=False):
            try:
                self._write_pending()
            finally:
                self.lock.release()

    def drain(self) -> None:
        """Write what is pending, waiting for the lock (at stop)."""
        if self.pending:
            with self.lock:
                self._write_pending()

    def run(self) -> None:
        """Step until ``stop`` is set (or ``wait`` raises: the context is shutting down)."""
        try:
            while not self.stop.is_set():
                self.step()
        finally:
            self.drain()

    def _write_pending(self) -> None:
        pending, self.pending = self.pending, {}
        for source, batch in pending.values():
            self.write(source, batch)
