"""Plumbing shared by every package of the suite, and nothing of any package's logic.

Plain modules (no ROS): :mod:`~hls_common.errors` (base errors), :mod:`~hls_common.params_file`
(the one params-file loader), :mod:`~hls_common.ament` (where a package's files are),
:mod:`~hls_common.realtime` (scheduling, heap freezing), :mod:`~hls_common.friction` (the one
Tustin/Stribeck friction law), :mod:`~hls_common.plant_constants` (the names of the table's
constants), :mod:`~hls_common.topics` (topic names).

ROS plumbing (imports rclpy): :mod:`~hls_common.qos`, :mod:`~hls_common.executors`,
:mod:`~hls_common.node_main`.

Nothing but :mod:`~hls_common.compiled_cache` is imported here, so ``import
hls_common.friction`` loads neither rclpy nor YAML; it points numba's cache at the directory
of the kernels' current sources before any kernel module is imported.
"""

from .compiled_cache import use_versioned_cache

use_versioned_cache()
