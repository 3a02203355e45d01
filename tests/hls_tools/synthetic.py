"""Synthetic runs with known answers, and bags of them written with rosbags alone.

The signals are analytic (a second-order step response, a ramp with prescribed stops), so
the tests can compute the expected metrics independently of hls_tools.metrics.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, Optional, Sequence, Tuple

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from hls_controller.controller_state import FIELDS, LABEL

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


@dataclass
class Run:
    """Sampled signals of one synthetic run (all on ``time_s``)."""

    time_s: np.ndarray
    reference_m: np.ndarray
    position_m: np.ndarray
    velocity_m_s: np.ndarray
    current_a: np.ndarray


def second_order_step(
    zeta: float,
    omega_n: float,
    size_m: float,
    t0: float,
    dt: float,
    duration_s: float,
    initial_m: float = 0.0,
) -> Run:
    """Underdamped second-order response to a step of ``size_m`` at ``t0`` (analytic)."""
    t = np.arange(int(round(duration_s / dt)) + 1) * dt
    tau = np.clip(t - t0, 0.0, None)
    wd = omega_n * math.sqrt(1.0 - zeta**2)
    decay = np.exp(-zeta * omega_n * tau)
    unit = 1.0 - decay * (np.cos(wd * tau) + zeta / math.sqrt(1.0 - zeta**2) * np.sin(wd * tau))
    unit_velocity = omega_n / math.sqrt(1.0 - zeta**2) * decay * np.sin(wd * tau)
    reference = np.where(t >= t0, initial_m + size_m, initial_m)
    position = initial_m + size_m * unit
    velocity = size_m * unit_velocity
    current = np.where(t >= t0, 0.5 * np.exp(-tau / 0.002), 0.0) + 0.01 * unit
    return Run(t, reference, position, velocity, current)


def ramp_with_stops(
    speed_m_s: float, t0: float, dt: float, duration_s: float, stops: Dict[float, float], lag_m: float = 0.0
) -> Run:
    """A ramp from ``t0`` followed by a table that moves at the ramp speed except during
    ``stops`` (``{stop_start_s: dwell_s}``), where its velocity is exactly 0; after a stop it
    catches up at twice the speed. ``lag_m`` is a constant following error."""
    n = int(round(duration_s / dt)) + 1
    t = np.arange(n) * dt
    reference = np.where(t >= t0, speed_m_s * (t - t0), 0.0)
    velocity = np.where(t >= t0, speed_m_s, 0.0)
    for start, dwell in stops.items():
        stuck = (t >= start) & (t < start + dwell)
        velocity[stuck] = 0.0
        catch = (t >= start + dwell) & (t < start + 2 * dwell)
        velocity[catch] = 2.0 * speed_m_s
    velocity[t < t0] = 0.0
    position = np.concatenate(([0.0], np.cumsum(0.5 * (velocity[1:] + velocity[:-1]) * dt)))
    position = np.where(t >= t0, position - lag_m, 0.0)
    current = np.where(t >= t0, 0.05, 0.0)
    return Run(t, reference, position, velocity, current)


def _stamp(seconds: float):
    sec = int(math.floor(seconds))
    return TYPESTORE.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=int(round((seconds - sec) * 1e9)))


def _joint_state(t: float, position: float, velocity: float, effort: float):
    T = TYPESTORE.types
    header = T["std_msgs/msg/Header"](stamp=_stamp(t), frame_id="")
    return T["sensor_msgs/msg/JointState"](
        header=header,
        name=["ballscrew"],
        position=np.array([position]),
        velocity=np.array([velocity]),
        effort=np.array([effort]),
    )


def _float64(value: float):
    return TYPESTORE.types["std_msgs/msg/Float64"](data=float(value))


def _controller_state(t: float, reference: float, position: float, current: float, revision: int):
    T = TYPESTORE.types
    row = {name: 0.0 for name in FIELDS}
    row.update(
        stamp_s=t,
        reference_m=reference,
        position_error_m=reference - position,
        command_unsaturated_a=current,
        command_a=current,
        design_revision=float(revision),
    )
    layout = T["std_msgs/msg/MultiArrayLayout"](
        dim=[T["std_msgs/msg/MultiArrayDimension"](label=LABEL, size=len(FIELDS), stride=len(FIELDS))],
        data_offset=0,
    )
    return T["std_msgs/msg/Float64MultiArray"](layout=layout, data=np.array([row[n] for n in FIELDS]))


def write_run_bag(
    path: Path,
    run: Run,
    *,
    preset: Optional[str] = "case2",
    design_revision: int = 1,
    encoder_resolution_m: float = 1e-7,
    with_controller_state: bool = True,
    later_designs: Sequence[Tuple[float, str, int]] = (),
    with_inputs: bool = False,
) -> Path:
    """Write ``run`` as the graph would record it: true state, encoder, current, reference,
    controller state, the design JSON (latched, once) and /clock. Timestamps: sim time.

    ``later_designs``: ``(time_s, preset, revision)`` of designs published during the run;
    controller-state rows from ``time_s`` on carry ``revision`` (an interactive run).
    ``with_inputs``: each design document carries ``inputs``, the flat design parameters
    of its preset (as the design node's do), from which the report rebuilds the design."""
    writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    conns = {}
    for topic, msgtype in (
        ("/hls/design", "std_msgs/msg/String"),
        ("/clock", "rosgraph_msgs/msg/Clock"),
        ("/ballscrew/true_state", "sensor_msgs/msg/JointState"),
        ("/ballscrew/joint_states", "sensor_msgs/msg/JointState"),
        ("/ballscrew/current_command", "std_msgs/msg/Float64"),
        ("/ballscrew/reference", "std_msgs/msg/Float64"),
        ("/ballscrew/controller_state", "std_msgs/msg/Float64MultiArray"),
    ):
        if topic == "/ballscrew/controller_state" and not with_controller_state:
            continue
        conns[topic] = writer.add_connection(topic, msgtype, typestore=TYPESTORE)

    def put(topic, t, msg):
        writer.write(conns[topic], int(round(t * 1e9)), TYPESTORE.serialize_cdr(msg, conns[topic].msgtype))

    def put_design(t, name, revision):
        design = {
            "weight": {"preset": name, "numerator": [10.0], "denominator": [1.0, 0.0]},
            "gamma": 2.5,
            "design_revision": revision,
        }
        if with_inputs:
            design["inputs"] = {"weight.preset": name}
        put("/hls/design", t, TYPESTORE.types["std_msgs/msg/String"](data=json.dumps(design)))

    if preset is not None:
        put_design(0.0, preset, design_revision)
    pending = sorted(later_designs)
    encoder = np.round(run.position_m / encoder_resolution_m) * encoder_resolution_m
    for k, t in enumerate(run.time_s):
        t = float(t)
        while pending and pending[0][0] <= t + 1e-12:
            _, name, design_revision = pending.pop(0)
            put_design(t, name, design_revision)
        put("/clock", t, TYPESTORE.types["rosgraph_msgs/msg/Clock"](clock=_stamp(t)))
        put("/ballscrew/true_state", t, _joint_state(t, run.position_m[k], run.velocity_m_s[k], 0.0))
        put("/ballscrew/joint_states", t, _joint_state(t, encoder[k], run.velocity_m_s[k], 0.0))
        put("/ballscrew/reference", t, _float64(run.reference_m[k]))
        put("/ballscrew/current_command", t, _float64(run.current_a[k]))
        if with_controller_state:
            put(
                "/ballscrew/controller_state",
                t,
                _controller_state(
                    t, run.reference_m[k], run.position_m[k], run.current_a[k], design_revision
                ),
            )
    writer.close()
    return path
