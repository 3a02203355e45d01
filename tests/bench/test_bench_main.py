"""``python -m bench``: a benchmark that fails costs only its own figures."""

from __future__ import annotations

import json
import types

import bench.__main__ as bench_main
from bench import Figure


def test_a_failing_benchmark_is_reported_and_the_others_are_kept(tmp_path, monkeypatch):
    for name in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "RMW_IMPLEMENTATION"):
        monkeypatch.setenv(name, "unchanged")  # isolate_ros sets these; restored afterwards
    ran = []

    def fails(quick, out_dir):
        ran.append("offline")
        raise RuntimeError("the run did not finish in 90 s")

    def works(quick, out_dir):
        ran.append("design")
        return [Figure("design", "whole design", 6.0, "ms", target="<= 50", met=True)]

    modules = {
        "bench.offline": types.SimpleNamespace(run=fails),
        "bench.design": types.SimpleNamespace(run=works),
    }
    monkeypatch.setattr(bench_main.importlib, "import_module", modules.__getitem__)
    assert bench_main.main(["offline", "design", "--out", str(tmp_path)]) == 1
    assert ran == ["offline", "design"]
    report = json.loads((tmp_path / "bench.json").read_text())
    assert report["failed"] == {"offline": "RuntimeError: the run did not finish in 90 s"}
    assert [f["name"] for f in report["figures"]] == ["whole design"]
    assert set(report["load_after"]) == {"offline", "design"}

    from bench.readme_table import render

    assert "offline failed: RuntimeError: the run did not finish in 90 s" in render([report])
