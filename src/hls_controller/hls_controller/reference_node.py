"""``reference_node``: publishes a reference profile for the controller.

Thin shell around :class:`hls_controller.references.ReferenceProfile`, with two outputs:

* ``output: trajectory`` (default): the whole profile once, at start-up and after every
  accepted parameter change, as a trajectory_msgs/JointTrajectory on
  ``/ballscrew/reference_trajectory`` (joint ``ballscrew``, transient local depth 1, so a
  controller started later still gets it). ``header.stamp`` is 0 and the point times are
  absolute sim time (:func:`hls_controller.references.trajectory_points`). The controller
  evaluates it at each measurement stamp, so in lockstep the reference of every step is
  r(t_k) whatever the process scheduling.
* ``output: stream``: with ``publish_period_s: 0`` it publishes r(t) on
  ``/ballscrew/reference`` on every ``/clock`` tick, evaluating the profile at the tick's
  time (lockstep sim time); with a period > 0 it uses a timer on the node clock (sim time
  when ``use_sim_time`` is set). It publishes ``/ballscrew/reference_velocity`` too for the
  ramp, sine and trapezoid profiles (never for a step).

With ``trajectory`` the node still subscribes to ``/clock`` and advertises (without
writing) ``/ballscrew/reference`` and ``/ballscrew/reference_velocity``: the graph
readiness checks of ``hls run`` name those links. The controller does not depend on this
node: any publisher of either interface will do.

A profile change through the parameters is validated as a whole and refused with the
parameter named (the old profile stays); an accepted change applies from the next tick.

With ``move_to.enabled`` (the default, read at start-up) the node also serves the
``move_to`` action (hls_interfaces/action/MoveTo) for goals from other nodes: each goal's
profile is published as a trajectory, as above (:mod:`hls_controller.move_to_server`). The
node's own profile, published after a parameter change, preempts a goal.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any, List, Optional, Union

from builtin_interfaces.msg import Duration
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.subscription import Subscription
from rclpy.timer import Timer
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from hls_common import topics
from hls_common.errors import HlsError
from hls_common.node_main import refuse_unknown_overrides
from hls_common.parameters import declare_parameters, parameter_comments
from hls_common.qos import DATA_QOS, LATCHED_QOS, REFERENCE_QOS
from hls_common.stamps import stamp_to_s
from hls_common.topics import JOINT_NAME

from .controller_config import (
    REFERENCE_NODE_NAME,
    REFERENCE_RANGES,
    ReferenceNodeConfig,
    default_params,
    default_params_path,
)
from .errors import ControllerError
from .references import trajectory_points

if TYPE_CHECKING:  # imported when MoveTo is enabled (it needs the action types)
    from .move_to_server import MoveToServer

__all__ = ["ReferenceNode", "main"]


class ReferenceNode(Node):
    """The reference node (see the module docstring).

    Parameters
    ----------
    params_file : str or Path, optional
        Params file giving the declared defaults (default ``config/reference_node.yaml``).
    node_name : str
        Default ``reference_node``.
    **node_kwargs
        Passed to :class:`rclpy.node.Node`.

    Raises
    ------
    HlsError
        An invalid start-up parameter or params file (the message names it).
    """

    def __init__(
        self,
        params_file: Union[str, Path, None] = None,
        node_name: str = REFERENCE_NODE_NAME,
        **node_kwargs: Any,
    ) -> None:
        super().__init__(node_name, **{"namespace": topics.DEFAULT_NAMESPACE, **node_kwargs})
        defaults = default_params(REFERENCE_NODE_NAME, params_file)
        try:
            declare_parameters(
                self,
                defaults,
                comments=parameter_comments(default_params_path(REFERENCE_NODE_NAME)),
                ranges=REFERENCE_RANGES,
            )
        except HlsError:
            self.destroy_node()
            raise
        self._names = list(defaults)
        try:
            refuse_unknown_overrides(self)
            self._config = ReferenceNodeConfig.from_params(self._values())
        except HlsError:
            self.destroy_node()
            raise
        self._reference = Float64()
        # Latched, as set point publishers should be (hls_common.qos): a controller that
        # starts later still gets the last set point streamed.
        self._reference_pub = self.create_publisher(Float64, topics.REFERENCE, REFERENCE_QOS)
        self._trajectory_pub = self.create_publisher(
            JointTrajectory, topics.REFERENCE_TRAJECTORY, LATCHED_QOS
        )
        self._clock_sub: Optional[Subscription] = None
        self._timer: Optional[Timer] = None
        self.published = 0
        self.trajectories_published = 0
        self.ticks = 0
        self._schedule()
        if self._config.output == "trajectory":
            self.publish_trajectory()
        self._move_to: Optional[MoveToServer] = None
        if self._config.move_to.enabled:
            from .move_to_server import MoveToServer

            self._move_to = MoveToServer(
                self,
                lambda: self._config.move_to,
                lambda: self._config.output == "trajectory",
                lambda: self._config.trajectory_sample_period_s,
                self._trajectory_pub.publish,
            )
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._post_set_parameters)
        profile = self._config.profile
        self.get_logger().info(
            f"{profile.profile} reference from {profile.initial_position_m:g} m at "
            f"t = {profile.start_time_s:g} s, published " + self._output_text()
        )
        self._warn_travel()

    def _values(self):
        return {name: self.get_parameter(name).value for name in self._names}

    def _output_text(self) -> str:
        cfg = self._config
        if cfg.output == "trajectory":
            bound = cfg.profile.interpolation_error_bound_m(cfg.trajectory_sample_period_s)
            return f"once as a trajectory on {topics.REFERENCE_TRAJECTORY}" + (
                f" (curved parts every {cfg.trajectory_sample_period_s:g} s, interpolation "
                f"error <= {bound:.3g} m)"
                if bound > 0.0
                else ""
            )
        return "on every /clock tick" if cfg.publish_period_s == 0.0 else f"every {cfg.publish_period_s:g} s"

    def _warn_travel(self) -> None:
        cfg = self._config
        exit_time = cfg.profile.travel_exit_time_s(cfg.travel_min_m, cfg.travel_max_m)
        if math.isfinite(exit_time):
            self.get_logger().warning(
                f"the endless ramp leaves the travel at t = {exit_time:g} s; "
                + (
                    "the trajectory holds the travel limit from then on"
                    if cfg.output == "trajectory"
                    else "the controller will reject references from then on"
                )
                + " (set duration_s)"
            )

    def _schedule(self) -> None:
        if self._timer is not None:
            self.destroy_timer(self._timer)
            self._timer = None
        if self._config.output == "trajectory":
            # Published once; nothing to do per tick, so no 10 kHz /clock subscription.
            if self._clock_sub is not None:
                self.destroy_subscription(self._clock_sub)
                self._clock_sub = None
        elif self._config.publish_period_s == 0.0:
            if self._clock_sub is None:
                self._clock_sub = self.create_subscription(Clock, topics.CLOCK, self._on_clock, DATA_QOS)
        else:
            if self._clock_sub is not None:
                self.destroy_subscription(self._clock_sub)
                self._clock_sub = None
            self._timer = self.create_timer(self._config.publish_period_s, self._on_timer)

    def _on_set_parameters(self, parameters) -> SetParametersResult:
        merged = self._values()
        for parameter in parameters:
            if parameter.name in merged:
                merged[parameter.name] = parameter.value
        try:
            ReferenceNodeConfig.from_params(merged)
        except ControllerError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _post_set_parameters(self, parameters) -> None:
        old = self._config
        self._config = ReferenceNodeConfig.from_params(self._values())
        if (self._config.publish_period_s, self._config.output) != (old.publish_period_s, old.output):
            self._schedule()
        if self._config.output == "trajectory" and self._config != old:
            self.publish_trajectory()  # replaces the previous one (and any Float64 reference)
        self._warn_travel()

    # -- publishing ---------------------------------------------------------------------
    def _on_clock(self, msg: Clock) -> None:
        self.ticks += 1
        if self._config.output == "stream":
            self.publish_at(stamp_to_s(msg.clock.sec, msg.clock.nanosec))

    def trajectory_message(self) -> JointTrajectory:
        """The profile as one JointTrajectory (stamp 0: point times are absolute sim time)."""
        cfg = self._config
        points = trajectory_points(
            cfg.profile,
            cfg.travel_min_m,
            cfg.travel_max_m,
            cfg.trajectory_sample_period_s,
            cfg.trajectory_horizon_s,
        )
        if points.truncated:
            self.get_logger().warning(
                f"the endless sine is published for trajectory_horizon_s = "
                f"{cfg.trajectory_horizon_s:g} s after its start and held from then on "
                f"(set duration_s, a longer horizon, or output: stream)"
            )
        msg = JointTrajectory(joint_names=[JOINT_NAME])
        msg.points = [
            JointTrajectoryPoint(
                positions=[p],
                velocities=[v],
                time_from_start=Duration(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000),
            )
            for ns, p, v in zip(points.times_ns, points.positions_m, points.velocities_m_s)
        ]
        return msg

    def publish_trajectory(self) -> None:
        """Publish the whole profile once on /ballscrew/reference_trajectory (latched); it
        replaces a MoveTo goal's trajectory, and so preempts the goal."""
        msg = self.trajectory_message()
        move_to = getattr(self, "_move_to", None)  # None too while __init__ publishes
        if move_to is not None:
            move_to.preempt("preempted by the reference node's own profile (a parameter change)")
        self._trajectory_pub.publish(msg)
        self.trajectories_published += 1
        last = msg.points[-1].time_from_start
        self.get_logger().info(
            f"published a trajectory of {len(msg.points)} points, the last at "
            f"t = {stamp_to_s(last.sec, last.nanosec):.9g} s"
        )

    def destroy_node(self) -> None:
        """End a running MoveTo goal and remove its server before the node goes."""
        move_to = getattr(self, "_move_to", None)
        if move_to is not None:
            move_to.destroy()
            self._move_to = None
        super().destroy_node()

    def _on_timer(self) -> None:
        self.publish_at(self.get_clock().now().nanoseconds * 1e-9)

    def publish_at(self, t_s: float) -> None:
        """Publish r(t_s) as a Float64 position [m].

        A streamed reference carries no velocity: the velocity reference comes with a
        trajectory (``output: trajectory``), whose points hold both and cannot tear.
        """
        position, _velocity = self._config.profile.evaluate(t_s)
        self._reference.data = position
        self._reference_pub.publish(self._reference)
        self.published += 1


#: ``reference_node --help``'s description.
DESCRIPTION = (
    "Step, ramp, sine and trapezoid position references, in sim time: once as a "
    "stamped trajectory on /ballscrew/reference_trajectory (output: trajectory, "
    "default; positions and velocities) or streamed as Float64 positions on "
    "/ballscrew/reference (output: stream). Topic names are relative to the node's "
    "namespace (default /ballscrew)."
)


def main(args: Optional[List[str]] = None) -> int:
    """Console script ``reference_node``; returns the exit status."""
    from hls_common.node_main import run_node

    return run_node(
        args,
        "reference_node",
        DESCRIPTION,
        "config/reference_node.yaml of hls_controller",
        ReferenceNode,
        (HlsError,),
        lambda node: "events",
    )


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
