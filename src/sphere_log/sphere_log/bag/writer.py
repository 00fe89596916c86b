"""The bag writer (pure; no rclpy).

MCAP (profile ros2, cdr, ros2msg schemas, zstd chunks, Statistics) split into files by size and
duration, with metadata.yaml written on close.

Crash safety: :meth:`BagWriter.flush` ends the open chunk and hands every byte to the
operating system, so a process killed afterwards loses nothing written before the flush; the
caller flushes every ``flush_interval``. A killed recording leaves files without a summary,
which :func:`sphere_log.bag.recover.recover` completes in place.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

from mcap.writer import CompressionType, Writer

from sphere_common.errors import BagError
from sphere_log.bag import metadata

LIBRARY = 'sphere_recorder'


@dataclass(frozen=True)
class Topic:
    """A topic as the bag stores it."""

    name: str
    type_name: str          #: pkg/msg/Type
    schema_text: str        #: ros2msg definition with nested types
    qos_yaml: str           #: offered_qos_profiles
    type_hash: str = ''     #: RIHS01_... when known


@dataclass
class TopicStats:
    messages: int = 0
    size_bytes: int = 0


class BagWriter:
    """Writes a bag directory ``directory`` (created; it must not exist).

    :param max_bag_size: start a new file once the current one reaches this many bytes
        (0: never).
    :param max_bag_duration_ns: start a new file once the current one spans this long
        (0: never).
    :param chunk_size: uncompressed bytes per chunk before it is closed regardless of flushes.
    """

    def __init__(self, directory: str | Path, max_bag_size: int = 0,
                 max_bag_duration_ns: int = 0, chunk_size: int = 4 * 1024 * 1024) -> None:
        self.directory = Path(directory)
        if self.directory.exists():
            raise BagError(f'output {self.directory} already exists; choose a new bag name')
        try:
            self.directory.mkdir(parents=True)
        except OSError as exc:
            raise BagError(f'cannot create bag directory {self.directory}: '
                           f'{exc.strerror}') from exc
        self.max_bag_size = int(max_bag_size)
        self.max_bag_duration_ns = int(max_bag_duration_ns)
        self.chunk_size = int(chunk_size)
        self.files: list[Path] = []
        self.topics: dict[str, Topic] = {}
        self.stats: dict[str, TopicStats] = {}
        self._stream: BinaryIO | None = None
        self._writer: Writer | None = None
        self._channels: dict[str, int] = {}
        self._sequence: dict[str, int] = {}
        self._file_start_ns: int | None = None
        self._unflushed = 0
        self.closed = False
        self._open_file()

    # -- files -------------------------------------------------------------------------------
    def _open_file(self) -> None:
        path = self.directory / f'{self.directory.name}_{len(self.files)}.mcap'
        try:
            self._stream = open(path, 'wb')
            self._writer = Writer(self._stream, chunk_size=self.chunk_size,
                                  compression=CompressionType.ZSTD)
            self._writer.start(profile='ros2', library=LIBRARY)
            self._stream.flush()
        except OSError as exc:
            raise BagError(f'cannot open {path}: {exc.strerror}') from exc
        self.files.append(path)
        self._channels = {}
        self._schemas: dict[str, int] = {}
        self._file_start_ns = None
        self._unflushed = 0
        for topic in self.topics.values():
            self._register(topic)

    def _finish_file(self) -> None:
        assert self._writer is not None and self._stream is not None
        try:
            self._writer.finish()
            self._stream.close()
        except OSError as exc:
            raise BagError(f'cannot finish {self.files[-1].name}: {exc.strerror}') from exc
        finally:
            self._writer = None

    def _register(self, topic: Topic) -> None:
        assert self._writer is not None
        schema_id = self._schemas.get(topic.type_name)
        if schema_id is None:
            schema_id = self._writer.register_schema(topic.type_name, 'ros2msg',
                                                     topic.schema_text.encode())
            self._schemas[topic.type_name] = schema_id
        meta = {'offered_qos_profiles': topic.qos_yaml}
        if topic.type_hash:
            meta['topic_type_hash'] = topic.type_hash
        self._channels[topic.name] = self._writer.register_channel(
            topic.name, 'cdr', schema_id, meta)

    def _split_due(self, log_time_ns: int, size: int) -> bool:
        if self._file_start_ns is None:
            return False
        if self.max_bag_size and self.current_size() + size > self.max_bag_size:
            return True
        return bool(self.max_bag_duration_ns
                    and log_time_ns - self._file_start_ns >= self.max_bag_duration_ns)

    def current_size(self) -> int:
        """Bytes of the current file, counting messages not flushed yet (uncompressed)."""
        return (self._stream.tell() if self._stream else 0) + self._unflushed

    # -- API ---------------------------------------------------------------------------------
    def add_topic(self, topic: Topic) -> None:
        """Declare a topic (once); later files repeat it."""
        if self.closed:
            raise BagError('the bag is closed')
        if topic.name in self.topics:
            return
        self.topics[topic.name] = topic
        self.stats[topic.name] = TopicStats()
        self._sequence[topic.name] = 0
        try:
            self._register(topic)
        except OSError as exc:
            raise BagError(f'cannot write to {self.files[-1].name}: {exc.strerror}') from exc

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        """Append one serialized message (log time = receive time)."""
        if self.closed:
            raise BagError('the bag is closed')
        if topic not in self._channels:
            raise BagError(f'topic {topic} was not added')
        try:
            if self._split_due(log_time_ns, len(data)):
                self._finish_file()
                self._open_file()
            if self._file_start_ns is None:
                self._file_start_ns = log_time_ns
            self._sequence[topic] += 1
            self._writer.add_message(self._channels[topic], log_time_ns, data,  # type: ignore
                                     publish_time_ns, self._sequence[topic])
        except OSError as exc:
            raise BagError(f'cannot write to {self.files[-1].name}: {exc.strerror}') from exc
        self._unflushed += len(data)
        stats = self.stats[topic]
        stats.messages += 1
        stats.size_bytes += len(data)

    def write_batch(self, topic: str, items: list[tuple[bytes, int, int]]) -> None:
        """Append messages (data, log time, publish time) of one topic.

        The same as calling :meth:`write` for each, with less overhead per message.
        """
        if not (self.max_bag_size or self.max_bag_duration_ns):
            if self.closed:
                raise BagError('the bag is closed')
            if topic not in self._channels or not items:
                if items:
                    raise BagError(f'topic {topic} was not added')
                return
            if self._file_start_ns is None:
                self._file_start_ns = items[0][1]
            add = self._writer.add_message  # type: ignore[union-attr]
            channel, seq, size = self._channels[topic], self._sequence[topic], 0
            try:
                for data, log_time, publish_time in items:
                    seq += 1
                    add(channel, log_time, data, publish_time, seq)
                    size += len(data)
            except OSError as exc:
                raise BagError(f'cannot write to {self.files[-1].name}: '
                               f'{exc.strerror}') from exc
            finally:
                done = seq - self._sequence[topic]
                self._sequence[topic] = seq
                self._unflushed += size
                self.stats[topic].messages += done
                self.stats[topic].size_bytes += size
            return
        for data, log_time, publish_time in items:
            self.write(topic, data, log_time, publish_time)

    def flush(self) -> None:
        """End the open chunk and hand all bytes to the OS (survives a SIGKILL after this)."""
        if self.closed or self._writer is None:
            return
        try:
            self._writer.flush()
        except OSError as exc:
            raise BagError(f'cannot write to {self.files[-1].name}: {exc.strerror}') from exc
        self._unflushed = 0

    def close(self) -> dict:
        """Finish the current file (summary, Statistics) and write metadata.yaml."""
        if self.closed:
            return metadata.read(self.directory)
        self.closed = True
        if self._writer is not None:
            self._finish_file()
        return metadata.write(self.directory, self.files)
