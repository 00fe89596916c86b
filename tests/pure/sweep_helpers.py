"""Case functions for the sweep tests (``--runner sweep_helpers:NAME``; no physics).

Imported by the Dask workers the tests start, so this folder is on their PYTHONPATH.
"""

from __future__ import annotations

import os
from pathlib import Path
import time

GATE_ENV = 'SPHERE_SWEEP_TEST_GATE'


def _row(study, case, setting, **extra):
    row = {'case': case, 'setting': setting, 'setting_label': study.label(setting),
           'seed': study.seed, 'digest': study.digest, 'error': '', 'state': 'succeeded',
           'passed': True, 'worker': f'pid:{os.getpid()}', 'wall': 0.0,
           'position_error': 1e-4 * (case + 1), 'orientation_error_deg': 0.01 * setting}
    row.update(extra)
    return row


def quick_case(study, case, setting):
    """Return a row at once."""
    return _row(study, case, setting)


def slow_case(study, case, setting):
    """Return a row after 0.2 s (a study that lasts long enough to be interrupted)."""
    time.sleep(0.2)
    return _row(study, case, setting)


def raising_case(study, case, setting):
    """Case 1 raises on the worker (outside run_case's own guard); the others are rows."""
    if case == 1:
        raise RuntimeError('case 1 breaks the runner')
    return _row(study, case, setting)


def gated_case(study, case, setting):
    """Say it started (a file named by case and pid), then wait for the gate file to exist."""
    gate = Path(os.environ[GATE_ENV])
    (gate.parent / f'started-{case}-{os.getpid()}').write_text('')
    deadline = time.monotonic() + 300.0
    while not gate.exists() and time.monotonic() < deadline:
        time.sleep(0.02)
    return _row(study, case, setting)
