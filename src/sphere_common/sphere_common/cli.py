"""What every command-line tool shares: one line per error, and its exit code (pure)."""

from __future__ import annotations

import sys
from typing import Callable

from sphere_common.errors import SphereError


def run_tool(prog: str, body: Callable[[], object]) -> int:
    """Run a tool's work; return 0, or print ``prog: error: ...`` and return 1 on a SphereError.

    Any other exception is a bug and keeps its traceback.
    """
    try:
        body()
    except SphereError as exc:
        print(f'{prog}: error: {exc}', file=sys.stderr)
        return 1
    return 0
