"""Which hybrid integrator hls commission keeps: the slowest ramp whose twin step settles."""

from __future__ import annotations

import numpy as np

from hls_commission.commission import _hybrid_tries, _kept_try
from hls_commission.settings import Settings
from hls_commission.twin import StepResponse
from hls_controller.hybrid_integrator import HybridIntegrator


def _step(final_error_m: float) -> StepResponse:
    """A 1 mm step that reaches the reference at 50 ms, ending ``final_error_m`` short."""
    t = np.arange(1000) * 1e-3
    reference = np.where(t >= 0.01, 1e-3, 0.0)
    position = np.where(t >= 0.05, 1e-3 - final_error_m, 0.0)
    return StepResponse(t, position, reference, np.zeros_like(t))


def test_the_tries_double_the_ramp_from_the_slowest_and_none_when_disabled():
    tries = _hybrid_tries(Settings.from_flat({}))
    assert [h.breakaway_ramp_a_per_s for h in tries] == [25.0, 50.0, 100.0, 200.0]
    assert all(h.enabled and h.breakaway_brake_a == 0.05 for h in tries)
    assert _hybrid_tries(Settings.from_flat({"hybrid_integrator.enabled": False})) == [HybridIntegrator()]


def test_the_slowest_ramp_that_settles_is_kept_else_the_one_that_holds_best():
    slow, mid, fast = (HybridIntegrator(enabled=True, breakaway_ramp_a_per_s=r) for r in (25.0, 50.0, 100.0))
    kept, _ = _kept_try([(slow, _step(3e-6)), (mid, _step(0.5e-6)), (fast, _step(0.1e-6))])
    assert kept is mid  # the first into ±1 µm, not the one closest to the target
    kept, _ = _kept_try([(slow, _step(3e-6)), (mid, _step(2e-6))])
    assert kept is mid  # none settles: the smallest error held
