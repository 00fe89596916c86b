"""Pure modules import with rclpy and every message package blocked.

Every module not named as ROS-facing is pure.
"""

from pathlib import Path
import re
import subprocess
import sys

ROOT = Path(__file__).resolve().parents[2]
#: The ROS-facing modules are named so: nodes (``*_node``), message conversions (``ros_*``),
#: the node runner and the goal client (``client``). Every other module of every package is pure.
ROS_FACING = re.compile(r'(^|_)node$|^ros_|^node_main$|^client$')


def _modules():
    for path in sorted(ROOT.glob('src/*/sphere_*/**/*.py')):
        package_dir = path.relative_to(ROOT / 'src').parts[0]
        parts = path.relative_to(ROOT / 'src' / package_dir).with_suffix('').parts
        if parts[-1] == '__init__':
            parts = parts[:-1]
        yield '.'.join(parts)


PURE = [m for m in _modules() if not ROS_FACING.search(m.rsplit('.', 1)[-1])]
BLOCKED = ['rclpy', 'std_msgs', 'geometry_msgs', 'nav_msgs', 'sensor_msgs', 'trajectory_msgs',
           'visualization_msgs', 'diagnostic_msgs', 'rosgraph_msgs', 'builtin_interfaces',
           'rcl_interfaces', 'std_srvs', 'sphere_interfaces', 'action_msgs']

SCRIPT = """
import importlib, sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in {blocked!r}:
            raise ImportError('blocked ROS import: ' + name)
sys.meta_path.insert(0, Block())
for mod in {modules!r}:
    importlib.import_module(mod)
print('ok')
"""


def test_pure_modules_import_without_ros():
    """Every pure module imports in a process where ROS imports raise ImportError."""
    assert len(PURE) > 40 and 'sphere_control.goal_executor' in PURE \
        and 'sphere_log.bag.writer' in PURE and 'sphere_control.planner_node' not in PURE
    code = SCRIPT.format(blocked=BLOCKED, modules=PURE)
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == 'ok'


def test_simulator_does_not_import_the_control_law():
    """The simulator's modules never import sphere_control (it must judge the planner)."""
    code = SCRIPT.format(blocked=BLOCKED + ['sphere_control'],
                         modules=[m for m in PURE if m.startswith('sphere_sim')])
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
