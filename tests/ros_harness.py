"""Fixtures to start node executables as separate processes and always stop them by pid."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Iterator, List, Optional, Sequence

import pytest

BIN_DIR = Path(sys.executable).parent


def executable(name: str) -> str:
    """Path of a console script installed into the test interpreter's environment."""
    path = BIN_DIR / name
    if not path.exists():
        raise FileNotFoundError(f"console script {name!r} is not installed in {BIN_DIR}")
    return str(path)


class NodeProcesses:
    """Start processes, remember their pids, and stop all of them at teardown."""

    def __init__(self, log_dir: Path) -> None:
        self.log_dir = log_dir
        self.procs: List[subprocess.Popen] = []

    def start(
        self,
        name: str,
        args: Sequence[str] = (),
        env: Optional[dict] = None,
        log_name: Optional[str] = None,
        command: Optional[Sequence[str]] = None,
    ) -> subprocess.Popen:
        """Start console script ``name`` (or ``command`` instead, e.g. ``python -m ...``)."""
        log_path = self.log_dir / f"{log_name or name}.log"
        log = open(log_path, "wb")
        argv = [*(command or [executable(name)]), *args]
        proc = subprocess.Popen(
            argv,
            stdout=log,
            stderr=subprocess.STDOUT,
            env={**os.environ, **(env or {})},
            start_new_session=True,
        )
        proc.log_path = log_path  # type: ignore[attr-defined]
        self.procs.append(proc)
        return proc

    @staticmethod
    def stop(proc: subprocess.Popen, sig: int = signal.SIGINT, timeout: float = 10.0) -> int:
        if proc.poll() is None:
            proc.send_signal(sig)
            try:
                proc.wait(timeout)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(5)
        return proc.returncode

    def stop_all(self) -> None:
        for proc in reversed(self.procs):
            self.stop(proc)

    @staticmethod
    def log_text(proc: subprocess.Popen) -> str:
        return Path(proc.log_path).read_text(errors="replace")  # type: ignore[attr-defined]


@pytest.fixture
def node_processes(tmp_path: Path) -> Iterator[NodeProcesses]:
    procs = NodeProcesses(tmp_path)
    try:
        yield procs
    finally:
        procs.stop_all()


@pytest.fixture
def rclpy_context(monkeypatch):
    """An rclpy context of its own; after the test every node made in it is destroyed and
    the context shut down and destroyed.

    Shutting a context down does not destroy its nodes: a node a test did not destroy (a
    failed assertion before its ``finally``, a helper that forgot) kept its DDS readers on
    the graph's topics in this process, and every later lockstep run in the same domain
    delivered its 10 kHz traffic to them too (a full-suite run's paper experiments took 2.5x
    their time alone). The fixture therefore tracks the nodes made in its context.
    """
    import weakref

    import rclpy
    from rclpy.node import Node

    context = rclpy.Context()
    rclpy.init(context=context)
    made = weakref.WeakSet()
    original_init = Node.__init__

    def tracking_init(node, *args, **kwargs):
        original_init(node, *args, **kwargs)
        if node.context is context:
            made.add(node)

    monkeypatch.setattr(Node, "__init__", tracking_init)
    try:
        yield context
    finally:
        monkeypatch.setattr(Node, "__init__", original_init)
        for node in list(made):
            try:
                node.destroy_node()
            except Exception:  # noqa: BLE001 - destroyed already, or half-built
                pass
        if context.ok():
            rclpy.shutdown(context=context)
        context.destroy()


def wait_until(predicate, timeout: float, period: float = 0.01) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(period)
    return predicate()
