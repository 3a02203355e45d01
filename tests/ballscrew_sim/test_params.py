"""Parameter file and validation: one source of truth, errors that name the parameter."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from ballscrew_sim import kernel
from ballscrew_sim.errors import PlantParameterError
from ballscrew_sim.params import NODE_NAME, default_params_path, load_sim_params
from hls_common.axis import NODE_PARAMETERS, load_axis
from hls_common.errors import ParameterError
from hls_common.params_file import load_ros_params
from ballscrew_sim.plant import ROS_NAMES, PlantParameters
from ballscrew_sim.simulator import SimSettings


def test_config_file_is_found_and_complete():
    flat = load_ros_params(default_params_path(), NODE_NAME)
    assert default_params_path().is_file() and default_params_path().name == "sim_node.yaml"
    # The file and the default axis file together define every plant field, each in one of
    # them: the axis's quantities are not written in the simulator's file.
    axis_names = set(NODE_PARAMETERS[NODE_NAME])
    assert not axis_names & set(flat)
    assert load_sim_params() == {
        **flat,
        **{name: load_axis()[field] for name, field in NODE_PARAMETERS[NODE_NAME].items()},
    }
    assert set(ROS_NAMES.values()) <= set(flat) | axis_names
    assert {"mode", "start_paused", "stop_time_s", "lockstep_timeout_s", "executor", "axis_file"} <= set(flat)


def test_file_defaults_agree_with_the_dataclass_defaults():
    from_file = PlantParameters.from_file()
    assert from_file == PlantParameters()
    assert SimSettings.from_ros_params(load_sim_params()) == SimSettings()


def test_table1_derived_values(params):
    assert params.force_per_ampere_n_per_a == pytest.approx(0.34 / 6.37e-4)
    assert 533 < params.force_per_ampere_n_per_a < 535
    assert params.mechanical_time_constant_s == pytest.approx(0.49 / 5000.0)
    assert params.substep_s < params.mechanical_time_constant_s / 5
    # 0.4 A of §2.4 exceeds the static friction, so the open-loop run breaks away.
    assert 0.4 > params.breakaway_current_a
    # The friction curve falls at low speed (Stribeck drop beats the viscous rise).
    drop_slope = (params.static_friction_n - params.coulomb_friction_n) / params.stribeck_velocity_m_s
    assert drop_slope > params.viscous_friction_n_s_per_m


def test_to_array_layout(params):
    p = params.to_array()
    assert p.shape == (kernel.PARAM_SIZE,) and p.dtype == np.float64
    assert p[kernel.P_MASS] == params.mass_kg
    assert p[kernel.P_FORCE_PER_AMPERE] == params.force_per_ampere_n_per_a
    assert p[kernel.P_STATIC] == params.static_friction_n
    assert p[kernel.P_SUBSTEPS] == params.substeps
    assert p[kernel.P_VELOCITY_SOURCE] == kernel.VELOCITY_ENCODER
    assert (
        params.replace(velocity_source="ideal").to_array()[kernel.P_VELOCITY_SOURCE] == kernel.VELOCITY_IDEAL
    )


def test_ros_params_round_trip(params):
    assert PlantParameters.from_ros_params(params.to_ros_params(), strict=True) == params


@pytest.mark.parametrize(
    "ros_name, value, fragment",
    [
        ("plant.mass_kg", 0.0, "> 0"),
        ("plant.mass_kg", -0.49, "> 0"),
        ("plant.mass_kg", math.nan, "finite"),
        ("plant.viscous_friction_n_s_per_m", math.inf, "finite"),
        ("plant.torque_constant_n_m_per_a", "0.34", "number"),
        ("plant.current_limit_a", 0.0, "> 0"),
        ("friction.static_n", 50.0, "Coulomb"),
        ("friction.coulomb_n", -1.0, ">= 0"),
        ("friction.stribeck_velocity_m_s", 0.0, "> 0"),
        ("encoder.resolution_m", -1e-7, ">= 0"),
        ("encoder.velocity_source", "tachometer", "one of"),
        ("encoder.noise_std_m", -1.0, ">= 0"),
        ("encoder.noise_seed", 1.5, "integer"),
        ("encoder.noise_seed", True, "integer"),
        ("substeps", 0, "sub-step cannot be longer"),
        ("substeps", 1, "mechanical time constant"),
        ("control_period_s", -1e-4, "> 0"),
        ("plant.travel_min_m", 0.2, "travel_min_m"),
        ("plant.initial_position_m", 0.5, "outside the travel"),
    ],
)
def test_non_physical_parameters_are_refused_by_name(params, ros_name, value, fragment):
    flat = params.to_ros_params()
    flat[ros_name] = value
    with pytest.raises(PlantParameterError) as info:
        PlantParameters.from_ros_params(flat, strict=True)
    assert info.value.parameter == ros_name
    assert str(info.value).startswith(ros_name)
    assert fragment in str(info.value)
    assert isinstance(info.value, ValueError)


def test_substep_limit_message_suggests_enough_substeps(params):
    with pytest.raises(PlantParameterError, match=r"substeps >= 11"):
        params.replace(control_period_s=1e-3, substeps=10)
    assert params.replace(control_period_s=1e-3, substeps=11).substep_s <= params.mechanical_time_constant_s


def test_strict_requires_every_parameter(params):
    flat = params.to_ros_params()
    del flat["friction.coulomb_n"]
    with pytest.raises(PlantParameterError, match="friction.coulomb_n: missing"):
        PlantParameters.from_ros_params(flat, strict=True)
    assert PlantParameters.from_ros_params(flat).coulomb_friction_n == 80.0


def test_frozen(params):
    with pytest.raises(dataclasses.FrozenInstanceError):
        params.mass_kg = 1.0  # type: ignore[misc]


@pytest.mark.parametrize(
    "name, value",
    [
        ("mode", "fast"),
        ("stop_time_s", -1.0),
        ("lockstep_timeout_s", 0.0),
        ("diagnostics_period_s", math.nan),
        ("executor", "multi"),
        ("start_paused", 1),
        ("realtime_priority", 100),
        ("realtime_priority", -1),
        ("realtime_priority", 50.0),
        ("realtime_priority", True),
        ("loop_qos", "fastest"),
    ],
)
def test_settings_validation(name, value):
    with pytest.raises(PlantParameterError) as info:
        SimSettings.from_ros_params({name: value})
    assert info.value.parameter == name


def test_stop_step_rounds():
    assert SimSettings(stop_time_s=0.05).stop_step(1e-4) == 500
    assert SimSettings(stop_time_s=0.0).stop_step(1e-4) == 0
    assert SimSettings(stop_time_s=1.00004).stop_step(1e-4) == 10000


def test_a_partial_params_file_overlays_the_package_defaults(tmp_path):
    path = tmp_path / "mine.yaml"
    path.write_text("ballscrew_sim:\n  ros__parameters:\n    friction: {coulomb_n: 70.0}\n")
    params = PlantParameters.from_file(path, overrides={"encoder.noise_std_m": 1e-7})
    assert params.coulomb_friction_n == 70.0 and params.noise_std_m == 1e-7
    assert params.static_friction_n == 100.0  # from the package file
    assert load_sim_params(path)["mode"] == "lockstep"
    path.write_text("ballscrew_sim:\n  ros__parameters:\n    friction: {kinetic_n: 70.0}\n")
    with pytest.raises(
        ParameterError,
        match=r"mine.yaml:friction.kinetic_n: is not a simulator "
        r"parameter \(did you mean 'friction\.",
    ):
        load_sim_params(path)
    with pytest.raises(ParameterError, match="encoder.noise_sd_m: is not a simulator parameter"):
        PlantParameters.from_file(overrides={"encoder.noise_sd_m": 1e-7})


def test_the_simulated_drive_at_a_longer_period_raises_its_substeps_only_as_needed():
    """A 4 ms drive loop on the 0.1 ms plant of config/sim_node.yaml: the sub-step stays
    within M/Fv (it was refused, naming substeps); at the file's own period nothing changes."""
    import math

    from ballscrew_sim.drive import simulated_drive

    own = simulated_drive(control_period_s=1e-4).plant.params
    slow = simulated_drive(control_period_s=4e-3).plant.params
    assert slow.substeps == math.ceil(4e-3 / own.mechanical_time_constant_s)
    assert slow.substep_s <= own.mechanical_time_constant_s
    assert own.substeps == 10
