"""``--help`` for node executables, answered before any ROS start-up (as ``ros2 run PKG EXE --help``)."""
from __future__ import annotations

import argparse
import os
import sys
from typing import Any, Callable, List, Optional, Tuple, Type

__all__ = ["check_command_line", "run_node"]


def check_command_line(argv: Optional[List[str]], prog: str, description: str,
                       params_file: str) -> Optional[int]:
    """Parse the non-ROS arguments; return an exit code to stop with, or None to start the node.

    Everything after ``--ros-args`` is left to rclpy. ``--help`` prints the usage (exit 0);
    an unknown argument prints the error (exit 2).
    """
    from rclpy.utilities import remove_ros_args

    argv = list(sys.argv if argv is None else argv)
    parser = argparse.ArgumentParser(
        prog=prog, description=description,
        epilog=f"Parameters: {params_file}; override with --ros-args -p NAME:=VALUE "
               "or --params-file FILE.")
    try:
        parser.parse_args(remove_ros_args(argv)[1:])
    except SystemExit as exit_:
        return int(exit_.code or 0)
    return None


def run_node(args: Optional[List[str]], prog: str, description: str, params_file: str,
             make_node: Callable[[], Any], config_errors: Tuple[Type[Exception], ...],
             executor_kind: Callable[[Any], str]) -> int:
    """The ``main()`` of a node executable: ``--help``, rclpy start-up, one node spun until
    SIGINT/SIGTERM, and a clean shutdown. Returns the exit status (1: invalid parameters)."""
    code = check_command_line(args, prog, description, params_file)
    if code is not None:
        return code
    import rclpy

    from .executors import EXECUTOR_ENV, make_executor, spin

    rclpy.init(args=args)
    try:
        try:
            node = make_node()
        except config_errors as exc:
            print(f"{prog}: invalid parameter: {exc}", file=sys.stderr)
            return 1
        executor = make_executor(os.environ.get(EXECUTOR_ENV) or executor_kind(node))
        executor.add_node(node)
        try:
            spin(executor)
        finally:
            executor.shutdown()
            node.destroy_node()
    finally:
        rclpy.try_shutdown()
    return 0
