"""Foxglove WebSocket clients for the tests and benchmarks: one that reads, one that stops.

Written from the protocol (server -> client text ops ``serverInfo``, ``advertise``,
``unadvertise``, ``status``; binary op 1 "message data": uint32 subscription id, uint64 log time,
payload; binary op 2 "time": uint64), with the ``websockets`` package: no code of the SDK.
Protobuf channels are decoded with Google's ``protobuf`` package from the FileDescriptorSet the
channel advertised (:func:`protobuf_decoder`), JSON channels with ``json``.
"""

from __future__ import annotations

import base64
from contextlib import ExitStack
import json
import os
import socket
import struct
import time
from typing import Any, Callable

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from google.protobuf.descriptor import FieldDescriptor
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

SUBPROTOCOLS = ['foxglove.sdk.v1', 'foxglove.websocket.v1']


class FoxgloveClient:
    """A client that reads everything the server sends and keeps it.

    :param keep: keep the payloads (else only count messages and bytes per topic).
    """

    def __init__(self, port: int, timeout: float = 20.0, keep: bool = True) -> None:
        self.keep = keep
        self.counts: dict[str, list[int]] = {}            # topic -> [messages, bytes]
        self._stack = ExitStack()
        self.ws = self._stack.enter_context(connect(
            f'ws://127.0.0.1:{port}', subprotocols=SUBPROTOCOLS, max_size=None,
            open_timeout=timeout))
        self.server_info: dict[str, Any] = json.loads(self.ws.recv(timeout=timeout))
        self.channels: dict[str, dict[str, Any]] = {}     # topic -> its advertisement
        self.unadvertised: list[int] = []
        self.statuses: list[dict[str, Any]] = []
        self.subscriptions: dict[int, str] = {}           # subscription id -> topic
        self.wanted: dict[str, int] = {}                  # topic subscribed -> its channel id
        self.messages: dict[str, list[tuple[int, bytes]]] = {}   # topic -> (log time, data)
        self.times: list[int] = []
        self._next_id = 1

    def pump(self, timeout: float = 0.05) -> bool:
        """Read one message if one comes within ``timeout`` [s]; return whether one came."""
        try:
            m = self.ws.recv(timeout=timeout)
        except TimeoutError:
            return False
        if isinstance(m, str):
            op = json.loads(m)
            if op['op'] == 'advertise':
                again = []
                for c in op['channels']:
                    self.channels[c['topic']] = c
                    if c['topic'] in self.wanted and self.wanted[c['topic']] != c['id']:
                        again.append(c['topic'])
                if again:       # a topic that went and came back: subscribed again, as a viewer
                    self.subscribe(*again)
            elif op['op'] == 'unadvertise':
                self.unadvertised += op['channelIds']
                gone = set(op['channelIds'])
                self.channels = {t: c for t, c in self.channels.items() if c['id'] not in gone}
            elif op['op'] == 'status':
                self.statuses.append(op)
        elif m[0] == 1:
            sub, log_time = struct.unpack_from('<IQ', m, 1)
            topic = self.subscriptions.get(sub)
            if topic is not None:
                count = self.counts.setdefault(topic, [0, 0])
                count[0] += 1
                count[1] += len(m) - 13
                if self.keep:
                    self.messages.setdefault(topic, []).append((log_time, bytes(m[13:])))
        elif m[0] == 2:
            self.times.append(struct.unpack_from('<Q', m, 1)[0])
        return True

    def wait(self, predicate: Callable[[], bool], timeout: float = 30.0,
             between: Callable[[], None] | None = None) -> bool:
        """Read until ``predicate()`` or the steady-clock deadline; ``between`` runs each turn."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            # read what has arrived (up to 500 messages) before looking again: a client that
            # checks after every message falls behind a busy server
            if self.pump():
                for _ in range(500):
                    if not self.pump(0.0):
                        break
            if between is not None:
                between()
        return bool(predicate())

    def subscribe(self, *topics: str) -> None:
        """Subscribe to the topics' channels, and again to a channel that replaces one of them."""
        subs = []
        for topic in topics:
            sid = self._next_id
            self._next_id += 1
            self.subscriptions[sid] = topic
            self.wanted[topic] = self.channels[topic]['id']
            subs.append({'id': sid, 'channelId': self.channels[topic]['id']})
        self.ws.send(json.dumps({'op': 'subscribe', 'subscriptions': subs}))

    def subscribe_all(self) -> None:
        """Subscribe to every advertised channel not subscribed yet."""
        taken = set(self.subscriptions.values())
        new = [t for t in self.channels if t not in taken]
        if new:
            self.subscribe(*new)

    def json_messages(self, topic: str) -> list[dict[str, Any]]:
        return [json.loads(data) for _, data in self.messages.get(topic, [])]

    def decoded(self, topic: str, last: int | None = None) -> list[dict[str, Any]]:
        """Return the topic's messages (the ``last`` ones) as dicts, by its channel's encoding."""
        channel = self.channels[topic]
        kept = self.messages.get(topic, [])
        kept = kept[-last:] if last else kept
        if channel['encoding'] == 'json':
            return [json.loads(data) for _, data in kept]
        if channel['encoding'] != 'protobuf':
            raise ValueError(f'{topic}: no decoder here for {channel["encoding"]!r}')
        decode = protobuf_decoder(channel['schemaName'], base64.b64decode(channel['schema']))
        return [decode(data) for _, data in kept]

    def close(self) -> None:
        try:
            self._stack.close()
        except ConnectionClosed:
            pass


#: well-known protobuf times in Foxglove's JSON form
_TIMES = ('google.protobuf.Timestamp', 'google.protobuf.Duration')


def protobuf_decoder(schema_name: str,
                     file_descriptor_set: bytes) -> Callable[[bytes], dict[str, Any]]:
    """Return a decoder of ``schema_name`` messages to dicts in Foxglove's JSON form.

    Every field is present (defaults included), enums are their numbers, and times are
    ``{sec, nsec}`` as in the JSON form of Foxglove's schemas.
    """
    pool = descriptor_pool.DescriptorPool()
    files = descriptor_pb2.FileDescriptorSet.FromString(file_descriptor_set)
    for f in files.file:
        pool.Add(f)
    cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema_name))

    def plain(msg: Any) -> dict[str, Any]:
        if msg.DESCRIPTOR.full_name in _TIMES:
            return {'sec': msg.seconds, 'nsec': msg.nanos}
        out: dict[str, Any] = {}
        for field in msg.DESCRIPTOR.fields:
            value = getattr(msg, field.name)
            message = field.type == FieldDescriptor.TYPE_MESSAGE
            if field.is_repeated:
                out[field.name] = [plain(v) for v in value] if message else list(value)
            else:
                out[field.name] = plain(value) if message else value
        return out

    return lambda data: plain(cls.FromString(data))


def _masked_text_frame(text: str) -> bytes:
    data = text.encode()
    mask = os.urandom(4)
    if len(data) < 126:
        header = bytes([0x81, 0x80 | len(data)])
    else:
        header = bytes([0x81, 0x80 | 126]) + struct.pack('>H', len(data))
    return header + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(data))


def stalled_client(port: int, channel_ids: list[int]) -> socket.socket:
    """Connect, subscribe to ``channel_ids``, and never read again (a tiny receive buffer).

    Returns the socket; close it to end the client.
    """
    s = socket.socket()
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    s.connect(('127.0.0.1', port))
    key = base64.b64encode(os.urandom(16)).decode()
    s.sendall((f'GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n'
               f'Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13'
               f'\r\nSec-WebSocket-Protocol: {SUBPROTOCOLS[0]}\r\n\r\n').encode())
    reply = b''
    while b'\r\n\r\n' not in reply:
        chunk = s.recv(4096)
        if not chunk:
            raise ConnectionError('the server closed the connection during the handshake')
        reply += chunk
    if not reply.startswith(b'HTTP/1.1 101'):
        raise ConnectionError(reply.split(b'\r\n')[0].decode())
    subs = [{'id': k + 1, 'channelId': c} for k, c in enumerate(channel_ids)]
    s.sendall(_masked_text_frame(json.dumps({'op': 'subscribe', 'subscriptions': subs})))
    return s


def garbage_client(port: int) -> None:
    """Send what no Foxglove client sends, then drop the connection without a close frame."""
    with ExitStack() as stack:
        ws = stack.enter_context(connect(f'ws://127.0.0.1:{port}', subprotocols=SUBPROTOCOLS,
                                         max_size=None))
        _send_garbage(ws)


def _send_garbage(ws: Any) -> None:
    ws.recv(timeout=10)
    ws.send('this is not JSON {')
    ws.send(json.dumps({'op': 'no such op'}))
    ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [{'id': 1, 'channelId': 987654}]}))
    ws.send(json.dumps({'op': 'unsubscribe', 'subscriptionIds': [42]}))
    ws.send(b'\x07\xff\x00garbage')
    ws.socket.shutdown(socket.SHUT_RDWR)    # no close handshake
    ws.socket.close()
