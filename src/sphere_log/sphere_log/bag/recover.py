"""Complete, in place, a bag whose recorder was killed (``sphere_recorder --recover BAG``).

Each ``.mcap`` file of the directory without a readable summary is read record by record up to
the first incomplete or damaged record (a chunk is only taken whole, its CRC checked); its
schemas, channels and messages are written to a new complete file (summary, Statistics, zstd
chunks) that replaces the old one atomically. Then metadata.yaml is written from the files.
Every message the recorder flushed before it died is kept.
"""

from __future__ import annotations

from dataclasses import dataclass
import os
from pathlib import Path
import re

from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from sphere_common.errors import BagError
from sphere_log.bag import metadata
from sphere_log.bag.writer import LIBRARY


@dataclass
class Repair:
    """What recovery did to one file."""

    path: Path
    repaired: bool
    messages: int
    note: str = ''


def bag_files(directory: Path) -> list[Path]:
    """Return the directory's .mcap files in recording order (by the index in their name)."""
    def key(p: Path) -> tuple[int, str]:
        m = re.search(r'_(\d+)\.mcap$', p.name)
        return (int(m.group(1)) if m else -1, p.name)
    return sorted(directory.glob('*.mcap'), key=key)


def _complete(path: Path) -> bool:
    try:
        metadata.summarise(path)
    except BagError:
        return False
    return True


def repair_file(path: Path) -> Repair:
    """Rewrite ``path`` from its readable records; returns what was kept."""
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    messages: list[Message] = []
    note = 'read to the end'
    with open(path, 'rb') as handle:
        reader = StreamReader(handle, validate_crcs=True)
        try:
            for record in reader.records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    messages.append(record)
        except Exception as exc:  # truncated or damaged tail: stop there
            note = f'stopped at an incomplete record ({type(exc).__name__})'
    tmp = path.with_suffix('.mcap.recovering')
    with open(tmp, 'wb') as out:
        writer = Writer(out, compression=CompressionType.ZSTD)
        writer.start(profile='ros2', library=LIBRARY)
        schema_ids = {sid: writer.register_schema(s.name, s.encoding, s.data)
                      for sid, s in schemas.items()}
        channel_ids = {}
        for cid, c in channels.items():
            if c.schema_id not in schema_ids:
                continue
            channel_ids[cid] = writer.register_channel(c.topic, c.message_encoding,
                                                       schema_ids[c.schema_id], c.metadata)
        kept = 0
        for m in sorted(messages, key=lambda m: m.log_time):
            if m.channel_id in channel_ids:
                writer.add_message(channel_ids[m.channel_id], m.log_time, m.data,
                                   m.publish_time, m.sequence)
                kept += 1
        writer.finish()
        out.flush()
        os.fsync(out.fileno())
    tmp.replace(path)
    return Repair(path, True, kept, note)


def recover(directory: str | Path) -> list[Repair]:
    """Repair every incomplete file of the bag and write its metadata.yaml."""
    directory = Path(directory)
    if not directory.is_dir():
        raise BagError(f'{directory} is not a bag directory')
    files = bag_files(directory)
    if not files:
        raise BagError(f'{directory} holds no .mcap file')
    done = []
    for path in files:
        if _complete(path):
            done.append(Repair(path, False, metadata.summarise(path).message_count,
                               'complete'))
        else:
            try:
                done.append(repair_file(path))
            except OSError as exc:
                raise BagError(f'cannot rewrite {path.name}: {exc.strerror}') from exc
    metadata.write(directory, files)
    return done
