"""The disk fills during a run: the recording ends cleanly and the axis is not disturbed.

* composed graph, an injected full disk (the bag writer's file system made small): the
  recorder stops recording, closes a readable bag for what it holds (its metadata says the
  disk filled), logs one ERROR with the path and the free space; the run goes on to its end
  and the table's path is, bit for bit, the one the fused offline loop computes without any
  fault: the control was not touched. With ``on_disk_full: stop_run`` the run stops cleanly
  instead, and run.json says why;
* separate processes on a real 3 MiB tmpfs (where the machine lets the test mount one; the
  composed cases need no mount): the same, through ``hls run``, whose run.json is written in
  full on the full disk; and ``hls run`` refuses to start on it with the space it needs.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from hls_tools.bag import read_bag, read_bag_metadata, reserve_bytes

from ..hls_tools.test_bag import _SmallDisk

pytestmark = [pytest.mark.ros, pytest.mark.slow]

DURATION_S = 0.5
#: Room for the bag beyond its close reserve: about 1600 of the run's 5000 steps [bytes].
ROOM_BYTES = 1 * 2**20


def _small_disk(monkeypatch, root: Path) -> None:
    from hls_tools.bag import writer as writer_module

    root.mkdir(parents=True, exist_ok=True)
    monkeypatch.setattr(writer_module, "os", _SmallDisk(root, reserve_bytes(262144) + ROOM_BYTES))


def test_a_full_disk_stops_the_recording_and_not_the_axis(tmp_path, monkeypatch, capfd):
    from hls_bringup.composed import ComposedGraph
    from hls_bringup.graph import graph_description
    from hls_tools.sweep.case import LOOP_NODES, CaseInputs, case_design, case_signals

    bag = tmp_path / "disk" / "bag"
    _small_disk(monkeypatch, tmp_path / "disk")
    graph = graph_description("case2", "step", bag_path=bag, duration_s=DURATION_S)
    with ComposedGraph(graph, tmp_path / "params") as composed:
        composed.wait_ready(timeout_s=60.0)
        progress = composed.run(stall_timeout_s=20.0)
        position = composed.sim.core.plant.position_m
        stopped = composed.recorder.recording_stopped
        composed.finish()
    steps = round(DURATION_S / 1e-4)
    assert progress.finished and progress.steps == steps  # the run went on to its end
    assert stopped is not None and "disk full" in stopped
    # The bag is closed and readable up to where the disk filled; its metadata says so.
    metadata = read_bag_metadata(bag)
    recorded = metadata.message_counts["/ballscrew/true_state"]
    assert 500 < recorded < steps, recorded
    assert "hls.disk_full" in metadata.custom_data
    data = read_bag(bag)
    # The table's path is the one of the fault-free fused loop: the control went on as if
    # nothing had happened (the recorded part, and the position at the end of the run).
    # One step more offline: its position at index `steps` is the table's after the run's last
    # period (a step depends only on the commands before it).
    inputs = CaseInputs(DURATION_S + 1e-4, {name: graph.node(name).flat_parameters() for name in LOOP_NODES})
    offline = case_signals(inputs, case_design(inputs))
    assert np.array_equal(data.true_state.position_m, offline["true_position_m"][:recorded])
    assert position == offline["true_position_m"][steps]
    log = capfd.readouterr().err
    errors = [line for line in log.splitlines() if "[ERROR]" in line and "[recorder]" in line]
    assert len(errors) == 1 and str(bag) in errors[0] and "bytes free" in errors[0], errors


def test_on_disk_full_stop_run_ends_the_run_cleanly_and_says_why(tmp_path, monkeypatch):
    from hls_bringup.composed import ComposedError, run_composed

    out = tmp_path / "disk" / "run"
    _small_disk(monkeypatch, tmp_path / "disk")
    params = tmp_path / "stop_run.yaml"
    params.write_text(yaml.safe_dump({"recorder": {"ros__parameters": {"on_disk_full": "stop_run"}}}))
    with pytest.raises(ComposedError, match="stopped.*disk full"):
        run_composed("case2", "step", out, [params], show_progress=False, duration_s=2.0, min_free_bytes=0)
    summary = json.loads((out / "run.json").read_text())
    assert "disk full" in summary["stopped"] and 0 < summary["steps"] < 20000
    assert read_bag_metadata(out / "bag").message_counts["/ballscrew/true_state"] > 0


@pytest.fixture
def tmpfs(tmp_path):
    """A 3 MiB tmpfs (the issue's), mounted for the test and unmounted after it."""
    mount = tmp_path / "tmpfs"
    mount.mkdir()
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=3m", "tmpfs", str(mount)], capture_output=True, text=True
    )
    if done.returncode != 0:
        pytest.skip(
            f"cannot mount a tmpfs here ({done.stderr.strip()}); the composed tests "
            "fill an injected disk instead"
        )
    try:
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], check=False)


@pytest.mark.serial
def test_hls_run_on_a_full_tmpfs_ends_cleanly_and_writes_run_json(tmpfs):
    command = [
        sys.executable,
        "-m",
        "hls_bringup.cli",
        "run",
        "--case",
        "case2",
        "--scenario",
        "step",
        "--quiet",
        "--duration",
        "1.0",
    ]
    refused = subprocess.run(
        [*command, "--out", str(tmpfs / "refused")], capture_output=True, text=True, timeout=120
    )
    assert refused.returncode == 1 and "MiB free, and the run needs about" in refused.stderr
    assert not (tmpfs / "refused" / "bag").exists()

    out = tmpfs / "run"
    done = subprocess.run(
        [*command, "--out", str(out), "--min-free-mb", "0"], capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 1, done.stdout + done.stderr
    assert "recording stopped: disk full" in done.stderr and "Traceback" not in done.stderr
    summary = json.loads((out / "run.json").read_text())  # whole, on the full disk
    assert summary["steps"] == 10000 and "disk full" in summary["recording_stopped"]
    assert all(code == 0 for code in summary["exit_codes"].values()), summary["exit_codes"]
    metadata = read_bag_metadata(out / "bag")
    assert 0 < metadata.message_counts["/ballscrew/true_state"] < 10000
    recorder_log = (out / "logs" / "recorder.log").read_text()
    assert recorder_log.count("[ERROR]") == 1 and "Traceback" not in recorder_log
    for log in (out / "logs").glob("*.log"):
        assert "Traceback" not in log.read_text() and "[FATAL]" not in log.read_text(), log
