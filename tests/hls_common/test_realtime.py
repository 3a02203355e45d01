"""Process settings of a real-time loop (``hls_common.realtime``) and the loop QoS."""

from __future__ import annotations

import gc
import os
import subprocess
import sys

import pytest

from hls_common.realtime import (
    freeze_start_up_heap,
    realtime_loop_on_this_thread,
    realtime_priority_problem,
    set_realtime_priority,
)


@pytest.mark.parametrize("value", [0, 1, 50, 99])
def test_valid_priorities_have_no_problem(value):
    assert realtime_priority_problem(value) is None


@pytest.mark.parametrize("value", [-1, 100, 50.0, "50", True, None])
def test_invalid_priorities_are_described(value):
    problem = realtime_priority_problem(value)
    assert problem is not None and "0" in problem and "99" in problem


def test_set_priority_refuses_a_bad_value_by_name():
    with pytest.raises(ValueError, match="realtime_priority"):
        set_realtime_priority(100)


def test_priority_zero_leaves_the_scheduling_alone():
    before = os.sched_getscheduler(0)
    assert set_realtime_priority(0) is None
    assert os.sched_getscheduler(0) == before


def _run_in_a_child(code: str) -> None:
    """Run ``code`` in a child process, so this one keeps its scheduling: exit 0 passes, 3 is
    a machine that refuses SCHED_FIFO (skipped, with what it said), anything else fails."""
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    if result.returncode == 3:
        pytest.skip(f"this machine refuses SCHED_FIFO: {result.stdout.strip()}")
    assert result.returncode == 0, result.stdout + result.stderr


@pytest.mark.skipif(not hasattr(os, "SCHED_FIFO"), reason="no SCHED_FIFO on this platform")
def test_priority_applies_to_every_thread_and_to_threads_started_later():
    # In a child process, so the test process keeps its scheduling.
    code = (
        "import os, threading, time, sys\n"
        "from hls_common.realtime import set_realtime_priority\n"
        "stop = threading.Event()\n"
        "early = threading.Thread(target=stop.wait); early.start()\n"
        "refused = set_realtime_priority(7)\n"
        "if refused: print('REFUSED', refused); stop.set(); sys.exit(3)\n"
        "late = threading.Thread(target=stop.wait); late.start()\n"
        "tids = [int(t) for t in os.listdir('/proc/self/task')]\n"
        "ok = all(os.sched_getscheduler(t) == os.SCHED_FIFO and os.sched_getparam(t).sched_priority == 7 "
        "for t in tids)\n"
        "stop.set(); print(len(tids), ok); sys.exit(0 if ok and len(tids) >= 3 else 1)\n"
    )
    _run_in_a_child(code)


@pytest.mark.skipif(not hasattr(os, "SCHED_FIFO"), reason="no SCHED_FIFO on this platform")
def test_priority_of_the_calling_thread_only_leaves_the_others_alone():
    """The controller's drive loop: its thread above the node's other threads."""
    code = (
        "import os, threading, sys\n"
        "from hls_common.realtime import set_realtime_priority\n"
        "stop = threading.Event()\n"
        "other = threading.Thread(target=stop.wait); other.start()\n"
        "out, ready = {}, threading.Event()\n"
        "def loop():\n"
        "    out['refused'] = set_realtime_priority(9, calling_thread_only=True)\n"
        "    out['mine'] = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)\n"
        "    ready.set(); stop.wait()\n"
        "t = threading.Thread(target=loop); t.start(); ready.wait()\n"
        "if out['refused']: print('REFUSED', out['refused']); stop.set(); sys.exit(3)\n"
        "others = {os.sched_getscheduler(int(tid)) for tid in os.listdir('/proc/self/task')\n"
        "          if int(tid) != t.native_id}\n"
        "stop.set()\n"
        "ok = out['mine'] == (os.SCHED_FIFO, 9) and others == {os.SCHED_OTHER}\n"
        "print(out['mine'], others); sys.exit(0 if ok else 1)\n"
    )
    _run_in_a_child(code)


@pytest.mark.skipif(not hasattr(os, "SCHED_FIFO"), reason="no SCHED_FIFO on this platform")
def test_a_loop_on_this_thread_runs_at_its_priority_and_leaves_it_as_it_was():
    """hls commission's stages: the main thread under SCHED_FIFO, the other threads one below,
    and a short switch interval while they run; a worker started meanwhile goes back to
    normal scheduling; afterwards every thread is as it was."""
    code = (
        "import os, sys, threading\n"
        "from hls_common.realtime import normal_scheduling, realtime_loop_on_this_thread\n"
        "warned = []\n"
        "stop = threading.Event()\n"
        "other = threading.Thread(target=stop.wait); other.start()  # a bus's receive thread\n"
        "def policy(tid): return (os.sched_getscheduler(tid), os.sched_getparam(tid).sched_priority)\n"
        "before = (os.sched_getscheduler(0), sys.getswitchinterval(), policy(other.native_id))\n"
        "with realtime_loop_on_this_thread(11, 2e-4, warned.append):\n"
        "    if warned: print('REFUSED', warned); stop.set(); sys.exit(3)\n"
        "    inside = (*policy(0), sys.getswitchinterval(), policy(other.native_id))\n"
        "    seen = {}\n"
        "    def work():\n"
        "        seen['inherited'] = os.sched_getscheduler(0)\n"
        "        normal_scheduling(); seen['worker'] = os.sched_getscheduler(0)\n"
        "    t = threading.Thread(target=work); t.start(); t.join()\n"
        "after = (os.sched_getscheduler(0), sys.getswitchinterval(), policy(other.native_id))\n"
        "stop.set()\n"
        "ok = (inside[:2] == (os.SCHED_FIFO, 11) and abs(inside[2] - 2e-4) < 1e-9 and after == before\n"
        "      and inside[3] == (os.SCHED_FIFO, 10)\n"
        "      and seen == {'inherited': os.SCHED_FIFO, 'worker': os.SCHED_OTHER})\n"
        "print(before, inside, after, seen); sys.exit(0 if ok else 1)\n"
    )
    _run_in_a_child(code)


def test_a_refused_priority_on_this_thread_is_warned_and_the_interval_still_set(monkeypatch):
    def refuse(*_args):
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(os, "sched_setscheduler", refuse)
    warned = []
    before = sys.getswitchinterval()
    with realtime_loop_on_this_thread(50, 3e-4, warned.append):
        inside = sys.getswitchinterval()
    assert len(warned) == 1 and "CAP_SYS_NICE" in warned[0]
    assert inside == pytest.approx(3e-4) and sys.getswitchinterval() == before


def test_a_refused_priority_is_reported_not_raised(monkeypatch):
    def refuse(*_args):
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(os, "sched_setscheduler", refuse)
    message = set_realtime_priority(50)
    assert message is not None and "realtime_priority 50" in message and "CAP_SYS_NICE" in message


def test_freeze_moves_the_start_up_heap_out_of_the_collector():
    try:
        frozen = freeze_start_up_heap()
        assert frozen == gc.get_freeze_count() and frozen > 1000
        # Objects created afterwards are still tracked and collected.
        cycle = []
        cycle.append(cycle)
        del cycle
        assert gc.collect() >= 1
    finally:
        gc.unfreeze()
