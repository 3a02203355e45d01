"""No false alarm of the claim: the graph's own runs raise no claim fault and refuse nothing.

Every scenario, through the composed graph and the separate-process graph, and two axes
(``hls run --axes x,y``): the bag's ``true_state`` shows no claim fault and no refused
command (claim, stale, future, foreign), the simulator's diagnostics count no claim fault,
and the composed and the process graph give bit-identical positions and commands.

The issue asks for 10 runs of each; that is over half an hour on this machine, too long
for ``make test``. The suite runs every scenario once composed, the step once as processes
too (compared bit for bit with the composed one) and two axes once; ``HLS_CLAIM_REPEAT=10``
runs every scenario in both forms, 10 times each, as done by hand.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]

REPEAT = int(os.environ.get("HLS_CLAIM_REPEAT", "1"))
#: Sim time per run [s]: long enough for each scenario's reference to have started moving.
DURATION_S = 0.2
SCENARIOS = ("step", "ramp", "sine")


def assert_no_claim_fault(bag: Path) -> None:
    """No claim fault and no refused command in any axis of ``bag``."""
    from tests.reliability.graph import bag_messages

    from hls_tools.bag import bag_namespaces, read_bag_metadata

    for namespace in bag_namespaces(read_bag_metadata(bag)):
        states = [m for _, m in bag_messages(bag, f"{namespace}/true_state")]
        assert states, f"{namespace}: no true_state"
        assert not any(m.command_claim_fault for m in states), namespace
        last = states[-1]
        refused = {
            name: getattr(last, name)
            for name in (
                "claim_refused_commands",
                "stale_commands",
                "future_commands",
                "foreign_commands",
                "rejected_commands",
                "soft_limit_cuts",
            )
        }
        assert not any(refused.values()), (namespace, refused)
        statuses = [
            s
            for _, m in bag_messages(bag, "/diagnostics")
            for s in m.status
            if s.name == f"{namespace}/ballscrew_sim: simulator"
        ]
        values = {kv.key: kv.value for kv in statuses[-1].values}
        assert values["command_claim_faults"] == "0", values
        assert values["command_claim"].startswith(f"{namespace}/hls_controller"), values


def _positions_and_commands(bag: Path):
    from hls_tools.bag import read_bag

    data = read_bag(bag)
    return data.true_state.position_m, data.current_command.data


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_every_scenario_composed_and_as_processes_raises_no_claim_fault(scenario, tmp_path):
    from hls_bringup.composed import run_composed
    from hls_bringup.runner import run_scenario

    for k in range(REPEAT):
        composed = run_composed(
            "case2", scenario, tmp_path / f"composed{k}", show_progress=False, duration_s=DURATION_S
        )
        assert_no_claim_fault(tmp_path / f"composed{k}" / "bag")
        if scenario != "step" and REPEAT == 1:
            continue  # make test: the process graph of the step only
        processes = run_scenario(
            "case2", scenario, tmp_path / f"processes{k}", show_progress=False, duration_s=DURATION_S
        )
        assert composed["steps"] == processes["steps"] == round(DURATION_S / 1e-4)
        assert not processes["node_errors"], processes["node_errors"]
        assert_no_claim_fault(tmp_path / f"processes{k}" / "bag")
        x_c, u_c = _positions_and_commands(tmp_path / f"composed{k}" / "bag")
        x_p, u_p = _positions_and_commands(tmp_path / f"processes{k}" / "bag")
        assert np.array_equal(x_c, x_p) and np.array_equal(u_c, u_p)


def test_two_axes_raise_no_claim_fault(tmp_path):
    for k in range(REPEAT):
        out = tmp_path / f"xy{k}"
        result = subprocess.run(
            [
                sys.executable,
                "-m",
                "hls_bringup.cli",
                "run",
                "--axes",
                "x,y",
                "--case",
                "case2",
                "--scenario",
                "step",
                "--duration",
                str(DURATION_S),
                "--quiet",
                "--out",
                str(out),
            ],
            capture_output=True,
            text=True,
            timeout=240,
        )
        assert result.returncode == 0, result.stdout + result.stderr
        assert_no_claim_fault(out / "bag")
