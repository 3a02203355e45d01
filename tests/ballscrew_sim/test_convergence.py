"""Sub-step convergence: halving the sub-step changes closed-loop step metrics by < 1 %."""

from __future__ import annotations

import numpy as np
import pytest

from tests.ballscrew_sim.conftest import pi_step_response

STEP_M = 1e-4


def step_metrics(displacement: np.ndarray, ts: float) -> dict:
    """Metrics that are not quantised to the control period (crossings are interpolated)."""

    def crossing(level: float) -> float:
        i = int(np.argmax(displacement >= level))
        return (i - 1 + (level - displacement[i - 1]) / (displacement[i] - displacement[i - 1])) * ts

    return {
        "rise_time_s": crossing(0.9 * STEP_M) - crossing(0.1 * STEP_M),
        "overshoot_pct": 100 * (displacement.max() - STEP_M) / STEP_M,
        "iae_m_s": float(np.sum(np.abs(displacement - STEP_M)) * ts),
    }


@pytest.mark.parametrize("coarse", [10, 20])
def test_halving_the_substep_changes_step_metrics_below_one_percent(params, coarse):
    results = [
        step_metrics(pi_step_response(params.replace(substeps=n), STEP_M), params.control_period_s)
        for n in (coarse, 2 * coarse)
    ]
    # The loop overshoots clearly (PI with strong integral action), so friction matters.
    assert results[0]["overshoot_pct"] > 10
    for name in results[0]:
        change = abs(results[1][name] - results[0][name]) / abs(results[1][name])
        assert change < 0.01, (name, results)


def test_the_loop_is_sensitive_to_friction(params):
    """Guard against a vacuous convergence test: the metrics do react to the friction model."""
    base = step_metrics(pi_step_response(params), params.control_period_s)
    no_stribeck = step_metrics(
        pi_step_response(params.replace(static_friction_n=80.0)), params.control_period_s
    )
    assert abs(no_stribeck["iae_m_s"] - base["iae_m_s"]) / base["iae_m_s"] > 0.01
