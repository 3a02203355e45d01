"""run_node's stop: in order and exit 0 after SIGINT; a stop that hangs says where and exits 1."""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap
import time

import pytest

NODE = textwrap.dedent("""
    import sys, time
    from hls_common import node_main
    node_main.STOP_DEADLINE_S = {deadline}

    def make_node():
        from rclpy.node import Node

        class Stubborn(Node):
            def destroy_node(self):
                if {hang}:
                    time.sleep(60)        # a stop that never ends
                return super().destroy_node()

        node = Stubborn("stop_probe")
        node.create_timer(0.05, lambda: None)
        print("ready", flush=True)
        return node

    sys.exit(node_main.run_node(sys.argv, "stop_probe", "probe", "none", make_node, (),
                                lambda node: "single_threaded"))
""")


def _run(hang: bool, deadline: float = 1.0):
    proc = subprocess.Popen(
        [sys.executable, "-c", NODE.format(hang=hang, deadline=deadline)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout.readline().strip() == "ready"
        time.sleep(0.3)
        proc.send_signal(signal.SIGINT)
        start = time.monotonic()
        out, err = proc.communicate(timeout=30)
        return proc.returncode, time.monotonic() - start, err
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


@pytest.mark.ros
def test_sigint_stops_the_node_in_order_with_exit_0():
    code, _, err = _run(hang=False)
    assert code == 0, err
    assert "SIGINT: stopping" in err and "Traceback" not in err


@pytest.mark.ros
def test_a_stop_that_hangs_prints_the_stacks_and_exits_1_at_the_deadline():
    code, elapsed, err = _run(hang=True, deadline=1.0)
    assert code == 1
    assert 0.8 <= elapsed < 10.0
    assert "most recent call first" in err and "destroy_node" in err
