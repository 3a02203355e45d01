"""Oversized sweeps and tunes: estimated and refused before anything runs; cases streamed."""

from __future__ import annotations

import time
import tracemalloc

import pytest
import yaml

from hls_bringup.sweep import base_parameters_for
from hls_bringup.sweep import main as sweep_main
from hls_bringup.tune import main as tune_main
from hls_tools.sweep.engine import stream_chunks
from hls_tools.sweep.errors import SweepError
from hls_tools.sweep.estimate import check_limit, sweep_estimate
from hls_tools.sweep.spec import case_count, iter_cases, parse_spec

BASE = base_parameters_for([])
#: 1000 x 1000: the issue's grid of a million points.
MILLION = {
    "ballscrew_sim.friction.static_n": [100.0 + 0.01 * i for i in range(1000)],
    "ballscrew_sim.plant.mass_kg": [0.4 + 1e-4 * i for i in range(1000)],
}


def _spec(grid, **extra):
    return parse_spec({"base": {"case": "case2", "scenario": "step"}, "grid": grid, **extra})


def test_a_million_cases_are_counted_and_estimated_without_building_them():
    tracemalloc.start()
    start = time.perf_counter()
    spec = _spec(
        MILLION,
        random={"samples": 3, "seed": 0, "ballscrew_sim.friction.coulomb_n": {"uniform": [60.0, 80.0]}},
    )
    estimate = sweep_estimate(spec, BASE, workers=2)
    elapsed = time.perf_counter() - start
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert case_count(spec) == estimate.cases == 3_000_000 and estimate.designs == 1
    assert estimate.steps == 3_000_000 * 10_000  # 1 s of the step at 10 kHz
    assert estimate.wall_s > 3600 and estimate.memory_bytes > 1e9
    assert elapsed < 5.0 and peak < 50e6, (elapsed, peak)
    with pytest.raises(
        SweepError, match="3,000,000 cases.*more than --max-cases 100,000.*--max-cases 3000000"
    ):
        check_limit(estimate, 100_000, "hls sweep")
    # The cases stream: the first ones come at once, the million is never held.
    first = [c.values for c, _ in zip(iter_cases(spec, BASE), range(3))]
    assert [v["ballscrew_sim.friction.static_n"] for v in first] == [100.0] * 3


def test_streamed_chunks_hold_each_designs_cases_until_a_chunk_is_full():
    spec = _spec(
        {
            "design_node.gamma_factor": [1.1, 1.2],
            "ballscrew_sim.friction.static_n": [100.0 + i for i in range(25)],
        }
    )
    cases = iter_cases(spec, BASE)
    planned = list(stream_chunks(cases, workers=1, total_cost_s=0.5))
    assert sum(len(group) for _, group in planned) == 50
    assert len({key for key, _ in planned}) == 2
    assert all(len({c.design_key for c in group}) == 1 for _, group in planned)


def test_hls_sweep_refuses_the_million_with_the_estimate(tmp_path, capsys):
    spec = tmp_path / "big.yaml"
    spec.write_text(yaml.safe_dump({"base": {"case": "case2", "scenario": "step"}, "grid": MILLION}))
    start = time.perf_counter()
    assert sweep_main([str(spec), "--out", str(tmp_path / "out"), "--workers", "2"]) == 2
    err = capsys.readouterr().err
    assert time.perf_counter() - start < 30.0
    assert "1,000,000 cases" in err and "--max-cases 1000000" in err and " h on 2 workers" in err
    assert not (tmp_path / "out").exists()


def test_hls_tune_refuses_a_million_plants_with_the_estimate(tmp_path, capsys):
    spec = tmp_path / "tune.yaml"
    spec.write_text(
        yaml.safe_dump(
            {
                "base": {"case": "case2"},
                "scenarios": ["step"],
                "parameters": {"gamma_factor": {"uniform": [1.05, 1.4]}},
                "uncertainty": {"grid": MILLION},
                "objective": [{"scenario": "step", "metric": "overshoot_pct"}],
                "budget": {"trials": 10},
                "baselines": [],
            }
        )
    )
    assert tune_main([str(spec), "--out", str(tmp_path / "out"), "--workers", "2"]) == 2
    err = capsys.readouterr().err
    assert "10,000,010 cases" in err and "more than --max-cases" in err, err
    assert not (tmp_path / "out").exists()
