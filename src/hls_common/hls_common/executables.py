"""The node executables' entry points: the node's module is imported inside the call.

A console script imports the module it names before it calls anything. A node's module
imports rclpy, NumPy and numba, the design node's python-control and SciPy as well: 0.3 s to
3 s in which a SIGINT (Ctrl-C, ``hls run`` stopping a graph that is still starting) printed a
``KeyboardInterrupt`` traceback from the import machinery. The executables therefore point
at this module's functions, which import the node's module themselves; an interrupt there
is one line and exit 130, as :func:`hls_common.node_main.run_node` gives for the start-up
after it. Nothing here imports rclpy.

The KeyboardInterrupt alone does not say that the start was interrupted: a library may
swallow it (a finaliser or a broad ``except`` running when the signal lands; the node
then started and ran until it was killed) or turn it into another error (SciPy's import
gave a ``RuntimeError`` from ``__set_name__``). The SIGINT is therefore also recorded, from
the call until :class:`hls_common.signals.ShutdownSignals` takes over, and the record
decides (:func:`interrupted_at_start`).
"""

from __future__ import annotations

import importlib
import signal
import sys
import threading
from typing import Callable

__all__ = [
    "INTERRUPTED_EXIT_CODE",
    "interrupted_at_start",
    "interrupted_while_starting",
    "node_executable",
    "run_main_of",
]

#: Exit status of a process stopped by SIGINT (128 + 2), as a shell reports it.
INTERRUPTED_EXIT_CODE = 130

_start_up_sigint = False


def _record_start_up_sigint(_signum, _frame) -> None:
    global _start_up_sigint
    _start_up_sigint = True
    raise KeyboardInterrupt


def interrupted_at_start() -> bool:
    """Whether a SIGINT arrived since :func:`run_main_of` began, whatever became of its
    KeyboardInterrupt."""
    return _start_up_sigint


def interrupted_while_starting(executable: str) -> int:
    """Say that ``executable`` was interrupted before its node ran; the exit status (130)."""
    print(f"{executable}: interrupted while starting", file=sys.stderr, flush=True)
    return INTERRUPTED_EXIT_CODE


def run_main_of(module: str, executable: str) -> int:
    """Import ``module`` and return what its ``main()`` returns.

    Parameters
    ----------
    module : str
        The node's module (``hls_controller.controller_node``).
    executable : str
        The executable's name, for the message (``controller_node``).
    """
    # Python allows a handler in the main thread only; it stays until the node's
    # ShutdownSignals replaces it.
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, _record_start_up_sigint)
    try:
        main = importlib.import_module(module).main
    except KeyboardInterrupt:
        return interrupted_while_starting(executable)
    except BaseException:
        if _start_up_sigint:
            return interrupted_while_starting(executable)
        raise
    if _start_up_sigint:
        return interrupted_while_starting(executable)
    return main()


def node_executable(module: str, executable: str) -> Callable[[], int]:
    """The console-script function of ``executable``: :func:`run_main_of` ``module``.

    A package lists one per node, ``controller_node = node_executable(
    "hls_controller.controller_node", "controller_node")``, and its ``setup.py`` names it.
    """

    def run() -> int:
        return run_main_of(module, executable)

    run.__name__ = run.__qualname__ = executable
    run.__doc__ = f"``{executable}``: ``{module}.main()``, imported when called."
    return run
