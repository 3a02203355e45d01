"""The shipped Foxglove layout (``config/foxglove_layout.json``), built with foxglove-sdk's
``foxglove.layouts``: ``python -m hls_tools.live.layout [NAMESPACE] > FILE``.

Every series names its topic and the message field by name
(``/ballscrew/controller_state.position_error_m``) and is placed on the time axis by the
message's header stamp, so the layout shows the same curves for a live graph (the
``foxglove_bridge``) and for a recorded bag opened in the app: both carry the same topic
names, types and stamps. ``tests/hls_tools/test_live_view.py`` checks that the shipped file
is this module's output and that every path is a field of its topic's type.
"""

from __future__ import annotations

import json
import sys
from typing import List, Optional, Tuple

from hls_common.topics import (
    CONTROLLER_STATE,
    CURRENT_COMMAND,
    DEFAULT_NAMESPACE,
    DESIGN_RECORD,
    DIAGNOSTICS,
    JOINT_STATES,
    PLANT_STATE,
    qualify,
)

__all__ = ["series_paths", "build_layout", "layout_json", "main"]


def series_paths(namespace: str = DEFAULT_NAMESPACE) -> List[Tuple[str, List[Tuple[str, str]]]]:
    """``[(plot title, [(message path, legend label), ...]), ...]`` of the layout's plots."""
    js, ts = qualify(JOINT_STATES, namespace), qualify(PLANT_STATE, namespace)
    cc, cs = qualify(CURRENT_COMMAND, namespace), qualify(CONTROLLER_STATE, namespace)
    return [
        (
            "position and reference [m]",
            [
                (f"{cs}.reference_m", "reference"),
                (f"{js}.position[0]", "encoder position"),
                (f"{ts}.position_m", "true position"),
            ],
        ),
        ("position error r - y [m]", [(f"{cs}.position_error_m", "position error")]),
        (
            "current command [A]",
            [
                (f"{cc}.current_a", "command sent"),
                (f"{cs}.command_unsaturated_a", "before the limit"),
                (f"{cs}.feedforward_a", "friction feed-forward"),
            ],
        ),
        ("saturation (1 = limited)", [(f"{cs}.saturated", "saturated")]),
        (
            "controller state",
            [
                (f"{cs}.velocity_error_m_s", "velocity error [m/s]"),
                (f"{cs}.reference_velocity_m_s", "reference velocity [m/s]"),
                (f"{ts}.velocity_m_s", "true velocity [m/s]"),
            ],
        ),
        (
            "design revision and compute time",
            [(f"{cs}.design_revision", "design revision"), (f"{cs}.compute_time_s", "compute time [s]")],
        ),
    ]


def build_layout(namespace: str = DEFAULT_NAMESPACE):
    """The layout for one axis (``foxglove.layouts.Layout``)."""
    import foxglove.layouts as fl

    def plot(title: str, series: List[Tuple[str, str]], step: bool = False):
        return fl.PlotPanel(
            title=title,
            config=fl.PlotConfig(
                paths=[
                    fl.PlotSeries(
                        value=path,
                        label=label,
                        enabled=True,
                        timestamp_method="headerStamp",
                        line_interpolation="step" if step else None,
                    )
                    for path, label in series
                ],
                show_legend=True,
                x_axis_val="timestamp",
            ),
        )

    plots = [
        plot(title, series, step=title.startswith(("saturation", "design")))
        for title, series in series_paths(namespace)
    ]

    def row(*contents, proportions: Optional[List[float]] = None):
        proportions = proportions or [1.0] * len(contents)
        return fl.SplitContainer(
            direction="row",
            items=[fl.SplitItem(proportion=p, content=c) for p, c in zip(proportions, contents)],
        )

    side = fl.SplitContainer(
        direction="column",
        items=[
            fl.SplitItem(proportion=2, content=fl.ParametersPanel(title="parameters")),
            fl.SplitItem(
                proportion=1,
                content=fl.DiagnosticsSummaryPanel(
                    title="diagnostics", config=fl.DiagnosticsSummaryConfig(topic_to_render=DIAGNOSTICS)
                ),
            ),
            fl.SplitItem(
                proportion=1,
                content=fl.RawMessagesPanel(
                    title="design in force",
                    config=fl.RawMessagesConfig(topic_path=qualify(DESIGN_RECORD, namespace)),
                ),
            ),
        ],
    )
    grid = fl.SplitContainer(
        direction="column",
        items=[
            fl.SplitItem(content=row(plots[0], plots[1])),
            fl.SplitItem(content=row(plots[2], plots[3], proportions=[2.0, 1.0])),
            fl.SplitItem(content=row(plots[4], plots[5])),
        ],
    )
    return fl.Layout(content=row(grid, side, proportions=[3.0, 1.0]))


def layout_json(namespace: str = DEFAULT_NAMESPACE) -> str:
    """The layout as the file ships it (indented JSON, trailing newline)."""
    return json.dumps(json.loads(build_layout(namespace).to_json()), indent=2) + "\n"


def main(argv: Optional[List[str]] = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    sys.stdout.write(layout_json(argv[0] if argv else DEFAULT_NAMESPACE))
    return 0


if __name__ == "__main__":
    sys.exit(main())
