"""rosbag2 bags of the ball-screw graph: writing, recovery and reading, with rosbags alone.

One module per job, as in rosbags' own ``rosbag2`` package:

* :mod:`~hls_tools.bag.definitions`: message definitions and type hashes of connections;
* :mod:`~hls_tools.bag.writer`: :class:`BagWriter` (MCAP, metadata v9, early chunks);
* :mod:`~hls_tools.bag.recovery`: :func:`recover_bag` for a bag whose writer was killed;
* :mod:`~hls_tools.bag.reader`: :func:`read_bag` and friends (:func:`read_loop_samples`
  for a drive loop's periods), the suite's one bag reader;
* :mod:`~hls_tools.bag.records`: the design and controller records, typed and JSON.

Nothing here imports ``rclpy``; reports and analysis run on a machine without ROS.
"""

from .definitions import MessageDefinitionInfo, jazzy_typestore, message_definition
from .errors import RECOVER_HINT, BagDiskFull, BagError
from .reader import (
    LOOP_SAMPLE_COLUMNS,
    BagData,
    BagMetadata,
    ControllerStateSeries,
    JointStateSeries,
    LoopSamplesData,
    ScalarSeries,
    bag_namespaces,
    read_bag,
    read_bag_metadata,
    read_drive_states,
    read_joint_states,
    read_loop_samples,
    read_records,
    read_string_topic,
)
from .recovery import RecoveryReport, recover_bag
from .writer import (
    DEFAULT_CHUNK_SIZE_BYTES,
    MAX_CHUNK_SIZE_BYTES,
    MIN_CHUNK_SIZE_BYTES,
    BagWriter,
    free_bytes,
    reserve_bytes,
)

__all__ = [
    "BagError",
    "BagDiskFull",
    "RECOVER_HINT",
    "BagWriter",
    "free_bytes",
    "reserve_bytes",
    "MessageDefinitionInfo",
    "RecoveryReport",
    "BagMetadata",
    "JointStateSeries",
    "ScalarSeries",
    "ControllerStateSeries",
    "BagData",
    "jazzy_typestore",
    "message_definition",
    "recover_bag",
    "read_bag_metadata",
    "read_bag",
    "read_joint_states",
    "read_string_topic",
    "read_records",
    "bag_namespaces",
    "LoopSamplesData",
    "LOOP_SAMPLE_COLUMNS",
    "read_loop_samples",
    "read_drive_states",
    "DEFAULT_CHUNK_SIZE_BYTES",
    "MAX_CHUNK_SIZE_BYTES",
    "MIN_CHUNK_SIZE_BYTES",
]
