"""The controller and reference nodes as processes refuse invalid start-up parameters: exit 1
with one line that names the parameter, no traceback (a check of the validated
configuration, not of a parameter's declared type or range, once escaped as a traceback)."""

from __future__ import annotations

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]


@pytest.mark.parametrize(
    "executable, parameters, reason",
    [
        (
            "controller_node",
            ["travel_min_m:=0.2", "travel_max_m:=0.1"],
            "controller_node: invalid parameter: travel_min_m (0.2) must be < travel_max_m (0.1)",
        ),
        (
            "controller_node",
            ["use_sim_time:=true", "drive.plugin:=simulated"],
            "controller_node: invalid parameter: use_sim_time must be false with drive.plugin 'simulated'",
        ),
        (
            "reference_node",
            ["travel_min_m:=0.2", "travel_max_m:=0.1"],
            "reference_node: invalid parameter: travel_min_m",
        ),
    ],
)
def test_invalid_start_up_parameters_exit_with_the_reason(node_processes, executable, parameters, reason):
    args = ["--ros-args"]
    for parameter in parameters:
        args += ["-p", parameter]
    proc = node_processes.start(executable, args)
    assert proc.wait(timeout=60) == 1
    log = node_processes.log_text(proc)
    assert reason in log, log
    assert "Traceback" not in log, log
