"""``hls recover``, and what the reader and the report say about a bag that was not closed."""

from __future__ import annotations

import json

import pytest

from hls_tools.bag import BagError, read_bag, read_bag_metadata
from hls_tools.recover import main as recover
from hls_tools.report import bag_integrity, write_report

from .synthetic import second_order_step, write_run_bag


def _killed_bag(tmp_path):
    """A run's bag as a killed recorder leaves it: no metadata.yaml."""
    bag = write_run_bag(tmp_path / "bag", second_order_step(0.5, 80.0, 1e-3, 0.01, 1e-4, 0.3))
    (bag / "metadata.yaml").unlink()
    return bag


def test_recover_rebuilds_a_killed_bag_and_the_report_says_so(tmp_path, capsys):
    bag = _killed_bag(tmp_path)
    with pytest.raises(BagError, match=f"hls recover {bag}"):
        read_bag(bag)
    assert recover([str(bag)]) == 0
    out = capsys.readouterr().out
    assert f"{bag}: recovered" in out and "bag.mcap.killed" in out
    assert read_bag_metadata(bag).message_counts["/ballscrew/true_state"] == 3001
    assert recover([str(bag)]) == 0 and "complete already" in capsys.readouterr().out
    result = write_report([bag], tmp_path / "report")
    metrics = next(iter(result["runs"].values()))
    assert metrics["bag_integrity"]["state"] == "recovered"
    assert "the bag is recovered" in (tmp_path / "report" / "report.md").read_text()


def test_recover_names_what_it_cannot_rebuild(tmp_path, capsys):
    assert recover([str(tmp_path / "nothing")]) == 2
    assert "is not a directory" in capsys.readouterr().err


def test_integrity_from_the_metadata():
    assert bag_integrity({})["state"] == "complete"
    full = bag_integrity({"hls.disk_full": json.dumps({"messages": 120, "free_bytes": 0})})
    assert full["state"] == "truncated" and "after 120 messages" in full["detail"]
    assert bag_integrity({"hls.recovered": json.dumps({"chunks": 3})})["state"] == "recovered"
