"""Bags in the forms rosbag2 has written (Humble, Iron, Jazzy), made here with the mcap library.

The layouts follow what ``ros2 bag record -s mcap`` writes on each distro: MCAP profile ros2,
ros2msg schemas, cdr messages, channel metadata ``offered_qos_profiles`` (Humble and Iron: rmw
enum integers and the {2147483647, 4294967295} infinite; Jazzy: strings and its own
sentinel) and ``metadata.yaml`` versions 4 (no files list), 5 (Humble), 8 (Iron), 9 (Jazzy:
the profiles as a list, type hashes, ros_distro). No file is copied from anywhere.
"""

from __future__ import annotations

from pathlib import Path
import struct

from mcap.writer import Writer
import yaml

HUMBLE_QOS = [{'history': 3, 'depth': 0, 'reliability': 1, 'durability': 2,
               'deadline': {'sec': 2147483647, 'nsec': 4294967295},
               'lifespan': {'sec': 2147483647, 'nsec': 4294967295}, 'liveliness': 1,
               'liveliness_lease_duration': {'sec': 2147483647, 'nsec': 4294967295},
               'avoid_ros_namespace_conventions': False}]
HUMBLE_LATCHED = [dict(HUMBLE_QOS[0], durability=1, depth=1)]
JAZZY_QOS = [{'history': 'unknown', 'depth': 0, 'reliability': 'reliable',
              'durability': 'volatile', 'deadline': {'sec': 9223372036, 'nsec': 854775807},
              'lifespan': {'sec': 9223372036, 'nsec': 854775807}, 'liveliness': 'automatic',
              'liveliness_lease_duration': {'sec': 9223372036, 'nsec': 854775807},
              'avoid_ros_namespace_conventions': False}]
#: what normalise makes of either
CANONICAL = {'history': 'unknown', 'depth': 0, 'reliability': 'reliable',
             'durability': 'volatile', 'deadline': {'sec': 9223372036, 'nsec': 854775807},
             'lifespan': {'sec': 9223372036, 'nsec': 854775807}, 'liveliness': 'automatic',
             'liveliness_lease_duration': {'sec': 9223372036, 'nsec': 854775807},
             'avoid_ros_namespace_conventions': False}

STRING_SCHEMA = b'string data\n'
FOREIGN_SCHEMA = b'float64 x\nfloat64 y\n'
T0 = 1_650_000_000_000_000_000


def string_cdr(text: str) -> bytes:
    """Return a std_msgs/msg/String in CDR (little endian)."""
    raw = text.encode() + b'\0'
    body = struct.pack('<I', len(raw)) + raw
    return b'\x00\x01\x00\x00' + body + b'\0' * (-len(body) % 4)


def foreign_cdr(x: float, y: float) -> bytes:
    """Return a message of a type nobody has installed (foo_msgs/msg/Bar: two float64)."""
    return b'\x00\x01\x00\x00' + struct.pack('<dd', x, y)


def qos_text(form: str, latched: bool = False) -> str:
    if form == 'jazzy':
        return yaml.safe_dump([dict(JAZZY_QOS[0], durability='transient_local', depth=1)]
                              if latched else JAZZY_QOS, sort_keys=False)
    return yaml.safe_dump(HUMBLE_LATCHED if latched else HUMBLE_QOS, sort_keys=False)


def write_mcap(path: Path, form: str, topics: dict, messages: list, qos_in_channel=True,
               chunk_size: int = 1024 * 1024):
    """One MCAP file.

    topics: name -> (type, schema bytes, latched); messages: (topic, log_time_ns, data).
    """
    with open(path, 'wb') as handle:
        writer = Writer(handle, chunk_size=chunk_size)
        writer.start(profile='ros2', library=f'rosbag2 ({form})')
        ids = {}
        for name, (type_name, schema, latched) in topics.items():
            sid = writer.register_schema(type_name, 'ros2msg', schema)
            meta = {'offered_qos_profiles': qos_text(form, latched)} if qos_in_channel else {}
            if form in ('iron', 'jazzy'):
                meta['topic_type_hash'] = 'RIHS01_' + '0' * 64
            ids[name] = writer.register_channel(name, 'cdr', sid, meta)
        for seq, (topic, t, data) in enumerate(messages):
            writer.add_message(ids[topic], t, data, t, seq)
        writer.finish()


def write_metadata(directory: Path, form: str, version: int, topics: dict, files: list[str],
                   counts: dict, start: int, end: int, qos_form: str = 'text'):
    """metadata.yaml as the distro writes it (qos_form 'list' for version 9)."""
    entries = []
    for name, (type_name, _, latched) in topics.items():
        meta = {'name': name, 'type': type_name, 'serialization_format': 'cdr',
                'offered_qos_profiles': qos_text(form, latched) if qos_form == 'text'
                else yaml.safe_load(qos_text(form, latched))}
        if version >= 8:
            meta['type_description_hash'] = 'RIHS01_' + '0' * 64
        entries.append({'topic_metadata': meta, 'message_count': counts.get(name, 0)})
    info = {'version': version, 'storage_identifier': 'mcap',
            'duration': {'nanoseconds': end - start},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': sum(counts.values()), 'topics_with_message_count': entries,
            'compression_format': '', 'compression_mode': '', 'relative_file_paths': files}
    if version >= 5:
        info['files'] = [{'path': f, 'starting_time': {'nanoseconds_since_epoch': start},
                          'duration': {'nanoseconds': end - start}, 'message_count': 0}
                         for f in files]
    if version >= 6:
        info['custom_data'] = None
    if version >= 8:
        info['ros_distro'] = form
    (directory / 'metadata.yaml').write_text(
        yaml.safe_dump({'rosbag2_bagfile_information': info}, sort_keys=False))


def talker_bag(directory: Path, form: str = 'humble', version: int = 5, n: int = 20,
               foreign: bool = False, metadata: bool = True, qos_in_channel: bool = True,
               split: bool = False, empty_file: bool = False, only_foreign: bool = False,
               chunk_size: int = 1024 * 1024):
    """Write a talker bag and return the topic -> count map.

    /chatter (std_msgs/msg/String) at 10 Hz, a latched /status, and with ``foreign`` a /bar topic
    of an uninstalled type.
    """
    directory.mkdir(parents=True)
    topics = {} if only_foreign else {
        '/chatter': ('std_msgs/msg/String', STRING_SCHEMA, False),
        '/status': ('std_msgs/msg/String', STRING_SCHEMA, True)}
    if foreign or only_foreign:
        topics['/bar'] = ('foo_msgs/msg/Bar', FOREIGN_SCHEMA, False)
    messages = []
    for k in range(n):
        t = T0 + k * 100_000_000
        if '/chatter' in topics:
            messages.append(('/chatter', t, string_cdr(f'hello {k}')))
        if '/bar' in topics:
            messages.append(('/bar', t + 1, foreign_cdr(k, -k)))
    if '/status' in topics:
        messages.insert(0, ('/status', T0, string_cdr('ready')))
    name = directory.name
    chunks = [messages[:len(messages) // 2], messages[len(messages) // 2:]] if split \
        else [messages]
    if empty_file:
        chunks.append([])
    files = []
    for i, part in enumerate(chunks):
        files.append(f'{name}_{i}.mcap')
        write_mcap(directory / files[-1], form, topics, part, qos_in_channel, chunk_size)
    counts = {}
    for topic, _, _ in messages:
        counts[topic] = counts.get(topic, 0) + 1
    if metadata:
        write_metadata(directory, form, version, topics, files, counts, messages[0][1],
                       messages[-1][1], 'list' if version >= 9 else 'text')
    return counts
