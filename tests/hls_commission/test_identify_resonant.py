"""hls commission on simulated axes with a first resonance between 150 and 600 Hz drawn at random within ±50 % of the defaults:
identification recovers mass·Kt within 3 %, Fv within 10 %, Fs and Fc within 5 %, the resonance within 5 %."""
from __future__ import annotations

import pytest

SEEDS = (3, 4)


def relative(got: float, want: float) -> float:
    return abs(got / want - 1.0)


@pytest.mark.slow
@pytest.mark.parametrize("seed", SEEDS)
def test_identification_recovers_the_resonant_axis(commission_run, seed):
    truth, result, log = commission_run(seed, True)
    assert result.status == "done", (result.message, log)
    assert result.model.kind == "two_mass", log
    assert relative(result.model.values["resonance_hz"], truth["resonance_hz"]) < 0.05
    identified = result.identified
    # mass and force constant as one gain: K/M (Kt/R from the datasheet, as the user gives it)
    want = truth["plant.torque_constant_n_m_per_a"] / truth["plant.screw_constant_m_per_rad"] \
        / truth["plant.mass_kg"]
    assert relative(result.model.values["inertia_gain_m_s2_per_a"], want) < 0.03
    assert relative(identified["plant.mass_kg"], truth["plant.mass_kg"]) < 0.03
    assert relative(identified["plant.viscous_friction_n_s_per_m"],
                    truth["plant.viscous_friction_n_s_per_m"]) < 0.10
    for name in ("friction.static_n", "friction.coulomb_n"):
        assert relative(identified[name], truth[name]) < 0.05, name
    # Every output a user gets.
    for name in ("identified.yaml", "design.yaml", "report.md", "friction.png", "frf.png",
                 "loop.png", "twin_step.png", "measurements.npz", "identification.json"):
        assert (result.out / name).is_file(), name
    print(f"\nseed {seed}: " + ", ".join(
        f"{name} {identified[name]:.5g} (truth {truth[name]:.5g})"
        for name in ("plant.mass_kg", "plant.viscous_friction_n_s_per_m", "friction.static_n",
                     "friction.coulomb_n", "friction.stribeck_velocity_m_s")) + (f", resonance {result.model.values['resonance_hz']:.5g} Hz (truth {truth['resonance_hz']:.5g})" if "resonance_hz" in truth else ""))


@pytest.mark.slow
def test_a_resonance_the_design_cannot_handle_is_refused_with_the_reason(tmp_path):
    """Designed for a rigid model (commission.model.resonance: rigid), the measured resonance
    keeps the nu-gap above every b(P,K) the preset reaches: refused, and the reason says so
    and where; the axis is still identified and the drive disabled."""
    from tests.hls_commission.conftest import commissioned

    truth, result, log = commissioned(tmp_path, SEEDS[0], True,
                                      extra="  model: {resonance: rigid}\n")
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
