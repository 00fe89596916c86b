"""Lower the CPU priority of every thread of this process (Linux), so the view yields (pure).

On Linux a nice value belongs to each thread, and a new thread inherits its creator's. The
middleware's threads exist before a node is built, so they are set one by one
(``/proc/self/task``); threads started afterwards (the Foxglove server's, the relay's reader)
inherit the setting from the thread that starts them.
"""

from __future__ import annotations

import os
from pathlib import Path

LOW_NICE = 10
# (SCHED_IDLE was tried as a stronger mode: measured no better than nice 10, it once stalled
# the planner for 11 ms (a starved thread can hold a lock the middleware shares) and it starves
# the view altogether on a saturated machine)


def lower_priority(mode: str) -> int:
    """Apply ``mode`` to every thread now running; return how many threads were set.

    :param mode: ``low`` (10 added to each thread's nice value, 19 at most) or ``normal``
        (leave them).
    """
    if mode == 'normal':
        return 0
    if mode != 'low':
        raise ValueError(f'priority must be low or normal, not {mode!r}')
    count = 0
    for task in Path('/proc/self/task').iterdir():
        tid = int(task.name)
        try:
            os.setpriority(os.PRIO_PROCESS, tid,
                           min(19, os.getpriority(os.PRIO_PROCESS, tid) + LOW_NICE))
        except (ProcessLookupError, PermissionError):  # a thread that just ended
            continue
        count += 1
    return count
