"""Friction feed-forward (off by default) against the plant, with its Tustin parameters right
and 30 % off, on the offline fast path (the same kernels as the ROS nodes).

The issue's target: precision users want the residual within ±1 µm (10 counts). Without
feed-forward, Case 1's integrator leaves 25 µm half a second after a 1 mm step; with it,
the Coulomb-level term in the direction of the error breaks the table free.
"""

from __future__ import annotations

import numpy as np
import pytest

from ballscrew_sim.plant import PlantParameters
from hls_tools.closed_loop import simulate_closed_loop
from hls_controller.feedforward import FrictionFeedforward
from hls_controller.discrete_controller import ControllerOptions
from hls_controller.gains import ControllerGains
from hls_design.design import design_from_params

TS = 1e-4
PLANT = PlantParameters.from_file(None)
MODELS = {"nominal": 1.0, "30 % low": 0.7, "30 % high": 1.3}


def feedforward(scale):
    if scale is None:
        return FrictionFeedforward()
    return FrictionFeedforward(
        enabled=True, static_n=PLANT.static_friction_n * scale, coulomb_n=PLANT.coulomb_friction_n * scale
    )


def run(preset: str, kind: str, scale):
    gains = ControllerGains.from_design(design_from_params({"weight.preset": preset}))
    t = np.arange(int(round((1.0 if kind == "step" else 3.0) / TS))) * TS
    if kind == "step":
        r, rv = 0.05 + 1e-3 * (t >= 0.01), np.zeros_like(t)
    else:
        r, rv = 0.05 + 1e-4 * np.maximum(t - 0.01, 0.0), 1e-4 * (t >= 0.01)
    out = simulate_closed_loop(gains, PLANT, r, rv, ControllerOptions(feedforward=feedforward(scale)))
    return t, r, out["true_position_m"]


@pytest.mark.parametrize("model", sorted(MODELS))
def test_feedforward_brings_the_case1_step_residual_within_one_micrometre(model):
    t, r, y = run("case1", "step", MODELS[model])
    k = np.searchsorted(t, 0.51)
    assert abs(r[k] - y[k]) <= 1e-6
    assert (y.max() - r[-1]) / 1e-3 <= 0.005  # and no overshoot beyond 0.5 %
    t0, r0, y0 = run("case1", "step", None)
    assert abs(r0[k] - y0[k]) > 10e-6  # without it: the hunting residual of the paper's Case 1


@pytest.mark.parametrize("model", sorted(MODELS))
def test_feedforward_does_not_degrade_the_case2_ramp(model):
    t, r, y = run("case2", "ramp", MODELS[model])
    t0, r0, y0 = run("case2", "ramp", None)
    after = t > 1.01
    assert np.ptp((r - y)[after]) <= np.ptp((r0 - y0)[after]) + 0.5e-6


def test_feedforward_cannot_remove_the_case1_ramp_stick_slip():
    """The limit cycle comes from the negative Stribeck slope inside the loop; a model of the
    mean friction does not change that (stated in the controller README)."""
    t, r, y = run("case1", "ramp", 1.0)
    assert np.ptp((r - y)[t > 1.01]) > 10e-6
