"""docs/regression.md, "Regression tests for your machine", as a user runs it.

Every ``sh`` block of the page runs, in order, with bash in an empty directory outside the
repository (the venv's ``bin`` first on PATH, this test's isolated DDS domain), and must exit
as the page says (0, or the ``<!-- exit: N -->`` before it). The page's blocks make a
baseline, regress against it on a design change (the metric named, the JUnit file written),
compare directories and signals, refuse a typo in a tolerances file, and run the pytest
plugin from a project of their own with the venv's pytest. The files they leave are then
checked here too.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import List, Tuple

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.timeout(900)]

PAGE = Path(__file__).resolve().parents[2] / "docs" / "regression.md"
_BLOCK = re.compile(r"(?:<!-- exit: (\d+) -->\n)?```sh\n(.*?)```", re.S)


def page_blocks(text: str) -> List[Tuple[int, str]]:
    """``[(expected exit status, script)]`` of the page's ``sh`` blocks, in order."""
    return [(int(code or 0), script) for code, script in _BLOCK.findall(text)]


@pytest.fixture(scope="module")
def worked_through(tmp_path_factory):
    """The page's blocks, run; ``(directory, [(status, script, output)])``."""
    directory = tmp_path_factory.mktemp("my_machine")
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTEST_")}
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    done = []
    for expected, script in page_blocks(PAGE.read_text()):
        run = subprocess.run(
            ["bash", "-c", script],
            cwd=directory,
            env=env,
            text=True,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            timeout=600,
        )
        done.append((expected, script, run.returncode, run.stdout))
        assert run.returncode == expected, (
            f"docs/regression.md block exited {run.returncode}, the page says {expected}:\n"
            f"{script}\n--- output ---\n{run.stdout[-6000:]}"
        )
    return directory, done


def test_the_page_has_the_blocks_it_says_it_has():
    blocks = page_blocks(PAGE.read_text())
    assert sum(code == 1 for code, _ in blocks) >= 3 and any(code == 2 for code, _ in blocks)
    assert any("hls regress" in script and "--junit" in script for _, script in blocks)
    assert any("pytest" in script and "--hls-update-baselines" in script for _, script in blocks)


def test_every_block_of_the_page_exits_as_it_says(worked_through):
    _directory, done = worked_through
    assert len(done) == len(page_blocks(PAGE.read_text()))


def _output(done, needle: str) -> str:
    return next(out for _code, script, _status, out in done if needle in script)


def test_the_design_change_regresses_naming_the_metric_and_the_junit_file_parses(worked_through):
    directory, done = worked_through
    out = _output(done, "--junit regress.xml")
    assert "hls regress: FAILED" in out
    assert re.search(r"case2_step: settling_time_s: higher by [0-9.e+-]+ > ", out), out
    root = ET.parse(directory / "regress.xml").getroot()
    failed = {
        case.get("name")
        for suite in root.iter("testsuite")
        for case in suite.iter("testcase")
        if case.find("failure") is not None
    }
    assert "settling_time_s" in failed and int(root.get("failures")) == len(failed)
    assert root.get("errors") == "0"
    figure = directory / "plots" / "case2_step.png"
    assert figure.is_file() and figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "figure: plots/case2_step.png" in out


def test_wider_tolerances_pass_the_same_change_and_a_typo_is_named(worked_through):
    _directory, done = worked_through
    assert "hls regress: passed" in _output(done, "--tolerances tol.yaml --failures-only\n")
    assert (
        "typo.yaml:metrics.setling_time_s: is not a metric of metrics.json (did you mean 'settling_time_s'?)"
    ) in _output(done, "typo.yaml")


def test_signals_are_aligned_by_stamp_and_the_position_differs(worked_through):
    _directory, done = worked_through
    out = _output(done, "--signals")
    assert "signal position_m: max |difference|" in out and "aligned by stamp" in out
    assert "signal position_m" in out.split("hls regress: FAILED")[1]


def test_the_plugin_works_from_a_project_outside_the_repository(worked_through):
    directory, done = worked_through
    written = _output(done, "--hls-update-baselines")
    assert "hls: baselines written (--hls-update-baselines)" in written
    assert "tests/baselines/case2_step (test_my_axis.py::test_my_axis): new" in written
    assert "1 passed" in written
    baseline = directory / "tests" / "baselines" / "case2_step"
    assert sorted(p.name for p in baseline.iterdir()) == ["bag", "metrics.json", "params", "run.json"]
    failing = _output(done, "gamma_factor: 1.5/gamma_factor: 1.1")
    assert "1 failed" in failing and "regressed against" in failing
    # Back to the faster design: settling improves, the current it takes regresses.
    assert re.search(r"peak_current_a .* REGRESSED", failing), failing
    assert str(Path(__file__).resolve().parents[2]) not in str(directory)
