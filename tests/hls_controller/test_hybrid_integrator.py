"""The hybrid integrator (``hls_controller.hybrid_integrator``): its integrator mode, its rules
on plants that hunt without it, bumpless switching, and its parameters' errors."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

from ballscrew_sim.plant import PlantParameters
from hls_controller import hybrid_integrator as hi
from hls_controller.discrete_controller import ControllerOptions
from hls_controller.errors import ControllerConfigError, ControllerError
from hls_controller.gains import ControllerGains
from hls_controller.hybrid_integrator import HybridIntegrator, integrator_mode
from hls_controller.runtime import ControllerRuntime
from hls_design.design import design_from_params
from hls_tools import metrics
from hls_tools.closed_loop import simulate_closed_loop
from tests.hls_controller.helpers import R0_M, SAMPLE_TIME_S, gains, pid_gains, step_reference, times

ON = ControllerOptions(hybrid_integrator=HybridIntegrator(enabled=True))
#: A plant of the friction box on which the 2-DOF Case 2 hunts (Fs/Fc = 2.5).
HUNTING_PLANT = PlantParameters().replace(static_friction_n=150.0, coulomb_friction_n=60.0)


@lru_cache(maxsize=None)
def two_dof_gains() -> ControllerGains:
    return ControllerGains.from_design(
        design_from_params({"weight.preset": "case2", "two_dof.enabled": True}), revision=1
    )


def _step(gains_, plant, options, duration_s=2.0):
    n = int(round(duration_s / SAMPLE_TIME_S))
    reference = step_reference(n, 1e-3)
    out = simulate_closed_loop(gains_, plant, reference, None, options)
    positioning = metrics.positioning_metrics(
        times(n), out["true_position_m"], out["true_velocity_m_s"], reference
    )
    return out, positioning


@pytest.mark.parametrize("controller", ["case1", "case2", "2dof", "pid"])
def test_the_integrator_mode_is_w_s_eigenvalue_one_and_moves_alone(controller):
    g = {"2dof": two_dof_gains, "pid": pid_gains}.get(controller, lambda: gains(controller))()
    v, w, output_per_xi, g_rest = integrator_mode(g)
    np.testing.assert_allclose(g.a @ v, v, atol=1e-9 * np.abs(v).max())
    np.testing.assert_allclose(w @ g.a, w, atol=1e-9 * np.abs(w).max())
    assert w @ v == pytest.approx(1.0)
    assert output_per_xi == pytest.approx(float(g.c[0] @ v))
    # xi = w'x obeys xi+ = xi + w'B e whatever the other modes hold.
    rng = np.random.default_rng(1)
    x, e = rng.normal(size=g.n_states), rng.normal(size=g.n_inputs)
    assert w @ (g.a @ x + g.b @ e) == pytest.approx(w @ x + w @ g.b @ e, rel=1e-9, abs=1e-9)
    # The other modes' DC gain: with the integrator's coordinate held, their steady state.
    rest = np.eye(g.n_states) - np.outer(v, w)
    x_steady = np.linalg.solve(np.eye(g.n_states) - g.a + np.outer(v, w), rest @ g.b @ e)
    np.testing.assert_allclose(rest @ (g.a @ x_steady + g.b @ e), x_steady, atol=1e-7)
    assert g_rest @ e == pytest.approx(float(g.c[0] @ x_steady + g.d[0] @ e), rel=1e-9)


def test_a_controller_without_an_integrator_is_refused_when_the_integrator_is_on():
    g = gains()
    stable = ControllerGains(a=0.5 * g.a, b=g.b, c=g.c, d=g.d, sample_time_s=g.sample_time_s)
    with pytest.raises(
        ControllerError,
        match=r"hybrid_integrator.enabled: .*exactly one "
        r"integrator.*it has 0",
    ):
        ON.hybrid_integrator.vector(stable)
    runtime = ControllerRuntime(ON, control_period_s=SAMPLE_TIME_S)
    with pytest.raises(ControllerError, match="hybrid_integrator.enabled"):
        runtime.set_gains(stable)
    assert not runtime.has_gains  # nothing was installed
    assert ControllerOptions().hybrid_integrator.vector(stable)[hi.HI_ENABLED] == 0.0


def test_a_plant_known_to_hunt_is_flagged_and_the_hybrid_integrator_is_free_of_it():
    _, linear = _step(two_dof_gains(), HUNTING_PLANT, ControllerOptions())
    assert linear.hunting and linear.positioning_state == "hunting"
    assert linear.hunting_reversals >= 3 and linear.hunting_amplitude_m > 1e-6
    out, hybrid = _step(two_dof_gains(), HUNTING_PLANT, ON)
    assert hybrid.positioning_state == "settled" and not hybrid.hunting
    assert hybrid.time_within_tolerance_s < 0.15
    assert out["true_position_m"].max() - (R0_M + 1e-3) < 0.005e-3  # overshoot below 0.5 %
    # In position the integrator is held: the command stays constant to the end (the other
    # modes settle to the error at rest, by nano-amperes).
    tail = out["command_a"][-5000:]
    assert np.ptp(tail) < 1e-9
    counts = hi.counts(out["final_hybrid_vector"])
    assert counts["breakaways"] >= 1 and counts["freezes"] >= 1


@pytest.mark.parametrize("stiffness_n_per_m", [1e7, 1e9])
def test_under_lugre_friction_the_creep_of_pre_sliding_is_no_breakaway(stiffness_n_per_m):
    """LuGre's bristles let the table creep by counts while the ramp raises the force; taken
    for a breakaway, each creep would brake and release the ramped force, and the table would
    never break away (it did, with a brake at every count)."""
    plant = HUNTING_PLANT.replace(friction_model="lugre", lugre_stiffness_n_per_m=stiffness_n_per_m)
    _, linear = _step(two_dof_gains(), plant, ControllerOptions(), duration_s=1.0)
    out, hybrid = _step(two_dof_gains(), plant, ON, duration_s=1.0)
    assert hybrid.positioning_state == "settled" and hybrid.time_within_tolerance_s < 0.15
    assert not linear.settled or linear.time_within_tolerance_s > hybrid.time_within_tolerance_s


def test_a_breakaway_after_the_ramp_is_braked_for_one_period():
    out, _ = _step(two_dof_gains(), HUNTING_PLANT, ON, duration_s=0.3)
    brake = ON.hybrid_integrator.breakaway_brake_a
    braked = np.flatnonzero(np.isclose(np.abs(out["command_a"]), brake, rtol=0, atol=1e-12))
    assert braked.size == hi.counts(out["final_hybrid_vector"])["breakaways"] >= 1
    for k in braked:
        # Against the motion that was seen: the encoder moved since the last period.
        moved = out["position_m"][k] - out["position_m"][k - 1]
        assert abs(moved) > ON.hybrid_integrator.breakaway_step_m
        assert np.sign(out["command_a"][k]) == -np.sign(moved)
        assert abs(out["command_a"][k + 1]) != brake  # one period only


def test_switching_the_integrator_on_and_off_while_running_is_bumpless():
    """The period of a switch gives the command the loop gives without it: the switch
    changes nothing of the controller's state, only what follows."""
    n = 4000
    reference = step_reference(n, 1e-3)

    def run(switch_at):
        from tests.hls_controller.helpers import stepwise

        runtime = ControllerRuntime(control_period_s=SAMPLE_TIME_S)
        runtime.set_gains(two_dof_gains())

        def on_step(k, rt):
            if k in switch_at:
                rt.set_options(ControllerOptions(hybrid_integrator=HybridIntegrator(enabled=switch_at[k])))

        return stepwise(runtime, HUNTING_PLANT, reference, on_step=on_step)["command_a"]

    linear = run({})
    on = run({1500: True})
    assert np.array_equal(on[:1501], linear[:1501])  # the first period with it on: no jump
    assert not np.array_equal(on, linear)  # and it acts after
    on_off = run({1500: True, 3000: False})
    assert np.array_equal(on_off[:3001], on[:3001])  # off: the same period as staying on


@pytest.mark.parametrize(
    "changes, message",
    [
        (
            {"release_window_m": 0.5e-6},
            r"release_window_m .* must be > hybrid_integrator.in_position_window_m",
        ),
        ({"in_position_window_m": 0.0}, r"in_position_window_m must be > 0"),
        ({"standstill_time_s": -1.0}, r"standstill_time_s must be >= 0"),
        ({"breakaway_brake_a": float("nan")}, r"breakaway_brake_a must be finite"),
        ({"breakaway_step_m": 0.0}, r"breakaway_step_m must be > 0"),
        ({"tracking": "yes"}, r"tracking must be true or false"),
    ],
)
def test_bad_parameters_name_themselves(changes, message):
    flat = {f"hybrid_integrator.{k}": v for k, v in changes.items()}
    with pytest.raises(ControllerConfigError, match=message):
        HybridIntegrator.from_params(flat)


def test_the_node_config_reads_the_block_from_the_package_file():
    from hls_controller.controller_config import CONTROLLER_NODE_NAME, ControllerNodeConfig, default_params

    flat = default_params(CONTROLLER_NODE_NAME)
    assert ControllerNodeConfig.from_params(flat).options.hybrid_integrator == HybridIntegrator()
    flat["hybrid_integrator.enabled"] = True
    flat["hybrid_integrator.breakaway_ramp_a_per_s"] = 100  # an integer is a number
    config = ControllerNodeConfig.from_params(flat)
    assert config.options.hybrid_integrator.enabled
    assert config.options.hybrid_integrator.breakaway_ramp_a_per_s == 100.0
