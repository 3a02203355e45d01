"""The node behind ``hls topic``, ``hls param`` and ``hls lifecycle``, and how they end.

Each verb makes one node in an rclpy context of its own, spins it with ``spin_once`` (no
executor that busy-waits), and exits with ros2cli's conventions: 0 done, 1 when the graph
did not answer or refused (a node that is not running, a value it refused), 2 for bad input
on the command line (:class:`~hls_common.errors.ParameterError`, which names what is wrong).
"""
from __future__ import annotations

import os
import sys
import time
from typing import Callable

from hls_common.errors import HlsError, ParameterError

__all__ = ["CliNode", "run_verb"]


class CliNode:
    """One node in a context of its own, spun by ``spin_once`` (no busy executor)."""

    def __init__(self, name: str) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context,
                                      start_parameter_services=False)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_for(self, seconds: float, until: Callable[[], bool] = lambda: False) -> bool:
        """Spin for up to ``seconds``, or until ``until()``; whether it came true."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            if until():
                return True
            self.executor.spin_once(timeout_sec=min(0.05, max(0.0, deadline - time.monotonic())))
        return until()

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def run_verb(command: str, run: Callable[[CliNode], int], interrupted: int = 130) -> int:
    """``run(node)`` on a fresh :class:`CliNode` named after ``command`` (``'hls topic
    echo'``); its exit status, an error printed with ``command`` and its status (see the
    module docstring), or ``interrupted`` on Ctrl-C. The node is always closed."""
    cli = None
    try:
        cli = CliNode(f"{command.replace(' ', '_')}_{os.getpid()}")
        return run(cli)
    except ParameterError as exc:
        print(f"{command}: error: {exc}", file=sys.stderr)
        return 2
    except HlsError as exc:
        print(f"{command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return interrupted
    finally:
        if cli is not None:
            cli.close()
