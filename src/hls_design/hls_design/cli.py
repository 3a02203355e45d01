"""``hls design``: run the design from a params file and print or export it.

    hls design [--params FILE.yaml] [--preset eq9|case1|case2] [--set NAME=VALUE ...]
               [--json] [--plots DIR]

The parameters are the package defaults (``config/design_node.yaml``), overridden by the
``design_node`` (or ``/**``) section of ``--params``, then ``--preset``, then ``--set``.
Exit status: 0 designed, 1 design refused (the message names the parameter), 2 usage.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any, Dict, List, Optional

import yaml

from hls_common.errors import ParameterError
from hls_common.params_file import load_ros_params, parse_ros_value

from .blas import limit_blas_threads
from .design import PARAMETER_NAMES, design_from_params
from .errors import DesignError
from .params import DESIGN_NODE_NAME, check_known, default_params
from .two_dof import DESIGN_PRESETS
from .weights import WEIGHT_PRESETS

__all__ = ["build_parser", "design_parameters", "main"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hls design",
        description="H-infinity loop-shaping (McFarlane-Glover) design of the ball-screw "
        "positioning controller.",
    )
    parser.add_argument(
        "--params",
        metavar="FILE.yaml",
        help="ROS 2 params file; its design_node (or /**) section overrides the package defaults",
    )
    parser.add_argument(
        "--preset",
        choices=sorted([*WEIGHT_PRESETS, *DESIGN_PRESETS]),
        help="weight preset (sets weight.preset), or a design preset "
        "(case2_2dof: Case 2 with the two-degree-of-freedom block on)",
    )
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="override one parameter, VALUE in YAML syntax "
        "(e.g. --set gamma_factor=1.2 --set q_sqrt=[4000,80])",
    )
    parser.add_argument(
        "--json", action="store_true", help="print the design as one JSON object instead of the summary"
    )
    parser.add_argument("--plots", metavar="DIR", help="write Fig. 6 / Fig. 7 / loop Bode PNGs into DIR")
    return parser


def _parse_override(text: str) -> tuple:
    name, sep, value = text.partition("=")
    if not sep or not name.strip():
        raise DesignError("--set", f"expects NAME=VALUE, got {text!r}")
    name = name.strip()
    check_known([name], PARAMETER_NAMES)
    try:
        return name, parse_ros_value(value)
    except yaml.YAMLError as exc:
        raise DesignError(name, f"value {value!r} is not valid YAML ({exc})") from exc


def _report_error(error: ParameterError, as_json: bool) -> None:
    if as_json:
        print(
            json.dumps(
                {"error": str(error), "parameter": error.parameter, "details": error.details}, default=str
            )
        )
    print(f"hls design: design refused: {error}", file=sys.stderr)


def design_parameters(args: argparse.Namespace) -> dict:
    """The design node's parameters of parsed arguments: the package defaults, ``--params``,
    ``--preset`` and the ``--set`` overrides, in that order.

    Raises
    ------
    ParameterError
        A params file, preset or override the design node refuses (naming it).
    """
    given: Dict[str, Any] = {}
    if args.params:
        given.update(load_ros_params(args.params, DESIGN_NODE_NAME))
    if args.preset:
        given.update(DESIGN_PRESETS.get(args.preset, {"weight.preset": args.preset}))
    for text in args.overrides:
        name, value = _parse_override(text)
        given[name] = value
    check_known(given, PARAMETER_NAMES)
    # The defaults of the plant come from the axis file the given parameters name.
    params = default_params(axis_file=given.get("axis_file"))
    params.update(given)
    return params


def main(argv: Optional[List[str]] = None, parser: Optional[argparse.ArgumentParser] = None) -> int:
    """Run ``hls design``; returns the exit status. ``parser``: one that extends
    :func:`build_parser` (the ``hls`` command's, with the friction box)."""
    args = (parser or build_parser()).parse_args(argv)
    limit_blas_threads(1)
    try:
        result = design_from_params(design_parameters(args))
    except ParameterError as error:
        _report_error(error, args.json)
        return 1
    if args.json:
        print(result.to_json())
    else:
        from .report import format_summary

        print(format_summary(result))
    if args.plots:
        from .plots import write_design_plots

        for path in write_design_plots(result, args.plots):
            print(f"wrote {path}", file=sys.stderr if args.json else sys.stdout)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
