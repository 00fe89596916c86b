"""QoS profiles in rosbag2's ``offered_qos_profiles`` form (pure; no rclpy).

A profile is a plain dict with the keys rosbag2 writes: history, depth, reliability,
durability, deadline, lifespan, liveliness, liveliness_lease_duration,
avoid_ros_namespace_conventions; policies as lowercase strings, durations as
``{sec, nsec}`` with ``{sec: 9223372036, nsec: 854775807}`` for infinite (Jazzy's form, which
we write).

:func:`normalise` reads every form rosbag2 has written: Humble and Iron write the policies as
the rmw enum integers (history 3 = unknown, reliability 1 = reliable, durability 2 = volatile,
liveliness 1 = automatic, ...) and infinite durations as ``{sec: 2147483647, nsec:
4294967295}``; Jazzy writes strings and its own sentinel. Keys a profile lacks get the ROS
default.
"""

from __future__ import annotations

from typing import Any, Iterable

import yaml

from sphere_common.errors import BagError

INFINITE = {'sec': 9223372036, 'nsec': 854775807}
INFINITE_NS = 9223372036854775807
KEYS = ('history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan', 'liveliness',
        'liveliness_lease_duration', 'avoid_ros_namespace_conventions')
DURATION_KEYS = ('deadline', 'lifespan', 'liveliness_lease_duration')
#: rmw enum values as rosbag2 before Jazzy writes them (rmw/types.h order).
ENUMS = {
    'history': ('system_default', 'keep_last', 'keep_all', 'unknown'),
    'reliability': ('system_default', 'reliable', 'best_effort', 'unknown', 'best_available'),
    'durability': ('system_default', 'transient_local', 'volatile', 'unknown',
                   'best_available'),
    # 2 was manual_by_node (deprecated since Galactic): read as manual_by_topic, the manual
    # policy that remains
    'liveliness': ('system_default', 'automatic', 'manual_by_node', 'manual_by_topic',
                   'unknown', 'best_available'),
}
#: The policies a profile may name, in words (manual_by_node is read as manual_by_topic).
CHOICES = {key: tuple(v for v in values if v != 'manual_by_node')
           for key, values in ENUMS.items()}
#: Humble's and Iron's infinite duration (RMW_DURATION_INFINITE as {int32 sec, uint32 nsec}).
INFINITE_OLD = {'sec': 2147483647, 'nsec': 4294967295}
DEFAULTS = {'history': 'keep_last', 'depth': 0, 'reliability': 'reliable',
            'durability': 'volatile', 'deadline': {'sec': 0, 'nsec': 0},
            'lifespan': {'sec': 0, 'nsec': 0}, 'liveliness': 'system_default',
            'liveliness_lease_duration': {'sec': 0, 'nsec': 0},
            'avoid_ros_namespace_conventions': False}


def _policy(key: str, value: Any, where: str) -> str:
    if isinstance(value, bool):
        raise BagError(f'{where}: QoS {key} {value!r} is not a policy')
    if isinstance(value, int):
        names = ENUMS[key]
        if not 0 <= value < len(names):
            raise BagError(f'{where}: QoS {key} {value} is not one of the rmw values 0 to '
                           f'{len(names) - 1}')
        value = names[value]
    if not isinstance(value, str) or value.lower() not in CHOICES[key] + ('manual_by_node',):
        raise BagError(f'{where}: QoS {key} {value!r} is not one of '
                       f'{", ".join(CHOICES[key])}')
    value = value.lower()
    return 'manual_by_topic' if value == 'manual_by_node' else value


def _duration(key: str, value: Any, where: str) -> dict[str, int]:
    if isinstance(value, dict) and {'sec', 'nsec'} <= set(value):
        sec, nsec = value['sec'], value['nsec']
    elif isinstance(value, dict) and 'nanoseconds' in value:
        sec, nsec = divmod(value['nanoseconds'], 1_000_000_000)
    else:
        raise BagError(f'{where}: QoS {key} {value!r} is not a duration {{sec, nsec}}')
    if not all(isinstance(v, int) and not isinstance(v, bool) for v in (sec, nsec)) \
            or sec < 0 or nsec < 0:
        raise BagError(f'{where}: QoS {key} {value!r} is not a duration {{sec, nsec}}')
    if (sec, nsec) == (INFINITE_OLD['sec'], INFINITE_OLD['nsec']) or sec >= INFINITE['sec']:
        return dict(INFINITE)
    return duration(sec * 1_000_000_000 + nsec)


def normalise(raw: Any, where: str = 'offered_qos_profiles') -> dict[str, Any]:
    """One recorded profile, in any form rosbag2 has written, as a canonical profile dict.

    :param raw: the mapping read from YAML.
    :param where: what the profile belongs to (file and topic), for the error message.
    :raises BagError: naming ``where`` and the field, for a value no rosbag2 writes.
    """
    if not isinstance(raw, dict):
        raise BagError(f'{where}: a QoS profile is not a mapping but {raw!r}')
    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in DEFAULTS.items()}
    for key, value in raw.items():
        if key in CHOICES:
            out[key] = _policy(key, value, where)
        elif key in DURATION_KEYS:
            out[key] = _duration(key, value, where)
        elif key == 'depth':
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise BagError(f'{where}: QoS depth {value!r} is not a whole number')
            out[key] = value
        elif key == 'avoid_ros_namespace_conventions':
            if not isinstance(value, bool):
                raise BagError(f'{where}: QoS {key} {value!r} is not true or false')
            out[key] = value
    for key in DURATION_KEYS:
        out[key] = _duration(key, out[key], where)
    return out


def duration(ns: int) -> dict[str, int]:
    """Nanoseconds -> {sec, nsec} (rosbag2's infinite for INFINITE_NS or more)."""
    if ns >= INFINITE_NS:
        return dict(INFINITE)
    return {'sec': int(ns // 1_000_000_000), 'nsec': int(ns % 1_000_000_000)}


def duration_ns(value: dict[str, int]) -> int:
    """{sec, nsec} -> nanoseconds (INFINITE_NS for rosbag2's infinite)."""
    if int(value['sec']) >= INFINITE['sec']:
        return INFINITE_NS
    return int(value['sec']) * 1_000_000_000 + int(value['nsec'])


def profile(history: str = 'keep_last', depth: int = 10, reliability: str = 'reliable',
            durability: str = 'volatile', deadline_ns: int = INFINITE_NS,
            lifespan_ns: int = INFINITE_NS, liveliness: str = 'automatic',
            lease_ns: int = INFINITE_NS, avoid_ros_namespace_conventions: bool = False
            ) -> dict[str, Any]:
    """Return a profile dict, checked."""
    out = {'history': history, 'depth': int(depth), 'reliability': reliability,
           'durability': durability, 'deadline': duration(deadline_ns),
           'lifespan': duration(lifespan_ns), 'liveliness': liveliness,
           'liveliness_lease_duration': duration(lease_ns),
           'avoid_ros_namespace_conventions': bool(avoid_ros_namespace_conventions)}
    check(out)
    return out


def check(p: dict[str, Any]) -> None:
    """Raise BagError if ``p`` is not a complete profile."""
    missing = [k for k in KEYS if k not in p]
    if missing:
        raise BagError(f'QoS profile lacks {", ".join(missing)}')
    for key, choices in CHOICES.items():
        if p[key] not in choices:
            raise BagError(f'QoS {key} {p[key]!r} is not one of {", ".join(choices)}')


def to_yaml(profiles: Iterable[dict[str, Any]]) -> str:
    """YAML text of a list of profiles (the channel metadata value)."""
    items = list(profiles)
    for p in items:
        check(p)
    return yaml.safe_dump(items, sort_keys=False)


def from_yaml(text: Any, where: str = 'offered_qos_profiles') -> list[dict[str, Any]]:
    """Return the profiles of channel or metadata.yaml text.

    The text may also be the list metadata.yaml version 9 holds, in any form rosbag2 has written;
    an empty text or list gives no profiles.

    :raises BagError: naming ``where`` and the field, for text that is not a profile list.
    """
    if isinstance(text, list):
        items = text
    elif not text or not str(text).strip():
        return []
    else:
        try:
            items = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise BagError(f'{where}: offered_qos_profiles is not YAML: {exc}') from exc
    if items is None:
        return []
    if not isinstance(items, list):
        raise BagError(f'{where}: offered_qos_profiles is not a list')
    return [normalise(p, where) for p in items]


def subscription_profile(offered: list[dict[str, Any]], depth: int = 100) -> dict[str, Any]:
    """Return a profile compatible with every offered one (rosbag2's rule).

    Reliable only if all publishers are reliable, transient local only if all are; keep last
    ``depth``.
    """
    reliable = bool(offered) and all(p['reliability'] == 'reliable' for p in offered)
    latched = bool(offered) and all(p['durability'] == 'transient_local' for p in offered)
    return profile('keep_last', depth, 'reliable' if reliable else 'best_effort',
                   'transient_local' if latched else 'volatile')


def is_static_tf(topic: str) -> bool:
    """Whether ``topic`` is tf's static topic (``/tf_static``, or a namespace's)."""
    return topic == '/tf_static' or topic.endswith('/tf_static')


def replay_profile(offered: list[dict[str, Any]], topic: str = '',
                   count: int = 0) -> dict[str, Any]:
    """Return the profile a replayed topic is published with.

    The recorded publishers' (reliable and transient local if all of them were), keep last of their
    largest depth (at least 1 for a latched topic, so late subscribers get what was latched; at
    least 10 otherwise, as publishers report depth 0 and a depth of 1 would drop samples of a fast
    topic). ``/tf_static`` (:func:`is_static_tf`) is replayed reliable and transient local
    whatever was recorded, deep enough for all its ``count`` messages (each static broadcaster
    latches its own; one replaying publisher must latch them all), as tf2 listeners expect and
    rosbag2's QoS overrides are used for.
    """
    if is_static_tf(topic):
        depth = max([1, count] + [int(p['depth']) for p in offered])
        return profile('keep_last', depth, 'reliable', 'transient_local')
    if not offered:
        return profile()
    # (an unknown reliability counts as the ROS default, reliable; see unknown_policies)
    reliable = all(p['reliability'] in ('reliable', 'system_default', 'unknown')
                   for p in offered)
    latched = all(p['durability'] == 'transient_local' for p in offered)
    depth = max(1 if latched else 10, max(int(p['depth']) for p in offered))
    return profile('keep_last', depth, 'reliable' if reliable else 'best_effort',
                   'transient_local' if latched else 'volatile')


def unknown_policies(offered: list[dict[str, Any]]) -> list[str]:
    """Return the policies that decide a replay (reliability, durability) recorded as unknown.

    The replay then uses the ROS default (reliable, volatile), and says so.
    """
    return [key for key in ('reliability', 'durability')
            if any(p[key] == 'unknown' for p in offered)]
