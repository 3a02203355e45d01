"""The breakaway slide (``hls_commission.breakaway``) against the simulator's table: a table
at rest driven just past its static friction for one control period slides what the law
says, at most and within a few per cent once the period is long against the table's
start (the Stribeck drag it leaves out); and the longest period whose slide fits a band."""

from __future__ import annotations

import math

import pytest

from ballscrew_sim.plant import BallscrewPlant, PlantParameters
from hls_commission.breakaway import breakaway_slide_m, longest_period_within_s


def _simulated_slide_m(params: PlantParameters, force_n: float) -> float:
    plant = BallscrewPlant(params)
    start = plant.position_m
    plant.advance(force_n / params.force_per_ampere_n_per_a)
    return plant.position_m - start


@pytest.mark.parametrize(("period_s", "least_fraction"), [(4e-3, 0.95), (1e-3, 0.8)])
def test_a_breakaway_slides_what_the_law_says_in_one_period(period_s, least_fraction):
    # Sub-steps well below M/Fv (0.1 ms) and no encoder: the table's own motion.
    params = PlantParameters(
        control_period_s=period_s, substeps=int(period_s / 1e-5), encoder_resolution_m=0.0
    )
    force_n = 1.01 * params.static_friction_n
    simulated = _simulated_slide_m(params, force_n)
    law = breakaway_slide_m(
        params.mass_kg, force_n, params.coulomb_friction_n, params.viscous_friction_n_s_per_m, period_s
    )
    assert least_fraction * law <= simulated <= law, (simulated, law)


def test_the_slide_grows_with_the_period_and_the_longest_period_fits_the_band():
    axis = (0.49, 100.0, 80.0, 5000.0)
    slides = [breakaway_slide_m(*axis, period_s) for period_s in (1e-4, 2.5e-4, 1e-3, 4e-3)]
    assert slides == sorted(slides) and slides[0] < 1e-6 < slides[-1]
    longest = longest_period_within_s(1e-6, *axis)
    assert breakaway_slide_m(*axis, longest) == pytest.approx(1e-6, rel=1e-8)
    # Long against M/Fv the slide is (Fs - Fc)/Fv per period: 4 mm/s for 4 ms.
    assert breakaway_slide_m(*axis, 4e-3) == pytest.approx(4e-3 * (4e-3 - 0.49 / 5000.0), rel=1e-6)


def test_a_table_whose_static_friction_is_its_coulomb_friction_does_not_jump():
    assert breakaway_slide_m(0.49, 80.0, 80.0, 5000.0, 4e-3) == 0.0
    assert longest_period_within_s(1e-6, 0.49, 80.0, 80.0, 5000.0) == math.inf
