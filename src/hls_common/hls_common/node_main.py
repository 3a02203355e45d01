"""What every node executable does around its node: ``--help`` before any ROS start-up (as
``ros2 run PKG EXE --help``), the refusal of parameters the node does not have, the spin
until SIGINT/SIGTERM and the orderly stop (:func:`run_node`)."""

from __future__ import annotations

import argparse
import faulthandler
import os
import sys
from typing import TYPE_CHECKING, Any, Callable, List, Optional, Tuple, Type

from .executables import interrupted_at_start, interrupted_while_starting

if TYPE_CHECKING:  # pragma: no cover
    from .signals import ShutdownSignals

__all__ = [
    "SPIN_EXIT_DEADLINE_S",
    "STOP_DEADLINE_S",
    "check_command_line",
    "refuse_unknown_overrides",
    "run_node",
]

#: Wall time the orderly stop of a node (after its finish hook) may take [s]; beyond it the
#: process prints its threads' stacks and exits 1. Below the 15 s that `hls run` waits.
STOP_DEADLINE_S = 10.0

#: Wall time from the first SIGINT/SIGTERM to the end of the spin loop [s]. The loop ends
#: within one spin period of a signal unless a callback never returns; the process then
#: prints its threads' stacks and exits 1 rather than run on unsupervised (a supervisor
#: killed with SIGKILL cannot stop it any more).
SPIN_EXIT_DEADLINE_S = STOP_DEADLINE_S


def _arm_spin_exit_deadline() -> None:
    faulthandler.dump_traceback_later(SPIN_EXIT_DEADLINE_S, exit=True)


def check_command_line(
    argv: Optional[List[str]], prog: str, description: str, params_file: str
) -> Optional[int]:
    """Parse the non-ROS arguments; return an exit code to stop with, or None to start the node.

    Everything after ``--ros-args`` is left to rclpy. ``--help`` prints the usage (exit 0);
    an unknown argument prints the error (exit 2).
    """
    from rclpy.utilities import remove_ros_args

    argv = list(sys.argv if argv is None else argv)
    parser = argparse.ArgumentParser(
        prog=prog,
        description=description,
        epilog=f"Parameters: {params_file}; override with --ros-args -p NAME:=VALUE or --params-file FILE.",
    )
    try:
        parser.parse_args(remove_ros_args(argv)[1:])
    except SystemExit as exit_:
        return int(exit_.code or 0)
    return None


def _check_params_files(argv: Optional[List[str]], prog: str) -> Optional[int]:
    """Refuse an oversized ``--params-file`` before rcl parses it (exit 1 with the reason)."""
    from .errors import ParameterFileError
    from .params_file import check_file_size

    argv = list(sys.argv if argv is None else argv)
    for flag, value in zip(argv, argv[1:]):
        if flag == "--params-file":
            try:
                check_file_size(value)
            except ParameterFileError as exc:
                print(f"{prog}: invalid parameter: {exc}", file=sys.stderr, flush=True)
                return 1
    return None


def refuse_unknown_overrides(node, what: str = "") -> None:
    """Refuse a parameter that a params file or ``-p`` sets but ``node`` does not declare.

    rclpy silently ignores such an override, so a typo (``plant.mass`` for
    ``plant.mass_kg``) would start the node with the default. Call this after the node has
    declared all its parameters.

    Raises
    ------
    ParameterError
        Naming the first unknown parameter and the closest declared one ("did you mean ...?").
    """
    from .params_file import check_known

    # rclpy keeps the overrides that rcl matched to this node (params files and -p) here;
    # there is no public accessor.
    overrides = getattr(node, "_parameter_overrides", {})
    declared = [name for name in overrides if node.has_parameter(name)]
    declared += [name for name in getattr(node, "_parameters", {}) if name not in declared]
    check_known(
        overrides,
        declared,
        what=what or f"parameter of {node.get_fully_qualified_name()}",
        source="--ros-args",
    )


def run_node(
    args: Optional[List[str]],
    prog: str,
    description: str,
    params_file: str,
    make_node: Callable[[], Any],
    config_errors: Tuple[Type[Exception], ...],
    executor_kind: Callable[[Any], str],
    finish: Optional[Callable[[Any, Any, ShutdownSignals], None]] = None,
    invalid_exit_code: int = 1,
) -> int:
    """The ``main()`` of a node executable.

    ``--help`` is answered before ROS starts. rclpy starts without its own signal handlers
    (see :mod:`hls_common.executors`), the node is built (``config_errors`` exit with
    ``invalid_exit_code`` and the reason, naming the parameter), spun until SIGINT or
    SIGTERM, then ``finish(node, executor, signals)`` runs (e.g. the recorder's drain) and
    the node is stopped in order before the context shuts down. Returns the exit status:
    0 after a signal.
    """
    # Before anything of rcl sees the arguments: rcl parses a --params-file as it reads them.
    code = _check_params_files(args, prog)
    if code is not None:
        return code
    code = check_command_line(args, prog, description, params_file)
    if code is not None:
        return code
    try:
        # A stop asked for while the node still imports (a runner stopping a graph that is
        # starting) is an exit, not a traceback; from ShutdownSignals on it is a flag.
        import rclpy
        from rclpy.signals import SignalHandlerOptions

        from .executors import EXECUTOR_ENV, make_executor, spin, stop_node
        from .signals import ShutdownSignals

        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except KeyboardInterrupt:
        return interrupted_while_starting(prog)
    except BaseException:
        if interrupted_at_start():
            return interrupted_while_starting(prog)
        raise
    try:
        with ShutdownSignals(on_first=_arm_spin_exit_deadline) as signals:
            # A SIGINT whose KeyboardInterrupt a library swallowed before this (see
            # hls_common.executables) still ends the start.
            if interrupted_at_start():
                return interrupted_while_starting(prog)
            try:
                node = make_node()
            except config_errors as exc:
                print(f"{prog}: invalid parameter: {exc}", file=sys.stderr, flush=True)
                return invalid_exit_code
            executor = make_executor(os.environ.get(EXECUTOR_ENV) or executor_kind(node))
            executor.add_node(node)
            try:
                spin(executor, until=lambda: signals.received)
                faulthandler.cancel_dump_traceback_later()  # the finish hook has its own bound
                if signals.received:
                    node.get_logger().info(f"{signals.name}: stopping")
                if finish is not None:
                    finish(node, executor, signals)
            finally:
                # A stop that hangs (seen once in ~50 lockstep runs, in the simulator after
                # its SIGINT) prints every thread's stack and exits 1 instead of hanging
                # until a supervisor's SIGKILL: the log then says where it hung.
                faulthandler.dump_traceback_later(STOP_DEADLINE_S, exit=True)
                stop_node(node, executor)
                executor.shutdown()
    finally:
        rclpy.try_shutdown()
        faulthandler.cancel_dump_traceback_later()
    return 0
