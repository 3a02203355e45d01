"""The task pool of ``hls demo``: tasks in child processes, at most ``jobs`` at a time.

Every task runs in a process of its own, forked from a ``multiprocessing`` fork server that
imported the heavy modules once (python-control, rclpy, matplotlib, the node classes; about
3.5 s of CPU per process otherwise). A task starts when the tasks it comes after have
finished; tasks that use ROS get a DDS domain of their own (``ROS_DOMAIN_ID``) for as long
as they run, so that two lockstep graphs with the same topic names never see each other.
A task's stdout and stderr (the nodes' console log included) go to its log file.

The first task that fails stops the others (SIGINT, then SIGKILL after a grace period) and
raises :class:`TaskFailed` naming the task; a KeyboardInterrupt in the parent does the same
and propagates. No child outlives :func:`run_tasks`.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import resource
import signal
import sys
import time
import traceback
from dataclasses import dataclass, field
from multiprocessing.connection import Connection, wait
from pathlib import Path
from typing import Any, Callable, Dict, Iterator, List, Optional, Sequence, Tuple

from hls_common.errors import HlsError
from hls_common.lifeline import die_with_parent

__all__ = ["Task", "TaskFailed", "run_tasks", "PRELOAD"]

#: Modules the fork server imports once for every task (:mod:`.demo_preload`: what a run's
#: nodes, the design report and the run report need, and the compiled kernels).
PRELOAD = ["hls_bringup.demo_preload"]

#: How long a stopped task may take to close its bag before it is killed [s].
STOP_GRACE_S = 30.0
#: A child's first message: it takes SIGINT from now on.
_STARTED = "started"


@dataclass
class Task:
    """One unit of work of the demo.

    Attributes
    ----------
    name : str
        Shown in progress lines and errors (``case2/ramp``).
    target : callable
        A module-level function (it is pickled by reference); called as
        ``target(*args)`` or, with ``args_from``, ``target(*args_from(results))``.
        Its return value (picklable) is the task's result.
    log_path : Path
        The child's stdout and stderr.
    after : tuple of str
        Names of the tasks that must have finished first.
    ros : bool
        The task needs a DDS domain of its own.
    args_from : callable, optional
        Builds the arguments from the results so far (``{name: result}``), when they
        depend on earlier tasks.
    """

    name: str
    target: Callable[..., Any]
    args: Tuple[Any, ...]
    log_path: Path
    after: Tuple[str, ...] = ()
    ros: bool = False
    args_from: Optional[Callable[[Dict[str, Any]], Tuple[Any, ...]]] = None
    started_s: float = field(default=0.0, init=False)
    #: Wall time [s] and CPU time [s] (user + system, of its process and the processes it
    #: waited for), once it has finished.
    wall_s: float = field(default=0.0, init=False)
    cpu_s: float = field(default=0.0, init=False)


class TaskFailed(HlsError, RuntimeError):
    """A task raised or its process died; ``task`` names it, ``log_path`` holds its output."""

    def __init__(self, task: str, message: str, log_path: Path) -> None:
        super().__init__(f"{task} failed: {message} (log: {log_path})")
        self.task, self.message, self.log_path = task, message, log_path


def _child(
    target: Callable[..., Any],
    args: Tuple[Any, ...],
    log_path: str,
    domain_id: Optional[int],
    conn: Connection,
) -> None:
    """The body of a task's process: output to the log, own domain, result to ``conn``."""
    parent_pid = os.getppid()  # the fork server
    # A process group of its own: a Ctrl-C at the terminal reaches the parent only, which
    # then sends each child exactly one SIGINT (a second one cuts a recorder's drain short).
    os.setpgid(0, 0)
    # Stopping is one SIGINT per child: a child must take it even when the parent ignores
    # SIGINT (nohup, a script's background job, a test runner's worker), which the fork
    # server and so every task would inherit (the siblings of a failed run were killed
    # after STOP_GRACE_S instead of closing their bags), nor blocked: a fork server started
    # by the first Process.start() inside _sigint_deferred can hand its mask down (seen
    # after a Dask cluster had run in the parent). Until it says it is started, a SIGINT
    # could still be lost: the parent waits for this message before it sends one.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    # The fork server exits when the demo does (even on kill -9): the task then gets SIGINT
    # and stops its run and nodes as on a Ctrl-C (hls_common.lifeline).
    die_with_parent(signal.SIGINT, parent_pid=parent_pid)
    conn.send((_STARTED,))
    fd = os.open(log_path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    sys.stdout.flush()
    sys.stderr.flush()
    # At the file-descriptor level: rclpy's console log is written by C code.
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    os.close(fd)
    if domain_id is not None:
        os.environ["ROS_DOMAIN_ID"] = str(domain_id)
    os.environ["PYTHONUNBUFFERED"] = "1"
    try:
        result = target(*args)
    except BaseException as exc:  # noqa: BLE001 - reported to the parent, which decides
        traceback.print_exc()
        message = str(exc) or type(exc).__name__
        if isinstance(exc, KeyboardInterrupt):
            message = "interrupted"
        conn.send(("error", f"{type(exc).__name__}: {message}"))
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(1)
    # With the processes it waited for: the nodes of a --processes run.
    cpu_s = sum(
        u.ru_utime + u.ru_stime
        for u in (resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN))
    )
    conn.send(("ok", result, cpu_s))
    sys.stdout.flush()
    sys.stderr.flush()
    # Skip interpreter teardown: rclpy and Fast DDS are already shut down by the task.
    os._exit(0)


class _Running:
    def __init__(
        self,
        task: Task,
        process: multiprocessing.process.BaseProcess,
        conn: Connection,
        domain_id: Optional[int],
    ) -> None:
        self.task, self.process, self.conn, self.domain_id = task, process, conn, domain_id
        self.reply: Optional[Tuple[Any, ...]] = None
        self.started = False  # the child takes SIGINT (see _child)

    def receive(self, timeout_s: float = 0.0) -> None:
        """Take what the child sent: that it started, and its reply (taken before it
        exits, so a large result cannot block it on a full pipe)."""
        try:
            while self.reply is None and self.conn.poll(timeout_s):
                message = self.conn.recv()
                if message == (_STARTED,):
                    self.started = True
                else:
                    self.reply = message
        except (EOFError, OSError):
            pass


@contextlib.contextmanager
def _sigint_deferred() -> Iterator[None]:
    """SIGINT held back until the block is done: a Ctrl-C between a child's fork and its
    entry in the list of running tasks would leave that child unstopped, and the
    interpreter's exit would wait for it. Each task unblocks SIGINT itself (:func:`_child`)."""
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def _stop(running: Sequence[_Running], grace_s: float = STOP_GRACE_S) -> None:
    """SIGINT every live child (a run closes its bag), SIGKILL what is left after
    ``grace_s``; waits for all of them."""
    deadline = time.monotonic() + grace_s
    for item in running:
        while item.process.is_alive() and not item.started and time.monotonic() < deadline:
            item.receive(timeout_s=0.05)
        if item.process.is_alive():
            try:
                os.kill(item.process.pid, signal.SIGINT)
            except ProcessLookupError:
                pass
    for item in running:
        item.process.join(max(deadline - time.monotonic(), 0.0))
        if item.process.is_alive():
            item.process.kill()
            item.process.join(5.0)
        item.conn.close()


def run_tasks(
    tasks: Sequence[Task],
    jobs: int,
    domains: Sequence[int],
    on_start: Optional[Callable[[Task], None]] = None,
    on_done: Optional[Callable[[Task, Any, float], None]] = None,
    preload: Sequence[str] = PRELOAD,
) -> Dict[str, Any]:
    """Run ``tasks`` (in list order as they become ready), at most ``jobs`` at a time.

    Parameters
    ----------
    tasks : sequence of Task
        Names unique; ``after`` names only earlier or later tasks of the list.
    jobs : int
        Processes at a time (>= 1).
    domains : sequence of int
        DDS domain ids for the ROS tasks; at most ``len(domains)`` of them run at a time.
    on_start, on_done : callable, optional
        ``on_start(task)``; ``on_done(task, result, wall_time_s)``.

    Returns
    -------
    dict
        ``{task name: result}``.

    Raises
    ------
    TaskFailed
        A task raised or its process died (the other tasks are stopped first).
    ValueError
        Duplicate names, an unknown ``after`` name, ``jobs`` < 1, or ROS tasks and no
        domain.
    """
    names = [task.name for task in tasks]
    if len(set(names)) != len(names):
        raise ValueError(f"task names must be unique: {names}")
    unknown = sorted({a for task in tasks for a in task.after} - set(names))
    if unknown:
        raise ValueError(f"tasks come after unknown tasks {unknown}")
    if jobs < 1:
        raise ValueError(f"jobs must be >= 1, got {jobs}")
    if any(task.ros for task in tasks) and not domains:
        raise ValueError("ROS tasks need at least one DDS domain id")
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(list(preload))
    pending: List[Task] = list(tasks)
    running: List[_Running] = []
    free = list(domains)
    results: Dict[str, Any] = {}
    try:
        while pending or running:
            for task in list(pending):
                if len(running) >= jobs:
                    break
                if not all(name in results for name in task.after) or (task.ros and not free):
                    continue
                pending.remove(task)
                args = task.args_from(results) if task.args_from is not None else task.args
                domain = free.pop(0) if task.ros else None
                task.log_path.parent.mkdir(parents=True, exist_ok=True)
                receiver, sender = ctx.Pipe(duplex=False)
                process = ctx.Process(
                    target=_child,
                    name=f"hls demo: {task.name}",
                    args=(task.target, args, str(task.log_path), domain, sender),
                )
                task.started_s = time.monotonic()
                with _sigint_deferred():
                    process.start()
                    sender.close()
                    running.append(_Running(task, process, receiver, domain))
                if on_start is not None:
                    on_start(task)
            if not running:
                blocked = ", ".join(task.name for task in pending)
                raise ValueError(f"tasks that can never start (a cycle in 'after'?): {blocked}")
            wait(
                [item.process.sentinel for item in running]
                + [item.conn for item in running if item.reply is None]
            )
            for item in list(running):
                item.receive()
                if item.process.is_alive():
                    continue
                item.process.join()
                item.receive()
                running.remove(item)
                item.conn.close()
                if item.domain_id is not None:
                    free.append(item.domain_id)
                status, value = item.reply[:2] if item.reply is not None else (None, None)
                if status != "ok" or item.process.exitcode != 0:
                    message = (
                        value
                        if status == "error"
                        else f"its process exited with code {item.process.exitcode} without a result"
                    )
                    raise TaskFailed(item.task.name, message, item.task.log_path)
                results[item.task.name] = value
                item.task.wall_s = time.monotonic() - item.task.started_s
                item.task.cpu_s = float(item.reply[2])
                if on_done is not None:
                    on_done(item.task, value, item.task.wall_s)
    finally:
        _stop(running)
    return results
