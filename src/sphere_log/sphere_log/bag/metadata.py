"""``metadata.yaml`` of a rosbag2 bag directory, version 9 (Jazzy), built from its MCAP files.

Everything is read back from the files' summaries (Statistics, Channels, Schemas), so the same
code serves a normal close and a recovery: the metadata always describes what is on disk.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.reader import make_reader
import yaml

from sphere_common.errors import BagError
from sphere_log.bag import qos

VERSION = 9
ROS_DISTRO = 'jazzy'


@dataclass
class FileSummary:
    """What one MCAP file holds."""

    path: Path
    start_ns: int
    end_ns: int
    message_count: int
    #: topic -> (type name, offered QoS YAML text, type hash, message count)
    topics: dict[str, tuple[str, str, str, int]] = field(default_factory=dict)
    #: the file's MCAP summary (schemas, channels, statistics)
    summary: Any = None


def summarise(path: Path) -> FileSummary:
    """Read a complete MCAP file's summary; BagError if it has none (not closed)."""
    try:
        with open(path, 'rb') as handle:
            summary = make_reader(handle).get_summary()
    except Exception as exc:  # the mcap reader raises several kinds on a damaged file
        raise BagError(f'{path.name} has no readable summary ({exc}); run '
                       f'sphere_recorder --recover on its directory') from exc
    if summary is None or summary.statistics is None:
        raise BagError(f'{path.name} has no summary statistics; run sphere_recorder '
                       f'--recover on its directory')
    stats = summary.statistics
    out = FileSummary(path, stats.message_start_time, stats.message_end_time,
                      stats.message_count, summary=summary)
    for cid, channel in summary.channels.items():
        schema = summary.schemas.get(channel.schema_id)
        type_name = schema.name if schema is not None else ''
        count = stats.channel_message_counts.get(cid, 0)
        prev = out.topics.get(channel.topic)
        if prev is not None:
            count += prev[3]
        out.topics[channel.topic] = (type_name, channel.metadata.get('offered_qos_profiles', ''),
                                     channel.metadata.get('topic_type_hash', ''), count)
    return out


def build(directory: Path, files: list[Path]) -> dict[str, Any]:
    """Return the metadata dict for ``files`` (in order) of the bag at ``directory``."""
    summaries = [summarise(f) for f in files]
    with_msgs = [s for s in summaries if s.message_count]
    start = min((s.start_ns for s in with_msgs), default=0)
    end = max((s.end_ns for s in with_msgs), default=0)
    topics: dict[str, list[Any]] = {}
    for s in summaries:
        for name, (type_name, qos_text, type_hash, count) in s.topics.items():
            entry = topics.setdefault(name, [type_name, qos_text, type_hash, 0])
            entry[3] += count
    topic_list = []
    for name, (type_name, qos_text, type_hash, count) in topics.items():
        topic_list.append({'topic_metadata': {
            'name': name, 'type': type_name, 'serialization_format': 'cdr',
            'offered_qos_profiles': qos.from_yaml(qos_text),
            'type_description_hash': type_hash}, 'message_count': count})
    return {'rosbag2_bagfile_information': {
        'version': VERSION,
        'storage_identifier': 'mcap',
        'duration': {'nanoseconds': end - start},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': sum(s.message_count for s in summaries),
        'topics_with_message_count': topic_list,
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [s.path.name for s in summaries],
        'files': [{'path': s.path.name,
                   'starting_time': {'nanoseconds_since_epoch': s.start_ns if s.message_count
                                     else 0},
                   'duration': {'nanoseconds': (s.end_ns - s.start_ns) if s.message_count
                                else 0},
                   'message_count': s.message_count} for s in summaries],
        'custom_data': None,
        'ros_distro': ROS_DISTRO,
    }}


def write(directory: Path, files: list[Path]) -> dict[str, Any]:
    """Write ``metadata.yaml`` (atomically: a temporary file renamed) and return it."""
    data = build(directory, files)
    target = directory / 'metadata.yaml'
    tmp = directory / 'metadata.yaml.tmp'
    try:
        tmp.write_text(yaml.safe_dump(data, sort_keys=False))
        tmp.replace(target)
    except OSError as exc:
        raise BagError(f'cannot write {target}: {exc.strerror}') from exc
    return data


def read(directory: Path) -> dict[str, Any]:
    """Return the ``rosbag2_bagfile_information`` mapping of a bag directory."""
    path = directory / 'metadata.yaml'
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise BagError(f'cannot read {path}: {exc}') from exc
    if not isinstance(data, dict) or 'rosbag2_bagfile_information' not in data:
        raise BagError(f'{path} is not rosbag2 metadata')
    return data['rosbag2_bagfile_information']
