"""Build ``diagnostic_msgs`` messages: the one place the stack writes diagnostics fields."""

from __future__ import annotations

from typing import Any, Mapping

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

LEVELS = {'ok': DiagnosticStatus.OK, 'warn': DiagnosticStatus.WARN,
          'error': DiagnosticStatus.ERROR, 'stale': DiagnosticStatus.STALE}


def _text(value: Any) -> str:
    if isinstance(value, float):
        return f'{value:.9g}'
    return str(value)


def status(name: str, level: str, message: str, values: Mapping[str, Any],
           hardware_id: str = '') -> DiagnosticStatus:
    """One ``DiagnosticStatus``.

    :param name: status name (the node's fully qualified name).
    :param level: ``ok``, ``warn``, ``error`` or ``stale``.
    :param message: what a person should know or do.
    :param values: key -> value, written as text.
    :param hardware_id: optional hardware id.
    """
    return DiagnosticStatus(level=LEVELS[level], name=name, message=message,
                            hardware_id=hardware_id,
                            values=[KeyValue(key=str(k), value=_text(v))
                                    for k, v in values.items()])


def array(stamp: Time, statuses: list[DiagnosticStatus]) -> DiagnosticArray:
    """Wrap statuses in a stamped ``DiagnosticArray``."""
    msg = DiagnosticArray()
    msg.header.stamp = stamp
    msg.status = statuses
    return msg
