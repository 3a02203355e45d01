"""Test-wide isolation: every pytest run gets its own DDS domain on loopback only.

The environment is set at import time, before any test module imports rclpy, so that
rclpy contexts and every node process started by a test inherit the same isolated domain.
"""
from __future__ import annotations

import os

# Domains 1..100 are valid on Linux with the default port mapping. Derive one from the
# pid so that concurrent pytest runs on the same machine do not see each other.
os.environ["ROS_DOMAIN_ID"] = os.environ.get("HLS_TEST_DOMAIN_ID") or str(1 + os.getpid() % 100)
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
# Synchronous publication puts a sample on the wire inside publish(): a process killed right
# after publishing has still delivered it (with the asynchronous default it dies queued).
os.environ.setdefault("RMW_FASTRTPS_PUBLICATION_MODE", "SYNCHRONOUS")
os.environ.setdefault("PYTHONUNBUFFERED", "1")
os.environ.setdefault("MPLBACKEND", "Agg")

pytest_plugins = ["tests.ros_harness"]
