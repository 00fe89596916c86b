"""The relay's bookkeeping without ROS: time from /clock, message times, counts (pure)."""

from __future__ import annotations

from dataclasses import dataclass, field

from sphere_log.receiving import DropCounter, Taken

CLOCK_TOPIC = '/clock'


@dataclass
class RelayCounts:
    """Per relayed topic: messages passed on, and those lost before the bridge took them."""

    messages: int = 0
    drops: DropCounter = field(default_factory=DropCounter)

    def count(self, batch: list[Taken], single_publisher: bool) -> None:
        self.messages += len(batch)
        if single_publisher:
            self.drops.count(item[3] for item in batch)


def log_times(batch: list[Taken], sim_ns: int | None) -> list[int]:
    """Return the time each message is stamped with for the viewer [ns].

    On sim time (a /clock has been seen) the latest clock time, so that the messages and the
    server's time (broadcast from /clock) share one time base; otherwise the receive time (the
    sender's when the middleware gives no receive time).
    """
    if sim_ns is not None:
        return [sim_ns] * len(batch)
    return [received or source for _, received, source, _ in batch]
