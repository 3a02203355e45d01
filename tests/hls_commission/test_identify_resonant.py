"""hls commission on simulated axes with a first resonance between 150 and 600 Hz drawn at random within ±50 % of the defaults:
identification recovers mass·Kt within 3 %, Fv within 10 %, Fs and Fc within 5 %, the resonance within 5 %."""

from __future__ import annotations

import pytest

from .plants import check_identification, relative

#: Seed 6 (298 Hz, Fs 142 N) is the axis whose proportional holding loop stops 0.25 mm into
#: the envelope's 0.5 mm move: static friction's lag, which the move check allows for.
SEEDS = (3, 4, 6)


@pytest.mark.slow
@pytest.mark.parametrize("seed", SEEDS)
def test_identification_recovers_the_resonant_axis(commission_run, seed):
    truth, result, log = commission_run(seed, True)
    assert result.status == "done", (result.message, log)
    assert result.model.kind == "two_mass", log
    resonance_hz = result.model.values["resonance_hz"]
    assert relative(resonance_hz, truth["resonance_hz"]) < 0.05
    print(
        f"\nseed {seed}: "
        + check_identification(truth, result, log)
        + f", resonance {resonance_hz:.5g} Hz (truth {truth['resonance_hz']:.5g})"
    )


@pytest.mark.slow
def test_a_resonance_the_design_cannot_handle_is_refused_with_the_reason(tmp_path):
    """Designed for a rigid model (commission.model.resonance: rigid), the measured resonance
    keeps the nu-gap above every b(P,K) the preset reaches: refused, and the reason says so
    and where; the axis is still identified and the drive disabled."""
    from tests.hls_commission.conftest import commissioned

    truth, result, log = commissioned(tmp_path, SEEDS[0], True, extra="  model: {resonance: rigid}\n")
    assert result.status == "refused" and result.exit_code == 3, (result.message, log)
    reason = result.design.reason
    assert "does not exceed the nu-gap" in reason, reason
    assert result.design.nu_gap_design >= result.design.ncf_margin_model
    # The distance peaks at the resonance the rigid model does not have.
    assert relative(result.design.peak_hz, truth["resonance_hz"]) < 0.15, reason
    assert "design refused" in result.message and "design refused" in log
    assert not (result.out / "design.yaml").exists()
    assert (result.out / "identified.yaml").is_file()
    assert "Refused" in (result.out / "report.md").read_text()
