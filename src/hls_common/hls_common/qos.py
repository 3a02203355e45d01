"""QoS profiles of the suite: the closed-loop topics, shared by the simulator and the
controller, and the latched topics (one message in force: a trajectory, a design, a record).

Publishers are always reliable, so a recorder receives every sample. Their history is
deep in lockstep (:data:`DATA_QOS`) and shallow in real time (:data:`REALTIME_DATA_QOS`).
The loop's own subscriptions change with ``loop_qos``:

* lockstep: reliable, deep, because every measurement and command is one step of the run;
* real time: best effort, depth 1 (:data:`LATEST_QOS`). Under packet loss a reliable
  subscription gets the lost sample repaired ~100 ms later, holds the samples behind it
  until then, and delivers them all at once; the loop then answers stale measurements
  and applies stale commands. With depth 1 a late sample is skipped and the newest one
  answered.

Streamed set points (``reference``, std_msgs/Float64, any node -> controller): a set point
published before the controller's subscription matched reaches it only if both sides are
TRANSIENT_LOCAL (the publisher keeps its last sample for late joiners), and a TRANSIENT_LOCAL
subscription matches no VOLATILE publisher. So the controller subscribes with both
(:mod:`hls_controller.set_point_subscription`): a publisher with :data:`REFERENCE_QOS`
(reliable, transient local, depth 1; what ``ros2 topic pub`` offers by default) has its
last set point delivered to a controller that starts, or restarts, after it published; a
VOLATILE publisher (rclpy's default) still works, but must wait until the controller is
matched (``publisher.get_subscription_count() > 0``) before its first set point, or that
one is lost.
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from .realtime import LOOP_QOS_CHOICES

__all__ = [
    "DATA_QOS",
    "REALTIME_DATA_QOS",
    "LATEST_QOS",
    "LATCHED_QOS",
    "REFERENCE_QOS",
    "loop_publisher_qos",
    "loop_subscription_qos",
]


def _keep_last(
    depth: int, reliability: ReliabilityPolicy, durability: DurabilityPolicy = DurabilityPolicy.VOLATILE
) -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=reliability, durability=durability
    )


# Reliable, KEEP_LAST 10000 (1 s at 10 kHz): a lagging subscriber (the recorder) may fall
# that far behind before a sample is overwritten. KEEP_ALL would block the publisher instead,
# and a publish that blocks past Fast DDS's max_blocking_time fails and stops the node.
DATA_QOS = _keep_last(10000, ReliabilityPolicy.RELIABLE)
# Real time: reliable, KEEP_LAST 100 (0.1 s at 1 kHz). The time a reliable Fast DDS writer
# holds its publishing thread grows with its history: at 1 kHz with the recorder and
# SCHED_FIFO, depth 10000 stalled the loop ~3 ms every 3 s (Fast DDS's heartbeat period),
# depth 3000 cost 65 unanswered periods in 20 s, depth 1000 stalled it every second, and
# depth 100 cost 1 (bench realtime, 20 s runs). The price: a recorder that falls more than
# 0.1 s behind loses samples, so give it a realtime_priority too on a busy machine.
REALTIME_DATA_QOS = _keep_last(100, ReliabilityPolicy.RELIABLE)
LATEST_QOS = _keep_last(1, ReliabilityPolicy.BEST_EFFORT)
# One message in force for a whole run (a reference trajectory, the design, the controller
# record): latched, so that a node started after the publisher still receives it.
LATCHED_QOS = _keep_last(1, ReliabilityPolicy.RELIABLE, DurabilityPolicy.TRANSIENT_LOCAL)
# Streamed set points: the last one in force, kept for a controller that joins late (module
# docstring). The same profile as LATCHED_QOS, named for what a set point publisher uses.
REFERENCE_QOS = LATCHED_QOS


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
