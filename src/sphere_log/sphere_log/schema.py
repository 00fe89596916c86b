"""ROS 2 message definitions for MCAP ``ros2msg`` schemas, built from installed ``.msg`` files.

A schema is the type's ``.msg`` text followed, for every nested type (depth first, each once),
by a line of 80 ``=``, a line ``MSG: pkg/Type`` and that type's text: the layout rosbag2 writes
and Foxglove needs (a channel whose schema lacks a nested type is refused). Pure Python: the
``.msg`` files are found under ``share/<pkg>/msg/`` of the prefixes in ``AMENT_PREFIX_PATH``.
"""

from __future__ import annotations

import os
from pathlib import Path
import re
import sys
from typing import Iterable, Sequence

from sphere_common.errors import BagError

PRIMITIVES = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16',
              'uint16', 'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'}
SEPARATOR = '=' * 80


def prefixes() -> list[Path]:
    """Return the install prefixes from AMENT_PREFIX_PATH, in order, then this Python's own.

    The last is where the ROS wheels of a venv put their share/ folders.
    """
    found = [Path(p) for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    return found + [Path(sys.prefix)]


def split_type(type_name: str) -> tuple[str, str]:
    """'nav_msgs/msg/Odometry' or 'nav_msgs/Odometry' -> ('nav_msgs', 'Odometry')."""
    parts = type_name.split('/')
    if len(parts) == 3 and parts[1] == 'msg':
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise BagError(f'not a message type name: {type_name!r} (expected pkg/msg/Type)')


def msg_text(package: str, name: str, search: Sequence[Path] | None = None) -> str:
    """Return the ``.msg`` text of package/name from the first prefix that has it."""
    for prefix in (prefixes() if search is None else search):
        path = prefix / 'share' / package / 'msg' / f'{name}.msg'
        if path.is_file():
            return path.read_text()
    raise BagError(f'no definition of {package}/msg/{name} under AMENT_PREFIX_PATH')


def field_types(text: str, package: str) -> Iterable[tuple[str, str]]:
    """Nested (package, Type) of each field of a .msg text, in order."""
    for line in text.splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        token = line.split()[0]
        # constants (NAME=value) are always of primitive types, so they drop out below
        base = re.sub(r'\[.*\]$', '', token)
        base = re.sub(r'<=\d+$', '', base)
        if base in PRIMITIVES:
            continue
        if '/' in base:
            pkg, typ = base.split('/')[0], base.split('/')[-1]
        else:
            pkg, typ = package, base
        yield pkg, typ


def definition(type_name: str, search: Sequence[Path] | None = None) -> str:
    """Full ros2msg schema text of a type, with every nested definition appended."""
    package, name = split_type(type_name)
    root = msg_text(package, name, search)
    parts = [root.rstrip('\n')]
    seen = {(package, name)}
    stack = list(field_types(root, package))[::-1]
    while stack:
        pkg, typ = stack.pop()
        if (pkg, typ) in seen:
            continue
        seen.add((pkg, typ))
        text = msg_text(pkg, typ, search)
        parts += [SEPARATOR, f'MSG: {pkg}/{typ}', text.rstrip('\n')]
        stack.extend(list(field_types(text, pkg))[::-1])
    return '\n'.join(parts) + '\n'
