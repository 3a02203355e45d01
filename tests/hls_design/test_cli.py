"""`hls design` command logic (hls_design.cli.main) and the rclpy-free core."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from hls_design import design_from_params
from hls_design.cli import main

REQUIRED_KEYS = (
    "gamma_min",
    "gamma",
    "ncf_margin",
    "controller_continuous",
    "controller_discrete",
    "reduced_order",
    "controller_poles",
    "crossover_rad_s",
    "phase_margin_deg",
    "gain_margin_db",
    "discrete_closed_loop_stable",
)


def run(capsys, argv):
    code = main(argv)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_summary_shows_the_design(capsys):
    code, out, _ = run(capsys, [])
    assert code == 0
    reference = design_from_params({})
    assert f"gamma_min = {reference.gamma_min:.5g}" in out
    assert f"crossover {reference.continuous_margins.crossover_rad_s:.4g} rad/s" in out
    assert "Eq. 18" in out and "Eq. 19" in out and "Eq. 20" in out
    assert "stable" in out


def test_json_has_the_required_keys_and_matches_the_library(capsys):
    code, out, _ = run(capsys, ["--json", "--preset", "eq9"])
    assert code == 0
    document = json.loads(out)
    for key in REQUIRED_KEYS:
        assert key in document
    for key in ("a", "b", "c", "d", "dt"):
        assert key in document["controller_discrete"]
    reference = design_from_params({"weight.preset": "eq9"})
    assert document["crossover_rad_s"] == pytest.approx(reference.continuous_margins.crossover_rad_s)
    assert document["inputs"]["weight.preset"] == "eq9"


def test_params_file_and_set_overrides(capsys, tmp_path):
    params = tmp_path / "mine.yaml"
    params.write_text(
        "design_node:\n  ros__parameters:\n    gamma_factor: 1.5\n    weight:\n      preset: case1\n"
    )
    code, out, _ = run(capsys, ["--json", "--params", str(params), "--set", "reduced_order=3"])
    assert code == 0
    document = json.loads(out)
    assert document["gamma_factor"] == 1.5
    assert document["inputs"]["weight.preset"] == "case1"
    assert document["reduced_order"] == 3
    # --preset wins over the file.
    code, out, _ = run(capsys, ["--json", "--params", str(params), "--preset", "case2"])
    assert json.loads(out)["inputs"]["weight.preset"] == "case2"


def test_refused_design_exits_1_and_names_the_parameter(capsys):
    code, out, err = run(capsys, ["--json", "--set", "sample_time=1e-3"])
    assert code == 1
    document = json.loads(out)
    assert document["parameter"] == "sample_time"
    assert document["details"]["max_abs_discrete_pole"] > 1
    assert "sample_time" in err and "UNSTABLE" in err
    code, _, err = run(capsys, ["--set", "plant.mas_kg=1"])
    assert code == 1 and "plant.mas_kg" in err


def test_malformed_params_file_is_reported(capsys, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("design_node: {ros__parameters: [1, 2\n")
    code, _, err = run(capsys, ["--params", str(bad)])
    assert code == 1 and str(bad) in err and "not valid YAML" in err


def test_usage_error_exits_2(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--preset", "eq18"])
    assert info.value.code == 2


@pytest.mark.slow
def test_plots_are_written_as_png(capsys, tmp_path):
    code, out, _ = run(capsys, ["--plots", str(tmp_path / "figs")])
    assert code == 0
    names = sorted(p.name for p in (tmp_path / "figs").iterdir())
    assert names == sorted(
        [
            "fig6_disturbance_to_position.png",
            "fig7_controller_gain.png",
            "loop_bode.png",
            "sensitivity.png",
            "ncf_margin.png",
            "nyquist.png",
        ]
    )
    for name in names:
        data = (tmp_path / "figs" / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20000
        assert name in out


@pytest.mark.slow
def test_python_dash_m_runs_the_cli():
    completed = subprocess.run(
        [sys.executable, "-m", "hls_design", "--json"], capture_output=True, text=True, timeout=60
    )
    assert completed.returncode == 0, completed.stderr
    assert json.loads(completed.stdout)["discrete_closed_loop_stable"] is True


@pytest.mark.slow
def test_core_modules_do_not_import_rclpy():
    code = (
        "import sys\n"
        "import hls_design, hls_design.cli, hls_design.design, hls_design.plots, "
        "hls_design.report, hls_design.analysis, hls_design.synthesis, "
        "hls_design.reduction, hls_design.discretise, hls_design.blas\n"
        "hls_design.design_from_params({})\n"
        "bad = sorted(m for m in sys.modules if m == 'rclpy' or m.startswith('rclpy.'))\n"
        "print(','.join(bad))\n"
    )
    completed = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert completed.returncode == 0, completed.stderr
    assert completed.stdout.strip() == ""
