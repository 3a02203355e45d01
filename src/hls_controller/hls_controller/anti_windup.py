"""Observer-form anti-windup of the discrete controller: the gain ``L`` and the rule behind it.

No ROS here.

Anti-windup (observer form)
---------------------------
``x+ = A x + B e + L (u_sat - u)``, with ``u = C x + D e + u_ff``. Below the limit the
correction is zero, so the nominal controller runs exactly. At the limit the state evolves
with ``A - L C``. :func:`observer_gain` chooses ``L`` so that the integrator of W (every
mode on or outside the unit circle) is moved onto the slowest stable real zero of the
position-error channel — W's own zero for the paper's weights, where W's PI part then
acts as a plain gain while saturated (tracking time = integral time, Hanus' conditioning
restricted to the integrator) — or to ``exp(-anti_windup_bandwidth_rad_s·dt)`` when the
channel has no such zero. The other modes are left where they are.
"""

from __future__ import annotations

import math
from typing import List, Tuple

import numpy as np

from . import kernel
from .errors import ControllerError
from .gains import ControllerGains

__all__ = [
    "ANTI_WINDUP_MODES",
    "ANTI_WINDUP_CODES",
    "position_channel_zeros",
    "anti_windup_targets",
    "observer_gain",
]

#: Values of the ``anti_windup`` option.
ANTI_WINDUP_MODES = ("observer", "none")
#: ``anti_windup`` option -> code of :func:`hls_controller.kernel.controller_update`.
ANTI_WINDUP_CODES = {"observer": kernel.ANTI_WINDUP_OBSERVER, "none": kernel.ANTI_WINDUP_NONE}


def position_channel_zeros(gains: "ControllerGains") -> np.ndarray:
    """Finite transmission zeros of the position-error channel ``e_pos -> u`` (z-plane).

    Zeros of the Rosenbrock pencil ``[[A - zI, B_p], [C, D_p]]``; for ``D_p != 0`` these are
    the eigenvalues of ``A - B_p C / D_p``, the state matrix of Hanus' conditioned
    controller.

    Returns
    -------
    ndarray, complex, shape (k,)
    """
    n = gains.n_states
    if n == 0:
        return np.zeros(0, dtype=complex)
    pencil = np.zeros((n + 1, n + 1))
    pencil[:n, :n] = gains.a
    pencil[:n, n] = gains.b[:, 0]
    pencil[n, :n] = gains.c[0]
    pencil[n, n] = gains.d[0, 0]
    mass = np.zeros((n + 1, n + 1))
    mass[:n, :n] = np.eye(n)
    import scipy.linalg  # ~0.2 s to import: paid when gains arrive, not with the node

    values = scipy.linalg.eigvals(pencil, mass)
    return values[np.isfinite(values)]


def anti_windup_targets(gains: "ControllerGains", bandwidth_rad_s: float) -> List[Tuple[complex, float]]:
    """(mode to move, where to) pairs of the anti-windup rule (see :func:`observer_gain`)."""
    dt = gains.sample_time_s
    floor = math.exp(-bandwidth_rad_s * dt)
    eig = np.linalg.eigvals(gains.a) if gains.n_states else np.zeros(0)
    # Integrators (z = 1 up to rounding) and unstable modes would wind up.
    winding = sorted((z for z in eig if abs(z) >= 1.0 - 1e-9), key=lambda z: -abs(z))
    zeros = position_channel_zeros(gains)
    slow_zeros = sorted(
        (float(z.real) for z in zeros if abs(z.imag) <= 1e-9 and floor < z.real < 1.0 - 1e-9), reverse=True
    )
    pairs = []
    for k, mode in enumerate(winding):
        target = slow_zeros[k] if k < len(slow_zeros) else floor
        pairs.append((complex(mode), target))
    return pairs


def observer_gain(gains: "ControllerGains", bandwidth_rad_s: float) -> np.ndarray:
    """Anti-windup gain ``L`` of the observer form ``x+ = A x + B e + L (u_sat - u)``.

    Rule: every controller mode on or outside the unit circle (the integrator of W, or of
    the PID) is moved, while the limit is active, onto the slowest stable real zero of the
    position-error channel that is slower than ``bandwidth_rad_s``; when there is none, to
    ``exp(-bandwidth·dt)``. All other modes are kept. For ``W = k (s + w_z)/(s (τs + 1))``
    the zero is W's own ``-w_z``: while saturated, the PI part of W cancels to a gain and
    stops integrating — the classic tracking time ``Tt = Ti`` of PI anti-windup
    (Hanus' conditioning, applied to the integrator only, because the other zeros of a
    Tustin controller sit at z = -1 and would not be a stable tracking dynamics).

    The gain is built one mode at a time: for a simple eigenvalue λ with right
    eigenvector v, ``L_k = (λ - μ) v / (C v)`` moves λ to μ and leaves every other
    eigenvalue in place (the left eigenvectors of the others are orthogonal to v).

    Parameters
    ----------
    gains : ControllerGains
    bandwidth_rad_s : float
        Fallback tracking rate [rad/s], ``bandwidth·dt < π``.

    Returns
    -------
    ndarray, shape (n,)

    Raises
    ------
    ControllerError
        If a mode to move is not observable from the controller output, or the placement
        does not give the requested eigenvalues.
    """
    n = gains.n_states
    dt = gains.sample_time_s
    if n == 0:
        return np.zeros(0)
    if bandwidth_rad_s * dt >= math.pi:
        raise ControllerError(
            f"anti_windup_bandwidth_rad_s = {bandwidth_rad_s:g} is above the "
            f"Nyquist frequency {math.pi / dt:g} rad/s"
        )
    pairs = anti_windup_targets(gains, bandwidth_rad_s)
    work = gains.a.astype(np.complex128)
    c_row = gains.c[0].astype(np.complex128)
    gain = np.zeros(n, dtype=np.complex128)
    for mode, target in pairs:
        values, vectors = np.linalg.eig(work)
        k = int(np.argmin(np.abs(values - mode)))
        v = vectors[:, k]
        cv = complex(c_row @ v)
        if abs(cv) <= 1e-10 * np.linalg.norm(c_row) * np.linalg.norm(v):
            raise ControllerError(
                f"anti_windup: controller mode z = {mode:.6g} is not observable from the "
                f"controller output and cannot be moved; use anti_windup: none or a minimal "
                f"realisation"
            )
        step = (values[k] - target) * v / cv
        gain += step
        work = work - np.outer(step, c_row)
    if np.max(np.abs(gain.imag)) > 1e-6 * max(1.0, np.max(np.abs(gain.real))):
        raise ControllerError("anti_windup: observer gain is not real; placement failed")
    l_aw = np.ascontiguousarray(gain.real)
    placed = np.abs(np.linalg.eigvals(gains.a - np.outer(l_aw, gains.c[0])))
    if placed.size and placed.max() >= 1.0:
        raise ControllerError(f"anti_windup: placement left |z| = {placed.max():.9g} >= 1")
    return l_aw
