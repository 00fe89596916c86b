"""Read a bag directory (ours or ``ros2 bag record -s mcap``) or a single ``.mcap`` file.

:func:`open_bag` gives the topics (type, count, recorded QoS, schema) and the time span;
:meth:`Bag.messages` yields raw messages in log-time order across the bag's files.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

from mcap.reader import make_reader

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


def open_bag(path: str | Path) -> Bag:
    """Open a bag directory or a single .mcap file; BagError if it cannot be read."""
    path = Path(path)
    if path.is_dir():
        if (path / 'metadata.yaml').is_file():
            info = metadata.read(path)
            files = [path / p for p in info.get('relative_file_paths', [])]
            distro = str(info.get('ros_distro', ''))
        else:
            files, distro = bag_files(path), ''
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
        summ = metadata.summarise(f)
        size += f.stat().st_size
        summary = summ.summary
        for cid, ch in summary.channels.items():
            schema = summary.schemas.get(ch.schema_id)
            entry = topics.setdefault(ch.topic, TopicEntry(ch.topic,
                                                           schema.name if schema else ''))
            entry.count += summary.statistics.channel_message_counts.get(cid, 0)
            if not entry.qos_profiles:
                entry.qos_profiles = qos.from_yaml(ch.metadata.get('offered_qos_profiles', ''))
            if schema is not None and not entry.schema_text:
                entry.schema_text = schema.data.decode(errors='replace')
        if summ.message_count:
            start = summ.start_ns if start is None else min(start, summ.start_ns)
            end = summ.end_ns if end is None else max(end, summ.end_ns)
        count += summ.message_count
    return Bag(path, files, topics, start or 0, end or 0, count, size, distro)
