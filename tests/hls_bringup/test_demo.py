"""``hls demo``'s plan and task pool (hls_bringup.demo, hls_bringup.demo_pool), without ROS.

* the tasks: every run once, the longest first, each analysis after its run, the report last;
* concurrent ROS tasks get different DDS domains, from ROS_DOMAIN_ID up;
* a failing task fails the pool with its name and log, and stops the others;
* an interrupt stops every child (no process outlives the pool).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from hls_bringup import demo, demo_tasks
from hls_bringup.demo_pool import Task, TaskFailed, run_tasks

REPO = Path(__file__).parents[2]


# -- targets of the pool's children (module level: pickled by reference) -----------------


def _domain(delay_s: float) -> str:
    time.sleep(delay_s)
    return os.environ["ROS_DOMAIN_ID"]


def _square(x: int) -> int:
    print(f"squaring {x}")
    return x * x


def _fail(message: str) -> None:
    time.sleep(0.2)
    raise RuntimeError(message)


def _sleep_with_pid(pid_file: str, seconds: float) -> None:
    Path(pid_file).write_text(str(os.getpid()))
    time.sleep(seconds)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # A zombie is dead for our purpose; a live process has a state other than Z.
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


# -- the plan -----------------------------------------------------------------------------


def test_domain_ids_start_at_ros_domain_id():
    assert demo.domain_ids(2, {}) == [0, 1]
    assert demo.domain_ids(2, {"ROS_DOMAIN_ID": "61"}) == [61, 62]
    assert demo.domain_ids(1, {"ROS_DOMAIN_ID": " 7 "}) == [7]
    with pytest.raises(ValueError, match="integer"):
        demo.domain_ids(2, {"ROS_DOMAIN_ID": "x"})
    with pytest.raises(ValueError, match="232"):
        demo.domain_ids(2, {"ROS_DOMAIN_ID": "232"})


def test_the_tasks_run_every_run_once_longest_first_and_the_report_last(tmp_path):
    tasks = demo.build_tasks(tmp_path, demo.DEFAULT_RUNS)
    by_name = {task.name: task for task in tasks}
    runs = [task for task in tasks if task.target is demo_tasks.run]
    assert sorted(t.name for t in runs) == sorted(f"{c}/{s}" for c, s in demo.DEFAULT_RUNS)
    assert all(t.ros for t in runs) and not any(t.ros for t in tasks if t not in runs)
    scenarios = [t.args[1] for t in runs]
    assert scenarios == sorted(scenarios, key=lambda s: s != "ramp")  # ramps first
    for task in runs:
        case, scenario, out_dir = task.args[:3]
        assert out_dir == tmp_path / f"{case}_{scenario}"
        assert task.log_path.parent == out_dir / "logs"
        analysis = by_name[f"analysis {task.name}"]
        assert analysis.after == (task.name,)
        assert analysis.args == (out_dir / "bag",)
    designs = [t for t in tasks if t.target is demo_tasks.design_preset]
    assert [t.args[1] for t in designs] == list(demo_tasks.DESIGN_PRESETS)
    robustness = by_name["robustness"]
    assert robustness.args == (tmp_path / "robustness", demo.ROBUSTNESS_PLANTS)
    report = tasks[-1]
    assert report.name == "report"
    assert set(report.after) == {
        t.name
        for t in tasks
        if t.target in (demo_tasks.analyse, demo_tasks.design_preset, demo_tasks.robustness)
    }


def test_the_report_gets_the_bags_in_the_order_of_the_runs_and_every_analysis(tmp_path):
    runs = [("case2", "step"), ("case1", "ramp")]
    tasks = demo.build_tasks(tmp_path, runs, report_jobs=3)
    results = {t.name: {(f"key {t.name}", None): t.name} for t in tasks if t.target is demo_tasks.analyse}
    results["robustness"] = {"markdown": "## Robustness", "figure": "robustness.png"}
    bags, out, analyses, design_dir, jobs, robustness = tasks[-1].args_from(results)
    assert bags == [tmp_path / "case2_step" / "bag", tmp_path / "case1_ramp" / "bag"]
    assert (out, design_dir, jobs) == (tmp_path / "report", tmp_path / "design", 3)
    assert robustness == results["robustness"]
    assert sorted(analyses.values()) == ["analysis case1/ramp", "analysis case2/step"]


# -- the pool -----------------------------------------------------------------------------


@pytest.mark.slow  # child processes
def test_tasks_run_after_their_predecessors_with_their_results_and_logs(tmp_path):
    tasks = [
        Task(
            "b", _square, (), tmp_path / "b.log", after=("a",), args_from=lambda results: (results["a"] + 1,)
        ),
        Task("a", _square, (3,), tmp_path / "a.log"),
    ]
    done = []
    results = run_tasks(tasks, 2, [], on_done=lambda task, result, _s: done.append(task.name), preload=[])
    assert results == {"a": 9, "b": 100}
    assert done == ["a", "b"]
    assert (tmp_path / "b.log").read_text() == "squaring 10\n"


@pytest.mark.slow  # child processes
def test_concurrent_ros_tasks_get_different_domains(tmp_path):
    tasks = [Task(f"t{k}", _domain, (0.5,), tmp_path / f"t{k}.log", ros=True) for k in range(3)]
    results = run_tasks(tasks, 3, [71, 72], preload=[])
    assert set(results.values()) == {"71", "72"}  # the third waited for a free domain
    with pytest.raises(ValueError, match="domain"):
        run_tasks(tasks, 1, [], preload=[])


@pytest.mark.slow  # child processes
def test_a_failing_task_names_itself_and_stops_the_others(tmp_path):
    pid_file = tmp_path / "sleeper.pid"
    tasks = [
        Task("sleeper", _sleep_with_pid, (str(pid_file), 60.0), tmp_path / "sleeper.log"),
        Task("case9/ramp", _fail, ("no such case",), tmp_path / "fail.log"),
        Task("never", _square, (1,), tmp_path / "never.log", after=("case9/ramp",)),
    ]
    with pytest.raises(TaskFailed) as info:
        run_tasks(tasks, 2, [], preload=[])
    assert info.value.task == "case9/ramp"
    assert "RuntimeError: no such case" in str(info.value)
    assert info.value.log_path == tmp_path / "fail.log"
    assert "Traceback" in (tmp_path / "fail.log").read_text()
    assert not _alive(int(pid_file.read_text()))
    assert not (tmp_path / "never.log").exists()


#: How the parent of the pool treats SIGINT before run_tasks (code run in its process).
PARENT_SIGINT = {
    # nohup, a script's background job, a test runner's worker
    "ignored": "signal.signal(signal.SIGINT, signal.SIG_IGN)",
    # a Dask cluster run in the parent before (as in a full-suite run): the fork server,
    # started with SIGINT blocked around the first task's start, then handed the blocked
    # SIGINT down to every task (seen with Python 3.11; without a cluster it did not)
    "after_a_dask_cluster": textwrap.dedent("""
        from dask.distributed import Client, LocalCluster
        with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                          dashboard_address=None) as cluster, Client(cluster) as client:
            client.submit(sum, [1, 2]).result()
    """),
}


@pytest.mark.slow
@pytest.mark.parametrize("parent_sigint", sorted(PARENT_SIGINT))
def test_the_tasks_are_stopped_by_sigint_whatever_the_parent_does_with_it(tmp_path, parent_sigint):
    """A failed run's siblings stop at once on their SIGINT; with a parent that ignored
    SIGINT, or a fork server that blocked it, the tasks inherited that and were killed
    after the 30 s grace instead (bags not closed)."""
    pid_file = tmp_path / "sleeper.pid"
    script = textwrap.dedent(f"""
        import sys, time
        sys.path.insert(0, {str(REPO)!r})
        from pathlib import Path
        from hls_bringup.demo_pool import Task, TaskFailed, run_tasks
        from tests.hls_bringup.test_demo import _fail, _sleep_with_pid

        if __name__ == "__main__":
            import signal
            exec({PARENT_SIGINT[parent_sigint]!r})
            tasks = [Task("sleeper", _sleep_with_pid, ({str(pid_file)!r}, 60.0),
                          Path({str(tmp_path / "sleeper.log")!r})),
                     Task("case9/ramp", _fail, ("no such case",),
                          Path({str(tmp_path / "fail.log")!r}))]
            start = time.monotonic()
            try:
                run_tasks(tasks, 2, [], preload=[])
            except TaskFailed as failed:
                print(failed.task, round(time.monotonic() - start, 1))
    """)
    (tmp_path / "main.py").write_text(script)
    run = subprocess.run(
        [sys.executable, str(tmp_path / "main.py")], capture_output=True, text=True, timeout=60
    )
    assert run.returncode == 0, run.stderr
    task, seconds = run.stdout.split()
    assert task == "case9/ramp"
    assert float(seconds) < 10.0, run.stdout  # not the grace of STOP_GRACE_S (30 s)
    assert not _alive(int(pid_file.read_text()))
    assert "KeyboardInterrupt" in (tmp_path / "sleeper.log").read_text()


@pytest.mark.slow
def test_an_interrupt_stops_every_child_process(tmp_path):
    pid_file = tmp_path / "child.pid"
    script = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(REPO)!r})
        from pathlib import Path
        from hls_bringup.demo_pool import Task, run_tasks
        from tests.hls_bringup.test_demo import _sleep_with_pid

        if __name__ == "__main__":
            # A terminal's program, whatever the test runner's process ignores.
            import signal
            signal.signal(signal.SIGINT, signal.default_int_handler)
            tasks = [Task("sleeper", _sleep_with_pid, ({str(pid_file)!r}, 60.0),
                          Path({str(tmp_path / "child.log")!r}))]
            try:
                run_tasks(tasks, 1, [], preload=[])
            except KeyboardInterrupt:
                sys.exit(130)
    """)
    (tmp_path / "main.py").write_text(script)
    parent = subprocess.Popen([sys.executable, str(tmp_path / "main.py")])
    try:
        deadline = time.monotonic() + 30.0
        while not pid_file.exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert pid_file.exists(), "the task did not start"
        time.sleep(0.2)
        child = int(pid_file.read_text())
        assert _alive(child)
        parent.send_signal(signal.SIGINT)
        assert parent.wait(30.0) == 130
        assert not _alive(child)
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait()
