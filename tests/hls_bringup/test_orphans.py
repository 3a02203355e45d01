"""No node outlives a killed supervisor: ``kill -9`` of ``hls run``, ``hls demo`` and
``hls sweep --replay`` ends every process they started (hls_common.lifeline).

Each command is started with a long run; once its nodes run, its process tree is noted
(pid and start time, so that a reused pid is not mistaken for a survivor), the command is
killed with SIGKILL (no cleanup of its own can run), and every process of the tree must be
gone within the nodes' stop time. The recorder, told by SIGTERM, still closes its bag.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Dict, Set, Tuple

import pytest
import yaml

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.timeout(300)]

REPO = Path(__file__).resolve().parents[2]
#: A node stops in at most run_node's 10 s deadline; the recorder drains 0.3 s more.
GONE_WITHIN_S = 20.0


def _stat(pid: int) -> Tuple[int, int, str]:
    """(parent pid, start time in clock ticks, state) of a live process."""
    text = Path(f"/proc/{pid}/stat").read_text()
    fields = text[text.rindex(")") + 2 :].split()
    return int(fields[1]), int(fields[19]), fields[0]


def _tree(root: int) -> Dict[int, int]:
    """``{pid: start time}`` of ``root`` and every live descendant of it."""
    parents: Dict[int, Tuple[int, int]] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                ppid, start, state = _stat(int(entry))
            except (OSError, ValueError, IndexError):
                continue
            if state != "Z":
                parents[int(entry)] = (ppid, start)
    tree = {root: parents[root][1]} if root in parents else {}
    grew = True
    while grew:
        grew = False
        for pid, (ppid, start) in parents.items():
            if ppid in tree and pid not in tree:
                tree[pid] = start
                grew = True
    return tree


def _alive(tree: Dict[int, int]) -> Set[int]:
    alive = set()
    for pid, start in tree.items():
        try:
            _, now_start, state = _stat(pid)
        except (OSError, ValueError, IndexError):
            continue
        if now_start == start and state != "Z":
            alive.add(pid)
    return alive


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return "?"


def _kill_and_check(
    proc: subprocess.Popen, nodes: int, running=lambda: True, timeout: float = 180.0
) -> Dict[int, int]:
    """Wait until ``proc``'s tree holds ``nodes`` node executables and ``running()``,
    SIGKILL ``proc`` alone, and assert that the whole tree is gone within
    :data:`GONE_WITHIN_S`."""
    deadline = time.monotonic() + timeout
    tree: Dict[int, int] = {}
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.stdout.read() if proc.stdout else ""
        tree = _tree(proc.pid)
        started = [pid for pid in tree if "--ros-args" in _cmdline(pid)]
        if len(started) >= nodes and running():
            break
        time.sleep(0.5)
    else:
        pytest.fail(f"fewer than {nodes} nodes started: {[_cmdline(p) for p in tree]}")
    tree = _tree(proc.pid)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(10)
    gone_by = time.monotonic() + GONE_WITHIN_S
    while _alive(tree) and time.monotonic() < gone_by:
        time.sleep(0.2)
    survivors = _alive(tree)
    named = [f"{pid}: {_cmdline(pid)}" for pid in survivors]
    for pid in survivors:  # do not leave them to the next test
        os.kill(pid, signal.SIGKILL)
    assert not survivors, named
    return tree


def _start(args, tmp_path: Path) -> subprocess.Popen:
    log = open(tmp_path / "command.log", "wb")
    return subprocess.Popen(
        [sys.executable, "-m", "hls_bringup.cli", *args],
        stdout=log,
        stderr=subprocess.STDOUT,
        cwd=REPO,
        start_new_session=True,
    )


def test_no_node_outlives_a_killed_hls_run(tmp_path):
    out = tmp_path / "run"
    proc = _start(
        ["run", "--case", "case2", "--scenario", "step", "--duration", "60", "--quiet", "--out", str(out)],
        tmp_path,
    )
    bag = out / "bag" / "bag.mcap"
    # Running: the recorder has written chunks of the run (it closes one every 0.5 s).
    tree = _kill_and_check(proc, nodes=5, running=lambda: bag.exists() and bag.stat().st_size > 10**5)
    assert len(tree) >= 6  # the runner and its five nodes
    # Told by SIGTERM, the recorder drained and closed its bag.
    assert (out / "bag" / "metadata.yaml").exists()


def test_no_task_or_node_outlives_a_killed_hls_demo(tmp_path):
    proc = _start(
        [
            "demo",
            "--processes",
            "--jobs",
            "1",
            "--runs",
            "case2/step",
            "--out",
            str(tmp_path / "demo" / "latest"),
        ],
        tmp_path,
    )

    def bags():
        return [p for p in (tmp_path / "demo").glob("*/*/bag/bag.mcap") if p.stat().st_size > 10**5]

    _kill_and_check(proc, nodes=5, running=lambda: bool(bags()))


def test_no_node_outlives_a_killed_sweep_replay(tmp_path):
    from hls_tools.sweep.store import ResultsStore, row_schema

    sweep = tmp_path / "sweep"
    sweep.mkdir()
    key = "ballscrew_sim.friction.static_n"
    (sweep / "spec.yaml").write_text(
        yaml.safe_dump(
            {"base": {"case": "case2", "scenario": "step"}, "duration_s": 60.0, "grid": {key: [120.0]}}
        )
    )
    ResultsStore(sweep, row_schema({key: [120.0]})).write([{"case_id": "c0", key: 120.0}])
    proc = _start(["sweep", "--replay", str(sweep), "c0"], tmp_path)
    bag = sweep / "replay" / "c0" / "run" / "bag" / "bag.mcap"
    _kill_and_check(proc, nodes=5, running=lambda: bag.exists() and bag.stat().st_size > 10**5)
    assert (bag.parent / "metadata.yaml").exists()
