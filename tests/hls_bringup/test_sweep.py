"""``hls sweep`` as a user runs it: an external Dask scheduler, a killed and resumed sweep, and
one case replayed through the ROS graph, whose bag must give the row's metrics."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

import pyarrow.parquet as pq

DASK = Path(sys.executable).parent / "dask"


def _hls(*args: str, timeout: float = 300.0, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "hls_bringup.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        **kwargs,
    )


def _write_spec(path: Path, samples: int, duration_s: float = 0.3, **extra) -> Path:
    spec = {
        "base": {"case": "case2", "scenario": "step"},
        "duration_s": duration_s,
        "grid": {"ballscrew_sim.friction.static_n": [100.0, 140.0]},
        "random": {"samples": samples, "seed": 1, "ballscrew_sim.plant.mass_kg": {"uniform": [0.4, 0.6]}},
    }
    spec.update(extra)
    path.write_text(yaml.safe_dump(spec))
    return path


def _rows(out: Path):
    return pq.read_table(out / "results.parquet").to_pylist()


def _stop_group(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_a_sweep_runs_on_an_external_scheduler_and_its_workers(tmp_path):
    """The path to a real cluster: `dask scheduler` and `dask worker` started on their own,
    the sweep connecting with --scheduler."""
    scheduler_file = tmp_path / "scheduler.json"
    env = {**os.environ, "DASK_DISTRIBUTED__WORKER__DAEMON": "False"}
    scheduler = subprocess.Popen(
        [
            str(DASK),
            "scheduler",
            "--host",
            "127.0.0.1",
            "--port",
            "0",
            "--no-dashboard",
            "--scheduler-file",
            str(scheduler_file),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
        env=env,
    )
    workers = []
    try:
        deadline = time.monotonic() + 60
        while not scheduler_file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        address = json.loads(scheduler_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        for _ in range(2):
            workers.append(
                subprocess.Popen(
                    [
                        str(DASK),
                        "worker",
                        address,
                        "--nworkers",
                        "1",
                        "--nthreads",
                        "1",
                        "--no-dashboard",
                        "--no-nanny",
                    ],
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                    start_new_session=True,
                    env=env,
                )
            )
        spec = _write_spec(tmp_path / "spec.yaml", samples=3)
        result = _hls("sweep", str(spec), "--out", str(tmp_path / "out"), "--scheduler", address)
        assert result.returncode == 0, result.stderr
        assert f"to run on {address}" in result.stderr
        rows = _rows(tmp_path / "out")
        assert len(rows) == 6 and all(r["error"] is None for r in rows)
        record = json.loads((tmp_path / "out" / "sweep.json").read_text())
        assert record["workers"] == 2 and record["scheduler"] == address
    finally:
        for proc in [*workers, scheduler]:
            _stop_group(proc)


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_a_killed_sweep_keeps_what_finished_and_a_rerun_computes_only_the_rest(tmp_path):
    spec = _write_spec(tmp_path / "spec.yaml", samples=150, duration_s=0.5)
    out = tmp_path / "out"
    command = [
        sys.executable,
        "-m",
        "hls_bringup.cli",
        "sweep",
        str(spec),
        "--out",
        str(out),
        "--workers",
        "1",
        "--quiet",
    ]
    first = subprocess.Popen(
        command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True
    )
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and len(list((out / "results.parquet").glob("part-*"))) < 2:
            time.sleep(0.02)
    finally:
        _stop_group(first)  # SIGKILL: the sweep and its LocalCluster
    parts = {p.name: p.stat().st_mtime_ns for p in (out / "results.parquet").glob("part-*")}
    assert len(parts) >= 2
    kept = {r["case_id"] for r in _rows(out)}
    assert 0 < len(kept) < 300, "the first run must have been killed part way"
    second = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert second.returncode == 0, second.stderr
    assert f"300 cases (1 designs), {len(kept)} already in" in second.stderr
    for name, mtime in parts.items():  # nothing finished was rewritten
        assert (out / "results.parquet" / name).stat().st_mtime_ns == mtime
    rows = _rows(out)
    ids = [r["case_id"] for r in rows]
    assert len(ids) == len(set(ids)) == 300 and kept <= set(ids)
    assert json.loads((out / "sweep.json").read_text())["ran"] == 300 - len(kept)


@pytest.mark.ros
@pytest.mark.timeout(400)
def test_a_replayed_case_gives_the_rows_metrics_through_the_ros_graph(tmp_path):
    # The robust case: the design node serves the 2-DOF four-input controller, which the
    # controller node runs on the reference as well as the errors, with its hybrid
    # integrator (standstill, ramp, brake, in position) on the measurements it receives; the
    # 1-DOF Case 2 path is checked against ROS runs by the golden bags and the lockstep graph
    # tests. One ROS run here, at a friction the hybrid integrator was not tuned on, and with
    # the simulator's LuGre model (pre-sliding creep under the ramp).
    spec = _write_spec(
        tmp_path / "spec.yaml",
        samples=1,
        duration_s=0.5,
        grid={
            "case": ["robust"],
            "ballscrew_sim.friction.static_n": [130.0],
            "ballscrew_sim.friction.coulomb_n": [65.0],
            "ballscrew_sim.friction.model": ["lugre"],
        },
    )
    out = tmp_path / "out"
    result = _hls("sweep", str(spec), "--out", str(out), "--workers", "1", "--quiet")
    assert result.returncode == 0, result.stderr
    for row in _rows(out):
        replay = _hls("sweep", "--replay", str(out), row["case_id"], timeout=300)
        assert replay.returncode == 0, replay.stdout + replay.stderr
        assert "every metric equal" in replay.stdout, replay.stdout
        metrics = next((out / "replay" / row["case_id"] / "report").glob("*/metrics.json"))
        bag = json.loads(metrics.read_text())
        assert bag["overshoot_pct"] == row["overshoot_pct"]
        assert bag["n_samples"] == row["n_samples"] == 5000
        assert bag["label"] == row["design"] == "Case 2 2-DOF + hybrid integrator"
        assert bag["positioning_state"] == row["positioning_state"] == "settled"
