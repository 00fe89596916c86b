"""A study's results on disk: one Parquet row per run, written as runs finish (pure).

A results folder holds ``study.yaml`` (the study as given), ``study.json`` (its name, digest
and size) and ``rows/part-NNNNNN.parquet``, one file per batch of finished runs. A batch is
written to a temporary name and renamed into place, so a reader (or a resumed study) sees
whole files only: a study killed at any instant keeps every batch written before, and the
runs it had not written yet are simply not done. Reading takes the first row of each
(case, setting): a run is in the results once.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Iterable

import pyarrow as pa
import pyarrow.parquet as pq
import yaml

from sphere_common.errors import ParameterError
from sphere_sweep.study import OUTCOME, Study, VARIED

_INT = ('case', 'setting', 'seed', 'corrections', 'saturated', 'voltage_saturated')
_BOOL = ('corners', 'passed', 'settled')
_TEXT = ('setting_label', 'digest', 'error', 'worker', 'state', 'message')
COLUMNS = ('case', 'setting', 'setting_label', 'seed', 'digest', 'error', 'worker', 'wall',
           *VARIED, *OUTCOME)
SCHEMA = pa.schema([(name, pa.int64() if name in _INT else pa.bool_() if name in _BOOL
                     else pa.string() if name in _TEXT else pa.float64())
                    for name in COLUMNS])


class Results:
    """The results folder ``path`` of ``study`` (created; an existing one must match it)."""

    def __init__(self, path: str | Path, study: Study, resume: bool = False) -> None:
        self.path, self.study = Path(path), study
        self.rows_dir = self.path / 'rows'
        info = self.path / 'study.json'
        if info.exists():
            have = json.loads(info.read_text())
            if not resume:
                raise ParameterError(f'{self.path} holds results already ({have["name"]}); '
                                     'give --resume to continue them, or another --out')
            if have['digest'] != study.digest:
                raise ParameterError(
                    f'{self.path} holds the results of another study (digest '
                    f'{have["digest"]}, this one {study.digest}): its cases or settings '
                    'differ; give another --out')
        else:
            self.rows_dir.mkdir(parents=True, exist_ok=True)
            (self.path / 'study.yaml').write_text(yaml.safe_dump(study.source, sort_keys=False))
            _atomic_text(info, json.dumps({'name': study.name, 'digest': study.digest,
                                           'cases': study.cases,
                                           'settings': list(study.settings),
                                           'runs': study.runs}, indent=1))
        self.rows_dir.mkdir(exist_ok=True)
        parts = sorted(self.rows_dir.glob('part-*.parquet'))
        self._next = 1 + max((int(p.stem.split('-')[1]) for p in parts), default=-1)

    def done(self) -> set[tuple[int, int]]:
        """Return the (case, setting) pairs with a row."""
        return {(r['case'], r['setting']) for r in read_rows(self.path, ('case', 'setting'))}

    def write(self, rows: Iterable[dict[str, Any]]) -> Path | None:
        """Write a batch of rows as one part file (None: nothing to write)."""
        rows = [{name: row.get(name) for name in COLUMNS} for row in rows]
        if not rows:
            return None
        table = pa.Table.from_pylist(rows, schema=SCHEMA)
        final = self.rows_dir / f'part-{self._next:06d}.parquet'
        temp = final.with_suffix('.tmp')
        pq.write_table(table, temp)
        with open(temp, 'rb') as handle:
            os.fsync(handle.fileno())
        os.replace(temp, final)
        _sync_dir(self.rows_dir)
        self._next += 1
        return final


def read_table(path: str | Path, columns: Iterable[str] | None = None) -> pa.Table:
    """All rows of a results folder (or one Parquet file), one per (case, setting)."""
    path = Path(path)
    files = sorted((path / 'rows').glob('part-*.parquet')) if path.is_dir() else [path]
    if path.is_dir() and not (path / 'study.json').exists():
        raise ParameterError(f"{path} is not a study's results folder (no study.json)")
    if not path.exists():
        raise ParameterError(f'{path} not found')
    cols = list(columns) if columns is not None else None
    if cols is not None:
        cols = list(dict.fromkeys(['case', 'setting', *cols]))
    tables = [pq.read_table(f, columns=cols) for f in files]
    if not tables:
        return SCHEMA.empty_table() if cols is None else pa.schema(
            [SCHEMA.field(c) for c in cols]).empty_table()
    table = pa.concat_tables(tables)
    keys = list(zip(table.column('case').to_pylist(), table.column('setting').to_pylist()))
    seen: set[tuple[int, int]] = set()
    keep = []
    for i, key in enumerate(keys):
        if key not in seen:
            seen.add(key)
            keep.append(i)
    return table.take(keep) if len(keep) < len(keys) else table


def read_rows(path: str | Path, columns: Iterable[str] | None = None) -> list[dict[str, Any]]:
    """Return the rows of :func:`read_table` as dictionaries, sorted by (case, setting)."""
    rows = read_table(path, columns).to_pylist()
    return sorted(rows, key=lambda r: (r['case'], r['setting']))


def _atomic_text(path: Path, text: str) -> None:
    temp = path.with_suffix('.tmp')
    temp.write_text(text)
    os.replace(temp, path)


def _sync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
