"""The ``sphere_plan`` CSV: the contract between the planner, the simulator and the plots.

One header row, then one row per sample at t = 0, dt, 2 dt, ... and the final time, with the
columns of :data:`PLAN_COLUMNS`: planned contact point ``x,y`` [m]; orientation ``q`` (w, x, y,
z), body -> fixed as in ``nav_msgs/Odometry``; body angular velocity ``omega`` [rad/s];
gyrostatic momentum ``K`` [N m s] and ``dK`` [N m] in body axes; rotor speeds ``w`` [rad/s];
motor voltages ``u`` [V]; ``phase`` one of spin_start, roll, spin_end.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import IO

import numpy as np
from numpy.typing import NDArray

from sphere_common.errors import PlanningError
from sphere_control.maneuver import PlanTable

PLAN_COLUMNS = ('t', 'phase', 'x', 'y', 'qw', 'qx', 'qy', 'qz', 'omega_x', 'omega_y',
                'omega_z', 'K_1', 'K_2', 'K_3', 'dK_1', 'dK_2', 'dK_3', 'w_1', 'w_2', 'w_3',
                'u_1', 'u_2', 'u_3')


def table_columns(table: PlanTable) -> NDArray[np.float64]:
    """Return the numeric columns (all but ``phase``) as an (n, 22) array in CSV order."""
    return np.column_stack([table.t, table.position, table.quat, table.omega, table.momentum,
                            table.dmomentum, table.rotor_speed, table.voltage])


def write_plan_csv(table: PlanTable, out: str | Path | IO[str]) -> None:
    """Write a sampled plan; floats with 17 significant digits (round-trip exact)."""
    values = table_columns(table)
    if not np.all(np.isfinite(values)):
        raise PlanningError('internal: the plan has NaN or infinite values; nothing written')

    def emit(handle: IO[str]) -> None:
        writer = csv.writer(handle, lineterminator='\n')
        writer.writerow(PLAN_COLUMNS)
        for name, row in zip(table.phase, values):
            text = [repr(float(v)) for v in row]
            writer.writerow([text[0], str(name)] + text[1:])

    if isinstance(out, (str, Path)):
        with open(out, 'w', newline='') as handle:
            emit(handle)
    else:
        emit(out)


def read_plan_csv(path: str | Path) -> dict[str, NDArray]:
    """Read a plan CSV into column name -> array (``phase`` as strings).

    :raises PlanningError: on a missing file, a wrong header or a malformed value.
    """
    try:
        with open(path, newline='') as handle:
            rows = list(csv.reader(handle))
    except OSError as exc:
        raise PlanningError(f'cannot read plan {path}: {exc.strerror}') from exc
    if not rows or tuple(rows[0]) != PLAN_COLUMNS:
        raise PlanningError(f'{path}: header must be {",".join(PLAN_COLUMNS)}')
    body = rows[1:]
    if not body:
        raise PlanningError(f'{path}: no samples')
    out: dict[str, NDArray] = {}
    for k, name in enumerate(PLAN_COLUMNS):
        col = [r[k] if len(r) == len(PLAN_COLUMNS) else None for r in body]
        if any(c is None for c in col):
            raise PlanningError(f'{path}: every row needs {len(PLAN_COLUMNS)} values')
        if name == 'phase':
            out[name] = np.array(col)
        else:
            try:
                out[name] = np.array([float(c) for c in col])
            except ValueError as exc:
                raise PlanningError(f'{path}: column {name}: {exc}') from exc
    return out
