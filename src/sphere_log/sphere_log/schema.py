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


def split_interface(type_name: str) -> tuple[str, str, str]:
    """Return (package, kind, name) of a message type; kind is msg, srv or action.

    'pkg/msg/Name' and 'pkg/Name' are msgs; 'pkg/srv/Name_Event', 'pkg/action/Name_Feedback'
    and the like are messages a service or an action generates.
    """
    parts = type_name.split('/')
    if len(parts) == 3 and parts[1] in ('srv', 'action'):
        if '_' not in parts[2]:
            raise BagError(f'{type_name!r} is a service or action, not a message type')
        return parts[0], parts[1], parts[2]
    package, name = split_type(type_name)
    return package, 'msg', name


#: The messages rosidl generates for an action Name besides its three sections (Name_Goal,
#: Name_Result, Name_Feedback): their fields, with SECTION standing for Name.
ACTION_MESSAGES = {
    'FeedbackMessage': 'unique_identifier_msgs/UUID goal_id\nSECTION_Feedback feedback\n',
    'SendGoal_Request': 'unique_identifier_msgs/UUID goal_id\nSECTION_Goal goal\n',
    'SendGoal_Response': 'bool accepted\nbuiltin_interfaces/Time stamp\n',
    'GetResult_Request': 'unique_identifier_msgs/UUID goal_id\n',
    'GetResult_Response': 'int8 status\nSECTION_Result result\n',
}
#: Jazzy's service event message of a service Name (what ``ros2 bag record --services``
#: stores), SECTION standing for Name.
SERVICE_EVENT = ('service_msgs/ServiceEventInfo info\nSECTION_Request[<=1] request\n'
                 'SECTION_Response[<=1] response\n')


def _file_text(package: str, kind: str, name: str, search: Sequence[Path] | None) -> str:
    for prefix in (prefixes() if search is None else search):
        path = prefix / 'share' / package / kind / f'{name}.{kind}'
        if path.is_file():
            return path.read_text()
    raise BagError(f'no definition of {package}/{kind}/{name} under AMENT_PREFIX_PATH')


def _sections(text: str, count: int) -> list[str]:
    """Split a .srv (2) or .action (3) text at its lines of '---'."""
    parts, current = [], []
    for line in text.splitlines(keepends=True):
        if line.strip() == '---':
            parts.append(''.join(current))
            current = []
        else:
            current.append(line)
    parts.append(''.join(current))
    if len(parts) != count:
        raise BagError(f'expected {count} sections separated by ---, found {len(parts)}')
    return parts


def interface_text(package: str, kind: str, name: str,
                   search: Sequence[Path] | None = None) -> str:
    """Return the message text of a msg, or of a message a service or action generates.

    ``pkg/srv/Name_Request``, ``_Response`` and ``_Event``; ``pkg/action/Name_Goal``,
    ``_Result``, ``_Feedback`` and those of :data:`ACTION_MESSAGES`, as rosidl generates them.
    """
    if kind == 'msg':
        return msg_text(package, name, search)
    base, part = name.split('_', 1)
    if kind == 'srv':
        sections = dict(zip(('Request', 'Response'),
                            _sections(_file_text(package, 'srv', base, search), 2)))
        if part == 'Event':
            _file_text(package, 'srv', base, search)    # (the service must exist)
            return SERVICE_EVENT.replace('SECTION', base)
    else:
        sections = dict(zip(('Goal', 'Result', 'Feedback'),
                            _sections(_file_text(package, 'action', base, search), 3)))
        if part in ACTION_MESSAGES:
            return ACTION_MESSAGES[part].replace('SECTION', base)
    if part not in sections:
        raise BagError(f'{package}/{kind}/{base} generates no message {name}')
    return sections[part]


def msg_text(package: str, name: str, search: Sequence[Path] | None = None) -> str:
    """Return the ``.msg`` text of package/name from the first prefix that has it."""
    for prefix in (prefixes() if search is None else search):
        path = prefix / 'share' / package / 'msg' / f'{name}.msg'
        if path.is_file():
            return path.read_text()
    raise BagError(f'no definition of {package}/msg/{name} under AMENT_PREFIX_PATH')


def field_types(text: str, package: str, kind: str = 'msg'
                ) -> Iterable[tuple[str, str, str]]:
    """Nested (package, kind, Type) of each field of a message text, in order.

    In the text of a service's or action's message, a bare name with an underscore is one of
    that interface's generated messages (same package and kind); any other is a msg.
    """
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
        parts = base.split('/')
        if len(parts) == 3:
            yield parts[0], parts[1], parts[2]
        elif len(parts) == 2:
            yield parts[0], 'msg', parts[1]
        else:
            yield package, kind if kind != 'msg' and '_' in base else 'msg', base


def _header(package: str, kind: str, name: str) -> str:
    # msgs as rosbag2 writes them (pkg/Type); a service's or action's with its kind, which
    # the readers need to tell them apart (rosbags resolves pkg/action/Name_Feedback)
    return f'MSG: {package}/{name}' if kind == 'msg' else f'MSG: {package}/{kind}/{name}'


def definition(type_name: str, search: Sequence[Path] | None = None) -> str:
    """Full ros2msg schema text of a type, with every nested definition appended.

    Messages, and the messages services and actions generate (``pkg/srv/Name_Event``,
    ``pkg/action/Name_FeedbackMessage``, ...): every topic ``ros2 bag`` can record.
    """
    package, kind, name = split_interface(type_name)
    root = interface_text(package, kind, name, search)
    parts = [root.rstrip('\n')]
    seen = {(package, kind, name)}
    stack = list(field_types(root, package, kind))[::-1]
    while stack:
        entry = stack.pop()
        if entry in seen:
            continue
        seen.add(entry)
        text = interface_text(*entry, search)
        parts += [SEPARATOR, _header(*entry), text.rstrip('\n')]
        stack.extend(list(field_types(text, entry[0], entry[1]))[::-1])
    return '\n'.join(parts) + '\n'
