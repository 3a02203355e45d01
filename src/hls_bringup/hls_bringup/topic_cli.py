"""``hls topic list|echo|pub``: the graph's topics from a machine without ros2cli.

The recipes of the docs use ``ros2 topic``; ros2cli is not on PyPI, so the project's
virtual environment has these three verbs instead, with the same arguments where they
overlap::

    hls topic list [-t]
    hls topic echo /ballscrew/controller_state [--once | -n N] [--field reference_m]
    hls topic pub /ballscrew/reference std_msgs/msg/Float64 "{data: 0.051}" [--once]

``echo`` prints each message as a YAML document (``---`` between them), ``pub`` fills the
message from YAML (:mod:`hls_bringup.message_text`). Quality of service: ``echo`` reads best
effort (it hears reliable and best-effort publishers alike) and ``--latched`` reads the last
sample of a transient-local publisher (``reference_trajectory``); ``pub`` writes reliable,
and ``--latched`` transient local, depth 1 (the controller takes both on ``reference``).
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any, List, Optional

import yaml

from hls_common.errors import ParameterError
from hls_common.params_file import parse_ros_value

from .cli_node import CliNode, run_verb
from .message_text import fill_message, message_class, message_to_data, yaml_text

__all__ = ["main"]


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hls topic", description=__doc__.split("\n\n")[0])
    verbs = parser.add_subparsers(dest="verb", required=True)
    listing = verbs.add_parser("list", help="the topics on the graph")
    listing.add_argument("-t", "--show-types", action="store_true", help="with their types")
    listing.add_argument(
        "--wait", type=float, default=1.5, metavar="S", help="discovery time before listing [s] (default 1.5)"
    )
    echo = verbs.add_parser("echo", help="print the messages on a topic as YAML")
    echo.add_argument("topic")
    echo.add_argument("type", nargs="?", help="package/msg/Type (default: from the graph)")
    echo.add_argument("--once", action="store_true", help="one message, then exit")
    echo.add_argument(
        "-n",
        "--count",
        type=int,
        default=0,
        metavar="N",
        help="exit after N messages (default: until Ctrl-C)",
    )
    echo.add_argument(
        "--field", default="", metavar="NAME", help="print only this field (dotted for nested: header.stamp)"
    )
    echo.add_argument(
        "--latched", action="store_true", help="read transient local (the last sample of a latched publisher)"
    )
    echo.add_argument(
        "--timeout",
        type=float,
        default=0.0,
        metavar="S",
        help="exit 1 when no message came within S seconds (default: wait)",
    )
    pub = verbs.add_parser("pub", help="publish a message filled from YAML")
    pub.add_argument("topic")
    pub.add_argument("type", help="package/msg/Type")
    pub.add_argument("values", nargs="?", default="{}", help="YAML mapping of field values")
    pub.add_argument("--once", action="store_true", help="publish once, then exit (default)")
    pub.add_argument(
        "-r",
        "--rate",
        type=float,
        default=0.0,
        metavar="HZ",
        help="publish at HZ until Ctrl-C or --times (default: once)",
    )
    pub.add_argument(
        "-t", "--times", type=int, default=0, metavar="N", help="with --rate: exit after N messages"
    )
    pub.add_argument("--latched", action="store_true", help="transient local, depth 1")
    pub.add_argument(
        "--wait-matched",
        type=float,
        default=5.0,
        metavar="S",
        help="wait up to S seconds for a subscriber before the first message (default 5; 0: do not wait)",
    )
    return parser


def _list(graph: CliNode, args) -> int:
    graph.spin_for(args.wait)
    for name, types in sorted(graph.node.get_topic_names_and_types()):
        print(f"{name} [{', '.join(types)}]" if args.show_types else name)
    return 0


def _field(data: Any, dotted: str) -> Any:
    for part in dotted.split("."):
        if not isinstance(data, dict) or part not in data:
            raise ParameterError("--field", f"{dotted!r} is not a field of the message")
        data = data[part]
    return data


def _echo(graph: CliNode, args) -> int:
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    topic = graph.node.resolve_topic_name(args.topic)
    type_name = args.type
    if type_name is None:
        found = graph.spin_for(
            5.0, lambda: any(name == topic for name, _ in graph.node.get_topic_names_and_types())
        )
        types = dict(graph.node.get_topic_names_and_types()).get(topic, [])
        if not found or not types:
            raise ParameterError("topic", f"{topic} is not on the graph (give its type to wait for it)")
        type_name = types[0]
    cls = message_class(type_name)
    qos = (
        QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
        )
        if args.latched
        else QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
    )
    wanted = 1 if args.once else args.count
    received: List[Any] = []

    def on_message(message) -> None:
        if wanted and len(received) >= wanted:
            return
        received.append(message)
        data = message_to_data(message)
        if args.field:
            data = _field(data, args.field)
        text = yaml_text(data)
        print(text if args.field or len(received) == 1 else f"---\n{text}", flush=True)

    graph.node.create_subscription(cls, topic, on_message, qos)
    started = time.monotonic()
    while not (wanted and len(received) >= wanted):
        graph.executor.spin_once(timeout_sec=0.1)
        if args.timeout and not received and time.monotonic() - started > args.timeout:
            print(f"hls topic echo: no message on {topic} within {args.timeout:g} s", file=sys.stderr)
            return 1
    return 0


def _pub(graph: CliNode, args) -> int:
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    cls = message_class(args.type)
    try:
        values = parse_ros_value(args.values) if args.values.strip() else {}
    except yaml.YAMLError as exc:
        raise ParameterError("values", f"{args.values!r} is not valid YAML ({exc})") from None
    message = fill_message(cls(), values or {})
    if args.rate < 0 or args.times < 0 or args.wait_matched < 0:
        raise ParameterError(
            "--rate" if args.rate < 0 else "--times" if args.times < 0 else "--wait-matched", "must be >= 0"
        )
    qos = (
        QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
        )
        if args.latched
        else QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    )
    publisher = graph.node.create_publisher(cls, args.topic, qos)
    topic = publisher.topic_name
    if args.wait_matched and not graph.spin_for(
        args.wait_matched, lambda: publisher.get_subscription_count() > 0
    ):
        print(
            f"hls topic pub: no subscriber on {topic} after {args.wait_matched:g} s; publishing anyway",
            file=sys.stderr,
        )
    once = args.once or not args.rate
    sent = 0
    while True:
        publisher.publish(message)
        sent += 1
        print(f"publishing #{sent}: {yaml_text(message_to_data(message), flow=True)}", flush=True)
        if once or (args.times and sent >= args.times):
            break
        graph.spin_for(1.0 / args.rate)
    graph.spin_for(0.5 if not args.latched else 1.0)  # let a reliable reader take it
    return 0


def main(argv: Optional[List[str]] = None) -> int:
    args = _parser().parse_args(argv)
    verb = {"list": _list, "echo": _echo, "pub": _pub}[args.verb]
    # Ctrl-C is how an echo or a repeated pub ends: a normal end.
    return run_verb(f"hls topic {args.verb}", lambda cli: verb(cli, args), interrupted=0)


if __name__ == "__main__":
    sys.exit(main())
