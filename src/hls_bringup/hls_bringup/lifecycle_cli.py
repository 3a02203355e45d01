"""``hls lifecycle get|set``: drive a managed node by hand from a machine without ros2cli.

The same verbs and arguments as ``ros2 lifecycle``, over the node's own lifecycle services
(``<node>/get_state``, ``<node>/change_state``)::

    hls lifecycle get /ballscrew/ballscrew_sim
    hls lifecycle set /ballscrew/ballscrew_sim configure
    hls lifecycle set /ballscrew/hls_controller deactivate

A transition is named by its label (``configure``, ``activate``, ``deactivate``,
``cleanup``, ``shutdown``). One the node's state has not got is refused by the node: the
command exits 1 and says so; the node goes on in its state.
"""

from __future__ import annotations

import argparse
import sys
from typing import List, Optional

from hls_common.errors import ParameterError

from .cli_node import CliNode, verb_main, verb_parser

__all__ = ["main"]

#: The transitions a user asks for by label (lifecycle_msgs/Transition ids).
TRANSITIONS = {"configure": 1, "cleanup": 2, "activate": 3, "deactivate": 4, "shutdown": 5}


def _parser() -> argparse.ArgumentParser:
    return verb_parser(
        "hls lifecycle",
        __doc__,
        {
            "get": ("the node's state", {"node": None}),
            "set": ("trigger a transition", {"node": None, "transition": " | ".join(TRANSITIONS)}),
        },
    )


def _call(cli: CliNode, service_type, name: str, request, timeout_s: float):
    client = cli.node.create_client(service_type, name)
    cli.wait_for(f"{name} (a managed node's service)", client.service_is_ready, timeout_s)
    return cli.answer(name, client.call_async(request), timeout_s)


def _run(cli: CliNode, args) -> int:
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState, GetState

    node = args.node.rstrip("/")
    if args.verb == "set":
        if args.transition not in TRANSITIONS:
            raise ParameterError(
                "transition", f"expects one of {', '.join(TRANSITIONS)}, got {args.transition!r}"
            )
        answer = _call(
            cli,
            ChangeState,
            f"{node}/change_state",
            ChangeState.Request(transition=Transition(id=TRANSITIONS[args.transition])),
            args.timeout,
        )
        if not answer.success:
            print(f"Transitioning failed: {node} refused {args.transition} in its state", file=sys.stderr)
            return 1
        print("Transitioning successful")
        return 0
    state = _call(cli, GetState, f"{node}/get_state", GetState.Request(), args.timeout)
    print(f"{state.current_state.label} [{state.current_state.id}]")
    return 0


def main(argv: Optional[List[str]] = None) -> int:
    return verb_main("hls lifecycle", _parser(), argv, _run)


if __name__ == "__main__":
    sys.exit(main())
