"""A signal ends a node between callbacks, never inside one (sphere_common.node_main).

The node under test runs in its own process; its timer callback says when it has started, and
the test sends SIGINT only after reading that line, so the signal lands inside the callback on
every machine, fast or slow.
"""

import signal
import subprocess
import sys
import textwrap
import time

from .conftest import ROOT

NODE = textwrap.dedent("""
    import sys, time
    from rclpy.node import Node
    from sphere_common import node_main
    from sphere_common.node_main import run_node

    class Slow(Node):
        def __init__(self):
            super().__init__('slow_callback')
            self.create_timer(0.05, self.work)
            self.busy = False

        def work(self):
            if self.busy:
                return
            self.busy = True
            print('callback started', flush=True)
            t_end = time.monotonic() + float(sys.argv[1])
            seen = False
            while time.monotonic() < t_end:     # Python bytecodes and sleeps: a signal's
                time.sleep(0.01)                # handler runs in here
                if node_main._stop_requested.is_set() and not seen:
                    seen = True
                    print('stop requested', flush=True)
            print('callback finished', flush=True)

        def on_shutdown(self):
            print('on_shutdown ran', flush=True)

    sys.exit(run_node(Slow, 'slow_callback', 'test node', argv=['slow_callback']))
""")


def start(tmp_path, seconds):
    script = tmp_path / 'slow_node.py'
    script.write_text(NODE)
    return subprocess.Popen([sys.executable, str(script), str(seconds)], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def wait_for_line(proc, text, timeout=120.0):
    lines = []
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line)
        if text in line:
            return lines
    proc.kill()
    raise AssertionError(f'no {text!r} in the output: {"".join(lines)}')


def interrupt(proc, *waits):
    """Send SIGINT after each line of ``waits`` appears; return the output after the last."""
    try:
        for text in waits:
            wait_for_line(proc, text)
            proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    return out


def test_sigint_inside_a_callback_lets_it_finish_then_shuts_down(tmp_path):
    proc = start(tmp_path, 1.0)
    out = interrupt(proc, 'callback started')
    assert proc.returncode == 0, out
    assert 'callback finished' in out, out        # not cut in half by KeyboardInterrupt
    assert 'Traceback' not in out, out
    assert out.index('callback finished') < out.index('on_shutdown ran'), out


def test_a_second_sigint_breaks_out_of_a_callback_that_hangs(tmp_path):
    proc = start(tmp_path, 3600.0)
    # (the second waits for 'stop requested': two signals sent at once may merge into one)
    out = interrupt(proc, 'callback started', 'stop requested')
    assert proc.returncode == 0, out
    assert 'callback finished' not in out, out
    assert 'on_shutdown ran' in out, out


BUILDING = textwrap.dedent("""
    import os, signal, sys, threading
    from rclpy.node import Node
    from sphere_common.node_main import run_node

    class Building(Node):
        # a signal arrives while the node is built, after it started a thread of its own
        def __init__(self):
            super().__init__('building')
            self.stop = threading.Event()
            self.worker = threading.Thread(target=self.stop.wait, daemon=True)
            self.worker.start()
            os.kill(os.getpid(), signal.SIGINT)
            print('built', flush=True)

        def on_shutdown(self):
            self.stop.set()
            self.worker.join()
            print('threads stopped', flush=True)

    sys.exit(run_node(Building, 'building', 'a node hit by a signal while it is built'))
""")


def test_a_signal_while_the_node_is_built_shuts_it_down_cleanly(tmp_path):
    """The node is finished, then shut down as from the spin: its own threads are stopped.

    (Raised inside its constructor, the signal left a half-built node whose reader thread
    was still waiting in the middleware at exit: the recorder aborted, seen under load.)
    """
    script = tmp_path / 'building.py'
    script.write_text(BUILDING)
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          timeout=120, cwd=ROOT)
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stdout.split() == ['built', 'threads', 'stopped'], done.stdout + done.stderr
