"""QoS profiles in rosbag2's ``offered_qos_profiles`` form (pure; no rclpy).

A profile is a plain dict with the keys rosbag2 writes: history, depth, reliability,
durability, deadline, lifespan, liveliness, liveliness_lease_duration,
avoid_ros_namespace_conventions; policies as lowercase strings, durations as
``{sec, nsec}`` with ``{sec: 9223372036, nsec: 854775807}`` for infinite.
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
CHOICES = {
    'history': ('system_default', 'keep_last', 'keep_all', 'unknown'),
    'reliability': ('system_default', 'reliable', 'best_effort', 'unknown', 'best_available'),
    'durability': ('system_default', 'transient_local', 'volatile', 'unknown',
                   'best_available'),
    'liveliness': ('system_default', 'automatic', 'manual_by_topic', 'unknown',
                   'best_available'),
}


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
    """A profile dict, checked."""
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


def from_yaml(text: str) -> list[dict[str, Any]]:
    """Profiles from the channel metadata text; an empty text gives no profiles."""
    if not text or not text.strip():
        return []
    try:
        items = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise BagError(f'offered_qos_profiles is not YAML: {exc}') from exc
    if not isinstance(items, list):
        raise BagError('offered_qos_profiles is not a list')
    for p in items:
        if not isinstance(p, dict):
            raise BagError('offered_qos_profiles holds a non-mapping entry')
        check(p)
    return items


def subscription_profile(offered: list[dict[str, Any]], depth: int = 100) -> dict[str, Any]:
    """A profile compatible with every offered one (rosbag2's rule): reliable only if all
    publishers are reliable, transient local only if all are; keep last ``depth``."""
    reliable = bool(offered) and all(p['reliability'] == 'reliable' for p in offered)
    latched = bool(offered) and all(p['durability'] == 'transient_local' for p in offered)
    return profile('keep_last', depth, 'reliable' if reliable else 'best_effort',
                   'transient_local' if latched else 'volatile')


def replay_profile(offered: list[dict[str, Any]]) -> dict[str, Any]:
    """The profile a replayed topic is published with: the recorded publishers' (reliable
    and transient local if all of them were), keep last of their largest depth (at least 1
    for a latched topic, so late subscribers get what was latched; at least 10 otherwise, as
    publishers report depth 0 and a depth of 1 would drop samples of a fast topic)."""
    if not offered:
        return profile()
    reliable = all(p['reliability'] in ('reliable', 'system_default') for p in offered)
    latched = all(p['durability'] == 'transient_local' for p in offered)
    depth = max(1 if latched else 10, max(int(p['depth']) for p in offered))
    return profile('keep_last', depth, 'reliable' if reliable else 'best_effort',
                   'transient_local' if latched else 'volatile')
