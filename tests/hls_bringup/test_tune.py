"""``hls tune`` as a user runs it: a small tune to the end, its best.yaml taken by hls design
and by hls run's layering, a tune continued with a larger budget, a killed tune resumed,
and a bad spec refused with the key named."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest
import yaml

from hls_bringup.sweep import base_parameters_for
from hls_tools.tune.study import INTERRUPTED


def _hls(*args: str, timeout: float = 300.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "hls_bringup.cli", *args], capture_output=True, text=True, timeout=timeout
    )


def _write_spec(path: Path, trials: int, **extra) -> Path:
    spec = {
        "base": {"case": "case2"},
        "scenarios": ["step"],
        "parameters": {"gamma_factor": {"uniform": [1.05, 1.5]}, "q_sqrt[1]": {"loguniform": [20.0, 100.0]}},
        "uncertainty": {"grid": {"ballscrew_sim.friction.static_n": [150.0]}},
        "objective": [{"scenario": "step", "metric": "settling_time_s", "scale": 1e-3}],
        "constraints": {"phase_margin_deg": {"min": 45.0}, "ncf_margin": {"min": 0.3}},
        "budget": {"trials": trials, "seed": 3, "startup_trials": 3},
        "baselines": ["case2"],
    }
    spec.update(extra)
    path.write_text(yaml.safe_dump(spec))
    return path


def _rows(out: Path):
    # The tune replaces trials.parquet atomically, but pyarrow stats the file before it
    # reads it: a replacement in between reads as a short file. Read again.
    for _ in range(20):
        try:
            return pq.read_table(out / "trials.parquet").to_pylist()
        except OSError:
            time.sleep(0.05)
    return pq.read_table(out / "trials.parquet").to_pylist()


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_a_tune_ends_with_a_best_yaml_that_hls_design_and_hls_run_take(tmp_path):
    spec = _write_spec(tmp_path / "tune.yaml", trials=5)
    out = tmp_path / "tune"
    done = _hls("tune", str(spec), "--out", str(out), "--workers", "1")
    assert done.returncode == 0, done.stderr
    assert "tune: 5/5 trials" in done.stderr
    rows = _rows(out)
    assert [r["trial"] for r in rows] == list(range(5))
    feasible = [r for r in rows if r["feasible"]]
    best = min(feasible, key=lambda r: r["objective"])
    summary = (out / "summary.md").read_text()
    assert f"Best design: trial {best['trial']}" in summary and "Case 2" in summary
    # The Pareto figure plots step overshoot against ramp tracking: this tune has no ramp.
    assert not (out / "pareto.png").exists() and "No Pareto figure" in summary
    # best.yaml is a design_node params file: hls design designs the best trial's controller.
    designed = _hls("design", "--params", str(out / "best.yaml"), "--json")
    assert designed.returncode == 0, designed.stderr
    assert json.loads(designed.stdout)["gamma"] == pytest.approx(best["analysis.gamma"], rel=1e-12)
    # hls run --params layers it over the case as it layers any params file.
    _, params = base_parameters_for([out / "best.yaml"])("case2", "step")
    assert params["design_node"]["gamma_factor"] == pytest.approx(best["value.gamma_factor"])
    assert params["design_node"]["q_sqrt"][1] == pytest.approx(best["value.q_sqrt[1]"])
    # A larger budget continues the same study; the baselines are not computed again.
    baselines = (out / "baselines.json").stat().st_mtime_ns
    more = _hls("tune", str(spec), "--out", str(out), "--workers", "1", "--trials", "7")
    assert more.returncode == 0, more.stderr
    assert "tune: 2/2 trials (+5 from before)" in more.stderr
    assert [r["trial"] for r in _rows(out)] == list(range(7))
    assert (out / "baselines.json").stat().st_mtime_ns == baselines
    # Another spec in the same directory is refused: its trials would mix with these.
    other = _write_spec(tmp_path / "other.yaml", trials=5, scenarios=["step", "ramp"])
    refused = _hls("tune", str(other), "--out", str(out), "--workers", "1")
    assert refused.returncode == 2 and "holds a tune of another spec" in refused.stderr


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_a_killed_tune_resumes_and_asks_the_interrupted_designs_again(tmp_path):
    spec = _write_spec(tmp_path / "tune.yaml", trials=10)
    out = tmp_path / "tune"
    proc = subprocess.Popen(
        [sys.executable, "-m", "hls_bringup.cli", "tune", str(spec), "--out", str(out), "--workers", "2"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            if (out / "trials.parquet").exists() and len(_rows(out)) >= 3:
                break
            time.sleep(0.1)
        assert proc.poll() is None, "the tune ended before it could be killed"
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finished = len(_rows(out))
    assert 3 <= finished < 10
    resumed = _hls("tune", str(spec), "--out", str(out), "--workers", "1")
    assert resumed.returncode == 0, resumed.stderr
    rows = _rows(out)
    interrupted = [r for r in rows if r["error"] == INTERRUPTED]
    counted = [r for r in rows if r["error"] != INTERRUPTED]
    assert len(counted) == 10
    # Each interrupted design was asked again, as a later trial with the same values; a
    # trial killed before its values were sampled had no design to ask again.
    for row in interrupted:
        if row["value.gamma_factor"] is None:
            continue
        again = [
            r
            for r in counted
            if r["trial"] > row["trial"] and r["value.gamma_factor"] == row["value.gamma_factor"]
        ]
        assert again, row


def test_a_bad_spec_is_refused_with_the_key_named(tmp_path):
    spec = _write_spec(tmp_path / "tune.yaml", trials=5, parameters={"gamma_factr": {"uniform": [1.05, 1.5]}})
    done = _hls("tune", str(spec), "--out", str(tmp_path / "tune"))
    assert done.returncode == 2
    assert "parameters.gamma_factr" in done.stderr and "did you mean 'gamma_factor'" in done.stderr
    assert not (tmp_path / "tune" / "study.journal").exists()


@pytest.mark.slow
@pytest.mark.timeout(400)
def test_a_seed_gives_the_same_trials_and_winner_on_one_worker_or_two(tmp_path):
    """The sampler is told each batch's results in trial order: which worker finishes first
    changes nothing. The objective is the worst time to +-1 um (a plant that never gets there
    counts as its run's length) with the plants that hunt counted."""
    spec = _write_spec(
        tmp_path / "tune.yaml",
        trials=6,
        objective=[
            {"scenario": "step", "metric": "time_within_tolerance_s", "scale": 1e-3},
            {"scenario": "step", "metric": "hunting", "weight": 100.0},
        ],
        uncertainty={"grid": {"ballscrew_sim.friction.static_n": [120.0, 150.0]}},
        baselines=[],
    )
    spec_doc = yaml.safe_load(spec.read_text())
    spec_doc["budget"]["batch"] = 3
    spec.write_text(yaml.safe_dump(spec_doc))
    found = {}
    for workers in ("1", "2"):
        out = tmp_path / f"tune{workers}"
        done = _hls("tune", str(spec), "--out", str(out), "--workers", workers)
        assert done.returncode == 0, done.stderr
        found[workers] = [
            (r["trial"], r["value.gamma_factor"], r["value.q_sqrt[1]"], r["objective"]) for r in _rows(out)
        ]
    assert found["1"] == found["2"] and len(found["1"]) == 6
    assert all(row[3] is not None and math.isfinite(row[3]) for row in found["1"])
