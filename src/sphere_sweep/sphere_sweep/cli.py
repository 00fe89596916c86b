"""``sphere_sweep``: run a robustness study, replay one of its cases, report its results.

    sphere_sweep run config/studies/robustness.yaml [--out DIR] [--workers N | --scheduler
        ADDRESS] [--resume] [--limit N]
    sphere_sweep replay config/studies/robustness.yaml --case 17 [--setting 0] [--record BAG]
    sphere_sweep report DIR [--out PAGE.png] [--markdown FILE]

``run`` writes DIR (default ``sweeps/<study name>``): the rows (Parquet, as cases finish),
then ``report.png`` and ``summary.md``. Ctrl-C stops it with every finished case kept (exit
130); ``--resume`` runs the rest.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
import sys
from typing import Sequence

from sphere_common.cli import run_tool
from sphere_common.errors import SphereError


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='sphere_sweep', description=__doc__.split('\n')[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest='command', required=True)
    run = sub.add_parser('run', help='run a study (Dask: a LocalCluster by default)')
    run.add_argument('study', help='study file (YAML)')
    run.add_argument('--out', help='results folder (default: sweeps/<study name>)')
    where = run.add_mutually_exclusive_group()
    where.add_argument('--workers', type=int, default=None,
                       help='LocalCluster workers (default: one per core; 0: serially, in '
                            'this process, without Dask)')
    where.add_argument('--scheduler', help='address of a running Dask scheduler '
                                           '(tcp://HOST:PORT)')
    run.add_argument('--resume', action='store_true',
                     help='continue the results in --out: run only the cases without a row')
    run.add_argument('--limit', type=int, help='run at most this many cases now')
    run.add_argument('--runner', default='sphere_sweep.study:run_case',
                     help='case function module:function, called as f(study, case, setting) '
                          'on the workers (default: the planner against the simulator)')
    run.add_argument('--no-report', action='store_true', help='skip report.png/summary.md')
    rep = sub.add_parser('replay', help='run one case alone (and record it as a bag)')
    rep.add_argument('study')
    rep.add_argument('--case', type=int, required=True)
    rep.add_argument('--setting', type=int, default=0)
    rep.add_argument('--record', help='write the case as a rosbag2 MCAP bag (a new folder)')
    report = sub.add_parser('report', help='summary table and figures of a results folder')
    report.add_argument('results')
    report.add_argument('--out', help='page of figures (.png or .svg; default: '
                                      'RESULTS/report.png)')
    report.add_argument('--markdown', help='also write the summary table to this file')
    return p


def _report(results: Path, page: str | None, md: str | None) -> None:
    from sphere_sweep import report, store
    rows = store.read_rows(results)
    text = report.markdown(rows)
    print(text, end='')
    page_path = Path(page) if page else results / 'report.png'
    if page_path.suffix.lower() not in ('.png', '.svg'):
        raise SphereError('--out must end in .png or .svg')
    if rows:
        report.draw(rows, page_path, title=f'{results.name}: {len(rows)} runs')
        print(f'sphere_sweep: figures -> {page_path}')
    target = Path(md) if md else (results / 'summary.md' if not page else None)
    if target is not None:
        target.write_text(text)
        print(f'sphere_sweep: summary -> {target}')


def _run(args: argparse.Namespace) -> int:
    from sphere_sweep import runner, study as studies
    study = studies.load(args.study)
    out = Path(args.out) if args.out else Path('sweeps') / study.name
    print(f'sphere_sweep: {study.name}: {study.cases} cases x {len(study.settings)} '
          f'setting(s) = {study.runs} runs -> {out}', file=sys.stderr)
    outcome = runner.run_study(study, str(out), args.workers, args.scheduler, args.resume,
                               args.limit, args.runner)
    where = 'serially' if outcome.workers == 0 else f'on {outcome.workers} Dask worker(s)'
    print(f'sphere_sweep: {outcome.ran} runs {where} in {outcome.wall:.1f} s'
          + (f', {outcome.skipped} already done' if outcome.skipped else ''), file=sys.stderr)
    if outcome.interrupted:
        print(f'sphere_sweep: interrupted; every finished run is in {out}; continue with '
              f'--resume', file=sys.stderr)
        return 130
    if not args.no_report:
        _report(out, None, None)
    return 0


def _replay(args: argparse.Namespace) -> None:
    from sphere_sweep import study as studies
    study = studies.load(args.study)
    if not 0 <= args.setting < len(study.settings):
        raise SphereError(f'--setting {args.setting}: the study has {len(study.settings)} '
                          f'setting(s)')
    study.scenario(args.case)       # a case outside the study is an error here
    recorder = None
    if args.record:
        from sphere_sweep.record import CaseRecorder
        if Path(args.record).exists():
            raise SphereError(f'{args.record} exists; choose a new bag name')
        recorder = CaseRecorder()
    row = studies.run_case(study, args.case, args.setting, observer=recorder)
    print(json.dumps({k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                      for k, v in row.items()}, indent=1))
    if row.get('error'):
        raise SphereError(f'case {args.case} raised: {row["error"]}')
    if recorder is not None:
        info = recorder.write(args.record)['rosbag2_bagfile_information']
        print(f'sphere_sweep: {info["message_count"]} messages -> {args.record} '
              f'(sphere_plot --bag {args.record} --out run.png)', file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.command == 'run':
        code = [0]

        def body() -> None:
            code[0] = _run(args)
        status = run_tool('sphere_sweep', body)
        return status or code[0]
    if args.command == 'replay':
        return run_tool('sphere_sweep', lambda: _replay(args))
    return run_tool('sphere_sweep', lambda: _report(Path(args.results), args.out,
                                                    args.markdown))


if __name__ == '__main__':
    sys.exit(main())
