"""The node behind ``hls topic``, ``hls param`` and ``hls lifecycle``, and how they end.

Each verb makes one node in an rclpy context of its own, spins it with ``spin_once`` (no
executor that busy-waits), and exits with ros2cli's conventions: 0 done, 1 when the graph
did not answer or refused (a node that is not running, a value it refused), 2 for bad input
on the command line (:class:`~hls_common.errors.ParameterError`, which names what is wrong).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from typing import Any, Callable, Mapping, Optional, Tuple

from hls_common.errors import HlsError, ParameterError

__all__ = ["CliNode", "run_verb", "verb_main", "verb_parser"]


class CliNode:
    """One node in a context of its own, spun by ``spin_once`` (no busy executor)."""

    def __init__(self, name: str) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context, start_parameter_services=False)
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

    def wait_for(self, what: str, ready: Callable[[], bool], timeout_s: float) -> None:
        """Spin until ``ready()``; :class:`HlsError` naming ``what`` after ``timeout_s``."""
        if not self.spin_for(timeout_s, ready):
            raise HlsError(
                f"{what} did not answer within {timeout_s:g} s (is the node running, in this ROS_DOMAIN_ID?)"
            )

    def answer(self, what: str, future, timeout_s: float) -> Any:
        """The result of a service call's ``future``; :class:`HlsError` after ``timeout_s``."""
        if not self.spin_for(timeout_s, future.done):
            raise HlsError(f"{what}: no answer within {timeout_s:g} s")
        return future.result()

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def verb_parser(
    prog: str, doc: str, verbs: Mapping[str, Tuple[str, Mapping[str, Optional[str]]]]
) -> argparse.ArgumentParser:
    """A command's parser: its description from ``doc``'s first paragraph, ``--timeout``, and
    ``verbs``, each verb's help and its positional arguments (name: help, or None)."""
    parser = argparse.ArgumentParser(prog=prog, description=doc.split("\n\n")[0])
    parser.add_argument(
        "--timeout",
        type=float,
        default=5.0,
        metavar="S",
        help="wait up to S seconds for the node's services (default 5)",
    )
    subparsers = parser.add_subparsers(dest="verb", required=True)
    for verb, (verb_help, positionals) in verbs.items():
        sub = subparsers.add_parser(verb, help=verb_help)
        for name, argument_help in positionals.items():
            sub.add_argument(name, help=argument_help)
    return parser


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


def verb_main(command: str, parser: argparse.ArgumentParser, argv, run) -> int:
    """Parse ``argv`` with ``parser`` and :func:`run_verb` ``run(node, args)`` as
    ``'<command> <verb>'``."""
    args = parser.parse_args(argv)
    return run_verb(f"{command} {args.verb}", lambda cli: run(cli, args))
