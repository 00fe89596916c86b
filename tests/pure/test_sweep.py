"""sphere_sweep: study files, cases, Dask runs (embedded and a real scheduler), results, reports.

The physics cases are short (0.3-0.5 m paths); the orchestration tests use the case functions
of ``sweep_helpers`` (no physics), which the Dask workers import from this folder.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pyarrow.parquet as pq
import pytest
import yaml

from sphere_common.errors import ParameterError
from sphere_harness.robots import CONFIG, ROOT
from sphere_harness.scenarios import generate, Ranges
from sphere_sweep import report, runner, store, study as studies
from sphere_sweep.runner import Progress, run_study

HERE = Path(__file__).resolve().parent
BIN = Path(sys.executable).parent
HELPERS = {'PYTHONPATH': os.pathsep.join([str(HERE), os.environ.get('PYTHONPATH', '')])}


def write_study(tmp_path, name='s', **raw) -> Path:
    raw = {'name': name, 'seed': 3, 'cases': 2, 'robot': str(CONFIG / 'sphere.yaml'),
           'goals': {'length': [0.3, 0.5]}, **raw}
    path = tmp_path / f'{name}.yaml'
    path.write_text(yaml.safe_dump(raw))
    return path


@pytest.fixture
def helpers_on_path(monkeypatch):
    """Make the case functions importable here and in every worker process started here."""
    monkeypatch.setenv('PYTHONPATH', HELPERS['PYTHONPATH'])
    monkeypatch.syspath_prepend(str(HERE))


# -- the study file ---------------------------------------------------------------------------

def test_the_shipped_studies_parse_and_their_defaults_are_the_issue_24_scenarios(tmp_path):
    big = studies.load(ROOT / 'config/studies/robustness.yaml')
    assert big.cases >= 1000 and big.runs == big.cases and big.settings == ({},)
    assert big.ranges.publish_rate == (25.0, 100.0)
    gains = studies.load(ROOT / 'config/studies/gains.yaml')
    assert gains.settings == ({'feedback.reserve': 0.2}, {'feedback.reserve': 0.35})
    assert gains.ranges == Ranges()
    # a study without sections draws exactly the issue-24 scenarios
    plain = studies.load(write_study(tmp_path, goals={}))
    nominal = plain.robot()
    assert plain.scenario(1, nominal) == generate(nominal, 3, 1)
    # case k is the same whoever builds it (a worker rebuilds it from the study and k)
    assert big.scenario(17) == studies.load(ROOT / 'config/studies/robustness.yaml').scenario(17)
    assert big.scenario(17) != big.scenario(18)
    rates = {big.scenario(k).publish_rate for k in range(20)}
    assert len(rates) == 20 and all(25.0 <= r <= 100.0 for r in rates)


def test_a_grid_of_planner_settings_and_a_list_combine(tmp_path):
    s = studies.load(write_study(tmp_path, planner={
        'settings': [{}], 'grid': {'feedback.reserve': [0.2, 0.3],
                                   'feedback.position_gain': [3.0, 4.0]}}))
    assert len(s.settings) == 5 and s.settings[0] == {} and s.runs == 10
    assert {'feedback.reserve': 0.3, 'feedback.position_gain': 3.0} in s.settings
    assert s.label(0) == 'defaults'
    assert s.pairs()[:5] == [(0, k) for k in range(5)]


@pytest.mark.parametrize('raw, match', [
    ({'speed': 1}, 'unknown study key'),
    ({'rotors': {'servo': 0.1}}, 'rotors.servo is not a study key; known: servo_max'),
    ({'goals': {'length': [2.0, 1.0]}}, 'low 2 is above high 1'),
    ({'sensors': {'rate_hz': [0, 10]}}, 'rate_hz: must be positive'),
    ({'floor': {'rolling_resistance_max': -1}}, 'not negative'),
    ({'planner': {'grid': {'feedback.nonsense': [1]}}}, 'unknown parameter'),
    ({'planner': {'grid': {'feedback.reserve': [5.0]}}}, 'feedback.reserve'),
    ({'planner': {'settings': [{'robot.mass': 3.0}]}}, "study's robot file"),
    ({'cases': 0}, 'at least 1'),
    ({'robot': 'nowhere.yaml'}, 'not found'),
])
def test_a_bad_study_is_refused_with_what_is_wrong(tmp_path, raw, match):
    with pytest.raises(ParameterError, match=match):
        studies.load(write_study(tmp_path, **raw))


def test_a_case_outside_the_study_is_an_error(tmp_path):
    s = studies.load(write_study(tmp_path))
    with pytest.raises(ParameterError, match='not in the study'):
        s.scenario(2)


# -- one case ---------------------------------------------------------------------------------

def test_run_case_is_the_planner_against_the_simulator_and_a_raise_is_a_row(tmp_path,
                                                                            monkeypatch):
    s = studies.load(write_study(tmp_path))
    row = studies.run_case(s, 0, 0)
    assert row['error'] == '' and row['state'] == 'succeeded' and row['passed'], row
    assert row['position_error'] <= 1e-3 and row['orientation_error_deg'] <= 0.5
    parts = sum(row[k] for k in ('cpu_planning', 'cpu_ticks', 'cpu_simulation',
                                 'cpu_estimation'))
    assert 0.0 < parts <= row['cpu_total'] <= row['wall']
    assert row['length'] == pytest.approx(s.scenario(0).length)
    # the same case again: the same row (timings aside)
    again = studies.run_case(s, 0, 0)
    assert {k: again[k] for k in studies.OUTCOME if not k.startswith('cpu')} == \
        {k: row[k] for k in studies.OUTCOME if not k.startswith('cpu')}

    import sphere_harness.scenario_run as harness

    def broken(*args, **kwargs):
        raise FloatingPointError('the integrator met a NaN')
    monkeypatch.setattr(harness, 'run_scenario', broken)
    bad = studies.run_case(s, 1, 0)
    assert bad['state'] == 'error' and 'FloatingPointError: the integrator met a NaN' in \
        bad['error'] and 'test_sweep.py' in bad['error']
    assert bad['case'] == 1 and bad['length'] == pytest.approx(s.scenario(1).length)


# -- runs: serial, embedded Dask, a real scheduler ------------------------------------------

def test_serial_and_an_embedded_cluster_give_the_same_rows(tmp_path):
    s = studies.load(write_study(tmp_path, cases=3))
    serial = run_study(s, str(tmp_path / 'serial'), workers=0, progress=False)
    dask = run_study(s, str(tmp_path / 'dask'), workers=2, progress=False)
    assert (serial.ran, serial.workers, dask.ran, dask.workers) == (3, 0, 3, 2)
    a, b = store.read_rows(tmp_path / 'serial'), store.read_rows(tmp_path / 'dask')
    keep = [k for k in studies.OUTCOME if not k.startswith('cpu')]
    assert [{k: r[k] for k in keep} for r in a] == [{k: r[k] for k in keep} for r in b]
    assert all(r['passed'] for r in a), a
    assert len({r['worker'] for r in b}) >= 1 and all(r['worker'] != a[0]['worker'] for r in b)
    # the results carry the study: a different one may not continue them
    with pytest.raises(ParameterError, match='holds results already'):
        run_study(s, str(tmp_path / 'serial'), workers=0, progress=False)
    other = studies.load(write_study(tmp_path, name='other', cases=4))
    with pytest.raises(ParameterError, match='another study'):
        run_study(other, str(tmp_path / 'serial'), workers=0, resume=True, progress=False)
    done = run_study(s, str(tmp_path / 'serial'), workers=0, resume=True, progress=False)
    assert (done.ran, done.skipped) == (0, 3)


def test_a_task_that_fails_on_a_worker_is_an_error_row(tmp_path, helpers_on_path):
    s = studies.load(write_study(tmp_path, cases=4))
    out = run_study(s, str(tmp_path / 'r'), workers=2, runner='sweep_helpers:raising_case',
                    progress=False)
    rows = store.read_rows(tmp_path / 'r')
    assert out.ran == 4 and [r['case'] for r in rows] == [0, 1, 2, 3]
    assert rows[1]['state'] == 'error' and 'case 1 breaks the runner' in rows[1]['error']
    assert all(r['error'] == '' for i, r in enumerate(rows) if i != 1)


def _start(cmd, log, env=None):
    return subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT,
                            env={**os.environ, **HELPERS, **(env or {})},
                            start_new_session=True)


def _wait_for(predicate, timeout, what):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.05)
    raise AssertionError(f'timed out waiting for {what}')


def test_a_real_scheduler_with_two_workers_survives_a_killed_worker(
        tmp_path, monkeypatch, helpers_on_path):
    """``dask scheduler`` and two ``dask worker`` processes; one is killed mid-case.

    The cases wait at a gate until the test has killed a worker that was running one; the
    scheduler runs that case again on the other worker; every case is in the results once.
    """
    gate = tmp_path / 'gate'
    runner_gate = 'SPHERE_SWEEP_TEST_GATE'
    monkeypatch.setenv(runner_gate, str(gate))
    info = tmp_path / 'scheduler.json'
    log = open(tmp_path / 'dask.log', 'w')
    procs = [_start([str(BIN / 'dask'), 'scheduler', '--scheduler-file', str(info), '--port',
                     '0', '--no-dashboard', '--host', '127.0.0.1'], log)]
    try:
        _wait_for(info.exists, 120, 'the scheduler file')
        address = json.loads(info.read_text())['address']
        for _ in range(2):
            procs.append(_start([str(BIN / 'dask'), 'worker', address, '--nthreads', '1',
                                 '--no-nanny', '--no-dashboard', '--host', '127.0.0.1'], log,
                                {runner_gate: str(gate)}))
        # (both workers registered before the study starts: it reports the count it found)
        from distributed import Client
        with Client(address, timeout='60s') as probe:
            probe.wait_for_workers(2, timeout=180)
        s = studies.load(write_study(tmp_path, cases=6))
        result = {}
        thread = threading.Thread(target=lambda: result.setdefault('out', run_study(
            s, str(tmp_path / 'r'), scheduler=address, runner='sweep_helpers:gated_case',
            progress=False)))
        thread.start()

        def started():
            return {p.name.split('-')[2] for p in tmp_path.glob('started-*')}
        _wait_for(lambda: len(started()) == 2, 180, 'a case started on each worker')
        victim = next(p for p in procs[1:] if str(p.pid) in started())
        killed_cases = {int(p.name.split('-')[1])
                        for p in tmp_path.glob(f'started-*-{victim.pid}')}
        os.killpg(victim.pid, signal.SIGKILL)
        victim.wait(timeout=30)
        gate.write_text('')
        thread.join(timeout=300)
        assert not thread.is_alive() and result['out'].workers == 2
        rows = store.read_rows(tmp_path / 'r')
        assert [r['case'] for r in rows] == list(range(6)), rows
        assert all(r['error'] == '' for r in rows), rows
        # the killed worker's case ran again elsewhere, and is in the results once
        raw = [(c, st) for f in sorted((tmp_path / 'r/rows').glob('*.parquet'))
               for c, st in zip(pq.read_table(f).column('case').to_pylist(),
                                pq.read_table(f).column('setting').to_pylist())]
        assert sorted(raw) == [(c, 0) for c in range(6)]
        for case in killed_cases:
            assert rows[case]['worker'] != f'pid:{victim.pid}'
    finally:
        for p in procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=30)
        log.close()


def test_an_interrupted_study_resumes_with_no_run_lost_or_twice(tmp_path):
    """Ctrl-C, then SIGKILL, of ``sphere_sweep run``; ``--resume`` each time; 30 runs once."""
    path = write_study(tmp_path, cases=15, planner={'grid': {'feedback.reserve': [0.2, 0.3]}})
    out = tmp_path / 'r'
    cmd = [str(BIN / 'sphere_sweep'), 'run', str(path), '--out', str(out), '--workers', '0',
           '--runner', 'sweep_helpers:slow_case', '--no-report']

    def rows_now():
        return len(store.read_rows(out)) if (out / 'study.json').exists() else 0
    counts = []
    for sig in (signal.SIGINT, signal.SIGKILL):
        proc = subprocess.Popen(cmd + (['--resume'] if counts else []), env={
            **os.environ, **HELPERS}, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
            text=True)
        before = rows_now()
        _wait_for(lambda: rows_now() > before, 120, 'a batch of rows written')
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=120)
        if sig == signal.SIGINT:
            assert proc.returncode == 130, err
            assert 'interrupted; every finished run is in' in err
        counts.append(rows_now())
        assert before < counts[-1] < 30
    done = subprocess.run(cmd + ['--resume'], env={**os.environ, **HELPERS},
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert f'{counts[-1]} already done' in done.stderr
    rows = store.read_rows(out)
    assert [(r['case'], r['setting']) for r in rows] == [(c, s) for c in range(15)
                                                         for s in range(2)]
    files = sorted((out / 'rows').glob('*.parquet'))
    assert sum(pq.read_metadata(f).num_rows for f in files) == 30      # none twice


# -- replay and record; the report ------------------------------------------------------------

def test_replay_runs_one_case_and_records_a_bag_that_sphere_plot_draws(tmp_path, capsys):
    from rosbags.highlevel import AnyReader
    from sphere_log.cli import plot
    from sphere_sweep.cli import main
    path = write_study(tmp_path)
    bag = tmp_path / 'case1'
    assert main(['replay', str(path), '--case', '1', '--record', str(bag)]) == 0
    row = json.loads(capsys.readouterr().out)
    assert row['case'] == 1 and row['state'] == 'succeeded'
    s = studies.load(path)
    goal = np.array(s.scenario(1).path[-1])
    # an independent reader (rosbags) decodes every topic
    counts, last_odom, states = {}, None, []
    with AnyReader([bag]) as reader:
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            if conn.topic == '/odom':
                last_odom = msg
            if conn.topic.endswith('goal_status'):
                states.append(msg.state)
    assert counts['/odom'] == counts['/joint_states'] > 100
    assert counts['/rotor_speed_controller/commands'] > counts['/odom']
    assert counts['/sphere_planner/planned_path'] == 1 + row['corrections']
    assert states[-1] == 'succeeded'
    p = last_odom.pose.pose.position
    # the last odometry (1 mm noise at most) is where the case says the ball ended
    assert math.hypot(p.x - goal[0], p.y - goal[1]) <= row['position_error'] + 4e-3
    png = tmp_path / 'case1.png'
    assert plot.main(['--bag', str(bag), '--out', str(png)]) == 0
    assert png.stat().st_size > 10_000
    assert main(['replay', str(path), '--case', '9']) == 1
    assert 'not in the study' in capsys.readouterr().err


def _synthetic(setting, case, passed, pos, ang, **extra):
    return {'case': case, 'setting': setting, 'seed': 4, 'setting_label': f'k={setting}',
            'state': 'succeeded' if passed else 'aborted', 'passed': passed, 'settled': True,
            'error': '', 'position_error': pos, 'orientation_error_deg': ang,
            'corrections': 1, 'time_to_end': 10.0, 'cpu_total': 1.0, 'message': 'm',
            'servo_time_constant': 0.01 * case, 'corners': case % 2 == 0, **extra}


def test_the_report_counts_bins_and_ranks_and_shows_settings_side_by_side(tmp_path):
    rows = [_synthetic(0, k, k < 8, 1e-4 * (k + 1), 0.01 * k) for k in range(10)]
    rows += [_synthetic(1, k, True, 5e-5, 0.02) for k in range(10)]
    rows.append({**_synthetic(1, 10, False, None, None), 'error': 'boom', 'state': 'error'})
    sums = report.summary(rows)
    assert [(s['setting'], s['runs'], s['passed'], s['errors']) for s in sums] == \
        [(0, 10, 8, 0), (1, 11, 10, 1)]
    assert sums[0]['states'] == {'aborted': 2, 'succeeded': 8}
    assert sums[0]['position_error_max_mm'] == pytest.approx(1.0)
    assert sums[0]['position_error_median_mm'] == pytest.approx(0.55)
    worst = report.worst(rows, 3)
    assert [(r['setting'], r['case']) for r in worst] == [(1, 10), (0, 9), (0, 8)]
    x, rate, n = report.pass_rate_bins(rows[:10], 'corners')
    assert list(x) == [0.0, 1.0] and list(n) == [5, 5] and list(rate) == [0.8, 0.8]
    x, rate, n = report.pass_rate_bins(rows[:10], 'servo_time_constant', bins=2)
    assert list(n) == [5, 5] and list(rate) == [1.0, 0.6]
    text = report.markdown(rows)
    assert '| setting 0: k=0 | setting 1: k=1 |' in text and '8 (80.0 %)' in text
    assert '| 10 | 1 | 4 | error |' in text
    page = report.draw(rows, tmp_path / 'page.png')
    assert page.stat().st_size > 20_000


def test_the_progress_line_says_done_rate_time_left_and_failures():
    class Tty:
        def __init__(self):
            self.text = ''

        def isatty(self):
            return True

        def write(self, s):
            self.text += s

        def flush(self):
            pass
    stream = Tty()
    bar = Progress(10, 2, stream=stream)
    bar.t0 -= 4.0                       # 4 s in
    bar.add({'passed': True, 'error': ''})
    bar.add({'passed': False, 'error': ''})
    bar.add({'passed': False, 'error': 'x'})
    line = stream.text.split('\r')[-1]
    assert line.startswith('[###############...............] 5/10 cases, 0.7')
    assert '1 failed, 1 errors' in line and '0:07 left' in line


def test_sweep_cli_run_writes_rows_report_and_summary(tmp_path, helpers_on_path):
    from sphere_sweep.cli import main
    path = write_study(tmp_path, cases=5)
    out = tmp_path / 'r'
    assert main(['run', str(path), '--out', str(out), '--workers', '0',
                 '--runner', 'sweep_helpers:quick_case']) == 0
    assert (out / 'report.png').stat().st_size > 10_000
    assert '5 (100.0 %)' in (out / 'summary.md').read_text()
    assert json.loads((out / 'study.json').read_text())['runs'] == 5
    assert main(['run', str(path), '--out', str(out), '--runner', 'nowhere:x']) == 1
    assert runner.resolve('sweep_helpers:quick_case').__name__ == 'quick_case'
