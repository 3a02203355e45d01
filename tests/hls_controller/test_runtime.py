"""Controller runtime: kernel arithmetic, anti-windup, bumpless switching, reset/hold, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ballscrew_sim.plant import PlantParameters
from hls_controller import kernel
from hls_tools.closed_loop import simulate_closed_loop
from hls_controller.errors import ControllerError
from hls_controller.anti_windup import anti_windup_targets, observer_gain, position_channel_zeros
from hls_controller.discrete_controller import ControllerOptions, DiscreteController, bumpless_state
from hls_controller.gains import ControllerGains
from hls_controller.runtime import ControllerRuntime

from .helpers import R0_M, SAMPLE_TIME_S, gains, pid_gains, ramp_reference, step_reference, stepwise


def _numpy_update(x, g, l_aw, e, u_ff, limit, observer):
    u = (g.c @ x + g.d @ e).item() + u_ff
    u_sat = min(max(u, -limit), limit)
    x_next = g.a @ x + g.b @ e + (l_aw * (u_sat - u) if observer else 0.0)
    return u, u_sat, x_next


# -- gains --------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "change, name",
    [
        (dict(a=np.full((4, 4), np.nan)), "controller.a"),
        (dict(b=np.zeros((3, 2))), "controller.b"),
        (dict(c=np.zeros((1, 5))), "controller.c"),
        (dict(d=np.zeros((1, 3))), "controller.d"),
        (dict(sample_time_s=0.0), "controller.sample_time"),
        (dict(sample_time_s=math.inf), "controller.sample_time"),
    ],
)
def test_invalid_gains_name_the_matrix(change, name):
    g = gains("case2")
    kwargs = dict(a=g.a, b=g.b, c=g.c, d=g.d, sample_time_s=g.sample_time_s)
    kwargs.update(change)
    with pytest.raises(ControllerError, match=name.replace(".", r"\.")):
        ControllerGains(**kwargs)


def test_flat_gains_are_row_major_and_checked():
    g = gains("case2")
    flat = dict(
        a=g.a.ravel().tolist(),
        b=g.b.ravel().tolist(),
        c=g.c.ravel().tolist(),
        d=g.d.ravel().tolist(),
        n_states=4,
        n_inputs=2,
        n_outputs=1,
        sample_time_s=SAMPLE_TIME_S,
    )
    rebuilt = ControllerGains.from_flat(**flat)
    assert np.array_equal(rebuilt.a, g.a) and np.array_equal(rebuilt.b, g.b)
    with pytest.raises(ControllerError, match="controller.n_outputs"):
        ControllerGains.from_flat(**{**flat, "n_outputs": 2})
    with pytest.raises(ControllerError, match="controller.b"):
        ControllerGains.from_flat(**{**flat, "b": flat["b"][:-1]})


# -- kernel -------------------------------------------------------------------------------
def test_kernel_matches_state_space_arithmetic():
    g = gains("case2")
    rng = np.random.default_rng(1)
    x = rng.normal(size=4) * 1e-3
    l_aw = rng.normal(size=4)
    for _ in range(50):
        e = rng.normal(size=2) * np.array([1e-4, 1e-3])
        u_ff = float(rng.normal() * 0.1)
        x_ref = x.copy()
        u_ref, u_sat_ref, x_next_ref = _numpy_update(x_ref, g, l_aw, e, u_ff, 0.5, True)
        u, u_sat = kernel.controller_update(
            x, g.a, g.b, g.c, g.d, l_aw, e, u_ff, 0.5, kernel.ANTI_WINDUP_OBSERVER
        )
        assert u == pytest.approx(u_ref, rel=1e-12, abs=1e-15)
        assert u_sat == pytest.approx(u_sat_ref, rel=1e-12, abs=1e-15)
        np.testing.assert_allclose(x, x_next_ref, rtol=1e-12, atol=1e-18)


def test_observer_form_is_exactly_nominal_below_the_limit():
    """Without saturation the correction is zero: identical output to anti_windup none."""
    n = 3000
    ref = step_reference(n, 1e-4)  # small step, far from the 2 A limit
    plant = PlantParameters()
    observer = simulate_closed_loop(
        gains("case2"), plant, ref, options=ControllerOptions(anti_windup="observer")
    )
    plain = simulate_closed_loop(gains("case2"), plant, ref, options=ControllerOptions(anti_windup="none"))
    assert observer["saturated"].sum() == 0
    assert np.array_equal(observer["command_a"], plain["command_a"])


# -- anti-windup --------------------------------------------------------------------------
def test_anti_windup_moves_the_integrator_onto_the_zero_of_w():
    """Case 2: W = (5s+10)/(s(0.01s+1)) has its zero at -2 rad/s; the rule puts the
    integrator mode there while saturated and leaves the other modes alone."""
    result = gains("case2")
    l_aw = observer_gain(result, 300.0)
    closed = np.linalg.eigvals(result.a - np.outer(l_aw, result.c[0]))
    nominal = np.linalg.eigvals(result.a)
    assert np.max(np.abs(closed)) < 1.0
    assert np.max(np.abs(nominal)) == pytest.approx(1.0, abs=1e-9)  # the integrator
    # Tustin image of the W zero s = -2 rad/s, computed from the weight the design used.
    numerator = np.array(gains_weight_numerator("case2"))
    s_zero = np.roots(numerator).real.max()
    z_zero = (1 + s_zero * SAMPLE_TIME_S / 2) / (1 - s_zero * SAMPLE_TIME_S / 2)
    assert np.min(np.abs(closed - z_zero)) < 1e-8
    kept = [z for z in nominal if abs(z) < 1.0 - 1e-9]
    for z in kept:
        assert np.min(np.abs(closed - z)) < 1e-8
    # The zero really is one of the position channel's.
    assert np.min(np.abs(position_channel_zeros(result) - z_zero)) < 1e-8


def gains_weight_numerator(preset):
    from .helpers import design

    return design(preset).spec.weight.numerator


def test_anti_windup_falls_back_to_the_bandwidth_without_a_slow_zero():
    g = pid_gains()  # PI corner 0.2 * crossover ~ 440 rad/s > 300 rad/s
    ((mode, target),) = anti_windup_targets(g, 300.0)
    assert abs(mode) == pytest.approx(1.0)
    assert target == pytest.approx(math.exp(-300.0 * SAMPLE_TIME_S))
    l_aw = observer_gain(g, 300.0)
    closed = np.abs(np.linalg.eigvals(g.a - np.outer(l_aw, g.c[0])))
    assert np.min(np.abs(closed - target)) < 1e-9


@pytest.mark.parametrize("preset", ["case2", "case1", "pid"])
def test_anti_windup_beats_none_when_the_limit_is_hit(preset):
    """5 mm step with a 0.3 A limit (0.3 A * 534 N/A = 160 N barely beats Fs = 100 N)."""
    g = pid_gains() if preset == "pid" else gains(preset)
    n = 15000
    size = 5e-3
    ref = step_reference(n, size)
    plant = PlantParameters()
    results = {}
    for mode in ("observer", "none"):
        out = simulate_closed_loop(
            g, plant, ref, options=ControllerOptions(current_limit_a=0.3, anti_windup=mode)
        )
        y = out["true_position_m"]
        err = np.abs(R0_M + size - y)
        results[mode] = dict(
            overshoot=(y.max() - (R0_M + size)) / size,
            error_at_0_6=err[6000],
            iae=err.sum() * SAMPLE_TIME_S,
            saturated=out["saturated"].mean(),
        )
    obs, none = results["observer"], results["none"]
    assert none["saturated"] > 0.1 and obs["saturated"] > 0.01  # the limit is really hit
    assert none["overshoot"] > 0.15
    assert obs["overshoot"] < 0.05
    assert obs["error_at_0_6"] < 0.1 * none["error_at_0_6"]
    assert obs["iae"] < 0.8 * none["iae"]


# -- bumpless switch ----------------------------------------------------------------------
@pytest.mark.parametrize("first, second", [("case2", "case1"), ("case1", "pid")])
def test_bumpless_switch_keeps_the_current_while_a_naive_switch_jumps(first, second):
    """Switch the gains in the middle of a 0.1 mm/s ramp (the integrator holds ~0.18 A)."""
    select = {"case1": gains("case1"), "case2": gains("case2"), "pid": pid_gains()}
    n, k_switch = 6000, 4000
    ref, vel = ramp_reference(n, 1e-4)
    jumps = {}
    for bumpless in (True, False):
        runtime = ControllerRuntime(bumpless=bumpless)
        runtime.set_gains(select[first])

        def switch(k, rt):
            if k == k_switch:
                rt.set_gains(select[second])

        out = stepwise(runtime, PlantParameters(), ref, vel, on_step=switch)
        du = np.abs(np.diff(out["command_a"]))
        jumps[bumpless] = (
            du[k_switch - 1],
            du[k_switch - 200 : k_switch - 1].max(),
            abs(out["command_a"][k_switch - 1]),
        )
        assert runtime.gains is select[second]
    jump, before, level = jumps[True]
    naive_jump = jumps[False][0]
    assert level > 0.1  # a real current is flowing at the switch
    assert jump <= 1e-9  # stated bound: the first new command equals the last one
    assert naive_jump > 0.5 * level  # a zero-state switch drops most of it
    assert naive_jump > 10 * before  # far beyond the normal step-to-step change


def test_bumpless_state_reproduces_the_output_and_is_stationary_at_rest():
    g = gains("case2")
    e = np.zeros(2)
    x = bumpless_state(g, e, 0.25)
    assert float(g.c[0] @ x + g.d[0] @ e) == pytest.approx(0.25, rel=1e-12)
    # At zero error the most stationary state is an equilibrium of the new controller.
    np.testing.assert_allclose(g.a @ x, x, rtol=0, atol=1e-9 * np.abs(x).max())


def test_switch_to_a_position_only_controller():
    g = gains("case2")
    one_input = ControllerGains(a=g.a, b=g.b[:, :1], c=g.c, d=g.d[:, :1], sample_time_s=g.sample_time_s)
    controller = DiscreteController(g)
    controller.update(np.array([1e-6, 0.0]))
    last = controller.last_command_a
    controller.switch_gains(one_input)
    assert controller.n_inputs == 1
    _, u_sat, _ = controller.update(np.array([1e-6]))
    assert u_sat == pytest.approx(last, abs=1e-12)


# -- reference handling, reset, hold, bad input ------------------------------------------
def _runtime():
    runtime = ControllerRuntime()
    runtime.set_gains(gains("case2"))
    return runtime


def test_bumpless_start_holds_the_first_measured_position():
    runtime = _runtime()
    u = runtime.step(0.0, 0.0731, 0.0)
    assert runtime.reference_m == 0.0731
    assert u == 0.0
    assert runtime.row[1] == 0.0731 and runtime.row[3] == 0.0


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, -1e-3, 0.1000001, 5.0])
def test_invalid_reference_is_rejected_and_the_last_valid_one_kept(bad):
    runtime = _runtime()
    assert runtime.set_reference(0.06) is None
    runtime.set_reference_velocity(1e-4)
    problem = runtime.set_reference(bad)
    assert problem is not None and repr(bad) in problem and "0.06" in problem
    assert runtime.reference_m == 0.06
    assert runtime.reference_velocity_m_s == 0.0  # no creeping on a stale velocity
    assert runtime.counters.rejected_references == 1
    assert runtime.set_reference_velocity(math.nan) is not None


def test_non_finite_measurement_holds_the_command_and_the_state():
    runtime = _runtime()
    runtime.set_reference(0.0501)
    for k in range(5):
        u = runtime.step(k * SAMPLE_TIME_S, 0.05, 0.0)
    state = runtime.controller.state
    for position, velocity in ((math.nan, 0.0), (0.05, math.inf)):
        assert runtime.step(1.0, position, velocity) == u
        np.testing.assert_array_equal(runtime.controller.state, state)
    assert runtime.counters.measurement_faults == 2


def test_hold_freezes_the_reference_and_reset_forgets_it():
    runtime = _runtime()
    runtime.set_reference(0.055)
    runtime.step(0.0, 0.05, 0.0)
    runtime.hold(True)
    runtime.set_reference(0.07)
    runtime.set_reference_velocity(1e-3)
    runtime.step(1e-4, 0.05, 0.0)
    assert runtime.reference_m == 0.055 and runtime.row[2] == 0.0
    assert runtime.counters.ignored_while_holding == 1
    runtime.hold(False)
    runtime.set_reference(0.07)
    assert runtime.reference_m == 0.07
    runtime.reset()
    assert runtime.reference_m is None
    assert not np.any(runtime.controller.state)
    assert runtime.step(2e-4, 0.0612, 0.0) == 0.0
    assert runtime.reference_m == 0.0612


def test_no_gains_commands_zero():
    runtime = ControllerRuntime()
    runtime.set_reference(0.06)
    assert runtime.step(0.0, 0.05, 0.0) == 0.0
    assert runtime.row[10] == -1.0
    assert runtime.counters.no_gains_updates == 1


def test_late_gains_start_bumpless_from_zero():
    runtime = ControllerRuntime()
    runtime.set_reference(0.0502)  # a 200 um error: the zero-state D e alone would be > 0.8 A
    runtime.step(0.0, 0.05, 0.0)
    runtime.set_gains(gains("case2"))
    assert abs(runtime.step(1e-4, 0.05, 0.0)) < 1e-12


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(current_limit_a=0.0), "current_limit_a"),
        (dict(current_limit_a=math.nan), "current_limit_a"),
        (dict(anti_windup="hanus"), "anti_windup"),
        (dict(anti_windup_bandwidth_rad_s=-1.0), "anti_windup_bandwidth_rad_s"),
    ],
)
def test_invalid_options_name_the_parameter(kwargs, name):
    with pytest.raises(ControllerError, match=name):
        ControllerOptions(**kwargs)


def test_bandwidth_above_nyquist_is_refused():
    with pytest.raises(ControllerError, match="Nyquist"):
        DiscreteController(pid_gains(), ControllerOptions(anti_windup_bandwidth_rad_s=4e4))
