"""Octave's ``ncfsyn`` (control package, SLICOT) timed on the design's own problems.

The design benchmark compares the project's whole design with ``ncfsyn`` alone, call for
call in the same rounds. :class:`OctaveSession` keeps one ``octave-cli`` running with each
preset's plant P, weight W, output weight Q^½ and γ factor defined (exactly what
:func:`hls_design.design.design_from_params` synthesises) and times, on request, one
``K = ncfsyn(P, W, Q, factor)`` with Octave's own ``tic``/``toc`` (the shaped plant,
SLICOT's SB10ID, ``K = W Ks Q^½``: with one output ``ncfsyn`` stops there). Asked for three
outputs it also builds the closed loop N and computes ``norm(N, inf)`` (to Octave's
tolerance); :meth:`OctaveSession.closed_loop_norm` does that once, untimed, so that the
benchmark can check that both solved the same problem: ``norm(N, inf)`` is ``1 / b(Ps, Ks)``,
the design's ``ncf_margin``.

Octave is optional: ``make bench-deps`` installs it (Debian packages ``octave`` and
``octave-control``); without it :func:`available` is false and the benchmark falls back to a
documented constant.
"""

from __future__ import annotations

import os
import select
import shutil
import subprocess
import time
from dataclasses import dataclass
from typing import Mapping, Optional, Sequence

import numpy as np

__all__ = ["NcfsynProblem", "OctaveError", "OctaveSession", "available", "octave_matrix", "setup_program"]

#: The Octave executable (without the GUI).
OCTAVE = "octave-cli"
#: What Octave prints when the setup is done (the end of a reply is one line).
READY = "hls-octave-ready"


class OctaveError(RuntimeError):
    """Octave is missing its control package, ``ncfsyn`` failed, or Octave did not answer."""


@dataclass(frozen=True)
class NcfsynProblem:
    """One ``ncfsyn(P, W1, W2, factor)`` call: state-space matrices of P and W1 (= W)."""

    plant: Sequence[np.ndarray]  # (A, B, C, D) of P, p outputs, m inputs
    weight: Sequence[np.ndarray]  # (A, B, C, D) of W, m x m
    q_sqrt: np.ndarray  # W2 = Q^½, shape (p, p)
    gamma_factor: float  # γ / γ_min


def available() -> bool:
    """``octave-cli`` is on PATH (whether its control package loads is found out on use)."""
    return shutil.which(OCTAVE) is not None


def octave_matrix(matrix: np.ndarray) -> str:
    """An Octave literal of a real matrix at full precision (``zeros(r, c)`` when empty)."""
    m = np.atleast_2d(np.asarray(matrix, dtype=float))
    if m.size == 0:
        return f"zeros({m.shape[0]}, {m.shape[1]})"
    return "[" + "; ".join(" ".join(repr(float(v)) for v in row) for row in m) + "]"


def setup_program(problems: Mapping[str, NcfsynProblem]) -> str:
    """Octave statements, one per line: load the control package, print
    ``version <Octave> control <package>``, define ``P_<name>``, ``W_<name>``, ``Q_<name>``,
    ``f_<name>`` per problem and call ``ncfsyn`` once on each (warm-up), then print
    :data:`READY`."""
    lines = [
        "pkg load control",
        "v = pkg('list', 'control');",
        "printf('version %s control %s\\n', OCTAVE_VERSION, v{1}.version);",
    ]
    for name, problem in problems.items():
        plant = ", ".join(octave_matrix(m) for m in problem.plant)
        weight = ", ".join(octave_matrix(m) for m in problem.weight)
        lines += [
            f"P_{name} = ss({plant});",
            f"W_{name} = ss({weight});",
            f"Q_{name} = {octave_matrix(problem.q_sqrt)};",
            f"f_{name} = {float(problem.gamma_factor)!r};",
            f"K = ncfsyn(P_{name}, W_{name}, Q_{name}, f_{name});",
        ]
    lines.append(f"printf('{READY}\\n'); fflush(stdout);")
    return "\n".join(lines) + "\n"


class OctaveSession:
    """One ``octave-cli`` reading statements from a pipe, the problems defined in it.

    Use as a context manager; Octave is stopped (and killed if it does not exit) on leaving.

    Raises
    ------
    OctaveError
        Octave exits, prints an error, or does not answer within ``timeout_s``.
    """

    def __init__(
        self, problems: Mapping[str, NcfsynProblem], octave: Optional[str] = None, timeout_s: float = 120.0
    ) -> None:
        self.names = list(problems)
        self.timeout_s = timeout_s
        self._buffer = b""
        self._process = subprocess.Popen(
            [octave or OCTAVE, "--quiet", "--norc", "--no-line-editing"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
        )
        try:
            self._send(setup_program(problems))
            lines = self._read_until(lambda line: line == READY)
        except BaseException:
            self.close()
            raise
        self.version = next((line.split(" ", 1)[1] for line in lines if line.startswith("version ")), "")

    def __enter__(self) -> "OctaveSession":
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    def time_ms(self, name: str) -> float:
        """Octave's own wall time [ms] of one ``K = ncfsyn(P, W, Q, factor)`` of ``name``."""
        self._send(
            f"t0 = tic; K = ncfsyn(P_{name}, W_{name}, Q_{name}, f_{name}); "
            f"printf('ms %.6f\\n', 1e3 * toc(t0)); fflush(stdout);\n"
        )
        return float(self._read_until(lambda line: line.startswith("ms "))[-1].split()[1])

    def closed_loop_norm(self, name: str) -> float:
        """``norm(N, inf)`` of ``name``'s loop, as ``[K, N, gamma] = ncfsyn(...)`` returns it."""
        self._send(
            f"[K, N, gamma] = ncfsyn(P_{name}, W_{name}, Q_{name}, f_{name}); "
            f"printf('norm %.15g\\n', gamma); fflush(stdout);\n"
        )
        return float(self._read_until(lambda line: line.startswith("norm "))[-1].split()[1])

    def close(self) -> None:
        process = self._process
        if process.poll() is None:
            try:
                process.stdin.write(b"exit\n")
                process.stdin.close()
                process.wait(timeout=5)
            except (OSError, subprocess.TimeoutExpired):
                process.kill()
                process.wait()

    # -- the pipe -----------------------------------------------------------------------
    def _send(self, text: str) -> None:
        try:
            self._process.stdin.write(text.encode())
            self._process.stdin.flush()
        except OSError as error:  # it exited: say what it printed before
            try:
                self._process.wait(timeout=5)
                rest = self._process.stdout.read() or b""
            except (OSError, ValueError, subprocess.TimeoutExpired):
                rest = b""
            said = (self._buffer + rest).decode(errors="replace").strip()
            raise OctaveError(f"octave-cli is gone ({error}): {said[-400:]}") from error

    def _read_until(self, last) -> list:
        """Lines Octave prints until one for which ``last(line)``; an ``error:`` line, an
        exit or the timeout is an :class:`OctaveError` that quotes what Octave said."""
        deadline = time.monotonic() + self.timeout_s
        lines = []
        stdout = self._process.stdout
        while True:
            while b"\n" in self._buffer:
                raw, self._buffer = self._buffer.split(b"\n", 1)
                line = raw.decode(errors="replace").strip()
                lines.append(line)
                if line.startswith("error:"):
                    raise OctaveError(f"Octave: {line}")
                if last(line):
                    return lines
            left = deadline - time.monotonic()
            if left <= 0:
                raise OctaveError(
                    f"no answer from octave-cli within {self.timeout_s:g} s: {' / '.join(lines)[-400:]}"
                )
            ready, _, _ = select.select([stdout], [], [], left)
            if ready:
                chunk = os.read(stdout.fileno(), 65536)
                if not chunk:
                    raise OctaveError(
                        f"octave-cli exited ({self._process.wait()}): "
                        f"{' / '.join(lines + [self._buffer.decode()])[-400:]}"
                    )
                self._buffer += chunk
