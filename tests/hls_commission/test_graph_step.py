"""The design hls commission writes (design.yaml), run through the ROS graph on the axis it
was identified on (the simulator with the true axis file): a 1 mm step settles within ±1 µm,
on a rigid axis and on one with a first resonance (228.5 Hz), each with the controller's
hybrid integrator as design.yaml sets it."""

from __future__ import annotations

import numpy as np
import pytest

from hls_bringup.composed import run_composed
from hls_tools.bag import read_bag, read_records
from tests.hls_commission.conftest import commissioned

DURATION_S = 1.5
BAND_M = 1e-6
FOR_GOOD_S = 0.2  # the last part of the run that must stay inside the band


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.parametrize("seed, resonance", [(1, False), (4, True)], ids=["rigid", "resonant"])
def test_the_design_settles_a_step_on_the_axis_through_the_ros_graph(tmp_path, seed, resonance):
    truth, result, log = commissioned(tmp_path / "commission", seed=seed, resonance=resonance)
    assert result.status == "done", (result.message, log)
    assert result.controller_parameters["hybrid_integrator.enabled"] is True
    simulator = tmp_path / "simulator.yaml"
    simulator.write_text(
        f"/**/ballscrew_sim:\n  ros__parameters:\n    axis_file: {tmp_path / 'commission' / 'truth.yaml'}\n"
    )
    summary = run_composed(
        "case2",
        "step",
        tmp_path / "run",
        params_files=[result.out / "design.yaml", simulator],
        duration_s=DURATION_S,
        show_progress=False,
    )
    assert summary["steps"] == round(DURATION_S / 1e-4)
    data = read_bag(tmp_path / "run" / "bag")
    # The graph ran the commissioned design, on the true axis.
    inputs = data.design["inputs"]
    assert inputs["plant.mass_kg"] == pytest.approx(result.identified["plant.mass_kg"])
    assert np.asarray(inputs["q_sqrt"]).reshape(2, 2).diagonal() == pytest.approx(
        result.design.parameters["q_sqrt"]
    )
    t = data.true_state.stamp_s
    reference = data.controller_state["reference_m"]
    error = reference - data.true_state.position_m
    assert reference[-1] - reference[0] == pytest.approx(1e-3)
    # ... with the hybrid integrator design.yaml gave the controller.
    [(_, (parameters, _gains))] = read_records(tmp_path / "run" / "bag", "controller")[-1:]
    assert parameters["hybrid_integrator.enabled"] is True
    assert parameters["hybrid_integrator.breakaway_ramp_a_per_s"] == pytest.approx(
        result.controller_parameters["hybrid_integrator.breakaway_ramp_a_per_s"]
    )
    late = t >= t[-1] - FOR_GOOD_S
    print(
        f"seed {seed}: |error| <= {np.max(np.abs(error[late])) * 1e6:.3f} µm over the last {FOR_GOOD_S:g} s"
    )
    assert np.max(np.abs(error[late])) <= BAND_M, np.max(np.abs(error[late]))
