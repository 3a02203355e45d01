"""Offline fused loop vs the node path one step at a time: bit-identical, plus paper sanity."""

from __future__ import annotations

import numpy as np
import pytest

from ballscrew_sim.plant import PlantParameters
from hls_tools.closed_loop import OUTPUTS, simulate_closed_loop
from hls_controller.errors import ControllerError
from hls_controller.feedforward import FrictionFeedforward
from hls_controller.discrete_controller import ControllerOptions
from hls_controller.runtime import ControllerRuntime

from tests.hls_controller.helpers import R0_M, gains, pid_gains, ramp_reference, step_reference, stepwise


def _reference(n):
    """A 2 mm step, then a ramp back: saturation, breakaway, stick and slow sliding."""
    step = step_reference(n, 2e-3)
    ramp, vel = ramp_reference(n, -1e-3, start_s=0.3)
    return np.where(np.arange(n) * 1e-4 < 0.3, step, ramp + 2e-3), np.where(
        np.arange(n) * 1e-4 < 0.3, 0.0, vel
    )


@pytest.mark.parametrize("preset, noise", [("case2", 0.0), ("case1", 3e-8), ("pid", 3e-8)])
def test_offline_loop_equals_stepwise_node_path_bit_for_bit(preset, noise):
    g = pid_gains() if preset == "pid" else gains(preset)
    plant = PlantParameters(noise_std_m=noise, noise_seed=7)
    options = ControllerOptions(
        current_limit_a=0.5, feedforward=FrictionFeedforward(enabled=preset != "case2")
    )
    n = 5000
    ref, vel = _reference(n)
    offline = simulate_closed_loop(g, plant, ref, vel, options)
    runtime = ControllerRuntime(options)
    runtime.set_gains(g)
    step_by_step = stepwise(runtime, plant, ref, vel)
    assert offline["saturated"].sum() > 10  # the limit and the anti-windup are exercised
    assert np.array_equal(offline["command_a"], step_by_step["command_a"])
    assert np.array_equal(offline["true_position_m"], step_by_step["true_position_m"])
    assert np.array_equal(offline["position_m"], step_by_step["position_m"])
    assert np.array_equal(offline["reference_m"], step_by_step["reference_m"])


def test_outputs_are_per_step_and_consistent():
    n = 3000
    out = simulate_closed_loop(gains("case2"), PlantParameters(), step_reference(n, 1e-3))
    for key in OUTPUTS:
        assert out[key].shape == (n,), key
    np.testing.assert_allclose(out["t_s"], np.arange(n) * 1e-4, rtol=0, atol=1e-15)
    assert np.array_equal(out["position_error_m"], out["reference_m"] - out["position_m"])
    assert np.array_equal(out["command_a"], np.clip(out["command_unsaturated_a"], -2.0, 2.0))
    assert np.array_equal(out["applied_current_a"], out["command_a"])  # same 2 A limit
    assert out["final_controller_state"].shape == (4,)


def test_paper_step_case2_no_overshoot_case1_overshoots():
    """§4.1: Case 2 reaches the 1 mm step without overshoot; Case 1 overshoots (friction)."""
    n = 6000
    size = 1e-3
    overshoot = {}
    for preset in ("case1", "case2"):
        y = simulate_closed_loop(gains(preset), PlantParameters(), step_reference(n, size))["true_position_m"]
        overshoot[preset] = (y.max() - (R0_M + size)) / size
    assert overshoot["case2"] < 0.005
    assert overshoot["case1"] > 4 * max(overshoot["case2"], 0.005)


def test_paper_ramp_case1_stick_slips_case2_follows():
    """§4.2: at 0.1 mm/s Case 1 shows stick-slip, Case 2 follows an order of magnitude closer."""
    n = 30000
    ref, vel = ramp_reference(n, 1e-4)
    p2p = {}
    for preset in ("case1", "case2"):
        out = simulate_closed_loop(gains(preset), PlantParameters(), ref, vel)
        error = (out["reference_m"] - out["true_position_m"])[10000:]
        p2p[preset] = np.ptp(error)
    assert p2p["case1"] > 10 * p2p["case2"]


def test_bad_inputs_are_refused():
    g = gains("case2")
    with pytest.raises(ControllerError, match="sample_time"):
        simulate_closed_loop(g, PlantParameters(control_period_s=2e-4, substeps=20), np.full(10, R0_M))
    with pytest.raises(ControllerError, match=r"reference_m\[3\]"):
        simulate_closed_loop(g, PlantParameters(), np.array([R0_M, R0_M, R0_M, np.nan]))
    with pytest.raises(ControllerError, match="reference_velocity_m_s"):
        simulate_closed_loop(g, PlantParameters(), np.full(10, R0_M), np.zeros(9))


def test_a_given_anti_windup_gain_gives_the_same_run_and_a_wrong_shape_is_refused():
    from hls_controller.discrete_controller import DiscreteController

    g = gains("case2")
    options = ControllerOptions(current_limit_a=0.3)
    ref = step_reference(3000, 2e-3)
    plain = simulate_closed_loop(g, PlantParameters(), ref, options=options)
    gain = DiscreteController(g, options).anti_windup_gain
    assert np.any(gain != 0.0)
    given = simulate_closed_loop(g, PlantParameters(), ref, options=options, anti_windup_gain=gain)
    assert plain["saturated"].sum() > 10
    assert np.array_equal(plain["command_a"], given["command_a"])
    with pytest.raises(ControllerError, match="anti_windup_gain must have shape"):
        simulate_closed_loop(g, PlantParameters(), ref, options=options, anti_windup_gain=gain[:1])
