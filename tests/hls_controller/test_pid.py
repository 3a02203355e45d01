"""PID baseline: the tuning rule hits the H∞ design's crossover, and it runs in the same kernel."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest

from ballscrew_sim.plant import PlantParameters
from hls_tools.closed_loop import simulate_closed_loop
from hls_controller.errors import PidTuningError
from hls_controller.gains_sources import pid_from_design_values, pid_standalone
from hls_controller.pid import PidRule, pid_controller, plant_coefficients, tune_pid

from .helpers import SAMPLE_TIME_S, design, step_reference


def _plant():
    b, a = plant_coefficients(0.49, 5.0e3, 0.34, 6.37e-4)
    return b, a, ct.tf([b], [1.0, a, 0.0])


def _crossover_and_margin(loop):
    gm, pm, wg, wc = ct.margin(loop)
    return wc, pm


def test_continuous_loop_crosses_over_at_the_design_crossover():
    b, a, plant = _plant()
    target = design("case2").continuous_margins.crossover_rad_s
    # Without the sample delay the plant alone leaves ~78 deg at crossover, so ask for more.
    rule = PidRule(phase_margin_deg=70.0, include_sample_delay=False)
    g = tune_pid(b, a, target, SAMPLE_TIME_S, rule)
    s = ct.tf("s")
    pid = g.kp + g.ki / s + g.kd * s * g.filter_rad_s / (s + g.filter_rad_s)
    wc, pm = _crossover_and_margin(pid * plant)
    assert wc == pytest.approx(target, rel=0.01)
    assert pm == pytest.approx(70.0, abs=0.5)
    assert g.ki / g.kp == pytest.approx(rule.integral_ratio * target)


def test_sampled_loop_keeps_crossover_and_margin_with_the_delay_rule():
    """Tustin PID in the shared-kernel form, ZOH-sampled plant: within a few % of the targets."""
    b, a, plant = _plant()
    target = design("case2").continuous_margins.crossover_rad_s
    rule = PidRule()  # 65 deg, half-sample delay included
    gains = pid_controller(tune_pid(b, a, target, SAMPLE_TIME_S, rule), SAMPLE_TIME_S)
    controller = ct.ss(gains.a, gains.b, gains.c, gains.d, SAMPLE_TIME_S)
    plant_ss = ct.ss([[0.0, 1.0], [0.0, -a]], [[0.0], [b]], np.eye(2), np.zeros((2, 1)))
    plant_d = ct.sample_system(plant_ss, SAMPLE_TIME_S, method="zoh")
    loop = ct.series(plant_d, controller)  # u -> [y, v] -> u (negative feedback)
    wc, pm = _crossover_and_margin(loop)
    assert wc == pytest.approx(target, rel=0.05)
    assert pm == pytest.approx(rule.phase_margin_deg, abs=3.0)
    # and the sampled closed loop is stable
    closed = ct.feedback(loop, 1)
    assert np.max(np.abs(closed.poles())) < 1.0


@pytest.mark.parametrize("crossover, margin", [(2194.0, 45.0), (79.3, 65.0)])
def test_surplus_phase_gives_a_pi_with_the_same_crossover_and_margin(crossover, margin):
    """Where Kd would be negative, Kd = 0 and the PI corner absorbs the surplus phase."""
    b, a, plant = _plant()
    rule = PidRule(phase_margin_deg=margin, include_sample_delay=False)
    g = tune_pid(b, a, crossover, SAMPLE_TIME_S, rule)
    assert g.kd == 0.0 and g.ki / g.kp > rule.integral_ratio * crossover
    s = ct.tf("s")
    wc, pm = _crossover_and_margin((g.kp + g.ki / s) * plant)
    assert wc == pytest.approx(crossover, rel=0.01)
    assert pm == pytest.approx(margin, abs=0.5)


def test_unreachable_margin_is_refused_naming_the_parameter():
    b, a, _ = _plant()
    with pytest.raises(PidTuningError, match="pid.phase_margin_deg"):
        tune_pid(b, a, 2.0e4, SAMPLE_TIME_S, PidRule(phase_margin_deg=60.0))
    with pytest.raises(PidTuningError, match="pid.crossover_rad_s"):
        tune_pid(b, a, 4.0e4, SAMPLE_TIME_S)
    with pytest.raises(PidTuningError, match="pid.integral_ratio"):
        PidRule(integral_ratio=1.5)


def test_position_only_form_has_the_same_loop():
    b, a, plant = _plant()
    g = tune_pid(b, a, 2000.0, SAMPLE_TIME_S)
    both = pid_controller(g, SAMPLE_TIME_S, velocity_input=True)
    pos = pid_controller(g, SAMPLE_TIME_S, velocity_input=False)
    assert pos.n_inputs == 1 and both.n_inputs == 2
    z = np.exp(1j * 700.0 * SAMPLE_TIME_S)
    s_d = 2 / SAMPLE_TIME_S * (z - 1) / (z + 1)  # Tustin's s for the velocity input

    def response(gn, inputs):
        return (gn.c @ np.linalg.solve(z * np.eye(2) - gn.a, gn.b @ inputs) + gn.d @ inputs).item()

    assert response(pos, np.array([1.0])) == pytest.approx(response(both, np.array([1.0, s_d])), rel=1e-9)


def test_pid_follows_the_served_design_and_runs_in_the_kernel():
    result = design("case2")
    values = {
        "design_revision": 3,
        "analysis.crossover_rad_s": result.continuous_margins.crossover_rad_s,
        "controller.sample_time": SAMPLE_TIME_S,
        "controller.n_inputs": 2,
        "plant.mass_kg": 0.49,
        "plant.viscous_friction_n_s_per_m": 5.0e3,
        "plant.torque_constant_n_m_per_a": 0.34,
        "plant.screw_constant_m_per_rad": 6.37e-4,
    }
    gains, pid = pid_from_design_values(values, PidRule())
    assert gains.revision == 3 and pid.crossover_rad_s == values["analysis.crossover_rad_s"]
    standalone, _ = pid_standalone(PidRule(), values["analysis.crossover_rad_s"], SAMPLE_TIME_S)
    np.testing.assert_allclose(standalone.a, gains.a, rtol=1e-12)
    out = simulate_closed_loop(gains, PlantParameters(), step_reference(5000, 1e-3))
    assert abs(out["position_error_m"][-1]) < 1e-6  # integral action: no stationary error
