"""``hls run`` stopped by SIGINT (Ctrl-C) or SIGTERM while the graph runs: the nodes are stopped,
the bag is closed, exit 130 with one line and no traceback (rclpy's own signal handler used
to shut the runner's context under its supervisor: a traceback and exit 1).

A burst of SIGTERMs is what ``hls run`` gets when its parent (``hls sweep --replay``) is
killed: the parent-death signal comes once per thread of the parent. The signals after the
first must not cut the orderly stop short (they used to kill the runner in its ``finally``,
leaving every node to stop on its own parent-death signal, the recorder unordered).

A signal whose KeyboardInterrupt is raised inside a finaliser is lost to Python ("Exception
ignored in ... __del__"); the run must end all the same, at its next check."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from hls_tools.bag import read_bag_metadata

pytestmark = [pytest.mark.ros, pytest.mark.slow]


@pytest.mark.parametrize(
    "stops",
    [[signal.SIGINT], [signal.SIGTERM], [signal.SIGTERM] * 3],
    ids=["SIGINT", "SIGTERM", "SIGTERM-burst"],
)
def test_a_stopped_run_stops_its_nodes_and_closes_the_bag(tmp_path, stops):
    out = tmp_path / "run"
    run = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "hls_bringup.cli",
            "run",
            "--case",
            "case2",
            "--scenario",
            "ramp",
            "--out",
            str(out),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        # Stopped while stepping: after the progress line that says how far it is.
        deadline = time.monotonic() + 120
        lines = []
        while time.monotonic() < deadline:
            line = run.stdout.readline()
            lines.append(line)
            if " steps " in line and "%" in line and not line.strip().startswith("0.0 %"):
                break
        else:
            pytest.fail("the run did not start stepping:\n" + "".join(lines))
        for stop in stops:
            run.send_signal(stop)
            time.sleep(0.01)
        rest, _ = run.communicate(timeout=90)
    finally:
        if run.poll() is None:
            run.kill()
            run.wait()
    output = "".join(lines) + rest
    assert run.returncode == 130, output
    assert "hls run: interrupted; the nodes are stopped" in output
    assert "Traceback" not in output
    metadata = read_bag_metadata(out / "bag")  # closed: metadata.yaml written
    assert 0 < metadata.message_counts["/ballscrew/joint_states"] < 30000
    logs = sorted((out / "logs").glob("*.log"))
    assert len(logs) == 5, logs
    for log in logs:
        text = log.read_text(errors="replace")
        assert "Traceback" not in text and "FATAL" not in text, (log.name, text[-2000:])
        # Stopped by the runner, in order (its SIGINT), not by a parent-death SIGTERM.
        assert "SIGINT: stopping" in text, (log.name, text[-2000:])


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")  # the lost signal
def test_a_stop_signal_lost_in_a_finaliser_still_ends_the_run():
    from hls_bringup import runner

    previous = runner._stop_signals_as_interrupt()
    try:
        runner.raise_if_stopped()  # no signal yet: nothing to raise

        class Finaliser:
            def __del__(self) -> None:
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.2)  # the handler runs here, and its exception is ignored

        Finaliser()  # collected at once, the signal handled inside its __del__
        with pytest.raises(KeyboardInterrupt, match="SIGINT"):
            runner.raise_if_stopped()
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
