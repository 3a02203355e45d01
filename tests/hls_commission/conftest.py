"""Commissioning runs shared by a test module: one per simulated axis (they take seconds)."""

from __future__ import annotations

import io

import pytest

from hls_commission.commission import commission
from hls_commission.settings import load_commission_file
from tests.hls_commission.plants import draw_truth, write_commissioning_file, write_truth_axis


def commissioned(directory, seed: int, resonance: bool, extra: str = ""):
    """``(truth, result, log)`` of ``hls commission`` on a drawn axis."""
    truth = draw_truth(seed, resonance)
    truth_axis = write_truth_axis(truth, directory / "truth.yaml")
    params = write_commissioning_file(truth_axis, truth, directory / "my_axis.yaml", extra)
    axis, settings = load_commission_file(params)
    log = io.StringIO()
    result = commission(axis, settings, directory / "out", stream=log)
    return truth, result, log.getvalue()


@pytest.fixture(scope="module")
def commission_run(tmp_path_factory):
    cache = {}

    def run(seed: int, resonance: bool):
        key = (seed, resonance)
        if key not in cache:
            cache[key] = commissioned(tmp_path_factory.mktemp(f"axis{seed}"), seed, resonance)
        return cache[key]

    return run
