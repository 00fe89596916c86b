"""Read the ``sphere_plan`` CSV (the columns are the planner's contract; see the README)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from sphere_common.errors import SimulationError

NEEDED = ('t', 'x', 'y', 'qw', 'qx', 'qy', 'qz', 'dK_1', 'dK_2', 'dK_3', 'w_1', 'w_2', 'w_3',
          'u_1', 'u_2', 'u_3')


def read_plan(path: str | Path) -> dict[str, NDArray[np.float64]]:
    """Numeric columns of a plan CSV by name.

    :raises SimulationError: on a missing file, missing columns or malformed numbers.
    """
    try:
        with open(path, newline='') as handle:
            reader = csv.reader(handle)
            header = next(reader, None)
            rows = list(reader)
    except OSError as exc:
        raise SimulationError(f'cannot read plan {path}: {exc.strerror}') from exc
    if header is None:
        raise SimulationError(f'{path}: empty file')
    missing = [c for c in NEEDED if c not in header]
    if missing:
        raise SimulationError(f'{path}: not a sphere_plan CSV (missing {", ".join(missing)})')
    if len(rows) < 2:
        raise SimulationError(f'{path}: a plan needs at least two samples')
    out = {}
    for name in NEEDED:
        k = header.index(name)
        try:
            out[name] = np.array([float(r[k]) for r in rows])
        except (ValueError, IndexError) as exc:
            raise SimulationError(f'{path}: column {name}: {exc}') from exc
        if not np.all(np.isfinite(out[name])):
            raise SimulationError(f'{path}: column {name} has NaN or infinite values')
    if np.any(np.diff(out['t']) <= 0):
        raise SimulationError(f'{path}: times must increase strictly')
    return out
