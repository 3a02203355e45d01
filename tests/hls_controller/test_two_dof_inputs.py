"""Controllers with four inputs ``[e, e_vel, r, r_vel]`` (gains.INPUT_LAYOUTS): a
two-degree-of-freedom controller sees the reference itself. The node's runtime and the
offline fused loop feed them the same way, and a switch between layouts is bumpless."""

from __future__ import annotations

import numpy as np
import pytest

from ballscrew_sim.plant import PlantParameters
from hls_controller.errors import ControllerError
from hls_controller.gains import ControllerGains
from hls_controller.runtime import ControllerRuntime
from hls_tools.closed_loop import simulate_closed_loop

from tests.hls_controller.helpers import gains, ramp_reference, step_reference, stepwise


def _four_inputs(g: ControllerGains, b_reference=None, d_reference=None) -> ControllerGains:
    """``g`` with two reference columns (zero unless given)."""
    n = g.n_states
    b_r = np.zeros((n, 2)) if b_reference is None else np.asarray(b_reference, dtype=float)
    d_r = np.zeros((1, 2)) if d_reference is None else np.asarray(d_reference, dtype=float)
    return ControllerGains(
        a=g.a,
        b=np.hstack([g.b, b_r]),
        c=g.c,
        d=np.hstack([g.d, d_r]),
        sample_time_s=g.sample_time_s,
        revision=g.revision,
        source="test",
    )


def _run(g: ControllerGains, n: int = 4000, ramp: bool = False):
    if ramp:
        ref, vel = ramp_reference(n, 1e-3)
    else:
        ref, vel = step_reference(n, 1e-3), np.zeros(n)
    runtime = ControllerRuntime()
    runtime.set_gains(g)
    return ref, vel, stepwise(runtime, PlantParameters(), ref, vel)


def test_zero_reference_columns_give_the_two_input_controller_bit_for_bit():
    _, _, two = _run(gains("case2"))
    _, _, four = _run(_four_inputs(gains("case2")))
    assert np.array_equal(two["command_a"], four["command_a"])


def test_the_reference_columns_act_and_the_offline_loop_feeds_them_as_the_node_does():
    g = gains("case2")
    # A prefilter-like term: the command also responds to r and r_vel directly.
    prefilter = _four_inputs(
        g, b_reference=g.b[:, :1] @ np.array([[0.3, 0.0]]), d_reference=[[0.5 * g.d[0, 0], 2.0]]
    )
    for ramp in (False, True):
        ref, vel, node_path = _run(prefilter, ramp=ramp)
        _, _, plain = _run(g, ramp=ramp)
        assert not np.array_equal(node_path["command_a"], plain["command_a"])
        offline = simulate_closed_loop(prefilter, PlantParameters(), ref, vel)
        assert np.array_equal(offline["command_a"], node_path["command_a"])
        assert np.array_equal(offline["true_position_m"], node_path["true_position_m"])


def test_a_switch_between_two_and_four_inputs_is_bumpless():
    g = gains("case2")
    prefilter = _four_inputs(
        g, b_reference=g.b[:, :1] @ np.array([[0.3, 0.0]]), d_reference=[[0.5 * g.d[0, 0], 0.0]]
    )
    n = 3000
    ref = step_reference(n, 1e-3)
    runtime = ControllerRuntime()
    runtime.set_gains(g)

    def switch(k, rt):
        if k == 1500:
            rt.set_gains(prefilter)
        if k == 2200:
            rt.set_gains(g)

    out = stepwise(runtime, PlantParameters(), ref, None, on_step=switch)
    u = out["command_a"]
    before = np.max(np.abs(np.diff(u[1400:1500])))
    for k in (1500, 2200):
        assert abs(u[k] - u[k - 1]) <= before + 1e-9, (k, u[k] - u[k - 1], before)
    assert runtime.counters.switches == 3


def test_gains_of_an_unknown_layout_are_refused_naming_the_layouts():
    with pytest.raises(
        ControllerError,
        match=r"controller.n_inputs must be 1, 2 or 4 .*"
        r"4: \[position_error_m, velocity_error_m_s, "
        r"reference_change_m, reference_velocity_m_s\]",
    ):
        ControllerGains.from_flat([0.0], [0.0] * 3, [0.0], [0.0] * 3, 1, 3, 1, 1e-4)
    four = ControllerGains.from_flat([0.5], [1.0, 0.0, 2.0, 0.0], [1.0], [0.1, 0.0, 0.2, 0.0], 1, 4, 1, 1e-4)
    assert four.n_inputs == 4
