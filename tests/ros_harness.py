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

    def start(self, name: str, args: Sequence[str] = (), env: Optional[dict] = None,
              log_name: Optional[str] = None) -> subprocess.Popen:
        log_path = self.log_dir / f"{log_name or name}.log"
        log = open(log_path, "wb")
        proc = subprocess.Popen([executable(name), *args], stdout=log, stderr=subprocess.STDOUT,
                                env={**os.environ, **(env or {})}, start_new_session=True)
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
def rclpy_context():
    """An rclpy context of its own, shut down after the test."""
    import rclpy

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        if context.ok():
            rclpy.shutdown(context=context)


def wait_until(predicate, timeout: float, period: float = 0.01) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(period)
    return predicate()
