"""QoS of the closed-loop topics, shared by the simulator and the controller.

Publishers are always reliable, so a recorder receives every sample. Their history is
deep in lockstep (:data:`DATA_QOS`) and shallower in real time (:data:`REALTIME_DATA_QOS`).
The loop's own subscriptions change with ``loop_qos``:

* lockstep: reliable, deep, because every measurement and command is one step of the run;
* real time: best effort, depth 1 (:data:`LATEST_QOS`). Under packet loss a reliable
  subscription gets the lost sample repaired ~100 ms later, holds the samples behind it
  until then, and delivers them all at once; the loop then answers stale measurements
  and applies stale commands. With depth 1 a late sample is skipped and the newest one
  answered.
"""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ballscrew_sim.realtime import LOOP_QOS_CHOICES

__all__ = ["DATA_QOS", "REALTIME_DATA_QOS", "LATEST_QOS", "loop_publisher_qos",
           "loop_subscription_qos"]

# Reliable, KEEP_LAST 10000 (1 s at 10 kHz): a lagging subscriber (the recorder) may fall
# that far behind before a sample is overwritten. KEEP_ALL would block the publisher instead,
# and a publish that blocks past Fast DDS's max_blocking_time fails and stops the node.
DATA_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10000,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
# Real time: reliable, KEEP_LAST 1000 (1 s at 1 kHz). With 10000 samples of history the
# loop stalled ~3 ms every 3 s, Fast DDS's default heartbeat period (we infer: the writer
# handling the readers' acknowledgements over its history), and missed 2-3 periods each
# time (bench realtime, 25 s: 48 unanswered periods at depth 10000, none at depth 100).
REALTIME_DATA_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                               reliability=ReliabilityPolicy.RELIABLE,
                               durability=DurabilityPolicy.VOLATILE)
LATEST_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                        reliability=ReliabilityPolicy.BEST_EFFORT,
                        durability=DurabilityPolicy.VOLATILE)


def loop_subscription_qos(loop_qos: str, lockstep: bool) -> QoSProfile:
    """QoS of a closed-loop subscription for a ``loop_qos`` value.

    Parameters
    ----------
    loop_qos : {'auto', 'reliable', 'latest'}
    lockstep : bool
        The loop runs in lockstep (the simulator's mode, or ``use_sim_time`` for the controller).
    """
    if loop_qos not in LOOP_QOS_CHOICES:
        raise ValueError(f"loop_qos must be one of {LOOP_QOS_CHOICES}, got {loop_qos!r}")
    if loop_qos == "latest" or (loop_qos == "auto" and not lockstep):
        return LATEST_QOS
    return DATA_QOS


def loop_publisher_qos(lockstep: bool) -> QoSProfile:
    """QoS of a closed-loop publisher: :data:`DATA_QOS` in lockstep, :data:`REALTIME_DATA_QOS` else."""
    return DATA_QOS if lockstep else REALTIME_DATA_QOS
