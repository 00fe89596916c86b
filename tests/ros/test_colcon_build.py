"""The colcon workspace builds with colcon from PyPI, and its executables run.

And `colcon test` runs the pure tests.
"""

import os
from pathlib import Path
import subprocess
import sys

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent


def _underlay():
    """Return the venv as the ROS underlay (what sourcing /opt/ros/jazzy/setup.bash sets).

    The ament index for the Python packages, the CMake prefix for the interface package.
    """
    prefix = os.environ.get('AMENT_PREFIX_PATH') or sys.prefix
    return dict(os.environ, AMENT_PREFIX_PATH=prefix, CMAKE_PREFIX_PATH=prefix)


def test_colcon_build_and_run_installed_executable(tmp_path):
    """Build ../src with colcon --symlink-install, then run lib/<pkg>/<exe> as ros2 run would."""
    build = subprocess.run(
        [str(BIN / 'colcon'), '--log-base', str(tmp_path / 'log'), 'build', '--symlink-install',
         '--base-paths', '../src', '--build-base', str(tmp_path / 'build'),
         '--install-base', str(tmp_path / 'install')],
        cwd=ROOT / 'ros2_ws', capture_output=True, text=True, timeout=600, env=_underlay())
    assert build.returncode == 0, build.stdout + build.stderr
    install = tmp_path / 'install'
    for pkg, exes in (('sphere_control', ('sphere_planner', 'sphere_plan', 'sphere_goal')),
                      ('sphere_sim', ('sphere_sim', 'sphere_simulate')),
                      ('sphere_log', ('sphere_recorder', 'sphere_replay', 'sphere_plot')),
                      ('sphere_viz', ('sphere_bridge',)), ('sphere_sweep', ('sphere_sweep',))):
        assert (install / pkg / 'share/ament_index/resource_index/packages' / pkg).exists()
        for exe in exes:
            assert (install / pkg / 'lib' / pkg / exe).exists(), exe
    # the interface package (ament_cmake + rosidl): its Python module and type support
    iface = install / 'sphere_interfaces'
    assert (iface / 'share/ament_index/resource_index/packages/sphere_interfaces').exists()
    site = next(iface.glob('lib/python3*/site-packages'))
    imported = subprocess.run(
        [sys.executable, '-c', 'from sphere_interfaces.action import FollowPath; '
         'from rclpy.serialization import serialize_message; '
         'print(len(serialize_message(FollowPath.Goal())))'],
        env=dict(os.environ, PYTHONPATH=str(site), AMENT_PREFIX_PATH=os.pathsep.join(
            [str(iface), os.environ.get('AMENT_PREFIX_PATH', '')])),
        capture_output=True, text=True, timeout=120)
    assert imported.returncode == 0 and int(imported.stdout) > 0, imported.stderr
    env = dict(os.environ, AMENT_PREFIX_PATH=os.pathsep.join(
        [str(install / p) for p in ('sphere_common', 'sphere_control', 'sphere_sim')]))
    out = tmp_path / 'circle.csv'
    run = subprocess.run([str(install / 'sphere_control/lib/sphere_control/sphere_plan'),
                          '--params', str(ROOT / 'config/paper.yaml'), '--example', 'circle',
                          '--dt', '0.01', '--out', str(out)],
                         env=env, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    lines = out.read_text().splitlines()
    assert lines[0].startswith('t,phase,x,y,qw') and len(lines) == 102
    helped = subprocess.run([str(install / 'sphere_sim/lib/sphere_sim/sphere_sim'), '--help'],
                            env=env, capture_output=True, text=True, timeout=120)
    assert helped.returncode == 0 and 'real time' in helped.stdout
    swept = subprocess.run([str(install / 'sphere_sweep/lib/sphere_sweep/sphere_sweep'), 'run',
                            '--help'], env=env, capture_output=True, text=True, timeout=120)
    assert swept.returncode == 0 and '--scheduler' in swept.stdout, swept.stderr
    # colcon test runs the repository's pure tests of each package (two packages here: the
    # whole pure suite runs in tests/pure already)
    tested = subprocess.run(
        [str(BIN / 'colcon'), '--log-base', str(tmp_path / 'log'), 'test', '--base-paths',
         '../src', '--build-base', str(tmp_path / 'build'), '--install-base',
         str(tmp_path / 'install'), '--packages-select', 'sphere_common', 'sphere_sim'],
        cwd=ROOT / 'ros2_ws', capture_output=True, text=True, timeout=600, env=_underlay())
    assert tested.returncode == 0, tested.stdout + tested.stderr
    summary = subprocess.run(
        [str(BIN / 'colcon'), 'test-result', '--test-result-base', str(tmp_path / 'build')],
        capture_output=True, text=True, timeout=120, env=_underlay())
    assert summary.returncode == 0, summary.stdout + summary.stderr
    counts = summary.stdout.strip().splitlines()[-1]
    assert '0 errors, 0 failures' in counts and int(counts.split()[1]) >= 20, counts
