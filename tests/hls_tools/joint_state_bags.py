"""Write small rosbag2 recordings of JointState topics for the tests (rosbags only)."""

from __future__ import annotations

from pathlib import Path
from typing import Dict, Sequence

import numpy as np
from rosbags.rosbag2 import Writer
from rosbags.typesys import Stores, get_typestore


def write_joint_state_bag(path: Path, topics: Dict[str, Sequence[np.ndarray]]) -> Path:
    """``topics``: name -> (time_s, position, velocity, effort); one message per sample."""
    store = get_typestore(Stores.ROS2_JAZZY)
    JointState = store.types["sensor_msgs/msg/JointState"]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    with Writer(path, version=9) as writer:
        for topic, (time_s, position, velocity, effort) in topics.items():
            connection = writer.add_connection(topic, JointState.__msgtype__, typestore=store)
            for t, x, v, e in zip(time_s, position, velocity, effort):
                stamp_ns = int(round(t * 1e9))
                sec, nanosec = divmod(stamp_ns, 1_000_000_000)
                message = JointState(
                    header=Header(stamp=Time(sec=sec, nanosec=nanosec), frame_id=""),
                    name=["ballscrew"],
                    position=np.array([x]),
                    velocity=np.array([v]),
                    effort=np.array([e]),
                )
                writer.write(
                    connection, stamp_ns + 1000, store.serialize_cdr(message, JointState.__msgtype__)
                )
    return path
