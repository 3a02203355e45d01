"""Read the simulator's JointState topics from a rosbag2 recording (rosbags, no ROS)."""
from __future__ import annotations

from pathlib import Path
from typing import Dict, Union

import numpy as np

from ballscrew_sim.errors import BallscrewSimError

__all__ = ["BagReadError", "read_joint_states"]


class BagReadError(BallscrewSimError):
    """The bag is missing, unreadable, or lacks the topic."""


def read_joint_states(bag_path: Union[str, Path], topic: str) -> Dict[str, np.ndarray]:
    """First-joint samples of a ``sensor_msgs/JointState`` topic, by header stamp.

    Parameters
    ----------
    bag_path : str or Path
        rosbag2 directory (any storage plugin rosbags reads).
    topic : str
        e.g. ``/ballscrew/joint_states`` or ``/ballscrew/true_state``.

    Returns
    -------
    dict of ndarray, each shape (N,)
        ``time_s`` (header stamp, the sim time of the sample), ``position_m``,
        ``velocity_m_s``, ``effort_n`` (NaN where a message has no such entry).
        Sorted by stamp; a sample re-published with the same stamp (a lockstep timeout
        re-sends the pending measurement) is kept once.
    """
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    bag_path = Path(bag_path)
    if not bag_path.exists():
        raise BagReadError(f"bag {bag_path} does not exist")
    stamps, columns = [], ([], [], [])
    try:
        reader_cm = AnyReader([bag_path], default_typestore=get_typestore(Stores.ROS2_JAZZY))
        with reader_cm as reader:
            connections = [c for c in reader.connections if c.topic == topic]
            if not connections:
                raise BagReadError(f"bag {bag_path} has no topic {topic!r} "
                                   f"(topics: {sorted({c.topic for c in reader.connections})})")
            for connection, _, rawdata in reader.messages(connections=connections):
                message = reader.deserialize(rawdata, connection.msgtype)
                if len(message.position) == 0:
                    continue
                stamp = message.header.stamp
                stamps.append(int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec))
                for column, field in zip(columns, (message.position, message.velocity, message.effort)):
                    column.append(float(field[0]) if len(field) else float("nan"))
    except BagReadError:
        raise
    except Exception as err:  # noqa: BLE001 - rosbags raises several unrelated types
        raise BagReadError(f"cannot read bag {bag_path}: {err}") from None
    stamps_ns = np.asarray(stamps, dtype=np.int64)
    order = np.argsort(stamps_ns, kind="stable")
    stamps_ns = stamps_ns[order]
    keep = np.concatenate(([True], np.diff(stamps_ns) != 0)) if stamps_ns.size else np.zeros(0, bool)
    result = {"time_s": stamps_ns[keep] * 1e-9}
    for name, column in zip(("position_m", "velocity_m_s", "effort_n"), columns):
        result[name] = np.asarray(column, dtype=np.float64)[order][keep]
    return result
