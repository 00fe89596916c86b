"""Every node executable comes up as a process with config/sphere.yaml and exits on SIGINT."""

import pytest
import rclpy

from tests.ros.conftest import spin_until

NODES = ['sphere_planner', 'sphere_sim', 'sphere_recorder', 'sphere_replay', 'sphere_bridge']


def node_args(exe, tmp_path):
    """Return what each executable needs to start: a fresh output, a bag to play."""
    if exe == 'sphere_recorder':
        return ['-p', f'output:={tmp_path / "bag"}']
    if exe == 'sphere_bridge':
        return ['-p', 'port:=0']       # any free port: the tests may run beside a live view
    if exe == 'sphere_replay':
        from rclpy.serialization import serialize_message
        from std_msgs.msg import Float64MultiArray
        from sphere_log.bag import qos
        from sphere_log.bag.writer import BagWriter, Topic
        from sphere_log.schema import definition
        writer = BagWriter(tmp_path / 'play')
        typ = 'std_msgs/msg/Float64MultiArray'
        writer.add_topic(Topic('/x', typ, definition(typ), qos.to_yaml([qos.profile()])))
        for k in range(2):
            writer.write('/x', serialize_message(Float64MultiArray(data=[k])), k * 10 ** 9, 0)
        writer.close()
        return ['-p', f'bag:={tmp_path / "play"}', '-p', 'loop:=true']
    return []


@pytest.mark.parametrize('ignored', [False, True], ids=['sigint', 'sigint-inherited-ignored'])
@pytest.mark.parametrize('exe', NODES)
def test_node_process_starts_and_stops(exe, ignored, context, executor, processes, tmp_path):
    """Check that the node appears in the ROS graph and exits with code 0 on SIGINT.

    Also when it was started with SIGINT ignored (a background job of a script).
    """
    proc = processes(exe, *node_args(exe, tmp_path), sigint_ignored=ignored)
    probe = rclpy.create_node('probe', context=context)
    executor.add_node(probe)
    try:
        seen = spin_until(executor, lambda: exe in probe.get_node_names(), timeout=30.0)
        assert seen, f'{exe} did not appear in the graph; output: {proc.interrupt()[1]}'
        code, out = proc.interrupt()
        assert code == 0, out
    finally:
        probe.destroy_node()


def test_namespaced_node_uses_wildcard_config(context, executor, processes):
    """Under -r __ns:=/ball1 the /** and /**/sphere_sim keys still apply."""
    proc = processes('sphere_sim', '-r', '__ns:=/ball1', '-p', 'publish_clock:=false')
    probe = rclpy.create_node('probe', context=context)
    executor.add_node(probe)
    try:
        found = spin_until(executor, lambda: ('sphere_sim', '/ball1') in
                           probe.get_node_names_and_namespaces(), timeout=30.0)
        assert found, proc.interrupt()[1]
        topics = dict(probe.get_topic_names_and_types())
        assert spin_until(executor, lambda: '/ball1/odom' in dict(
            probe.get_topic_names_and_types()), timeout=10.0), topics
        code, out = proc.interrupt()
        assert code == 0, out[-3000:]
    finally:
        probe.destroy_node()


def test_bad_start_up_parameter_exits_with_a_clear_error(processes):
    """An invalid robot (triangle inequality) stops the node at start-up with its reason."""
    proc = processes('sphere_planner', '-p', 'robot.inertia:=[1.0,1.0,3.0]')
    proc.proc.wait(timeout=30)
    assert proc.proc.returncode != 0
    assert 'triangle inequality' in proc.output()


@pytest.mark.parametrize('exe', NODES + ['sphere_goal'])
def test_a_domain_id_dds_cannot_use_is_one_clear_error(exe, tmp_path):
    """ROS_DOMAIN_ID=233: each executable says the id must be 0-232, and why; exit 2 (1 goal)."""
    import os
    import subprocess
    from tests.ros.conftest import BIN, ROOT
    env = dict(os.environ, ROS_DOMAIN_ID='233')
    args = ['--preset', 'square'] if exe == 'sphere_goal' else [
        '--ros-args', '--params-file', 'config/sphere.yaml', *node_args(exe, tmp_path)]
    done = subprocess.run([str(BIN / exe), *args], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == (1 if exe == 'sphere_goal' else 2), done.stdout + done.stderr
    assert "ROS_DOMAIN_ID='233' cannot be used" in done.stderr and '0-232' in done.stderr
    assert 'Traceback' not in done.stderr and 'port number' not in done.stderr
