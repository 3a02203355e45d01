"""Builders of the ``hls_interfaces`` messages that several nodes fill the same way.

``StateSpace`` holds a controller or a plant (the design node's records, the controller's
record of the gains in force); ``rcl_interfaces/Parameter[]`` holds a node's flat parameters
in both records. The reading side is :mod:`hls_tools.bag.records`.
"""

from __future__ import annotations

from typing import Any, List, Mapping, Sequence

import numpy as np

__all__ = ["state_space_message", "parameter_messages"]


def state_space_message(
    a: Any,
    b: Any,
    c: Any,
    d: Any,
    sample_time_s: float = 0.0,
    input_names: Sequence[str] = (),
    output_names: Sequence[str] = (),
):
    """An ``hls_interfaces/StateSpace`` of ``x+ = A x + B u, y = C x + D u``.

    Parameters
    ----------
    a, b, c, d : array_like, shapes (n, n), (n, m), (p, n), (p, m)
        Written row-major; ``n`` may be 0 (a static gain).
    sample_time_s : float
        0 for a continuous-time system [s].
    input_names, output_names : sequence of str
        Names of the ``m`` inputs and ``p`` outputs (may be empty).

    Raises
    ------
    ValueError
        The shapes do not fit together.
    """
    from hls_interfaces.msg import StateSpace

    d = np.atleast_2d(np.asarray(d, dtype=float))
    p, m = d.shape
    a = np.atleast_2d(np.asarray(a, dtype=float)) if np.size(a) else np.zeros((0, 0))
    n = a.shape[0]
    b = np.asarray(b, dtype=float).reshape(n, m) if n else np.zeros((0, m))
    c = np.asarray(c, dtype=float).reshape(p, n) if n else np.zeros((p, 0))
    if a.shape != (n, n):
        raise ValueError(f"state_space_message: A is {a.shape}, not square")
    return StateSpace(
        n_states=n,
        n_inputs=m,
        n_outputs=p,
        a=a.ravel().tolist(),
        b=b.ravel().tolist(),
        c=c.ravel().tolist(),
        d=d.ravel().tolist(),
        sample_time_s=float(sample_time_s),
        input_names=[str(s) for s in input_names],
        output_names=[str(s) for s in output_names],
    )


def parameter_messages(parameters: Mapping[str, Any]) -> List[Any]:
    """``rcl_interfaces/Parameter[]`` of flat ``{name: value}`` (None: not set), sorted by name."""
    from rclpy.parameter import Parameter

    return [
        Parameter(name, value=_plain(value)).to_parameter_msg() for name, value in sorted(parameters.items())
    ]


def _plain(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, tuple):
        return list(value)
    return value
