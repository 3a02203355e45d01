"""run_node's stop: in order and exit 0 after SIGINT; a stop that hangs, or a callback that never
returns after the signal, says where and exits 1; a burst of signals is one request to stop."""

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
    node_main.STOP_DEADLINE_S = node_main.SPIN_EXIT_DEADLINE_S = {deadline}

    def make_node():
        from rclpy.node import Node

        class Stubborn(Node):
            def destroy_node(self):
                if {hang}:
                    time.sleep(60)        # a stop that never ends
                return super().destroy_node()

        node = Stubborn("stop_probe")
        # A callback that never returns: the spin loop cannot see the signal.
        node.create_timer(0.05, (lambda: time.sleep(60)) if {stuck} else (lambda: None))
        print("ready", flush=True)
        return node

    sys.exit(node_main.run_node(sys.argv, "stop_probe", "probe", "none", make_node, (),
                                lambda node: "single_threaded"))
""")


def _run(hang: bool, deadline: float = 1.0, stuck: bool = False):
    proc = subprocess.Popen(
        [sys.executable, "-c", NODE.format(hang=hang, deadline=deadline, stuck=stuck)],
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


@pytest.mark.ros
def test_a_callback_that_never_returns_after_the_signal_prints_the_stacks_and_exits_1():
    code, elapsed, err = _run(hang=False, deadline=1.0, stuck=True)
    assert code == 1
    assert 0.8 <= elapsed < 10.0
    assert "most recent call first" in err and "<lambda>" in err


def test_signals_milliseconds_apart_are_one_request_and_a_later_one_is_a_second():
    from hls_common.signals import SAME_REQUEST_WITHIN_S, ShutdownSignals

    first = []
    with ShutdownSignals(on_first=lambda: first.append(True)) as signals:
        for _ in range(3):  # as a parent that dies with several threads sends them
            signal.raise_signal(signal.SIGTERM)
            time.sleep(0.005)
        assert (signals.name, signals.count, first) == ("SIGTERM", 1, [True])
        time.sleep(SAME_REQUEST_WITHIN_S + 0.1)
        signal.raise_signal(signal.SIGINT)  # a second Ctrl-C
        assert (signals.name, signals.count, first) == ("SIGTERM", 2, [True])
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL
