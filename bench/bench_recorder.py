"""Recorder throughput and replay jitter, side by side with two writers that skip ROS.

In one run, on nav_msgs/Odometry messages with varied contents (708 bytes serialized):

- ``raw mcap``: a loop that writes pre-serialized messages straight into the ``mcap`` writer
  (zstd chunks of 4 MiB, as ours), then finishes the file;
- ``rosbags``: the ``rosbags`` rosbag2 writer (version 9, MCAP storage);
- ``BagWriter``: our pure writer without ROS (what the recorder adds on top of raw mcap);
- ``sphere_recorder``: the node as a process, fed over DDS by a publisher in this process at
  fixed rates (2 s each, fresh recorder each time) and as fast as the publisher goes (it
  publishes from C, ``sphere_log._rawio``, so that the feeder is not the bottleneck); the
  count in the closed bag against the count sent; sustained = the highest rate without loss.

Then a mixed load: odometry and joint_states at 1 kHz, the planner's two command streams at
100 Hz, diagnostics at 1 Hz and one 17 s JointTrajectory at 1 kHz (the planner's largest
message), for 10 s; and replay jitter at rate 1: a 3 s bag of 1 kHz odometry replayed by
``sphere_replay``, each message's arrival against its bag time. Writes
bench/results/recorder.json.
"""

from __future__ import annotations

import json
from pathlib import Path
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

from sphere_harness.processes import planner_env, stop_processes

ROOT = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent

N_WRITE = 100000


def odometry_messages(n: int) -> list[bytes]:
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message
    rng = np.random.default_rng(1)
    out = []
    for k in range(n):
        m = Odometry()
        m.header.frame_id, m.child_frame_id = 'odom', 'base_link'
        m.header.stamp.sec, m.header.stamp.nanosec = k // 1000, (k % 1000) * 1_000_000
        p = m.pose.pose.position
        p.x, p.y, p.z = 0.001 * k, np.sin(0.001 * k), 0.15
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        o = m.pose.pose.orientation
        o.w, o.x, o.y, o.z = (float(v) for v in q)
        m.twist.twist.angular.x, m.twist.twist.angular.y = rng.normal(size=2).tolist()
        m.pose.covariance = [1e-8 if i % 7 == 0 else 0.0 for i in range(36)]
        m.twist.covariance = [1e-6 if i % 7 == 0 else 0.0 for i in range(36)]
        out.append(serialize_message(m))
    return out


def bench_writers(data: list[bytes], tmp: Path) -> dict:
    from mcap.writer import CompressionType, Writer
    from rosbags.rosbag2 import StoragePlugin, Writer as RbWriter
    from rosbags.typesys import get_typestore, Stores
    from sphere_log.bag import qos
    from sphere_log.bag.writer import BagWriter, Topic
    from sphere_log.schema import definition
    nbytes = sum(len(d) for d in data)
    out = {}

    def raw():
        with open(tmp / 'raw.mcap', 'wb') as f:
            w = Writer(f, chunk_size=4 * 1024 * 1024, compression=CompressionType.ZSTD)
            w.start('ros2', 'bench')
            sid = w.register_schema('nav_msgs/msg/Odometry', 'ros2msg',
                                    definition('nav_msgs/msg/Odometry').encode())
            cid = w.register_channel('/odom', 'cdr', sid, {})
            for k, d in enumerate(data):
                w.add_message(cid, k, d, k, k)
            w.finish()

    def rosbags():
        path = tmp / 'rosbags'
        shutil.rmtree(path, ignore_errors=True)
        store = get_typestore(Stores.ROS2_JAZZY)
        with RbWriter(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
            conn = w.add_connection('/odom', 'nav_msgs/msg/Odometry', typestore=store)
            for k, d in enumerate(data):
                w.write(conn, k, d)

    def ours():
        path = tmp / 'ours'
        shutil.rmtree(path, ignore_errors=True)
        w = BagWriter(path)
        w.add_topic(Topic('/odom', 'nav_msgs/msg/Odometry', definition('nav_msgs/msg/Odometry'),
                          qos.to_yaml([qos.profile()])))
        for k, d in enumerate(data):
            w.write('/odom', d, k, k)
        w.close()

    for name, fn in (('raw_mcap', raw), ('rosbags', rosbags), ('bag_writer', ours)):
        times = []
        for _ in range(3):
            t0 = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t0)
        wall = statistics.median(times)
        out[name] = {'messages': len(data), 'wall_s': wall, 'msgs_per_s': len(data) / wall,
                     'mb_per_s': nbytes / wall / 1e6}
        print(name, out[name], flush=True)
    return out


class Graph:
    """A node in this process to publish and listen, in an isolated ROS domain."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        self.rclpy = rclpy
        self.ctx = Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node('bench_recorder', context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)

    def spin_until(self, predicate, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if predicate():
                return True
            self.ex.spin_once(timeout_sec=0.01)
        return bool(predicate())

    def close(self) -> None:
        self.node.destroy_node()
        self.ex.shutdown()
        self.rclpy.try_shutdown(context=self.ctx)


def start_recorder(bag: Path, topics: list[str]) -> subprocess.Popen:
    return subprocess.Popen([str(BIN / 'sphere_recorder'), '--ros-args', '-p',
                             f'output:={bag}', '-p', f'topics:=[{",".join(topics)}]'],
                            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)


def bag_counts(bag: Path) -> dict[str, int]:
    from sphere_log.bag.reader import open_bag
    return {name: t.count for name, t in open_bag(bag).topics.items()}


def paced(pub, data: list[bytes], rate: float | None) -> float:
    """Publish data at ``rate`` [Hz] (None: as fast as possible) from C.

    The feeder is sphere_log._rawio, so that it is not the bottleneck. Returns the achieved rate.
    """
    from sphere_log import _rawio
    with pub.handle:
        wall = _rawio.publish_batch(pub.handle.pointer, data, int(1e9 / rate) if rate else 0)
    return len(data) / wall


def bench_recorder(g: Graph, data: list[bytes], tmp: Path) -> list[dict]:
    from nav_msgs.msg import Odometry
    from rclpy.qos import QoSProfile
    rows = []
    for rate in (5000, 10000, 20000, 30000, None):
        bag = tmp / f'rec_{rate or "max"}'
        rec = start_recorder(bag, ['/odom'])
        pub = g.node.create_publisher(Odometry, 'odom', QoSProfile(depth=5000))
        try:
            if not g.spin_until(lambda: pub.get_subscription_count() > 0, 30):
                raise SystemExit('bench: the recorder did not subscribe')
            n = min(len(data), int(1.5 * rate)) if rate else len(data)
            achieved = paced(pub, data[:n], rate)
            g.spin_until(lambda: False, 1.5)
        finally:
            stop_processes([rec], 60.0)
            g.node.destroy_publisher(pub)
        got = bag_counts(bag).get('/odom', 0)
        size = sum(len(d) for d in data[:n])
        rows.append({'rate_hz': rate, 'sent': n, 'recorded': got, 'lost': n - got,
                     'publish_rate_hz': achieved, 'mb_per_s': size / (n / achieved) / 1e6})
        print(rows[-1], flush=True)
    return rows


def take_only_subscriber(seconds: float) -> int:
    """(Run as a process) take /odom from C without writing; print the count and rate."""
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.qos import QoSProfile
    from sphere_log import _rawio
    rclpy.init()
    node = rclpy.create_node('take_only')
    sub = node.create_subscription(Odometry, 'odom', lambda m: None, QoSProfile(depth=5000),
                                   raw=True)
    got, first, last = 0, None, None
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        batch = _rawio.take_batch(sub.handle.pointer, 10000)
        if batch:
            first = first or time.perf_counter()
            last = time.perf_counter()
            got += len(batch)
        else:
            time.sleep(0.0002)
    print(json.dumps({'received': got, 'rate': got / (last - first) if got > 1 else 0.0}))
    return 0


def bench_transport(g: Graph, data: list[bytes]) -> dict:
    """Return the DDS ceiling: a C publisher to a C take-only subscriber process, no writing."""
    from nav_msgs.msg import Odometry
    from rclpy.qos import QoSProfile
    sub = subprocess.Popen([sys.executable, __file__, '--take-only', '8'], cwd=ROOT,
                           stdout=subprocess.PIPE, text=True)
    pub = g.node.create_publisher(Odometry, 'odom', QoSProfile(depth=5000))
    try:
        if not g.spin_until(lambda: pub.get_subscription_count() > 0, 30):
            raise SystemExit('bench: the take-only subscriber did not come up')
        achieved = paced(pub, data, None)
        out, _ = sub.communicate(timeout=60)
    finally:
        g.node.destroy_publisher(pub)
        if sub.poll() is None:
            sub.kill()
    result = json.loads(out.strip().splitlines()[-1])
    # delivered per second of publishing (what arrives while the publisher runs)
    result.update(sent=len(data), publish_rate_hz=achieved,
                  rate=result['received'] * achieved / len(data))
    print('transport', result, flush=True)
    return result


def bench_mixed(g: Graph, tmp: Path) -> dict:
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    topics = {'/odom': Odometry, '/joint_states': JointState,
              '/rotor_speed_controller/commands': Float64MultiArray,
              '/rotor_voltage_controller/commands': Float64MultiArray,
              '/diagnostics': DiagnosticArray,
              '/rotor_trajectory_controller/joint_trajectory': JointTrajectory}
    bag = tmp / 'mixed'
    rec = start_recorder(bag, list(topics))
    pubs = {name: g.node.create_publisher(cls, name, 100) for name, cls in topics.items()}
    odom = odometry_messages(1000)
    js = JointState(name=['rotor_1', 'rotor_2', 'rotor_3'], position=[0.1] * 3,
                    velocity=[1.0] * 3, effort=[0.01] * 3)
    traj = JointTrajectory(joint_names=['rotor_1', 'rotor_2', 'rotor_3'])
    for k in range(17000):
        p = JointTrajectoryPoint(velocities=[1.0 + k, 2.0, 3.0], accelerations=[0.1, 0.2, 0.3])
        p.time_from_start.sec, p.time_from_start.nanosec = k // 1000, (k % 1000) * 1_000_000
        traj.points.append(p)
    traj_bytes = serialize_message(traj)
    sent = dict.fromkeys(topics, 0)
    try:
        if not g.spin_until(lambda: all(p.get_subscription_count() > 0 for p in pubs.values()),
                            30):
            raise SystemExit('bench: the recorder did not subscribe to every topic')
        t0 = time.perf_counter()
        pubs['/rotor_trajectory_controller/joint_trajectory'].publish(traj_bytes)
        sent['/rotor_trajectory_controller/joint_trajectory'] += 1
        js_bytes = serialize_message(js)
        cmd = serialize_message(Float64MultiArray(data=[1.0, 2.0, 3.0]))
        diag = serialize_message(DiagnosticArray())
        for k in range(10000):                         # 10 s at 1 kHz
            due = t0 + k * 1e-3
            while time.perf_counter() < due:
                pass
            pubs['/odom'].publish(odom[k % 1000])
            pubs['/joint_states'].publish(js_bytes)
            sent['/odom'] += 1
            sent['/joint_states'] += 1
            if k % 10 == 0:
                pubs['/rotor_speed_controller/commands'].publish(cmd)
                pubs['/rotor_voltage_controller/commands'].publish(cmd)
                sent['/rotor_speed_controller/commands'] += 1
                sent['/rotor_voltage_controller/commands'] += 1
            if k % 1000 == 0:
                pubs['/diagnostics'].publish(diag)
                sent['/diagnostics'] += 1
        g.spin_until(lambda: False, 1.5)
    finally:
        stop_processes([rec], 60.0)
        for p in pubs.values():
            g.node.destroy_publisher(p)
    got = bag_counts(bag)
    out = {'seconds': 10.0, 'sent': sent, 'recorded': {k: got.get(k, 0) for k in topics},
           'trajectory_bytes': len(traj_bytes)}
    # (the recorder also records its own /diagnostics: count only what is missing)
    out['lost'] = sum(max(0, n - out['recorded'][k]) for k, n in sent.items())
    print('mixed', out, flush=True)
    return out


def bench_replay_jitter(g: Graph, data: list[bytes], tmp: Path) -> dict:
    from nav_msgs.msg import Odometry
    from sphere_log.bag import qos
    from sphere_log.bag.writer import BagWriter, Topic
    from sphere_log.schema import definition
    bag = tmp / 'jitter'
    w = BagWriter(bag)
    w.add_topic(Topic('/odom', 'nav_msgs/msg/Odometry', definition('nav_msgs/msg/Odometry'),
                      qos.to_yaml([qos.profile(depth=100)])))
    t0 = 1_700_000_000_000_000_000
    for k in range(3000):
        w.write('/odom', data[k], t0 + k * 1_000_000, t0 + k * 1_000_000)
    w.close()
    arrivals = []
    g.node.create_subscription(Odometry, 'odom', lambda m: arrivals.append(
        (time.perf_counter_ns(), m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec)), 1000)
    play = subprocess.Popen([str(BIN / 'sphere_replay'), str(bag), '--delay', '1.5'], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    g.spin_until(lambda: play.poll() is not None, 60)
    g.spin_until(lambda: False, 0.5)
    recv = np.array([a[0] for a in arrivals], dtype=np.int64)
    stamp = np.array([a[1] for a in arrivals], dtype=np.int64)
    offset = (recv - recv[0]) - (stamp - stamp[0])
    offset = offset - np.median(offset)
    jitter = np.abs(offset) / 1e3
    return {'messages': int(recv.size), 'sent': 3000, 'median_us': float(np.median(jitter)),
            'p99_us': float(np.percentile(jitter, 99)), 'max_us': float(jitter.max())}


def run_base(base: str) -> dict:
    """Run this benchmark on the recorder of checkout ``base`` (its sphere_log, sphere_common).

    In a process of its own, the same machine, just before this checkout's run; the compiled
    receive path (not part of a checkout) is copied in when the checkout lacks it.
    """
    pkg = Path(base) / 'src' / 'sphere_log' / 'sphere_log'
    for so in (ROOT / 'src' / 'sphere_log' / 'sphere_log').glob('_rawio*.so'):
        if not (pkg / so.name).exists():
            shutil.copy2(so, pkg / so.name)
    env = planner_env(base, ('sphere_log', 'sphere_common'))
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / 'base.json'
        subprocess.run([sys.executable, __file__, '--out', str(out)], cwd=ROOT, env=env,
                       check=True)
        result = json.loads(out.read_text())
    commit = subprocess.run(['git', '-C', base, 'rev-parse', '--short', 'HEAD'],
                            capture_output=True, text=True).stdout.strip()
    return {'commit': commit, **{k: result[k] for k in (
        'writers', 'recorder', 'sustained', 'mixed', 'replay_jitter')}}


def main() -> int:
    import argparse
    from sphere_harness.processes import isolated_domain
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--out', type=Path, default=ROOT / 'bench/results/recorder.json')
    parser.add_argument('--base', help='a checkout whose recorder runs this benchmark first '
                        '(side by side; its figures go into the result as "base")')
    args = parser.parse_args()
    base = run_base(args.base) if args.base else None
    with isolated_domain():
        data = odometry_messages(N_WRITE)
        with tempfile.TemporaryDirectory() as tmp_name:
            tmp = Path(tmp_name)
            result = {'benchmark': 'recorder', 'machine': platform.processor() or
                      platform.machine(), 'python': platform.python_version(),
                      'message_bytes': len(data[0])}
            result['writers'] = bench_writers(data, tmp)
            g = Graph()
            try:
                result['transport'] = bench_transport(g, data)
                result['recorder'] = bench_recorder(g, data, tmp)
                result['mixed'] = bench_mixed(g, tmp)
                result['replay_jitter'] = bench_replay_jitter(g, data, tmp)
            finally:
                g.close()
    ok = [r for r in result['recorder'] if r['lost'] == 0]
    best = max(ok, key=lambda r: r['publish_rate_hz']) if ok else None
    result['sustained'] = best
    raw = result['writers']['raw_mcap']['msgs_per_s']
    result['sustained_over_raw'] = best['publish_rate_hz'] / raw if best else 0.0
    result['transport_over_raw'] = result['transport']['rate'] / raw
    if base is not None:
        result['base'] = base
    args.out.write_text(json.dumps(result, indent=2) + '\n')
    print(markdown(result))
    return 0


def markdown(d: dict) -> str:
    w = d['writers']
    lines = ['| writer | messages/s | MB/s |', '|---|---:|---:|']
    names = {'raw_mcap': 'raw `mcap` writer (baseline)', 'rosbags': '`rosbags` writer (MCAP)',
             'bag_writer': 'our BagWriter (no ROS)'}
    for key, label in names.items():
        lines.append(f"| {label} | {w[key]['msgs_per_s']:,.0f} | {w[key]['mb_per_s']:.1f} |")
    lines += ['', '| `sphere_recorder` fed at | publisher achieved [msg/s] | sent | recorded '
              '| lost | MB/s |', '|---|---:|---:|---:|---:|---:|']
    for r in d['recorder']:
        rate = f"{r['rate_hz']:,} Hz" if r['rate_hz'] else 'as fast as possible'
        lines.append(f"| {rate} | {r['publish_rate_hz']:,.0f} | {r['sent']:,} | "
                     f"{r['recorded']:,} | {r['lost']:,} | {r['mb_per_s']:.1f} |")
    s = d['sustained']
    m = d['mixed']
    j = d['replay_jitter']
    sustained = (f"{s['publish_rate_hz']:,.0f} messages/s ({s['mb_per_s']:.1f} MB/s), "
                 f"{d['sustained_over_raw']:.2f} of the raw writer's") if s else 'none'
    t = d['transport']
    lines += ['', f'Sustained without loss: {sustained}. The transport itself (a C publisher '
              f"at {t['publish_rate_hz']:,.0f} messages/s to a C subscriber that only takes, "
              f"no writing) delivered {t['received']:,} of {t['sent']:,} at "
              f"{t['rate']:,.0f} messages/s, {d['transport_over_raw']:.2f} of the raw "
              f"writer's. Mixed load for {m['seconds']:.0f} s "
              '(1 kHz odometry and joint_states, 2 x 100 Hz commands, 1 Hz diagnostics, one '
              f"{m['trajectory_bytes'] / 1e6:.1f} MB JointTrajectory): "
              f"{sum(m['sent'].values()):,} sent, {sum(m['recorded'].values()):,} recorded, "
              f"{m['lost']} lost. Replay at rate 1 of 3,000 odometry messages at 1 kHz: "
              f"{j['messages']:,} received, timing jitter median {j['median_us']:.0f} us, "
              f"p99 {j['p99_us']:.0f} us, max {j['max_us']:.0f} us."]
    b = d.get('base')
    if b:
        def figures(r: dict) -> str:
            s, m, j = r['sustained'], r['mixed'], r['replay_jitter']
            rate = f"{s['publish_rate_hz']:,.0f} messages/s" if s else 'none'
            return (f"BagWriter {r['writers']['bag_writer']['msgs_per_s']:,.0f} messages/s, "
                    f"sustained {rate}, mixed load {m['lost']} lost, replay jitter median "
                    f"{r['replay_jitter']['median_us']:.0f} us (p99 {j['p99_us']:.0f})")
        lines += ['', f"Side by side (the recorder of {b['commit']} run just before, the same "
                  f"machine): {b['commit']}: {figures(b)}; this checkout: {figures(d)}."]
    return '\n'.join(lines)


if __name__ == '__main__':
    if len(sys.argv) == 3 and sys.argv[1] == '--take-only':
        sys.exit(take_only_subscriber(float(sys.argv[2])))
    sys.exit(main())
