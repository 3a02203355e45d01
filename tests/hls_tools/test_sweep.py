"""hls sweep's core without ROS: the spec's validation, a case against the ROS-free pieces it
is made of, rows on a LocalCluster against serial runs, the results store and the summary."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hls_bringup.sweep import base_parameters_for
from hls_tools.sweep.case import case_design, case_signals, lockstep_reference, run_case
from hls_tools.sweep.engine import chunks, run_cases, run_serial, validate_case
from hls_tools.sweep.errors import SweepSpecError
from hls_tools.sweep.spec import expand, parse_spec
from hls_tools.sweep.store import ResultsStore, row_schema
from hls_tools.sweep.summary import write_summary

BASE = base_parameters_for([])


def _cases(document, validate=validate_case):
    return expand(parse_spec(document, "spec.yaml"), BASE, validate)


def _spec(**extra):
    document = {"base": {"case": "case2", "scenario": "step"}, "duration_s": 0.3}
    document.update(extra)
    return document


# -- the spec ------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "document, message",
    [
        (
            _spec(grid={"ballscrew_sim.friction.static": [100.0]}),
            "is not a ballscrew_sim parameter (did you mean 'friction.static_n'?)",
        ),
        (
            _spec(grid={"ballscrew.friction.static_n": [100.0]}),
            "is not a node of the loop (NODE.PARAMETER) (did you mean 'ballscrew_sim'?)",
        ),
        (_spec(grid={"ballscrew_sim.executor": ["events"]}), "only shapes the ROS side"),
        (
            _spec(random={"samples": 3, "ballscrew_sim.plant.mass_kg": {"uniforn": [0.4, 0.6]}}),
            "is not a distribution (did you mean 'uniform'?)",
        ),
        (
            _spec(random={"samples": 3, "ballscrew_sim.plant.mass_kg": {"uniform": [0.6, 0.4]}}),
            "needs low <= high",
        ),
        (
            _spec(random={"samples": 0, "ballscrew_sim.plant.mass_kg": {"uniform": [0.4, 0.6]}}),
            "random.samples: must be an integer >= 1",
        ),
        (_spec(grid={"ballscrew_sim.plant.mass_kg": [0.49, -1.0]}), "plant.mass_kg"),
        (_spec(grid={"design_node.gamma_factor": [0.9]}), "gamma_factor"),
        (_spec(grid={"case": ["case3"]}), "unknown case 'case3'"),
        (_spec(grid={"design_node.sample_time": [1e-3]}), "the sample times differ"),
        (_spec(grdi={}), "is not a sweep spec key (did you mean 'grid'?)"),
        (
            _spec(
                grid={"ballscrew_sim.friction.static_n": [100.0]},
                summary={"heatmap": ["ballscrew_sim.friction.static", "case"]},
            ),
            "summary.heatmap:ballscrew_sim.friction.static: is not a swept key",
        ),
        (_spec(summary={"rank_by": "overshoot"}), "is not a metric (did you mean 'overshoot_pct'?)"),
        (
            _spec(
                grid={
                    "hls_controller.gains_source": ["design_json"],
                    "hls_controller.design_json_path": ["design.json"],
                }
            ),
            "cannot run in a sweep",
        ),
    ],
)
def test_a_bad_spec_is_refused_before_anything_runs_with_the_key_named(document, message):
    with pytest.raises(SweepSpecError) as info:
        _cases(document)
    assert message in str(info.value)


def test_the_grid_is_full_factorial_and_the_draws_are_shared_by_every_grid_point():
    cases = _cases(
        _spec(
            grid={"case": ["case1", "case2"], "ballscrew_sim.friction.static_n": [100.0, 150.0, 200.0]},
            random={
                "samples": 4,
                "seed": 7,
                "ballscrew_sim.plant.mass_kg": {"uniform": [0.4, 0.6]},
                "ballscrew_sim.encoder.noise_seed": {"randint": [0, 9]},
            },
        )
    )
    assert len(cases) == 2 * 3 * 4
    masses = [c.values["ballscrew_sim.plant.mass_kg"] for c in cases]
    assert masses[:4] == masses[4:8] == masses[-4:]  # common random numbers
    assert len(set(masses[:4])) == 4 and all(0.4 <= m <= 0.6 for m in masses)
    assert all(isinstance(c.values["ballscrew_sim.encoder.noise_seed"], int) for c in cases)
    assert {c.parameters["design_node"]["weight.preset"] for c in cases[:12]} == {"case1"}
    assert all(
        c.parameters["ballscrew_sim"]["plant.mass_kg"] == c.values["ballscrew_sim.plant.mass_kg"]
        for c in cases
    )
    assert len({c.case_id for c in cases}) == len(cases)
    assert len({c.design_key for c in cases}) == 2
    again = _cases(
        _spec(
            grid={"case": ["case1", "case2"], "ballscrew_sim.friction.static_n": [100.0, 150.0, 200.0]},
            random={
                "samples": 4,
                "seed": 7,
                "ballscrew_sim.plant.mass_kg": {"uniform": [0.4, 0.6]},
                "ballscrew_sim.encoder.noise_seed": {"randint": [0, 9]},
            },
        )
    )
    assert [c.case_id for c in again] == [c.case_id for c in cases]  # what resuming relies on


def test_chunks_keep_one_design_each_and_give_every_worker_several():
    cases = _cases(
        _spec(
            grid={"case": ["case1", "case2"]},
            random={"samples": 30, "ballscrew_sim.plant.mass_kg": {"uniform": [0.4, 0.6]}},
        )
    )
    planned = chunks(cases, workers=2)
    assert sum(len(group) for _, group in planned) == 60
    assert all(
        len({c.design_key for c in group}) == 1 and group[0].design_key == key for key, group in planned
    )
    assert len(planned) >= 8


# -- one case --------------------------------------------------------------------------------
def test_a_case_runs_the_loop_the_nodes_run():
    """The case's reference is the reference node's trajectory at the measurement stamps, and
    its loop is the fused loop with the design node's gains, the simulator's plant and the
    controller's options."""
    from ballscrew_sim.plant import PlantParameters
    from hls_controller.gains import ControllerGains
    from hls_design import design_from_params
    from hls_tools.closed_loop import simulate_closed_loop

    (inputs,) = _cases(_spec())
    design = case_design(inputs)
    expected_gains = ControllerGains.from_design(design_from_params({"weight.preset": "case2"}))
    for name in ("a", "b", "c", "d"):
        np.testing.assert_array_equal(getattr(design.gains, name), getattr(expected_gains, name))
    signals = case_signals(inputs, design)
    n = 3000
    r = np.full(n, 0.05)
    r[100:] = 0.05 + 1.0e-3  # the 1 mm step at 0.01 s, k = 100
    np.testing.assert_array_equal(signals["reference_m"], r)
    direct = simulate_closed_loop(expected_gains, PlantParameters.from_file(), r)
    np.testing.assert_array_equal(signals["command_a"], direct["command_a"])
    row = run_case(inputs, design)
    assert row["error"] is None and row["reference_kind"] == "step"
    assert 0.0 <= row["overshoot_pct"] < 1.0 and row["n_samples"] == n
    assert row["gamma"] == pytest.approx(design.gamma) and row["nu_gap"] == pytest.approx(0.0, abs=1e-6)
    assert row["certified_stable"] is True and row["diverged"] is False


def test_the_trajectory_is_sampled_at_the_simulators_stamps():
    from hls_controller.controller_config import ControllerNodeConfig, ReferenceNodeConfig

    (inputs,) = _cases(_spec(base={"case": "case2", "scenario": "ramp"}))
    reference = ReferenceNodeConfig.from_params(inputs.parameters["reference_node"])
    controller = ControllerNodeConfig.from_params(inputs.parameters["hls_controller"])
    r, rv = lockstep_reference(reference, controller, 500, 1e-4)
    t = np.arange(500) * 1e-4
    moving = t >= 0.01
    np.testing.assert_allclose(r[moving], 0.05 + 1e-4 * (t[moving] - 0.01), atol=1e-15)
    assert np.all(r[~moving] == 0.05) and np.all(rv[moving] == 1e-4)


def test_the_certificate_grows_with_the_plant_mismatch():
    cases = _cases(_spec(grid={"ballscrew_sim.plant.mass_kg": [0.49, 0.6, 2.0]}))
    design = case_design(cases[0])
    gaps = [run_case(c, design)["nu_gap"] for c in cases]
    assert gaps[0] == pytest.approx(0.0, abs=1e-6) and 0.0 < gaps[1] < gaps[2] <= 1.0


def test_a_design_that_fails_gives_rows_that_say_why():
    cases = _cases(_spec(grid={"design_node.reduced_order": [9]}), validate=None)
    (row,) = run_serial(cases)
    assert "design failed" in row["error"] and "reduced_order" in row["error"]


# -- many cases ------------------------------------------------------------------------------
SMALL = _spec(
    grid={"case": ["case1", "case2", "pid"]},
    random={
        "samples": 4,
        "seed": 3,
        "ballscrew_sim.plant.mass_kg": {"uniform": [0.4, 0.6]},
        "ballscrew_sim.friction.static_n": {"normal": [110.0, 10.0]},
    },
)


def _table_rows(store):
    table = store.read()
    return {row["case_id"]: row for row in table.to_pylist()}


def _same(a, b):
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_rows_on_a_local_cluster_equal_a_serial_run(tmp_path):
    cases = _cases(SMALL)
    spec = parse_spec(SMALL, "spec.yaml")
    store = ResultsStore(tmp_path, row_schema({k: [c.values[k] for c in cases] for k in spec.swept_keys}))
    stats = run_cases(cases, store, workers=2)
    assert stats["workers"] == 2 and stats["designs"] == 3
    rows = _table_rows(store)
    assert len(rows) == len(cases) == 12
    serial = {row["case_id"]: row for row in run_serial(cases)}
    for case_id, row in rows.items():
        expected = serial[case_id]
        for key, value in expected.items():
            if key == "wall_time_s":
                continue
            assert _same(row[key], value), (case_id, key, row[key], value)
    summary = write_summary(store.read(), spec, tmp_path)
    text = summary.read_text()
    assert "| Case 2 | 4 | 0 |" in text and "wins on `overshoot_pct`" in text
    # The positioning table counts every design's steps, a never-settled one as the worst.
    positioning = summary_table(text, "## Positioning to ±1 µm")
    for design in ("Case 1", "Case 2", "PID"):
        steps = [r for r in rows.values() if r["design"] == design]
        row = positioning[design]
        settled = sum(
            r["time_within_tolerance_s"] == r["time_within_tolerance_s"]
            and r["time_within_tolerance_s"] is not None
            for r in steps
        )
        assert row[0] == str(len(steps)) and row[1].startswith(f"{settled} (")
        assert row[5] == str(sum(r["positioning_state"] == "hunting" for r in steps))
        assert row[6] == str(sum(r["positioning_state"] == "stuck" for r in steps))
        if settled < len(steps):
            assert row[4] == "never"
    assert (tmp_path / "figures" / "nu_gap_scatter.png").stat().st_size > 10_000
    assert "figures/heatmap_overshoot_pct.png" in text


def summary_table(text: str, heading: str):
    """``{first cell: [other cells]}`` of the markdown table after ``heading``."""
    lines = text.split(heading, 1)[1].splitlines()
    rows = [line for line in lines if line.startswith("| ")]
    table = {}
    for line in rows[1:]:
        if line.startswith("| design") or line.startswith("|---"):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        table[cells[0]] = cells[1:]
    return table


def test_the_store_writes_whole_parts_and_knows_what_is_done(tmp_path):
    cases = _cases(_spec(random={"samples": 3, "ballscrew_sim.plant.mass_kg": {"uniform": [0.4, 0.6]}}))
    schema = row_schema(
        {"ballscrew_sim.plant.mass_kg": [c.values["ballscrew_sim.plant.mass_kg"] for c in cases]}
    )
    store = ResultsStore(tmp_path, schema)
    rows = list(run_serial(cases))
    store.write(rows[:2])
    store.write(rows[2:])
    assert store.done_case_ids() == {c.case_id for c in cases}
    assert not list(store.path.glob(".*.tmp"))
    table = store.read()
    assert table.schema == schema and table.num_rows == 3
    (store.path / "part-broken.parquet").write_bytes(b"not parquet")
    with pytest.raises(Exception, match="part-broken.parquet: not a readable results part"):
        store.done_case_ids()


def test_a_packed_chunk_unpacks_into_the_same_cases():
    from hls_tools.sweep.engine import pack_chunk, unpack_chunk

    cases = _cases(
        _spec(
            grid={"case": ["case2", "pid"]},
            random={
                "samples": 3,
                "ballscrew_sim.plant.mass_kg": {"uniform": [0.4, 0.6]},
                "ballscrew_sim.encoder.noise_seed": {"randint": [0, 5]},
            },
        )
    )
    base, deltas = pack_chunk(cases)
    assert sum(len(d) for _, diff, _ in deltas for d in diff.values()) < 5 * len(cases)
    again = unpack_chunk(base, deltas)
    assert [c.parameters for c in again] == [c.parameters for c in cases]
    assert [c.case_id for c in again] == [c.case_id for c in cases]
    assert [c.values for c in again] == [c.values for c in cases]
