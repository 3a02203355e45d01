"""`hls openloop|spectrum|identify` entry points (called here as functions)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ballscrew_sim.errors import SpectrumError
from ballscrew_sim.openloop import simulate_open_loop, sinusoidal_current
from ballscrew_sim.plant import PlantParameters
from ballscrew_sim.spectrum import dominant_frequency
from hls_tools.experiments import identify_main, main, openloop_main, read_position_bag, spectrum_main
from tests.hls_tools.joint_state_bags import write_joint_state_bag


@pytest.fixture
def params() -> PlantParameters:
    return PlantParameters()


def run_json(capsys, function, argv):
    assert function([*argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_openloop_constant_current(tmp_path, capsys, params):
    out = tmp_path / "ol"
    summary = run_json(capsys, openloop_main, ["--duration-s", "0.5", "--out", str(out)])
    assert summary["input"] == "constant 0.4 A"
    steady = (
        0.4 * params.force_per_ampere_n_per_a - params.coulomb_friction_n
    ) / params.viscous_friction_n_s_per_m
    assert summary["final_velocity_m_s"] == pytest.approx(steady, rel=1e-6)
    assert summary["breakaways"] == 1 and summary["limit_hits"] == 0
    # A steady slide has no stick-slip line: the "dominant" one is the lowest bin, 2 pi / T.
    assert summary["dominant_frequency_rad_s"] == pytest.approx(summary["spectrum_resolution_rad_s"])
    data = np.load(out / "openloop.npz")
    assert data["time_s"].size == 5000
    assert (out / "openloop_spectrum.png").read_bytes()[:4] == b"\x89PNG"


def test_openloop_sine_and_spectrum_of_its_npz(tmp_path, capsys):
    out = tmp_path / "sine"
    duration = 2 * math.pi / 10.0 * 4
    summary = run_json(
        capsys,
        openloop_main,
        [
            "--sine-amplitude-a",
            "0.4",
            "--sine-frequency-rad-s",
            "10",
            "--duration-s",
            str(duration),
            "--out",
            str(out),
        ],
    )
    assert summary["dominant_frequency_rad_s"] == pytest.approx(10.0, rel=1e-3)
    assert summary["breakaways"] == 8
    result = run_json(capsys, spectrum_main, [str(out / "openloop.npz"), "--plot", str(tmp_path / "s.png")])
    assert result["dominant_frequency_rad_s"] == pytest.approx(10.0, rel=1e-3)
    assert (tmp_path / "s.png").exists()


def test_spectrum_of_a_bag_with_start_offset(tmp_path, capsys, params):
    run = simulate_open_loop(
        params, sinusoidal_current(0.4, 20.0, 2 * math.pi / 20 * 6, params.control_period_s)
    )
    t = run["time_s"]
    bag = write_joint_state_bag(
        tmp_path / "bag",
        {"/ballscrew/true_state": (t, run["true_position_m"], run["true_velocity_m_s"], run["friction_n"])},
    )
    result = run_json(capsys, spectrum_main, [str(bag), "--start-s", str(2 * math.pi / 20)])
    assert result["dominant_frequency_rad_s"] == pytest.approx(20.0, rel=1e-3)
    assert result["samples"] == pytest.approx(t.size * 5 / 6, abs=2)


@pytest.mark.slow
def test_identify_simulated_with_noise(capsys, tmp_path):
    result = run_json(
        capsys, identify_main, ["--set", "encoder.noise_std_m=1e-7", "--plot", str(tmp_path / "id.png")]
    )
    for key in ("static_n", "coulomb_n", "viscous_n_s_per_m", "stribeck_velocity_m_s"):
        assert abs(result[f"{key}_error_pct"]) < 5.0
    assert result["method"] == "output error"
    assert (tmp_path / "id.png").exists()


@pytest.mark.slow
def test_identify_from_a_bag_uses_joint_state_effort(tmp_path, capsys, params):
    """The bag path: encoder position and motor force of /ballscrew/joint_states."""
    run = simulate_open_loop(params, sinusoidal_current(0.25, math.pi, 4.0, params.control_period_s))
    bag = write_joint_state_bag(
        tmp_path / "bag",
        {
            "/ballscrew/joint_states": (
                run["time_s"],
                run["position_m"],
                run["velocity_m_s"],
                run["motor_force_n"],
            )
        },
    )
    result = run_json(capsys, identify_main, ["--bag", str(bag)])
    assert result["static_n"] == pytest.approx(params.static_friction_n, rel=0.05)
    assert result["stribeck_velocity_m_s"] == pytest.approx(params.stribeck_velocity_m_s, rel=0.05)


@pytest.mark.parametrize(
    "function, argv, fragment",
    [
        (openloop_main, ["--set", "friction.static_n=50.0"], "friction.static_n"),
        (openloop_main, ["--set", "plant.nonexistent=1"], "is not a simulator parameter"),
        (openloop_main, ["--duration-s", "-1"], "duration_s"),
        (spectrum_main, ["/nonexistent/bag"], "does not exist"),
        (identify_main, ["--amplitude-a", "0.1"], "no breakaway"),
    ],
)
def test_bad_input_exits_2_naming_the_problem(tmp_path, capsys, function, argv, fragment):
    if function is openloop_main:
        argv = [*argv, "--out", str(tmp_path)]
    assert function(argv) == 2
    assert fragment in capsys.readouterr().err


def test_module_dispatch(capsys):
    assert main([]) == 2
    assert "usage" in capsys.readouterr().err


def test_position_bag_round_trip(tmp_path):
    t = np.arange(1000) * 1e-3
    w = 2 * math.pi * 12 / 1.0
    y = 0.05 + 1e-3 * t + 2e-6 * np.sin(w * t)
    zeros = np.zeros_like(t)
    # A re-published sample (same stamp) must be dropped, and order restored.
    t_dup = np.r_[t, t[500]]
    y_dup = np.r_[y, y[500]]
    bag = write_joint_state_bag(
        tmp_path / "bag",
        {
            "/ballscrew/true_state": (t_dup, y_dup, np.r_[zeros, 0.0], np.r_[zeros, 0.0]),
            "/ballscrew/joint_states": (t, y + 1e-9, zeros, zeros),
        },
    )
    time_s, position = read_position_bag(bag)
    np.testing.assert_allclose(time_s, t, atol=1e-12)
    np.testing.assert_array_equal(position, y)
    assert dominant_frequency(time_s, position) == pytest.approx(w)
    _, encoder = read_position_bag(bag, "/ballscrew/joint_states")
    np.testing.assert_array_equal(encoder, y + 1e-9)
    with pytest.raises(SpectrumError, match="no topic '/nope'"):
        read_position_bag(bag, "/nope")
    with pytest.raises(SpectrumError, match="does not exist"):
        read_position_bag(tmp_path / "missing")
