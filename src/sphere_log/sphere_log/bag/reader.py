"""Read a bag directory (ours or ``ros2 bag record -s mcap``) or a single ``.mcap`` file.

:func:`open_bag` gives the topics (type, count, recorded QoS, schema) and the time span;
:meth:`Bag.messages` yields raw messages in log-time order across the bag's files.

Every form rosbag2 has written is read: ``metadata.yaml`` versions 4 to 9 (or none: the
``.mcap`` files in the order of their index, as after a crash before ``ros2 bag reindex``),
``offered_qos_profiles`` as Humble's and Iron's integer enums or Jazzy's strings, in the channel
metadata or, where a channel has none, in ``metadata.yaml`` (as YAML text or, version 9, as a
list); files with zero messages. A file without a summary (torn by a crash) is an error that
names ``sphere_recorder --recover``. Types need not be installed: schemas come from the files.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

from mcap.reader import make_reader
from mcap.records import Channel, Schema

from sphere_common.errors import BagError
from sphere_log.bag import metadata, qos
from sphere_log.bag.recover import bag_files


@dataclass
class TopicEntry:
    name: str
    type_name: str
    count: int = 0
    qos_profiles: list = field(default_factory=list)
    schema_text: str = ''


@dataclass
class RawMessage:
    topic: str
    type_name: str
    data: bytes
    log_time_ns: int
    publish_time_ns: int


@dataclass
class Bag:
    """An opened bag: its files and what they hold."""

    path: Path
    files: list[Path]
    topics: dict[str, TopicEntry]
    start_ns: int
    end_ns: int
    message_count: int
    size_bytes: int
    distro: str = ''

    @property
    def duration_ns(self) -> int:
        return self.end_ns - self.start_ns

    def messages(self, start_ns: int | None = None,
                 topics: set[str] | None = None) -> Iterator[RawMessage]:
        """Raw messages with log time >= start_ns of the given topics, in log-time order."""
        for path in self.files:
            with open(path, 'rb') as handle:
                reader = make_reader(handle)
                wanted = sorted(topics) if topics is not None else None
                for schema, channel, message in reader.iter_messages(
                        topics=wanted, starting_at=start_ns, log_time_order=True):
                    yield RawMessage(channel.topic, schema.name if schema else '', message.data,
                                     message.log_time, message.publish_time)


@dataclass
class _FileInfo:
    """What open_bag needs of one file: channels with their schema and counts, times."""

    channels: dict[int, tuple[Channel, Schema | None, int]]
    start_ns: int
    end_ns: int
    message_count: int


def _file_info(path: Path) -> _FileInfo:
    """From the file's summary (BagError, with the way to recover it, when it has none)."""
    summ = metadata.summarise(path)
    summary = summ.summary
    channels = {cid: (ch, summary.schemas.get(ch.schema_id),
                      summary.statistics.channel_message_counts.get(cid, 0))
                for cid, ch in summary.channels.items()}
    return _FileInfo(channels, summ.start_ns, summ.end_ns, summ.message_count)


def _metadata_qos(info: dict) -> dict[str, list]:
    """Topic -> offered_qos_profiles (text or list) as metadata.yaml holds them."""
    out = {}
    for item in info.get('topics_with_message_count') or []:
        meta = (item or {}).get('topic_metadata') or {}
        if meta.get('name'):
            out[meta['name']] = meta.get('offered_qos_profiles') or ''
    return out


def open_bag(path: str | Path) -> Bag:
    """Open a bag directory or a single .mcap file.

    BagError if it cannot be read (the message names the file, and the topic and field for a bad
    QoS profile).
    """
    path = Path(path)
    meta_qos: dict[str, list] = {}
    if path.is_dir():
        info = metadata.read(path) if (path / 'metadata.yaml').is_file() else {}
        listed = info.get('relative_file_paths') or []
        files = [path / p for p in listed] if listed else bag_files(path)
        distro = str(info.get('ros_distro') or '')
        meta_qos = _metadata_qos(info)
        if not files:
            raise BagError(f'{path} holds no .mcap file')
    elif path.is_file():
        files, distro = [path], ''
    else:
        raise BagError(f'no bag at {path}')
    topics: dict[str, TopicEntry] = {}
    start, end, count, size = None, None, 0, 0
    for f in files:
        if not f.is_file():
            raise BagError(f'{f} listed in metadata.yaml is missing')
        summ = _file_info(f)
        size += f.stat().st_size
        for channel, schema, n in summ.channels.values():
            entry = topics.setdefault(channel.topic, TopicEntry(
                channel.topic, schema.name if schema else ''))
            entry.count += n
            if not entry.qos_profiles:
                text = channel.metadata.get('offered_qos_profiles', '')
                where = f'{f.name}, topic {channel.topic}'
                if not str(text).strip() and channel.topic in meta_qos:
                    text, where = meta_qos[channel.topic], f'metadata.yaml, topic {channel.topic}'
                entry.qos_profiles = qos.from_yaml(text, where)
            if schema is not None and not entry.schema_text:
                entry.schema_text = schema.data.decode(errors='replace')
        if summ.message_count:
            start = summ.start_ns if start is None else min(start, summ.start_ns)
            end = summ.end_ns if end is None else max(end, summ.end_ns)
        count += summ.message_count
    return Bag(path, files, topics, start or 0, end or 0, count, size, distro)
