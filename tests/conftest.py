"""Test-wide isolation: every pytest run gets its own DDS domain on loopback only.

The environment is set at import time, before any test module imports rclpy, so that
rclpy contexts and every node process started by a test inherit the same isolated domain.
"""

from __future__ import annotations

import os

# Domains 1..101 are valid on Linux with the default port mapping. A run derives its base
# domain from its pid, so that concurrent pytest runs on the same machine do not see each
# other, and passes it to its pytest-xdist workers (they inherit the environment); worker gwN
# takes base + 3 N, leaving the domain above its own to tests that start a second graph (the
# demo runs two at a time in ROS_DOMAIN_ID and ROS_DOMAIN_ID + 1).
DOMAINS_PER_WORKER = 3
os.environ.setdefault("HLS_TEST_DOMAIN_ID", str(1 + os.getpid() % 90))
_worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
_worker_index = int(_worker[2:]) if _worker[2:].isdigit() else 0
os.environ["ROS_DOMAIN_ID"] = str(
    1 + (int(os.environ["HLS_TEST_DOMAIN_ID"]) - 1 + DOMAINS_PER_WORKER * _worker_index) % 99
)
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
# Synchronous publication puts a sample on the wire inside publish(): a process killed right
# after publishing has still delivered it (with the asynchronous default it dies queued).
os.environ.setdefault("RMW_FASTRTPS_PUBLICATION_MODE", "SYNCHRONOUS")
os.environ.setdefault("PYTHONUNBUFFERED", "1")
os.environ.setdefault("MPLBACKEND", "Agg")

pytest_plugins = ["tests.ros_harness"]
