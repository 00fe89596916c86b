"""Raw subscriptions read outside the executor: one rcl wait set and batch take (bytes).

Shared by the recorder and the live-view bridge. The executor would cost tens of microseconds
per message, so these subscriptions are not given to it: a reader thread runs
:class:`sphere_log.receiving.ReceiveLoop` with :meth:`RawReader.wait` and :meth:`RawReader.take`.
A source is any object with ``name``, ``msg_class`` and ``handle`` (the rcl subscription).
"""

from __future__ import annotations

import threading
from typing import Any, Callable, Sequence

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.type_support import check_is_valid_msg_type

from sphere_log.receiving import Taken

try:  # batch take through rcl (C); without it, rclpy's take (slower per message)
    from sphere_log import _rawio
except ImportError:  # pragma: no cover - built by setup.py where rcl's headers are
    _rawio = None

#: what /diagnostics says about the receive path
RECEIVE_PATH = 'rcl batch take' if _rawio is not None else 'rclpy take'


class RawReader:
    """Subscribe raw, wait on the subscriptions, take their serialized messages.

    :param node: the node whose context and handle the subscriptions use.
    :param stop: set when a wait fails because the context is shutting down.
    :param on_error: called with a message when a take fails while not stopping.
    """

    def __init__(self, node: Node, stop: threading.Event,
                 on_error: Callable[[str], None]) -> None:
        self.node = node
        self.stop = stop
        self.on_error = on_error
        self._wait_set: Any = None
        self._members: tuple = ()

    def subscribe(self, name: str, msg_class: Any, profile: QoSProfile) -> Any:
        """Return an rcl subscription of ``name`` that no executor takes from."""
        check_is_valid_msg_type(msg_class)     # loads its type support
        with self.node.handle:
            return _rclpy.Subscription(self.node.handle, msg_class, name,
                                       profile.get_c_qos_profile())

    def wait(self, sources: Sequence[Any], timeout: float) -> None:
        """Block until one of ``sources`` has data, for at most ``timeout`` [s]."""
        members = tuple(sources)
        if self._members != members:
            self._wait_set = _rclpy.WaitSet(len(members), 0, 0, 0, 0, 0,
                                            self.node.context.handle)
            self._members = members
        wait_set = self._wait_set
        wait_set.clear_entities()
        for source in members:
            wait_set.add_subscription(source.handle)
        try:
            wait_set.wait(int(timeout * 1e9))
        except Exception:   # the context is shutting down: stop (what is pending is written)
            self.stop.set()

    def take(self, source: Any, limit: int = 20000) -> list[Taken]:
        """Take everything queued on one subscription.

        [(data, received ns, source ns, publication sequence)], by one rcl call (``_rawio``) or
        through rclpy.
        """
        try:
            if _rawio is not None:
                return _rawio.take_batch(source.handle.pointer, limit)
            take, cls, batch = source.handle.take_message, source.msg_class, []
            for _ in range(limit):
                taken = take(cls, True)
                if taken is None:
                    break
                data, info = taken
                batch.append((data, info.get('received_timestamp') or 0,
                              info.get('source_timestamp') or 0,
                              info.get('publication_sequence_number') or 0))
            return batch
        except Exception as exc:  # a destroyed subscription at shutdown
            if not self.stop.is_set():
                self.on_error(f'cannot take from {source.name}: {exc}')
            return []
