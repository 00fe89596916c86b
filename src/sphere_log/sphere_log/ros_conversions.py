"""rclpy <-> pure bag types: QoS profiles and message classes (the only rclpy glue of the logs)."""

from __future__ import annotations

import importlib
from typing import Any

from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile
from rclpy.qos import ReliabilityPolicy

from sphere_common.errors import BagError
from sphere_log.bag import qos

_POLICIES = {'history': HistoryPolicy, 'reliability': ReliabilityPolicy,
             'durability': DurabilityPolicy, 'liveliness': LivelinessPolicy}


def message_class(type_name: str) -> Any:
    """Return the Python class of 'pkg/msg/Type' (or a service event or action message type).

    BagError if it is not installed.
    """
    parts = type_name.split('/')
    # pkg/srv/Name_Event (Jazzy's service events) and pkg/action/Name_FeedbackMessage are
    # messages too
    if len(parts) != 3 or parts[1] not in ('msg', 'srv', 'action'):
        raise BagError(f'not a message type: {type_name!r}')
    try:
        module = importlib.import_module(f'{parts[0]}.{parts[1]}')
        if hasattr(module, parts[2]):
            return getattr(module, parts[2])
        # an action's generated types (Name_FeedbackMessage, Name_SendGoal_Request, ...) live
        # in the module of the action's class only
        interface = getattr(module, parts[2].split('_', 1)[0])
        return getattr(importlib.import_module(interface.__module__), parts[2])
    except (ImportError, AttributeError) as exc:
        raise BagError(f'message type {type_name} is not installed here') from exc


def _ns(value: Duration) -> int:
    return min(int(value.nanoseconds), qos.INFINITE_NS)


def profile_to_dict(p: QoSProfile) -> dict[str, Any]:
    """Rclpy profile -> rosbag2 dict."""
    return qos.profile(p.history.name.lower(), p.depth, p.reliability.name.lower(),
                       p.durability.name.lower(), _ns(p.deadline), _ns(p.lifespan),
                       p.liveliness.name.lower(), _ns(p.liveliness_lease_duration),
                       p.avoid_ros_namespace_conventions)


def dict_to_profile(d: dict[str, Any]) -> QoSProfile:
    """rosbag2 dict -> rclpy profile (durations of 0 mean the middleware default)."""
    kwargs: dict[str, Any] = {k: _POLICIES[k][d[k].upper()] for k in _POLICIES}
    kwargs['depth'] = max(1, int(d['depth']))
    if kwargs['history'] in (HistoryPolicy.UNKNOWN, HistoryPolicy.SYSTEM_DEFAULT):
        kwargs['history'] = HistoryPolicy.KEEP_LAST
    for key in ('reliability', 'durability', 'liveliness'):
        if kwargs[key].name == 'UNKNOWN':
            kwargs[key] = _POLICIES[key].SYSTEM_DEFAULT
    for key in qos.DURATION_KEYS:
        ns = qos.duration_ns(d[key])
        if 0 < ns < qos.INFINITE_NS:
            kwargs[key] = Duration(nanoseconds=ns)
    return QoSProfile(**kwargs)
