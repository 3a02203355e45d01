"""The numeric core must not import rclpy (functional core, thin ROS shell)."""

from __future__ import annotations

import subprocess
import sys

import pytest

CORE_MODULES = [
    "ballscrew_sim",
    "ballscrew_sim.kernel",
    "ballscrew_sim.plant",
    "ballscrew_sim.openloop",
    "ballscrew_sim.spectrum",
    "ballscrew_sim.identification",
    "ballscrew_sim.simulator",
    "ballscrew_sim.params",
    "hls_tools.experiments",
    "hls_tools.bag",
    "hls_common.realtime",
]


@pytest.mark.slow
def test_core_modules_do_not_import_rclpy():
    code = (
        "import importlib, sys\n"
        f"for name in {CORE_MODULES!r}: importlib.import_module(name)\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rosidl_runtime_py'))\n"
        "print(bad); sys.exit(1 if bad else 0)\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr


def test_sim_node_does_import_rclpy():
    """Control for the test above: the check does see rclpy when it is imported."""
    code = "import sys, ballscrew_sim.sim_node; sys.exit(0 if 'rclpy' in sys.modules else 1)"
    assert subprocess.run([sys.executable, "-c", code], timeout=120).returncode == 0
