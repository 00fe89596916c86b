"""Pure modules import with rclpy and every message package blocked."""

import subprocess
import sys

PURE = [
    'sphere_common.errors', 'sphere_common.param_table', 'sphere_common.params_file',
    'sphere_common.robot', 'sphere_common.rotations',
    'sphere_control.control_law', 'sphere_control.curves.ball', 'sphere_control.curves.connect',
    'sphere_control.curves.jets', 'sphere_control.curves.plane',
    'sphere_control.curves.waypoints', 'sphere_control.execution', 'sphere_control.goals',
    'sphere_control.maneuver', 'sphere_control.motor', 'sphere_control.plan_io',
    'sphere_control.planner_params', 'sphere_control.planning', 'sphere_control.timing',
    'sphere_control.plan_worker', 'sphere_control.time_base',
    'sphere_control.cli.plan',
    'sphere_sim.dynamics', 'sphere_sim.inputs', 'sphere_sim.integrators', 'sphere_sim.plan_csv',
    'sphere_sim.realtime', 'sphere_sim.sim_params', 'sphere_sim.cli.simulate',
    'sphere_log.log_params', 'sphere_log.cli.plot', 'sphere_log.schema',
]
BLOCKED = ['rclpy', 'std_msgs', 'geometry_msgs', 'nav_msgs', 'sensor_msgs', 'trajectory_msgs',
           'visualization_msgs', 'diagnostic_msgs', 'rosgraph_msgs', 'builtin_interfaces',
           'rcl_interfaces', 'std_srvs']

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
