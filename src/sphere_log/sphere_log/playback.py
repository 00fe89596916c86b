"""Replay logic without ROS: timing with rate and pauses, topic selection, remaps, bag info."""

from __future__ import annotations

import datetime
from typing import Sequence

from sphere_common.errors import BagError
from sphere_log.bag.reader import Bag


class Schedule:
    """Maps bag time to wall time: wall = wall0 + (bag - bag_start) / rate + paused time."""

    def __init__(self, bag_start_ns: int, rate: float) -> None:
        if not rate > 0:
            raise BagError(f'rate must be positive, got {rate}')
        self.bag_start_ns = int(bag_start_ns)
        self.rate = float(rate)
        self.wall0 = 0
        self.paused_ns = 0
        self._paused_at: int | None = None

    def start(self, wall_ns: int) -> None:
        self.wall0, self.paused_ns, self._paused_at = wall_ns, 0, None

    def pause(self, wall_ns: int) -> None:
        if self._paused_at is None:
            self._paused_at = wall_ns

    def resume(self, wall_ns: int) -> None:
        if self._paused_at is not None:
            self.paused_ns += wall_ns - self._paused_at
            self._paused_at = None

    def wall_due(self, bag_ns: int) -> int:
        """Wall time (monotonic ns) at which the message of bag time bag_ns is due."""
        return self.wall0 + self.paused_ns + int((bag_ns - self.bag_start_ns) / self.rate)

    def bag_now(self, wall_ns: int) -> int:
        """Bag time that corresponds to wall time wall_ns (frozen while paused)."""
        if self._paused_at is not None:
            wall_ns = self._paused_at
        return self.bag_start_ns + int((wall_ns - self.wall0 - self.paused_ns) * self.rate)


def absolute_topic(name: str) -> str:
    """Return a topic name made absolute (relative names are taken from the root namespace)."""
    return name if name.startswith('/') else '/' + name


def select_topics(bag: Bag, include: Sequence[str], exclude: Sequence[str],
                  clock: bool) -> list[str]:
    """Topics to play: ``include`` (all when empty) minus ``exclude``.

    With ``clock`` a recorded /clock is never replayed (the replay publishes its own). BagError for
    unknown topics.
    """
    inc = [absolute_topic(t) for t in include]
    unknown = [t for t in inc if t not in bag.topics]
    if unknown:
        raise BagError(f'the bag has no topic {", ".join(unknown)} (it has '
                       f'{", ".join(sorted(bag.topics))})')
    names = inc or sorted(bag.topics)
    drop = {absolute_topic(t) for t in exclude}
    if clock:
        drop.add('/clock')
    return [n for n in names if n not in drop]


def parse_remaps(items: Sequence[str]) -> dict[str, str]:
    """['FROM:=TO', ...] -> {'/FROM': '/TO'} (relative names made absolute)."""
    out = {}
    for item in items:
        if ':=' not in item:
            raise BagError(f'remap {item!r} is not FROM:=TO')
        src, dst = item.split(':=', 1)
        if not src or not dst:
            raise BagError(f'remap {item!r} is not FROM:=TO')
        out[absolute_topic(src)] = absolute_topic(dst)
    return out


def _stamp(ns: int) -> str:
    t = datetime.datetime.fromtimestamp(ns / 1e9, tz=datetime.timezone.utc)
    return f'{t:%b %d %Y %H:%M:%S}.{ns % 1_000_000_000:09d} ({ns // 10 ** 9}.{ns % 10 ** 9:09d})'


def _size(n: int) -> str:
    for unit in ('B', 'KiB', 'MiB', 'GiB'):
        if n < 1024 or unit == 'GiB':
            return f'{n:.1f} {unit}' if unit != 'B' else f'{n} B'
        n /= 1024
    return str(n)


def describe(bag: Bag) -> str:
    """Return the text ``ros2 bag info`` prints."""
    lines = [f'Files:             {bag.files[0].name}']
    lines += [f'                   {f.name}' for f in bag.files[1:]]
    lines += [f'Bag size:          {_size(bag.size_bytes)}',
              'Storage id:        mcap',
              f'ROS Distro:        {bag.distro or "unknown"}',
              f'Duration:          {bag.duration_ns / 1e9:.9f}s',
              f'Start:             {_stamp(bag.start_ns)}',
              f'End:               {_stamp(bag.end_ns)}',
              f'Messages:          {bag.message_count}']
    first = True
    for name in sorted(bag.topics):
        t = bag.topics[name]
        head = 'Topic information: ' if first else '                   '
        lines.append(f'{head}Topic: {name} | Type: {t.type_name} | Count: {t.count} | '
                     f'Serialization Format: cdr')
        first = False
    if first:
        lines.append('Topic information: ')
    return '\n'.join(lines)
