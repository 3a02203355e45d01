"""hls commission on rigid simulated axes drawn at random within ±50 % of the defaults:
identification recovers mass·Kt within 3 %, Fv within 10 %, Fs and Fc within 5 %."""

from __future__ import annotations

import pytest

from .plants import check_identification

SEEDS = (1, 2)


@pytest.mark.slow
@pytest.mark.parametrize("seed", SEEDS)
def test_identification_recovers_the_rigid_axis(commission_run, seed):
    truth, result, log = commission_run(seed, False)
    assert result.status == "done", (result.message, log)
    assert result.model.kind == "rigid", log
    print(f"\nseed {seed}: " + check_identification(truth, result, log))
