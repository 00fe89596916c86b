"""What the Foxglove SDK's WebSocket server says about its clients, counted (pure).

Subscriptions come from the SDK's API: :class:`SubscriptionListener` is the server's
``ServerListener`` (``on_subscribe`` / ``on_unsubscribe``, also called when a client
disconnects). What the SDK (0.30) has no API for, a client's connection and the slow-client
drop, is read from its log text, in :class:`ClientHealth` alone.

The server (``foxglove-sdk``, Rust core) reports through Python's ``logging`` under the
``foxglove`` logger: a client registered or unregistered, and "outbox for client ADDR full"
when a client reads too slowly. Then the server drops that client's oldest queued data messages
(its outbox holds ``message_backlog_size`` messages) and never blocks the sender: a slow viewer
loses messages, the bridge and the ROS graph do not wait for it. The SDK does not say how many
messages it dropped and says "full" at most once per 30 s for all clients together, so what is
counted here is the number of such reports, per client; the bridge puts them on /diagnostics.
Anything the server logs at WARNING or above (a client that sent garbage, a failed send) is
counted too and its last text kept.
"""

from __future__ import annotations

import logging
import re
import threading
from typing import Any, Callable

import foxglove

REGISTERED = re.compile(r'^Registered client (\S+)')
UNREGISTERED = re.compile(r'^Unregistered client (\S+)')
OUTBOX_FULL = re.compile(r'^outbox for client (\S+) full')


class ClientHealth(logging.Handler):
    """A logging handler for the ``foxglove`` logger that keeps client counts."""

    def __init__(self) -> None:
        super().__init__(logging.INFO)
        self.guard = threading.Lock()
        self.connected: set[str] = set()
        self.connections = 0
        self.outbox_full: dict[str, int] = {}
        self.problems = 0
        self.last_problem = ''

    def emit(self, record: logging.LogRecord) -> None:
        text = record.getMessage()
        with self.guard:
            if m := REGISTERED.match(text):
                self.connected.add(m.group(1))
                self.connections += 1
            elif m := UNREGISTERED.match(text):
                self.connected.discard(m.group(1))
            elif m := OUTBOX_FULL.match(text):
                self.outbox_full[m.group(1)] = self.outbox_full.get(m.group(1), 0) + 1
            elif record.levelno >= logging.WARNING:
                self.problems += 1
                self.last_problem = text

    def attach(self, logger_name: str = 'foxglove') -> None:
        """Listen to ``logger_name`` (INFO and up), without printing its records again."""
        logger = logging.getLogger(logger_name)
        logger.setLevel(logging.INFO)
        logger.addHandler(self)
        logger.propagate = False

    def detach(self, logger_name: str = 'foxglove') -> None:
        logging.getLogger(logger_name).removeHandler(self)

    def snapshot(self) -> dict[str, object]:
        """Return the counts for /diagnostics."""
        with self.guard:
            return {'clients_connected': len(self.connected),
                    'connections_total': self.connections,
                    'slow_client_reports': sum(self.outbox_full.values()),
                    'slow_clients': ', '.join(sorted(self.outbox_full)) or 'none',
                    'server_problems': self.problems,
                    'last_server_problem': self.last_problem or 'none'}


class SubscriptionListener(foxglove.ServerListener):
    """The server's listener: which channels each client is subscribed to, by client id.

    Kept by channel id, not topic: a topic that goes and comes back is a new channel, and the
    server may report the old channel's unsubscribe after the client subscribed to the new one.
    ``subscribed`` (optional) is told each topic a client subscribes to, on the server's thread
    (it must not wait for anything the threads logging to the server hold).
    """

    def __init__(self, subscribed: Callable[[str], None] | None = None) -> None:
        self.guard = threading.Lock()
        self.by_client: dict[int, set[int]] = {}
        self.subscribed = subscribed

    def on_subscribe(self, client: Any, channel: Any) -> None:
        with self.guard:
            self.by_client.setdefault(client.id, set()).add(channel.id)
        if self.subscribed is not None:
            self.subscribed(channel.topic)

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        with self.guard:
            topics = self.by_client.get(client.id, set())
            topics.discard(channel.id)
            if not topics:
                self.by_client.pop(client.id, None)

    def snapshot(self) -> dict[str, object]:
        """Return the counts for /diagnostics."""
        with self.guard:
            return {'clients_subscribed': len(self.by_client),
                    'subscriptions': sum(len(t) for t in self.by_client.values())}
