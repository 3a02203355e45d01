"""hls commission on rigid simulated axes drawn at random within ±50 % of the defaults:
identification recovers mass·Kt within 3 %, Fv within 10 %, Fs and Fc within 5 %."""
from __future__ import annotations

import pytest

SEEDS = (1, 2)


def relative(got: float, want: float) -> float:
    return abs(got / want - 1.0)


@pytest.mark.slow
@pytest.mark.parametrize("seed", SEEDS)
def test_identification_recovers_the_rigid_axis(commission_run, seed):
    truth, result, log = commission_run(seed, False)
    assert result.status == "done", (result.message, log)
    assert result.model.kind == "rigid", log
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
                     "friction.coulomb_n", "friction.stribeck_velocity_m_s")))
