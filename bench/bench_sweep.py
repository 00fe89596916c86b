"""Robustness studies at scale: cases per second serially, on 1 and on 2 Dask workers.

The same CASES cases of config/studies/robustness.yaml (cases 0 .. CASES-1) three ways, one
after the other on this machine, each a new ``sphere_sweep run`` process: serially in that
process (``--workers 0``, the baseline), then on an embedded LocalCluster of 1 and of 2
single-threaded worker processes; each writes its own results folder. Wall time includes the
process's and the cluster's start, so
the Dask overhead per case is (1-worker wall - serial wall) / cases, and the start is given
alone too. Where a case's time goes is the mean of the serial rows' CPU parts (planning, the
executor's ticks, the simulation, the estimation, and the rest: sensors, events, the row).
The three give the same rows (timings aside), which is checked. The serial and 2-worker runs
are made twice, interleaved (:data:`ORDER`), and their mean wall times compared.

``--full`` also runs the whole shipped study with the default command (``sphere_sweep run
config/studies/robustness.yaml``, one worker per core) and records its wall time, size and
pass count (``--full-only``: that alone, the side-by-side figures kept); docs/studies.md has
its report summary. Writes bench/results/sweep.json.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import platform
import shutil
import subprocess
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parent.parent
STUDY = ROOT / 'config/studies/robustness.yaml'
CASES = 80
PARTS = ('cpu_planning', 'cpu_ticks', 'cpu_simulation', 'cpu_estimation')
#: The runs, interleaved: this machine's speed drifts by 5-10 % over minutes, so the serial
#: baseline and the 2-worker cluster run three times each, one after the other, and each
#: figure is the mean of its runs.
ORDER = (('serial', 0), ('dask2', 2), ('dask1', 1), ('serial', 0), ('dask2', 2), ('serial', 0),
         ('dask2', 2))


def _timed_run(out: Path, workers: int) -> tuple[float, list[dict]]:
    """Run the first CASES cases by the CLI in a new process; return its wall time and rows.

    Every way starts cold (a new interpreter: imports, the compiled kernels' caches, the
    cluster if any), as a user's ``sphere_sweep run`` does.
    """
    from sphere_sweep import store
    command = [str(Path(sys.executable).parent / 'sphere_sweep'), 'run', str(STUDY), '--out',
               str(out), '--workers', str(workers), '--limit', str(CASES), '--no-report']
    t0 = time.perf_counter()
    subprocess.run(command, check=True, cwd=ROOT, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    rows = store.read_rows(out)
    assert len(rows) == CASES, len(rows)
    return wall, rows


def _startup() -> float:
    """Seconds from nothing to a 2-worker LocalCluster that has run one trivial task."""
    import logging
    from distributed import Client, LocalCluster
    t0 = time.perf_counter()
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None, silence_logs=logging.ERROR) as cluster, \
            Client(cluster) as client:
        client.submit(sum, [1, 2]).result()
        return time.perf_counter() - t0


def measure() -> dict:
    from sphere_sweep import study as studies
    base = Path(tempfile.mkdtemp(prefix='bench_sweep_'))
    try:
        out = {}
        rows = {}
        walls: dict[str, list[float]] = {}
        for run, (name, workers) in enumerate(ORDER):
            wall, got = _timed_run(base / f'{name}-{run}', workers)
            walls.setdefault(name, []).append(wall)
            rows.setdefault(name, got)
            same_run = [{k: r[k] for k in studies.OUTCOME if not k.startswith('cpu')}
                        for r in got]
            rows.setdefault(f'{name}-check', [])
            rows[f'{name}-check'].append(same_run)
            print(f'{name}: {wall:.1f} s, {CASES / wall:.2f} cases/s', flush=True)
        for name, workers in dict(ORDER).items():
            wall = sum(walls[name]) / len(walls[name])
            inside = sum(r['wall'] for r in rows[name])
            out[name] = {'workers': workers, 'wall_s': wall, 'runs_s': walls[name],
                         'cases_per_s': CASES / wall,
                         'passed': sum(bool(r['passed']) for r in rows[name]),
                         # time the workers were not inside a case (start, scheduling,
                         # results, idle at the end), per case (the first run's)
                         'outside_per_case_s': (max(1, workers) * walls[name][0] - inside)
                         / CASES}
        first = rows['serial-check'][0]
        same = all(run == first for name in ('serial', 'dask1', 'dask2')
                   for run in rows[f'{name}-check'])
        serial = rows['serial']
        parts = {k[4:]: sum(r[k] for r in serial) / CASES for k in PARTS}
        total = sum(r['cpu_total'] for r in serial) / CASES
        parts['other'] = total - sum(parts.values())
        startup = _startup()
        return {'cases': CASES, 'study': str(STUDY.relative_to(ROOT)), **out,
                'speedup_1': out['dask1']['cases_per_s'] / out['serial']['cases_per_s'],
                'speedup_2': out['dask2']['cases_per_s'] / out['serial']['cases_per_s'],
                'overhead_per_case_s': (out['dask1']['wall_s'] - out['serial']['wall_s'])
                / CASES, 'cluster_start_s': startup, 'same_rows': same,
                'case_cpu_s': total, 'case_cpu_parts_s': parts}
    finally:
        shutil.rmtree(base, ignore_errors=True)


def full() -> dict:
    """Run the shipped study by its README command; return its wall time, rows and passes."""
    from sphere_sweep import store
    base = Path(tempfile.mkdtemp(prefix='bench_sweep_full_'))
    try:
        out = base / 'robustness'
        t0 = time.perf_counter()
        subprocess.run([str(Path(sys.executable).parent / 'sphere_sweep'), 'run', str(STUDY),
                        '--out', str(out)], check=True, cwd=ROOT, stdout=subprocess.DEVNULL)
        wall = time.perf_counter() - t0
        rows = store.read_rows(out)
        summary = (out / 'summary.md').read_text()
        keep = ROOT / 'bench/results/sweep_full'
        shutil.rmtree(keep, ignore_errors=True)
        keep.mkdir(parents=True)
        shutil.copy(out / 'summary.md', keep / 'summary.md')
        shutil.copy(out / 'report.png', keep / 'report.png')
        return {'wall_s': wall, 'runs': len(rows), 'passed': sum(bool(r['passed']) for r in rows),
                'errors': sum(bool(r['error']) for r in rows), 'workers': os.cpu_count(),
                'summary': summary}
    finally:
        shutil.rmtree(base, ignore_errors=True)


def _runs(mode: dict) -> str:
    return ', '.join(f'{w:.1f}' for w in mode.get('runs_s', [mode['wall_s']]))


def markdown(data: dict) -> str:
    s, d1, d2 = data['serial'], data['dask1'], data['dask2']
    parts = data['case_cpu_parts_s']
    lines = [
        f'{data["cases"]} cases of `{data["study"]}`, the same three ways '
        f'(rows identical: {"yes" if data["same_rows"] else "NO"}):', '',
        '| run | workers | wall [s] (each run) | cases/s | against serial |',
        '|---|---|---|---|---|',
        f'| serial, one process | - | {s["wall_s"]:.1f} ({_runs(s)}) | '
        f'{s["cases_per_s"]:.2f} | 1.00x |',
        f'| Dask LocalCluster | 1 | {d1["wall_s"]:.1f} ({_runs(d1)}) | '
        f'{d1["cases_per_s"]:.2f} | {data["speedup_1"]:.2f}x |',
        f'| Dask LocalCluster | 2 | {d2["wall_s"]:.1f} ({_runs(d2)}) | '
        f'{d2["cases_per_s"]:.2f} | **{data["speedup_2"]:.2f}x** (target 1.8x) |', '',
        'Runs in this order: ' + ', '.join(n for n, _ in ORDER) + ' (the machine drifts; '
        'each figure is the mean of its runs).', '',
        "Dask overhead per case (worker time outside the cases: the cluster's start, "
        f'scheduling, results, the idle tail): {1e3 * d1["outside_per_case_s"]:.0f} ms with 1 '
        f'worker, {1e3 * d2["outside_per_case_s"]:.0f} ms with 2 (serial, the same outside the '
        f'case function: {1e3 * s["outside_per_case_s"]:.0f} ms); 1-worker wall against serial: '
        f'{1e3 * data["overhead_per_case_s"]:+.0f} ms per case. A 2-worker cluster starts in '
        f'{data["cluster_start_s"]:.1f} s. One case: {data["case_cpu_s"]:.2f} s of CPU, of '
        'which ' + ', '.join(f'{k} {v:.2f} s' for k, v in parts.items()) + '.']
    f = data.get('full')
    if f:
        lines += ['', f'The whole shipped study (`sphere_sweep run {data["study"]}`, '
                  f'{f["workers"]} workers): **{f["runs"]} runs in {f["wall_s"] / 60:.1f} min** '
                  f'(target 10 min), {f["passed"]} passed, {f["errors"]} errors.']
    return '\n'.join(lines)


def sections(data: dict) -> dict[str, str]:
    """Return the shipped study's report summary (docs/studies.md) of the last ``--full`` run."""
    f = data.get('full')
    if not f:
        return {}
    return {'sweep_summary': f'`sphere_sweep run {data["study"]}` on this machine '
            f'({f["workers"]} workers, {f["wall_s"] / 60:.1f} min): the summary it printed '
            '(`bench/results/sweep_full/` has its page of figures).\n\n' + f['summary'].strip()}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--full', action='store_true', help='also run the whole study')
    parser.add_argument('--full-only', action='store_true',
                        help='run the whole study only (keep the recorded side-by-side runs)')
    args = parser.parse_args(argv)
    path = ROOT / 'bench/results/sweep.json'
    old = json.loads(path.read_text()) if path.exists() else {}
    data = {k: v for k, v in old.items() if k != 'full'} if args.full_only else measure()
    if args.full or args.full_only:
        data['full'] = full()
    elif 'full' in old:
        data['full'] = old['full']
    data['machine'] = {'python': platform.python_version(), 'cpus': os.cpu_count(),
                       'processor': platform.processor() or platform.machine()}
    path.write_text(json.dumps(data, indent=1) + '\n')
    print(markdown(data))
    return 0


if __name__ == '__main__':
    sys.exit(main())
