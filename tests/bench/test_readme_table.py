"""The performance table script (bench.readme_table) on a given bench.json."""

from __future__ import annotations

import json

import pytest

from bench import Figure
from bench.readme_table import BEGIN, END, GOALS_BEGIN, GOALS_END, main, render, render_goals, replace_block


def _report(figures, quick=True, loads=None):
    return {
        "quick": quick,
        "benchmarks": sorted({f.benchmark for f in figures}),
        "load_after": loads or {},
        "elapsed_s": 12.5,
        "figures": [f.to_dict() for f in figures],
    }


LOCKSTEP = [
    Figure("lockstep", "baseline: Python loop", 200_000.0, "steps/s"),
    Figure(
        "lockstep",
        "(a) processes, events, synchronous",
        2_000.0,
        "steps/s",
        target=">= 5000",
        met=False,
        baseline="Python loop without ROS",
        ratio=0.01,
        extra={
            "floor_steps_per_s": 4_000.0,
            "fraction_of_floor": 0.5,
            "floor": "Float64 ping-pong, 2 processes, events, synchronous",
        },
    ),
    Figure("lockstep", "    real-time factor at 10 kHz", 0.2, "", target=">= 1.0", met=False),
]
OFFLINE = [
    Figure(
        "offline",
        "fused njit closed loop",
        7.5e7,
        "substeps/s",
        target=">= 3e7",
        met=True,
        baseline="pure-Python loop",
        ratio=1000.0,
    )
]


def test_rows_put_the_fraction_first_next_to_the_floor():
    table = render([_report(LOCKSTEP, loads={"lockstep": "load average 3.00"})], ["a.json"])
    lines = table.splitlines()
    assert lines[0] == (
        "From `a.json` (quick run of lockstep, 12.5 s; machine load after each: lockstep: load average 3.00)."
    )
    row = next(line for line in lines if "(a) processes" in line)
    assert row == (
        "| lockstep | (a) processes, events, synchronous | **0.5** of floor | 2,000 steps/s"
        " | Float64 ping-pong, 2 processes, events, synchronous: 4,000 steps/s"
        " | >= 5000 steps/s (missed) |"
    )
    # The floor wins over the baseline ratio; sub-figures are marked, not indented.
    assert "| lockstep | ↳ real-time factor at 10 kHz |  | 0.2 |  | >= 1.0 (missed) |" in lines


def test_without_a_floor_the_ratio_to_the_baseline_and_the_baseline_value():
    row = next(line for line in render([_report(OFFLINE)]).splitlines() if "fused" in line)
    assert row == (
        "| offline | fused njit closed loop | **1,000×** baseline | 7.5×10⁷ substeps/s"
        " | pure-Python loop: 75,000 substeps/s | >= 3e7 substeps/s (met) |"
    )


def test_a_later_report_replaces_a_benchmark_and_keeps_the_others():
    newer = [
        Figure(
            "lockstep",
            "(a) processes, events, synchronous",
            3_000.0,
            "steps/s",
            extra={"floor_steps_per_s": 5_000.0, "fraction_of_floor": 0.6, "floor": "ping-pong"},
        )
    ]
    table = render([_report(LOCKSTEP + OFFLINE), _report(newer, quick=False)], ["old", "new"])
    assert "2,000 steps/s" not in table and "**0.6** of floor | 3,000 steps/s" in table
    assert "7.5×10⁷ substeps/s" in table
    assert "From `old` (quick run of offline" in table and "From `new` (full run of lockstep" in table


def _written(tmp_path, figures, readme_text):
    """The bench.json of ``figures`` and a README of ``readme_text``, after ``--write``."""
    bench_json = tmp_path / "bench.json"
    bench_json.write_text(json.dumps(_report(figures)))
    readme = tmp_path / "README.md"
    readme.write_text(readme_text)
    assert main([str(bench_json), "--write", str(readme)]) == 0
    return bench_json, readme


def test_write_replaces_only_the_marked_block(tmp_path):
    bench_json, readme = _written(
        tmp_path, OFFLINE, f"# Title\n\nbefore\n{BEGIN}\n| old | table |\n{END}\nafter\n"
    )
    text = readme.read_text()
    assert text.startswith(f"# Title\n\nbefore\n{BEGIN}\nFrom `{bench_json}`")
    assert text.endswith(f"|\n{END}\nafter\n")
    assert "| old | table |" not in text and "7.5×10⁷ substeps/s" in text
    # Idempotent: a second write gives the same file.
    main([str(bench_json), "--write", str(readme)])
    assert readme.read_text() == text


def test_missing_or_repeated_markers_are_refused():
    with pytest.raises(ValueError):
        replace_block("no markers", "table")
    with pytest.raises(ValueError):
        replace_block(f"{BEGIN}\n{END}\n{BEGIN}\n{END}\n", "table")
    with pytest.raises(ValueError):
        replace_block(f"{END}\n{BEGIN}\n", "table")


def test_the_goals_are_every_figure_with_a_target_named_after_its_parent():
    goals = render_goals([_report(LOCKSTEP + OFFLINE)]).splitlines()
    assert goals[0] == "1 of 3 goals met."
    assert (
        "| lockstep | (a) processes, events, synchronous | 2,000 steps/s | **0.5** of floor"
        " | >= 5000 steps/s | **missed** |"
    ) in goals
    assert (
        "| lockstep | (a) processes, events, synchronous › real-time factor at 10 kHz | 0.2 |"
        "  | >= 1.0 | **missed** |"
    ) in goals
    assert (
        "| offline | fused njit closed loop | 7.5×10⁷ substeps/s | **1,000×** baseline"
        " | >= 3e7 substeps/s | met |"
    ) in goals
    assert not any("baseline: Python loop" in line for line in goals)


def test_write_fills_the_goals_block_too_when_the_file_has_one(tmp_path):
    _, readme = _written(
        tmp_path, LOCKSTEP, f"{GOALS_BEGIN}\nold goals\n{GOALS_END}\ntext\n{BEGIN}\nold\n{END}\n"
    )
    text = readme.read_text()
    assert text.startswith(f"{GOALS_BEGIN}\n0 of 2 goals met.\n") and "old goals" not in text
    assert "\ntext\n" in text and "| lockstep | ↳ real-time factor" in text
