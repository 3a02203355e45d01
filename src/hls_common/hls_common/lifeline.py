"""Child processes that die with their parent: nothing runs unsupervised.

A supervisor killed with SIGKILL (``kill -9``, the OOM killer) runs no cleanup: its children
are re-parented to PID 1 and keep running, a controller and a simulator without anyone to
stop them, a recorder whose bag grows without bound. On Linux the kernel can signal a child
when its parent dies: ``prctl(PR_SET_PDEATHSIG, sig)``, set in the child before it runs its
program (it is kept across ``exec``). Every process the suite starts to run a graph sets it:

* :func:`dying_with_parent` gives ``subprocess.Popen`` the ``preexec_fn`` that does it (the
  runner's node processes, ``hls sweep --replay``'s ``hls run``);
* :func:`die_with_parent` does it in a process already running (a task of ``hls demo``,
  forked from a fork server that itself exits when the demo does).

The signal is one the child stops cleanly on: SIGTERM for the node executables (a recorder
drains and closes its bag), SIGINT for a task that turns it into ``KeyboardInterrupt``. A
parent that died before the child set the signal (a race at start) is noticed: the child's
parent is then no longer the one it was forked from, and it signals itself at once.

The signal can come more than once: when a parent with several threads dies, the kernel
hands the child to each remaining thread in turn and signals it each time, milliseconds
apart. A child must take the repeats as the same request to stop
(:class:`hls_common.signals.ShutdownSignals`; ``hls run`` ignores them during its stop).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import signal
import sys
from typing import Callable, Optional

__all__ = ["PR_SET_PDEATHSIG", "available", "die_with_parent", "dying_with_parent"]

#: ``prctl`` option (linux/prctl.h).
PR_SET_PDEATHSIG = 1


def _load_prctl() -> Optional[Callable[..., int]]:
    if not sys.platform.startswith("linux"):
        return None
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True)
        return libc.prctl
    except (OSError, AttributeError):
        return None


# Resolved once, here: the child of a fork must not load libraries (dlopen takes locks a
# thread of the parent may have held at the fork).
_PRCTL = _load_prctl()


def available() -> bool:
    """Whether this platform can tie a child's life to its parent's (Linux)."""
    return _PRCTL is not None


def die_with_parent(sig: int = signal.SIGTERM, parent_pid: Optional[int] = None) -> bool:
    """Have the kernel send ``sig`` to this process when its parent exits.

    ``parent_pid`` is the parent it was started by: if the parent is already gone, ``sig``
    is raised now. Returns False where the platform cannot do it.
    """
    if _PRCTL is None or _PRCTL(PR_SET_PDEATHSIG, int(sig), 0, 0, 0) != 0:
        return False
    if parent_pid is not None and os.getppid() != parent_pid:
        os.kill(os.getpid(), sig)
    return True


def dying_with_parent(sig: int = signal.SIGTERM) -> Optional[Callable[[], None]]:
    """A ``preexec_fn`` for ``subprocess.Popen``: the child gets ``sig`` when this process
    (the thread that starts it) exits. None where the platform cannot do it."""
    if _PRCTL is None:
        return None
    parent = os.getpid()

    def preexec() -> None:
        die_with_parent(sig, parent)

    return preexec
