"""Send three MoveTo goals to an axis, print the feedback, and check the results.

A running axis to move (any graph with a reference node; the ``hold`` scenario holds
mid-stroke until goals come)::

    .venv/bin/hls run --case case2 --scenario hold --out /tmp/hold &
    .venv/bin/python examples/move_to_client.py                  # axis /ballscrew
    .venv/bin/python examples/move_to_client.py --axis /x --targets 0.052 0.049 0.05

The client first waits for the server and for the axis's loop to run (a measurement on
``<axis>/controller_state``, its batches ``<axis>/controller_state_batch`` or
``<axis>/loop_samples``): a goal sent while the graph is still
starting would be aborted, "the loop is not running". Each goal goes to ``<axis>/move_to``
(hls_interfaces/action/MoveTo) with the server's
speed and acceleration limits and the action's default tolerance (1 um, held for 50 ms;
``--tolerance`` sets another). The client
prints a line when the state changes (moving, settling, in position) and every
``--print-every`` feedback messages, then the result. It exits 0 when every goal was reached
within its tolerance, 1 otherwise (the line of the goal says why), 2 when no server answers
or the loop does not run.
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import List, Optional

import rclpy
from rclpy.action import ActionClient
from rclpy.qos import qos_profile_sensor_data

from hls_interfaces.action import MoveTo
from hls_interfaces.msg import ControllerState, LoopSamples, ObservationBatch

OUTCOMES = {
    MoveTo.Result.REACHED: "reached",
    MoveTo.Result.TIMED_OUT: "timed out",
    MoveTo.Result.REFUSED: "refused",
    MoveTo.Result.ABORTED: "aborted",
    MoveTo.Result.CANCELED: "canceled",
}
STATES = {
    MoveTo.Feedback.MOVING: "moving",
    MoveTo.Feedback.SETTLING: "settling",
    MoveTo.Feedback.IN_POSITION: "in position",
}


def spin_until(node, future, timeout_s: float) -> bool:
    """Spin ``node`` until ``future`` is done or ``timeout_s`` (wall clock) has passed."""
    deadline = time.monotonic() + timeout_s
    while not future.done() and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    return future.done()


def wait_for_loop(node, axis: str, timeout_s: float) -> bool:
    """Spin until the axis's controller publishes a measurement it answered, or ``timeout_s``."""
    seen = []
    subscriptions = [
        node.create_subscription(kind, f"{axis}/{topic}", seen.append, qos_profile_sensor_data)
        for kind, topic in (
            (ControllerState, "controller_state"),
            (ObservationBatch, "controller_state_batch"),  # observation_batch_steps > 1
            (LoopSamples, "loop_samples"),
        )
    ]
    deadline = time.monotonic() + timeout_s
    while not seen and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    for subscription in subscriptions:
        node.destroy_subscription(subscription)
    return bool(seen)


def move_to(
    node, client: ActionClient, target_m: float, tolerance_m: float, print_every: int, timeout_s: float
) -> Optional[MoveTo.Result]:
    """Send one goal, print its feedback and return its result (None: no answer in time)."""
    printed = {"state": None, "count": 0}

    def on_feedback(message) -> None:
        fb = message.feedback
        printed["count"] += 1
        if fb.state != printed["state"] or printed["count"] % print_every == 0:
            printed["state"] = fb.state
            print(
                f"  t = {fb.elapsed_s:7.4f} s  {STATES.get(fb.state, fb.state):<11}  "
                f"position {fb.position_m * 1e3:9.5f} mm  set point {fb.reference_m * 1e3:9.5f} "
                f"mm  error {fb.error_m * 1e6:+9.3f} um"
            )

    goal = MoveTo.Goal(target_position_m=target_m, tolerance_m=tolerance_m)
    sent = client.send_goal_async(goal, feedback_callback=on_feedback)
    if not spin_until(node, sent, timeout_s) or not sent.result().accepted:
        return None
    result = sent.result().get_result_async()
    if not spin_until(node, result, timeout_s):
        return None
    return result.result().result


def main(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--axis", default="/ballscrew", help="the axis namespace (default /ballscrew)")
    parser.add_argument(
        "--targets",
        type=float,
        nargs="+",
        default=[0.051, 0.0495, 0.05],
        metavar="M",
        help="goal positions [m] (default 0.051 0.0495 0.05)",
    )
    parser.add_argument(
        "--tolerance",
        type=float,
        default=MoveTo.Goal().tolerance_m,
        metavar="M",
        help="in position within this [m] (default: the action's, 1e-6)",
    )
    parser.add_argument(
        "--print-every",
        type=int,
        default=10,
        metavar="N",
        help="print every N-th feedback message besides state changes",
    )
    parser.add_argument(
        "--timeout",
        type=float,
        default=120.0,
        metavar="S",
        help="wall-clock time to wait for the server and for each result [s]",
    )
    args = parser.parse_args(argv)
    rclpy.init()
    node = rclpy.create_node("move_to_client")
    client = ActionClient(node, MoveTo, f"{args.axis.rstrip('/')}/move_to")
    try:
        deadline = time.monotonic() + args.timeout
        while not client.server_is_ready() and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
        if not client.server_is_ready():
            print(f"no MoveTo server at {args.axis}/move_to within {args.timeout:g} s", file=sys.stderr)
            return 2
        if not wait_for_loop(node, args.axis.rstrip("/"), max(deadline - time.monotonic(), 1.0)):
            print(
                f"the loop of {args.axis} does not run (no measurement on controller_state, "
                f"controller_state_batch or loop_samples within {args.timeout:g} s)",
                file=sys.stderr,
            )
            return 2
        failures = 0
        for target in args.targets:
            print(f"goal: move to {target * 1e3:.4f} mm")
            result = move_to(node, client, target, args.tolerance, args.print_every, args.timeout)
            if result is None:
                print(f"  no result within {args.timeout:g} s")
                failures += 1
                continue
            ok = result.outcome == MoveTo.Result.REACHED and abs(result.final_error_m) <= args.tolerance
            failures += not ok
            print(
                f"  result: {OUTCOMES.get(result.outcome, result.outcome)} after "
                f"{result.elapsed_s:.4f} s, final error {result.final_error_m * 1e6:+.3f} um "
                f"({result.message}): {'ok' if ok else 'NOT REACHED'}"
            )
        print(f"{len(args.targets) - failures} of {len(args.targets)} goals reached")
        return 1 if failures else 0
    finally:
        client.destroy()
        node.destroy_node()
        rclpy.shutdown()


if __name__ == "__main__":
    sys.exit(main())
