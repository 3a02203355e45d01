"""Limit the BLAS thread pools of this process (numpy, scipy and slycot bundle OpenBLAS).

The design works on matrices of order < 10. Multi-threaded OpenBLAS only adds hand-off
cost there, and on a loaded machine (simulator, controller and recorder sharing a few
cores) its spinning threads made one design ~10x slower (47 ms instead of 5 ms, measured
on the 2-core development box). ``threadpoolctl`` would do this but is not a dependency,
so the bundled libraries are found in ``/proc/self/maps`` and told directly.
"""

from __future__ import annotations

import ctypes
import os
from typing import List

__all__ = ["limit_blas_threads"]

_SETTERS = (
    "scipy_openblas_set_num_threads64_",
    "scipy_openblas_set_num_threads",
    "openblas_set_num_threads64_",
    "openblas_set_num_threads",
)


def _loaded_openblas_libraries() -> List[str]:
    try:
        with open("/proc/self/maps") as maps:
            paths = {line.split()[-1] for line in maps if "/" in line}
    except OSError:  # not Linux: nothing to do
        return []
    return sorted(
        p for p in paths if "openblas" in os.path.basename(p).lower() and ".so" in os.path.basename(p)
    )


def limit_blas_threads(threads: int = 1) -> List[str]:
    """Set the thread count of every OpenBLAS loaded in this process.

    Call it after numpy/scipy/slycot are imported (importing :mod:`hls_design` does that).
    Process-wide: the node and the command line call it; a library user decides.

    Parameters
    ----------
    threads : int
        Threads per library, >= 1.

    Returns
    -------
    list of str
        The libraries that were limited.
    """
    if threads < 1:
        raise ValueError(f"threads must be >= 1, got {threads}")
    import numpy  # noqa: F401  (make sure the libraries are loaded)
    import scipy.linalg  # noqa: F401
    import slycot  # noqa: F401

    limited = []
    for path in _loaded_openblas_libraries():
        try:
            library = ctypes.CDLL(path)
        except OSError:
            continue
        for name in _SETTERS:
            setter = getattr(library, name, None)
            if setter is not None:
                setter(ctypes.c_int(threads))
                limited.append(path)
                break
    return limited
