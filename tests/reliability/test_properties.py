"""Property-based bad-input tests of the design, plant and controller libraries.

Each property draws valid and invalid inputs alike; the outcome must be a usable result
or the package's ValueError subclass naming the parameter, never another exception, a
hang or an unsafe command. ``max_examples`` is bounded so the directory stays fast.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ballscrew_sim.errors import PlantParameterError
from hls_common.errors import HlsError, ParameterError
from ballscrew_sim.plant import BallscrewPlant, PlantParameters
from hls_controller.errors import ControllerError
from hls_controller.discrete_controller import ControllerOptions
from hls_controller.gains import ControllerGains
from hls_controller.runtime import ControllerRuntime
from hls_design import PARAMETER_NAMES, DesignError, design_from_params

pytestmark = pytest.mark.timeout(120)

FAST = settings(
    max_examples=25, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)

# Anything a params file or a `ros2 param set` could carry, plus what Python code could pass.
junk = st.one_of(
    st.none(),
    st.booleans(),
    st.text(max_size=5),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**6), 10**6),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=5),
)
finite_or_not = st.one_of(st.floats(1e-6, 1e6), st.sampled_from([0.0, -1.0, math.nan, math.inf, -math.inf]))


@lru_cache(maxsize=None)
def _gains() -> ControllerGains:
    result = design_from_params({"sample_time": 2e-3, "q_sqrt": [300.0, 4.0]})
    return ControllerGains.from_design(result, revision=1, source="test")


def _check_design_outcome(params, names_known: bool = True) -> None:
    """A valid, stable design or a DesignError naming the parameter (a known one when all
    names given are design parameters)."""
    try:
        result = design_from_params(params)
    except DesignError as err:
        assert err.parameter and str(err).startswith(err.parameter), err
        if names_known:
            assert err.parameter in PARAMETER_NAMES, err.parameter
        return
    served = result.served_parameters()
    for name in ("controller.a", "controller.b", "controller.c", "controller.d"):
        assert np.all(np.isfinite(served[name])), name
    assert result.discrete_closed_loop_stable
    assert result.gamma >= result.gamma_min > 1.0


@FAST
@given(
    q_pos=finite_or_not,
    q_vel=finite_or_not,
    gamma_factor=st.one_of(st.floats(0.5, 3.0), st.just(math.nan)),
    sample_time=st.one_of(st.sampled_from([1e-4, 2e-4, 1e-3, 1e-2]), finite_or_not),
    mass=finite_or_not,
    preset=st.sampled_from(["eq9", "case1", "case2", "custom", "bogus"]),
)
def test_design_random_weights_and_plants_give_a_design_or_a_named_error(
    q_pos, q_vel, gamma_factor, sample_time, mass, preset
):
    _check_design_outcome(
        {
            "q_sqrt": [q_pos, q_vel],
            "gamma_factor": gamma_factor,
            "sample_time": sample_time,
            "plant.mass_kg": mass,
            "weight.preset": preset,
        }
    )


@FAST
@given(name=st.sampled_from(sorted(PARAMETER_NAMES)), value=junk)
def test_design_any_parameter_of_any_type_gives_a_design_or_a_named_error(name, value):
    # Accepted: finite matrices, a stable sampled loop, gamma above gamma_min > 1.
    _check_design_outcome({name: value})


@FAST
@given(
    numerator=st.lists(finite_or_not, min_size=0, max_size=4),
    denominator=st.lists(finite_or_not, min_size=0, max_size=4),
)
def test_design_custom_weight_coefficients(numerator, denominator):
    _check_design_outcome(
        {"weight.preset": "custom", "weight.numerator": numerator, "weight.denominator": denominator}
    )


PLANT_NAMES = [
    "plant.mass_kg",
    "plant.torque_constant_n_m_per_a",
    "plant.screw_constant_m_per_rad",
    "plant.viscous_friction_n_s_per_m",
    "plant.current_limit_a",
    "plant.initial_position_m",
    "friction.static_n",
    "friction.coulomb_n",
    "friction.stribeck_velocity_m_s",
    "encoder.resolution_m",
    "control_period_s",
    "substeps",
    "encoder.noise_std_m",
]


@FAST
@given(overrides=st.dictionaries(st.sampled_from(PLANT_NAMES), junk, min_size=1, max_size=3))
def test_plant_parameters_are_valid_or_refused_by_name(overrides):
    flat = {**PlantParameters().to_ros_params(), **overrides}
    try:
        params = PlantParameters.from_ros_params(flat, strict=True)
    except PlantParameterError as err:
        assert err.parameter in str(err)
        assert err.parameter in set(flat) | set(PLANT_NAMES) or "." in err.parameter, err.parameter
        return
    plant = BallscrewPlant(params)
    for current in (params.current_limit_a, -params.current_limit_a, 0.0):
        plant.advance(current)
        assert np.isfinite(plant.position_m) and np.isfinite(plant.velocity_m_s)


@FAST
@given(
    currents=st.lists(
        st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(-5.0, 5.0)),
        min_size=1,
        max_size=300,
    ),
    period=st.sampled_from([1e-4, 1e-3, 2e-3]),
)
def test_plant_any_current_sequence_keeps_a_finite_state_within_the_travel(currents, period):
    substeps = int(math.ceil(period / 9.8e-5)) + 1
    params = PlantParameters(control_period_s=period, substeps=substeps)
    plant = BallscrewPlant(params)
    for current in currents:
        plant.measure()
        plant.advance(current)
        assert np.isfinite(plant.position_m) and np.isfinite(plant.velocity_m_s)
        assert params.travel_min_m <= plant.position_m <= params.travel_max_m
        assert abs(plant.applied_current_a) <= params.current_limit_a


samples = st.one_of(st.floats(-0.2, 0.3), st.sampled_from([math.nan, math.inf, -math.inf, 1e300]))
events = st.lists(
    st.tuples(st.sampled_from(["measure", "reference", "velocity", "hold", "reset"]), samples, samples),
    min_size=1,
    max_size=120,
)


@FAST
@given(events=events, limit=st.floats(0.1, 5.0), anti_windup=st.sampled_from(["observer", "none"]))
def test_controller_runtime_never_commands_an_unsafe_current(events, limit, anti_windup):
    """Random interleavings of measurements (NaN/inf included), references outside the
    travel or huge, velocity references, hold and reset: |u| <= limit and finite always."""
    runtime = ControllerRuntime(ControllerOptions(current_limit_a=limit, anti_windup=anti_windup))
    runtime.set_gains(_gains())
    t = 0.0
    for kind, a, b in events:
        if kind == "measure":
            t += 2e-3
            u = runtime.step(t, a, b)
            assert math.isfinite(u) and abs(u) <= limit, (u, a, b)
        elif kind == "reference":
            problem = runtime.set_reference(a)
            valid = math.isfinite(a) and runtime.travel_min_m <= a <= runtime.travel_max_m
            assert (problem is None) == valid
            if problem is not None:
                assert "reference" in problem
        elif kind == "velocity":
            runtime.set_reference_velocity(a)
        elif kind == "hold":
            runtime.hold(a > 0)
        else:
            runtime.reset()
        reference = runtime.reference_m
        assert reference is None or runtime.travel_min_m <= reference <= runtime.travel_max_m


@FAST
# n_states = 0 with leftover a/b/c entries: test_safe_state.py.
@given(
    n_states=st.integers(1, 4),
    size_error=st.sampled_from(["a", "b", "c", "d", None]),
    poison=st.sampled_from([None, math.nan, math.inf]),
)
def test_gains_of_wrong_size_or_non_finite_are_refused_and_the_old_ones_stay(n_states, size_error, poison):
    runtime = ControllerRuntime()
    runtime.set_gains(_gains())
    n, m = n_states, 2
    sizes = {"a": n * n, "b": n * m, "c": n, "d": m}
    if size_error is not None:
        sizes[size_error] += 1
    values = {k: [0.1] * v for k, v in sizes.items()}
    if poison is not None and sizes["d"]:
        values["d"][0] = poison
    try:
        gains = ControllerGains.from_flat(
            values["a"],
            values["b"],
            values["c"],
            values["d"],
            n_states=n,
            n_inputs=m,
            n_outputs=1,
            sample_time_s=2e-3,
        )
    except ControllerError as err:
        assert "controller." in str(err)
        assert size_error is not None or poison is not None
        assert runtime.gains is _gains() or runtime.gains == _gains()
        return
    assert size_error is None and poison is None
    runtime.set_gains(gains)
    # Accepted: commands stay finite and within the limit, even for these arbitrary gains.
    for k in range(20):
        u = runtime.step(k * 2e-3, 0.05 + 1e-4 * k, 0.0)
        assert math.isfinite(u) and abs(u) <= runtime.options.current_limit_a


def test_half_of_two_revisions_is_refused_by_the_gains_sources():
    """A response whose matrices come from two designs of different orders is refused
    (GainsUnavailable names the parameter); the runtime keeps the gains in force."""
    from hls_controller.gains_sources import gains_from_design_values

    old = design_from_params({"sample_time": 2e-3, "q_sqrt": [300.0, 4.0]}).served_parameters()
    new = design_from_params(
        {"sample_time": 2e-3, "q_sqrt": [300.0, 4.0], "reduced_order": 3}
    ).served_parameters()
    assert old["controller.n_states"] != new["controller.n_states"]
    runtime = ControllerRuntime()
    runtime.set_gains(_gains())
    for name in ("controller.a", "controller.b", "controller.c"):
        mixed = {**old, name: new[name], "design_revision": 2}
        with pytest.raises(ControllerError, match=name.replace(".", r"\.")):
            runtime.set_gains(gains_from_design_values(mixed))
        assert runtime.gains.revision == 1


# --- parameter files ----------------------------------------------------------------

yaml_text = st.one_of(
    st.text(max_size=60),
    st.sampled_from(
        [
            "",
            "design_node: 3",
            "design_node: {ros__parameters: 5}",
            "design_node:\n  ros__parameters:\n    q_sqrt: [1, 2\n",
            "design_node:\n  ros__parameters:\n    plant: {mass_kg: .nan}\n",
            "design_node:\n  ros__parameters:\n    bogus_key: 1\n",
            "design_node:\n  ros__parameters:\n    sample_time: '1e-4'\n",
            "other_node:\n  ros__parameters: {a: 1}\n",
            "- a\n- b\n",
            "{{{",
        ]
    ),
)


@FAST
@given(text=yaml_text)
def test_malformed_or_incomplete_design_params_files(tmp_path_factory, text):
    from hls_design import load_ros_params

    path = tmp_path_factory.mktemp("yaml") / "design_node.yaml"
    path.write_text(text)
    try:
        params = load_ros_params(path, "design_node")
    except ParameterError as err:
        assert err.parameter
        return
    _check_design_outcome(dict(params), names_known=False)


@FAST
@given(
    text=st.one_of(
        yaml_text.map(lambda t: t.replace("design_node", "ballscrew_sim")),
        st.sampled_from(
            [
                "ballscrew_sim:\n  ros__parameters:\n    substeps: 2.5\n",
                "ballscrew_sim:\n  ros__parameters:\n    mode: fast\n",
                "ballscrew_sim:\n  ros__parameters:\n    plant: 7\n",
            ]
        ),
    )
)
def test_malformed_or_incomplete_sim_params_files(tmp_path_factory, text):
    from ballscrew_sim.params import load_sim_params
    from ballscrew_sim.simulator import SimSettings

    path = tmp_path_factory.mktemp("yaml") / "sim_node.yaml"
    path.write_text(text)
    try:
        flat = load_sim_params(path)
        params = PlantParameters.from_ros_params(flat, strict=True)
        settings = SimSettings.from_ros_params(flat)
    except HlsError as err:
        assert str(err)
        return
    # Accepted: a simulator that steps, full current both ways, and stays finite and within
    # the travel.
    assert settings.mode in ("lockstep", "realtime") and settings.diagnostics_period_s > 0.0
    plant = BallscrewPlant(params)
    for current in (params.current_limit_a, -params.current_limit_a, 0.0) * 20:
        plant.measure()
        plant.advance(current)
        assert np.isfinite(plant.position_m) and np.isfinite(plant.velocity_m_s)
        assert params.travel_min_m <= plant.position_m <= params.travel_max_m


@FAST
@given(
    overrides=st.dictionaries(
        st.sampled_from(
            [
                "current_limit_a",
                "watchdog_timeout_s",
                "anti_windup",
                "travel_min_m",
                "travel_max_m",
                "gains_source",
                "diagnostics_period_s",
                "bumpless",
                "feedforward.gain",
                "anti_windup_bandwidth_rad_s",
                "gains_retry_period_s",
            ]
        ),
        junk,
        min_size=1,
        max_size=3,
    )
)
def test_controller_node_config_of_wrong_type_or_range_is_refused_by_name(overrides):
    from hls_controller.controller_config import CONTROLLER_NODE_NAME, ControllerNodeConfig, default_params

    flat = {**default_params(CONTROLLER_NODE_NAME), **overrides}
    try:
        config = ControllerNodeConfig.from_params(flat)
    except ControllerError as err:
        assert any(name in str(err) for name in overrides), (str(err), overrides)
        return
    # Accepted: a runnable controller whose commands stay within a finite, positive limit.
    limit = config.options.current_limit_a
    assert limit > 0 and math.isfinite(limit)
    assert config.travel_min_m < config.travel_max_m and config.watchdog_timeout_s >= 0.0
    runtime = ControllerRuntime(
        config.options,
        config.travel_min_m,
        config.travel_max_m,
        config.use_reference_velocity,
        config.bumpless,
    )
    try:
        runtime.set_gains(_gains())
    except ControllerError as err:  # an anti-windup the gains cannot take, named
        assert "anti_windup" in str(err)
        return
    runtime.set_reference(min(max(0.06, config.travel_min_m), config.travel_max_m))
    for k in range(50):
        u = runtime.step(k * 2e-3, 0.05, 0.0)
        assert math.isfinite(u) and abs(u) <= limit
