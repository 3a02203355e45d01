"""Commissioning a drive with a long period, 4 ms (what the CANopen bridge between processes
carries), end to end on the ``simulated`` drive (as fast as it goes): the design is placed
where the design node's checks allow at that period (a fifth of Nyquist), and the twin runs
at 4 ms. A placement must not start from the preset's crossover, which a 4 ms loop cannot
carry, and the twin must not keep the sub-steps of a 0.1 ms plant."""

from __future__ import annotations

import io
import json
import math

import pytest

from hls_commission.commission import commission
from hls_commission.settings import load_commission_file

pytestmark = [pytest.mark.slow]

PERIOD_S = 4.0e-3


def test_a_4_ms_drive_is_commissioned_end_to_end(tmp_path):
    (tmp_path / "my_axis.yaml").write_text(
        "axis:\n"
        "  drive:\n"
        "    plugin: simulated\n"
        f"    control_period_s: {PERIOD_S}\n"
        "commission:\n"
        "  clock: drive\n"
        "  frf: {period_samples: 512, periods: 4}\n"
        "  design: {min_crossover_rad_s: 30.0}\n"
    )
    axis, settings = load_commission_file(tmp_path / "my_axis.yaml")
    log = io.StringIO()
    result = commission(axis, settings, tmp_path / "out", stream=log)
    assert result.status == "done", log.getvalue()
    assert result.model.values["plant.mass_kg"] == pytest.approx(axis["plant.mass_kg"], rel=0.03)
    crossover = result.design.result.continuous_margins.crossover_rad_s
    assert crossover <= 0.2 * math.pi / PERIOD_S, log.getvalue()
    assert result.design.result.spec.sample_time == pytest.approx(PERIOD_S)
    assert math.isfinite(result.twin.metrics()["settling_time_1um_s"]), log.getvalue()
    assert (tmp_path / "out" / "design.yaml").exists()
    # At 4 ms a breakaway of the default axis slides (100 - 80) N / 5000 N s/m for about a
    # period, 16 µm: said in the progress, the summary and the report.
    slide = json.loads((tmp_path / "out" / "identification.json").read_text())["breakaway"]
    assert slide["slide_m"] == pytest.approx(result.breakaway_slide_m) and 14e-6 < slide["slide_m"] < 17e-6
    assert 0.3e-3 < slide["longest_period_within_band_s"] < 0.4e-3
    assert "warning: at 4 ms a breakaway slides about 1" in log.getvalue()
    assert (
        "no correction from standstill is smaller than ±1 µm" in (tmp_path / "out" / "report.md").read_text()
    )


def test_a_twin_that_cannot_run_ends_in_an_error_with_everything_written(tmp_path, monkeypatch):
    from ballscrew_sim.drive import simulated_drive
    from hls_commission import commission as pipeline
    from hls_common.drive_interface import DriveError

    (tmp_path / "my_axis.yaml").write_text(
        f"axis:\n  drive:\n    control_period_s: {PERIOD_S}\n"
        "commission:\n  clock: drive\n  frf: {period_samples: 512, periods: 4}\n"
        "  design: {min_crossover_rad_s: 30.0}\n"
    )
    axis, settings = load_commission_file(tmp_path / "my_axis.yaml")

    def refuse(*_args, **_kwargs):
        raise DriveError("drive.params_file: the twin's plugin refused it")

    monkeypatch.setattr(pipeline, "load_drive", refuse)
    log = io.StringIO()
    result = pipeline.commission(
        axis, settings, tmp_path / "out", stream=log, drive=simulated_drive(control_period_s=PERIOD_S)
    )
    assert result.status == "error" and "twin step: drive.params_file" in result.message, log.getvalue()
    assert result.exit_code == 1
    for name in ("identification.json", "report.md", "measurements.npz", "identified.yaml"):
        assert (tmp_path / "out" / name).exists(), name
