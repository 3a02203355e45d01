"""Offline replay of a recorded run through the controller library (no ROS).

The recorded measurements (``/ballscrew/joint_states``) and the reference the controller
used for each of them (``reference_m`` and ``reference_velocity_m_s`` of
``/ballscrew/controller_state``) are fed, one update per measurement as the node does, into
:class:`~hls_controller.runtime.ControllerRuntime` built from the controller recorded on
``/hls/controller`` (parameters and gains in force). The commands must equal the recorded
ones exactly: the node runs the same compiled kernel on the same float64 inputs, and a
JointState/Float64 round trip through CDR is lossless for float64.

The reference is taken from the controller state rather than from ``/ballscrew/reference``
because a Float64 reference carries no stamp: which measurement it first applied to is
decided by arrival order inside the controller process, and only the controller knows it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from hls_common import topics
from hls_controller.controller_config import ControllerNodeConfig
from hls_controller.gains import ControllerGains
from hls_controller.runtime import ControllerRuntime

from .bag import BagError, read_bag, read_records

__all__ = ["ReplayResult", "replay_bag"]


@dataclass(frozen=True)
class ReplayResult:
    """Recorded and replayed commands, per measurement.

    Attributes
    ----------
    recorded_a, replayed_a : ndarray, shape (N,)
        The commands [A] on ``/ballscrew/current_command`` and from the replay.
    max_abs_difference_a : float
    identical : bool
        True when every replayed command equals the recorded one bit for bit.
    """

    recorded_a: np.ndarray
    replayed_a: np.ndarray
    max_abs_difference_a: float
    identical: bool


def replay_bag(
    bag_path: Path,
    modify_gains: Optional[Callable[[ControllerGains], ControllerGains]] = None,
    namespace: Optional[str] = None,
) -> ReplayResult:
    """Replay one axis of a bag (default: its only axis); ``modify_gains`` may alter the
    recorded gains (regression checks)."""
    data = read_bag(bag_path, namespace=namespace)
    records = read_records(bag_path, "controller", data.namespace)
    record_topic = topics.qualify(topics.CONTROLLER_RECORD, data.namespace)
    if not records:
        raise BagError(f"{bag_path}: no {record_topic} message: the bag does not say which controller ran")
    states, joints, commands = data.controller_state, data.joint_states, data.current_command
    if states is None or joints is None or commands is None:
        names = ", ".join(
            topics.qualify(t, data.namespace)
            for t in (topics.JOINT_STATES, topics.CONTROLLER_STATE, topics.CURRENT_COMMAND)
        )
        raise BagError(f"{bag_path}: replay needs {names}")
    revisions = np.unique(states["design_revision"][states["design_revision"] >= 0])
    if revisions.size > 1:
        raise BagError(
            f"{bag_path}: gains changed during the run (revisions {revisions.tolist()}); "
            "replay covers runs on one set of gains"
        )
    params, gains = records[-1][1]
    if gains is None:
        raise BagError(f"{bag_path}: the recorded controller had no gains")
    if modify_gains is not None:
        gains = modify_gains(gains)
    n = len(joints)
    if len(states) != n or len(commands) != n:
        raise BagError(
            f"{bag_path}: {n} measurements, {len(states)} controller states and "
            f"{len(commands)} commands; replay needs one of each per step"
        )
    if not np.array_equal(states["stamp_s"], joints.stamp_s):
        raise BagError(f"{bag_path}: controller states are not in measurement order")
    config = ControllerNodeConfig.from_record(params)
    runtime = ControllerRuntime(
        config.options,
        config.travel_min_m,
        config.travel_max_m,
        config.use_reference_velocity,
        config.bumpless,
    )
    runtime.set_gains(gains)
    reference = states["reference_m"]
    reference_velocity = states["reference_velocity_m_s"]
    replayed = np.empty(n)
    for k in range(n):
        runtime.set_reference(float(reference[k]))
        runtime.set_reference_velocity(float(reference_velocity[k]))
        replayed[k] = runtime.step(
            float(joints.stamp_s[k]), float(joints.position_m[k]), float(joints.velocity_m_s[k])
        )
    recorded = commands.data
    diff = float(np.max(np.abs(replayed - recorded))) if n else 0.0
    return ReplayResult(recorded, replayed, diff, bool(np.array_equal(replayed, recorded)))
