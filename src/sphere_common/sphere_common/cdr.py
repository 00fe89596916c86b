"""Reading a time from serialized messages without deserializing them (pure).

CDR: a 4-byte encapsulation header (its second byte 1 for little endian, 0 for big), then the
message's fields; a rosgraph_msgs/Clock and a std_msgs/Header both start with a
builtin_interfaces/Time (int32 sec, uint32 nanosec).
"""

from __future__ import annotations

import struct


def clock_ns(cdr: bytes) -> int | None:
    """Return the time [ns] in a serialized rosgraph_msgs/Clock, None if it is not one."""
    if len(cdr) < 12 or cdr[0] != 0 or cdr[1] not in (0, 1):
        return None
    sec, nanosec = struct.unpack_from('<iI' if cdr[1] == 1 else '>iI', cdr, 4)
    if sec < 0 or nanosec >= 1_000_000_000:
        return None
    return sec * 1_000_000_000 + nanosec
