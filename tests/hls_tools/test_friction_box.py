"""The friction box's verdict (hls_tools.sweep.friction_box) and the describing-function screen
(hls_tools.describing_function)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hls_controller.gains import ControllerGains
from hls_tools.describing_function import friction_loop_response, hunting_screen
from hls_tools.sweep.errors import SweepSpecError
from hls_tools.sweep.friction_box import box_verdict, draw_plants, format_verdict, parse_box

BOX = {
    "friction": {"static_n": [100.0, 180.0], "coulomb_n": [60.0, 110.0]},
    "plant": {"mass_kg": [0.392, 0.588]},
    "models": ["switch", "lugre"],
    "samples": 50,
    "seed": 3,
}


@pytest.mark.parametrize(
    "document, key, message",
    [
        ({**BOX, "friction": {"static": [1.0, 2.0]}}, "friction:static", "did you mean 'static_n'"),
        ({**BOX, "friction": {"static_n": [2.0, 1.0]}}, "friction.static_n", "0 < low <= high"),
        ({**BOX, "models": ["dahl"]}, "models", "switch|lugre"),
        ({**BOX, "samples": 0}, "samples", "integer >= 1"),
        ({**BOX, "frictions": {}}, "frictions", "did you mean 'friction'"),
    ],
)
def test_a_bad_box_names_its_key(document, key, message):
    with pytest.raises(SweepSpecError, match=message) as raised:
        parse_box(document, "box.yaml")
    assert key in raised.value.parameter


def test_plants_are_drawn_in_the_box_with_fc_below_fs_and_the_same_for_a_seed():
    box = parse_box(BOX)
    plants = draw_plants(box)
    assert len(plants) == 50 and plants == draw_plants(box)
    fs = np.array([p["ballscrew_sim.friction.static_n"] for p in plants])
    fc = np.array([p["ballscrew_sim.friction.coulomb_n"] for p in plants])
    steps = np.array([p["reference_node.amplitude_m"] for p in plants])
    assert np.all(fc <= fs) and fs.min() >= 100.0 and fc.max() <= 110.0
    assert np.all((0.1e-3 <= np.abs(steps)) & (np.abs(steps) <= 2e-3))
    assert (steps > 0).any() and (steps < 0).any()
    assert draw_plants(parse_box({**BOX, "seed": 4})) != plants


def _row(model, state, amplitude=math.nan, fs=150.0, error=None):
    return {
        "design": "Case 2",
        "ballscrew_sim.friction.model": model,
        "error": error,
        "ballscrew_sim.friction.static_n": fs,
        "ballscrew_sim.friction.coulomb_n": 80.0,
        "positioning_state": state,
        "hunting": state == "hunting",
        "hunting_amplitude_m": amplitude,
        "hunting_period_s": 0.3 if state == "hunting" else math.nan,
    }


def test_the_verdict_counts_per_model_and_bounds_a_box_without_hunting():
    rows = (
        [_row("switch", "settled")] * 8
        + [_row("switch", "hunting", 2e-6), _row("switch", "hunting", 5e-6)]
        + [_row("lugre", "settled")] * 9
        + [_row("lugre", "stuck", error=None)]
        + [_row("lugre", "settled", error="boom"), _row("lugre", "settled", fs=80.0)]
    )
    screen = [True] * 9 + [False] + [None] * 12
    verdict = box_verdict(rows, linear=True, screen=screen)
    switch, lugre = verdict.models
    assert (switch.plants, switch.hunting, switch.settled) == (10, 2, 8)
    assert switch.worst["amplitude_m"] == 5e-6 and math.isnan(switch.hunting_share_bound)
    assert (lugre.plants, lugre.hunting, lugre.stuck, lugre.failed, lugre.pruned) == (10, 0, 1, 1, 1)
    assert lugre.hunting_share_bound == pytest.approx(1 - 0.05**0.1)  # about 3/n
    assert verdict.screen == {
        "true_positive": 1,
        "false_positive": 8,
        "false_negative": 1,
        "true_negative": 0,
    }
    text = format_verdict(verdict, parse_box(BOX))
    assert "HUNTS in the box" in text and "worst limit cycle 5.00 um" in text
    assert "below 25.9 % at 95 % confidence" in text
    free = box_verdict([_row("switch", "settled")] * 4, linear=False)
    assert not free.hunts and "free of hunting" in format_verdict(free, parse_box(BOX))


# -- the describing-function screen -----------------------------------------------------------
TS = 1e-4
KF = 0.34 / 6.37e-4


def _pi(kp, ki):
    """K = kp + ki Ts (z + 1) / (2 (z - 1)), Tustin's PI on the position error alone."""
    return ControllerGains(a=[[1.0]], b=[[TS]], c=[[ki]], d=[[kp + ki * TS / 2]], sample_time_s=TS)


def test_the_loop_seen_by_the_friction_is_the_one_written_out_here():
    gains = _pi(100.0, 2e6)
    omega = np.array([10.0, 330.0, 3000.0])
    z = np.exp(1j * omega * TS)
    k = 100.0 + 2e6 * TS * (z + 1.0) / (2.0 * (z - 1.0))
    s = 1j * omega
    np.testing.assert_allclose(
        friction_loop_response(gains, 0.49, 5e3, KF, omega), s / (0.49 * s**2 + 5e3 * s + KF * k), rtol=1e-12
    )


def test_the_screen_predicts_the_cycle_a_pi_with_a_fast_integrator_has_and_not_a_slow_one():
    """With K = Kp + Ki/s, H = s^2 / (M s^3 + Fv s^2 + kf Kp s + kf Ki) crosses the negative real
    axis at w = sqrt(kf Kp / M) exactly when Ki > Fv Kp / M (about 1e6 /s for Kp = 100 A/m)."""
    from ballscrew_sim.plant import PlantParameters

    plant = PlantParameters()
    fast = hunting_screen(_pi(100.0, 2e6), plant)
    assert fast.predicted and len(fast.intersections) == 1
    amplitude, w = fast.intersections[0]
    w_cross = math.sqrt(KF * 100.0 / 0.49)
    assert w == pytest.approx(w_cross, rel=0.01)
    # The amplitude balances the harmonic: N(A) = -1/H(jw) = (KF Ki - Fv w^2) / w^2, with N the
    # describing function of the friction, integrated here by the trapezoidal rule.
    needed = (KF * 2e6 - 5e3 * w_cross**2) / w_cross**2
    theta = np.linspace(0.0, np.pi, 20001)
    speed = amplitude * np.sin(theta)
    level = 80.0 + 20.0 * np.exp(-speed / 1e-3)
    n_of_a = 2.0 / (np.pi * amplitude) * np.trapezoid(level * np.sin(theta), theta)
    assert n_of_a == pytest.approx(needed, rel=0.03)
    assert not hunting_screen(_pi(100.0, 5e5), plant).predicted


# -- every case over the same plants ----------------------------------------------------------
def test_every_case_meets_the_same_plants_and_the_table_counts_a_plant_never_settled_as_worst():
    from hls_tools.sweep.robustness import robustness_cases, robustness_table

    box = parse_box({**BOX, "samples": 3})

    def base(case, scenario):
        return 1.0, {
            "design_node": {},
            "ballscrew_sim": {},
            "hls_controller": {"case": case},
            "reference_node": {"profile": scenario},
        }

    inputs = robustness_cases(box, ["case2", "robust"], base)
    # Per case: the nominal step, 3 steps and 3 ramps, on the same plants for both cases.
    assert len(inputs) == 14
    plants = {
        c: [
            (i.values["plant"], i.parameters["ballscrew_sim"].get("friction.static_n"))
            for i in inputs
            if i.values["case"] == c and i.values["scenario"] == "ramp"
        ]
        for c in ("case2", "robust")
    }
    assert plants["case2"] == plants["robust"] and len(plants["case2"]) == 3
    steps = [i for i in inputs if i.values["scenario"] == "step"]
    assert all(i.parameters["reference_node"]["amplitude_m"] == 1e-3 for i in steps)
    assert {i.duration_s for i in steps} == {box.duration_s}

    def row(case, scenario, plant, t=None, p2p=None, hunting=False):
        return {
            "case": case,
            "scenario": scenario,
            "plant": plant,
            "design": case.upper(),
            "time_within_tolerance_s": t,
            "tracking_error_p2p_m": p2p,
            "hunting": hunting,
            "overshoot_pct": 0.1,
        }

    rows = [
        row("case2", "step", "nominal", 0.7),
        row("case2", "step", "0", 0.5),
        row("case2", "step", "1", math.nan, hunting=True),
        row("case2", "step", "2", 0.9),
        row("case2", "ramp", "0", p2p=5e-6),
        row("case2", "ramp", "1", p2p=9e-6),
        row("case2", "ramp", "2", p2p=6e-6),
    ]
    (entry,) = robustness_table(rows, ["case2"])
    assert (entry.plants, entry.settled, entry.hunting) == (3, 2, 1)
    assert entry.median_s == 0.9 and entry.worst_s == math.inf and entry.nominal_s == 0.7
    assert entry.ramp_worst_p2p_m == 9e-6 and entry.ramp_median_p2p_m == 6e-6
