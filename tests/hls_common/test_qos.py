"""QoS of the loop topics (``hls_common.qos``): reliable in lockstep, newest-only in real time."""

from __future__ import annotations

import pytest
from rclpy.qos import HistoryPolicy, ReliabilityPolicy

from hls_common.qos import DATA_QOS, LATEST_QOS, REALTIME_DATA_QOS, loop_publisher_qos, loop_subscription_qos

pytestmark = pytest.mark.ros


@pytest.mark.parametrize(
    "loop_qos, lockstep, expected",
    [
        ("auto", True, DATA_QOS),
        ("auto", False, LATEST_QOS),
        ("reliable", False, DATA_QOS),
        ("latest", True, LATEST_QOS),
    ],
)
def test_subscription_qos_follows_loop_qos_and_mode(loop_qos, lockstep, expected):
    assert loop_subscription_qos(loop_qos, lockstep) is expected


def test_latest_is_best_effort_depth_one():
    assert LATEST_QOS.reliability == ReliabilityPolicy.BEST_EFFORT
    assert LATEST_QOS.history == HistoryPolicy.KEEP_LAST and LATEST_QOS.depth == 1


def test_publishers_stay_reliable_and_real_time_keeps_a_short_history():
    for qos in (loop_publisher_qos(True), loop_publisher_qos(False)):
        assert qos.reliability == ReliabilityPolicy.RELIABLE
    assert loop_publisher_qos(True).depth == 10000
    assert loop_publisher_qos(False) is REALTIME_DATA_QOS and REALTIME_DATA_QOS.depth < 1000


def test_unknown_loop_qos_is_named():
    with pytest.raises(ValueError, match="loop_qos"):
        loop_subscription_qos("fast", True)
