"""``--help`` for node executables, answered before any ROS start-up (as ``ros2 run PKG EXE --help``)."""
from __future__ import annotations

import argparse
import sys
from typing import List, Optional

__all__ = ["check_command_line"]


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
