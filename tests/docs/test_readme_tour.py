"""The README's five-minute tour, block by block, as a new user runs it.

Each ``sh`` block of the "A five-minute tour" section runs in order with bash, in a
directory of its own that holds links to the clone's ``.venv`` and ``examples`` (the tour's
``runs/`` land there, not in the clone). A block's background jobs are stopped (SIGTERM, as
a user's Ctrl-C would) when the block ends. What each step should leave is checked.
"""

from __future__ import annotations

import re
import subprocess
import time
from pathlib import Path
from typing import List

import pytest

# Five steps of a new user, two of them runs through the graph: about 4 min on a quiet
# 2-core machine, more beside the other worker.
pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.timeout(900)]

REPO = Path(__file__).resolve().parents[2]
#: Stop a block's background jobs when it ends, and wait for them.
_STOP_JOBS = (
    "trap 'status=$?; for job in $(jobs -p); do kill -TERM $job || true; done; "
    "wait || true; exit $status' EXIT\n"
)


def tour_blocks(readme: str) -> List[str]:
    """The ``sh`` blocks of the README's tour section, in order."""
    start = readme.index("## A five-minute tour")
    end = readme.index("\n## ", start + 1)
    return re.findall(r"```sh\n(.*?)```", readme[start:end], flags=re.S)


def test_the_tour_has_its_five_steps():
    blocks = tour_blocks((REPO / "README.md").read_text())
    assert len(blocks) == 5
    # Commands of the venv only: nothing the tour runs needs a ROS installation.
    assert all(block.startswith(".venv/bin/") for block in blocks)


def test_every_block_of_the_tour_runs_and_leaves_what_it_says(tmp_path):
    (tmp_path / ".venv").symlink_to(REPO / ".venv")
    (tmp_path / "examples").symlink_to(REPO / "examples")
    outputs = []
    for number, block in enumerate(tour_blocks((REPO / "README.md").read_text()), start=1):
        started = time.monotonic()
        done = subprocess.run(
            ["bash", "-c", "set -e\n" + _STOP_JOBS + block],
            cwd=tmp_path,
            capture_output=True,
            text=True,
            timeout=600,
        )
        assert done.returncode == 0, f"step {number}:\n{block}\n{done.stdout}\n{done.stderr}"
        outputs.append(done.stdout)
        print(f"step {number}: {time.monotonic() - started:.1f} s")
    runs = tmp_path / "runs"
    assert "gamma" in outputs[0].lower() or "γ" in outputs[0]
    assert (runs / "tour" / "bag" / "metadata.yaml").is_file()
    assert (runs / "tour" / "report" / "report.md").is_file()
    assert "/ballscrew/joint_states" in outputs[2]
    assert "3 of 3 goals reached" in outputs[3], outputs[3]
    # Case 1 against Case 2: a regression, named, and the JUnit file written.
    assert "regressed: exit 1" in outputs[4], outputs[4]
    assert (runs / "regress.xml").is_file()
