"""``hls design --friction-box``: the design, then its verdict over a box of friction values."""

from __future__ import annotations

import subprocess
import sys

import pytest
import yaml


def _design(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "hls_bringup.cli", "design", *args],
        capture_output=True,
        text=True,
        timeout=600,
    )


@pytest.fixture
def box(tmp_path):
    path = tmp_path / "box.yaml"
    path.write_text(
        yaml.safe_dump(
            {
                "friction": {"static_n": [140.0, 180.0], "coulomb_n": [60.0, 70.0]},
                "models": ["switch"],
                "samples": 6,
                "seed": 1,
                "duration_s": 1.5,
            }
        )
    )
    return path


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_the_verdict_finds_the_2dof_hunting_and_the_robust_case_free_of_it(box, tmp_path):
    linear = _design(
        "--preset",
        "case2_2dof",
        "--friction-box",
        str(box),
        "--workers",
        "1",
        "--quiet",
        "--out",
        str(tmp_path / "linear"),
    )
    assert linear.returncode == 0, linear.stderr
    assert "gamma" in linear.stdout  # the design's summary comes first
    assert "loop: Case 2 2-DOF\n" in linear.stdout and "verdict: HUNTS in the box" in linear.stdout
    assert "describing-function screen (a screen, not a certificate)" in linear.stdout
    robust = _design(
        "--preset",
        "robust",
        "--friction-box",
        str(box),
        "--workers",
        "1",
        "--quiet",
        "--out",
        str(tmp_path / "robust"),
    )
    assert robust.returncode == 0, robust.stderr
    assert "loop: Case 2 2-DOF + hybrid integrator" in robust.stdout
    assert "6 plants: 6 settled, 0 stuck, 0 hunting" in robust.stdout
    assert "verdict: free of hunting over the box" in robust.stdout
    assert "not applicable: the hybrid integrator" in robust.stdout


def test_a_bad_box_is_refused_naming_its_key(tmp_path):
    path = tmp_path / "box.yaml"
    path.write_text("friction: {static_n: [100.0]}\n")
    result = _design("--preset", "case2", "--friction-box", str(path))
    assert result.returncode == 1
    assert "box.yaml:friction.static_n: must be [low, high]" in result.stderr
