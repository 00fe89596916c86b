"""The offline tools: sphere_plan's CSV contract, sphere_simulate and sphere_plot, bad input."""

import csv
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest

from sphere_control.plan_io import PLAN_COLUMNS

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent


def tool(*args, cwd=ROOT):
    return subprocess.run([str(BIN / args[0]), *map(str, args[1:])], cwd=cwd,
                          capture_output=True, text=True, timeout=300)


def read(path):
    with open(path, newline='') as handle:
        rows = list(csv.reader(handle))
    return rows[0], rows[1:]


def test_plan_example_contract(tmp_path):
    """Header exactly as documented; rows at 0, dt, ... and the final time; phase roll."""
    out = tmp_path / 'circle.csv'
    done = tool('sphere_plan', '--params', 'config/paper.yaml', '--example', 'circle',
                '--dt', '0.003', '--out', out)
    assert done.returncode == 0, done.stderr
    header, rows = read(out)
    assert tuple(header) == PLAN_COLUMNS
    t = np.array([float(r[0]) for r in rows])
    assert t[0] == 0.0 and t[-1] == 1.0 and len(t) == 335
    np.testing.assert_allclose(np.diff(t[:-1]), 0.003, atol=1e-12)
    assert {r[1] for r in rows} == {'roll'}


def test_plan_path_simulate_and_plot(tmp_path):
    """A path file with both orientations is planned, simulated and plotted end to end."""
    path = tmp_path / 'path.csv'
    s = np.linspace(0, np.pi, 40)
    np.savetxt(path, np.stack([0.5 * np.sin(s), 0.3 * (1 - np.cos(s))], 1), delimiter=',',
               header='x,y', comments='')
    plan = tmp_path / 'plan.csv'
    done = tool('sphere_plan', '--params', 'config/sphere.yaml', '--path', path,
                '--initial-orientation', '0.8,0.6,0,0', '--final-orientation', '0,0,0,1',
                '--dt', '0.001', '--out', plan)
    assert done.returncode == 0, done.stderr
    header, rows = read(plan)
    phases = [r[1] for r in rows]
    assert set(phases) == {'roll'}      # the spin is spread along the roll: no spin phase
    last = np.array([float(v) for v in rows[-1][4:8]])
    assert min(np.abs(last - [0, 0, 0, 1]).max(), np.abs(last + [0, 0, 0, 1]).max()) < 1e-9
    run = tmp_path / 'run.csv'
    done = tool('sphere_simulate', '--params', 'config/sphere.yaml', '--plan', plan,
                '--out', run)
    assert done.returncode == 0, done.stderr
    rh, rr = read(run)
    assert rh == ['t', 'x', 'y', 'qw', 'qx', 'qy', 'qz', 'omega_x', 'omega_y', 'omega_z',
                  'K_1', 'K_2', 'K_3', 'w_1', 'w_2', 'w_3', 'M_x', 'M_y', 'M_z', 'slip']
    xy_plan = np.array([[float(r[2]), float(r[3])] for r in rows])
    xy_run = np.array([[float(r[1]), float(r[2])] for r in rr])
    # sampled at 1 kHz, the plan is followed to 1e-8 of its length (issue 12's target)
    length = np.hypot(*np.diff(xy_plan, axis=0).T).sum()
    assert np.abs(xy_plan - xy_run).max() < 1e-8 * length
    from sphere_log.figures import DPI, KINDS, SIZES
    for kind in KINDS:
        png = tmp_path / f'{kind}.png'
        done = tool('sphere_plot', '--plan', plan, '--run', run, '--kind', kind,
                    '--params', 'config/sphere.yaml', '--out', png)
        assert done.returncode == 0, done.stderr
        assert png_size(png) == (SIZES[kind][0] * DPI, SIZES[kind][1] * DPI), kind
        assert png.stat().st_size > 10000
    svg = tmp_path / 'summary.svg'
    done = tool('sphere_plot', '--plan', plan, '--run', run, '--out', svg)
    assert done.returncode == 0 and svg.read_text().lstrip().startswith('<?xml')
    done = tool('sphere_plot', '--plan', plan, '--kind', 'tracking', '--out', png)
    assert done.returncode != 0 and 'needs --run' in done.stderr


def png_size(path):
    """(width, height) from a PNG's header; fails on anything that is not a PNG."""
    data = Path(path).read_bytes()
    assert data[:8] == b'\x89PNG\r\n\x1a\n' and data[12:16] == b'IHDR'
    return int.from_bytes(data[16:20], 'big'), int.from_bytes(data[20:24], 'big')


@pytest.mark.parametrize('content, extra, words', [
    ('x,y\n', (), 'empty'),
    ('x,y\n1,2\n', (), 'single point'),
    ('x,y\n0,0\nnan,1\n', (), 'NaN'),
    ('x,y\n0,0\n0.01,0\n', ('--final-orientation', '0,1,0,0'), 'too short'),
    ('x,y\n0,0\n1,0\n', ('--duration', '0.01'), 'shortest feasible duration'),
    ('x,y\n0,0\n1,0\n', ('--initial-orientation', '1,1,0,0'), 'not a unit quaternion'),
    ('x,y\n0,0\n1,0\n', ('--final-orientation', '1,0,0'), '4 components'),
    ('a,b\n0,0\n1,0\n', (), 'header must name columns x and y'),
])
def test_plan_bad_input_one_line_error(tmp_path, content, extra, words):
    """Bad input exits non-zero with one clear line on stderr and writes no plan."""
    path = tmp_path / 'path.csv'
    path.write_text(content)
    out = tmp_path / 'plan.csv'
    done = tool('sphere_plan', '--params', 'config/sphere.yaml', '--path', path, *extra,
                '--dt', '0.01', '--out', out)
    assert done.returncode != 0
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], done.stderr
    assert not out.exists()


def test_simulate_bad_plan_one_line_error(tmp_path):
    """sphere_simulate rejects a file that is not a plan with one line."""
    bad = tmp_path / 'bad.csv'
    bad.write_text('t,x\n0,0\n')
    done = tool('sphere_simulate', '--params', 'config/sphere.yaml', '--plan', bad, '--out',
                tmp_path / 'o.csv')
    assert done.returncode != 0 and len(done.stderr.strip().splitlines()) == 1
    assert 'not a sphere_plan CSV' in done.stderr


def test_plan_csv_round_trip(tmp_path, paper_robot):
    """write_plan_csv then read_plan_csv gives back every value exactly."""
    from sphere_control.plan_io import read_plan_csv, table_columns, write_plan_csv
    from sphere_control.planning import plan_example
    table = plan_example('slalom', paper_robot).sample(np.linspace(0, 1, 57))
    path = tmp_path / 'plan.csv'
    write_plan_csv(table, path)
    back = read_plan_csv(path)
    values = table_columns(table)
    numeric = [c for c in PLAN_COLUMNS if c != 'phase']
    np.testing.assert_array_equal(np.column_stack([back[c] for c in numeric]), values)
    assert list(back['phase']) == list(table.phase)
