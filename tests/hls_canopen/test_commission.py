"""``hls commission`` through the ``canopen_cia402`` master against the simulated CiA 402
drive, both on one in-process virtual bus (the suite's default axis behind the drive): every
stage over CANopen in real time at a SYNC every 4 ms, the axis recovered within the
commissioning issue's bounds, the 4 ms period's breakaway warning given, and the drive
disabled at the end."""

from __future__ import annotations

import io
import json
import math

import pytest

from hls_commission.commission import commission
from hls_commission.settings import load_commission_file

pytestmark = [pytest.mark.slow, pytest.mark.serial, pytest.mark.timeout(240)]

PERIOD_S = 4.0e-3


def test_commissioning_over_canopen_recovers_the_axis_and_leaves_the_drive_disabled(rig_factory, tmp_path):
    from ballscrew_sim.plant import PlantParameters
    from hls_canopen.drive import canopen_cia402

    rig = rig_factory()
    plant = PlantParameters()  # the rig's drive runs the default axis
    # Both ends of the bus share this interpreter: the start-up heap freeze, a full collection
    # of about 0.1 s with everything imported, silences both heartbeats for longer than the
    # 0.1 s timeouts of canopen_cia402.yaml, the file for a real drive (a busy host does the
    # same to cia402_drive, which canopen_1khz.yaml rides through with 0.5 s).
    params_file = rig.params_file(**{"heartbeat.drive_timeout_s": 0.5, "heartbeat.master_timeout_s": 0.5})
    (tmp_path / "my_axis.yaml").write_text(
        "axis:\n"
        "  drive:\n"
        "    plugin: canopen_cia402\n"
        f"    params_file: {json.dumps(params_file)}\n"
        f"    control_period_s: {PERIOD_S}\n"
        "commission:\n"
        "  clock: wall\n"
        "  realtime: {priority: 50}\n"
        "  frf: {period_samples: 512, periods: 4}\n"
        "  design: {min_crossover_rad_s: 30.0}\n"
    )
    axis, settings = load_commission_file(tmp_path / "my_axis.yaml")
    log = io.StringIO()
    drive = canopen_cia402(control_period_s=PERIOD_S, params_file=params_file)
    rig.drives.append(drive)
    result = commission(axis, settings, tmp_path / "out", stream=log, drive=drive)
    text = log.getvalue()
    assert result.status == "done", text + "\n".join(rig.log)
    fitted = {**result.friction.values, **result.model.values}
    assert fitted["plant.mass_kg"] == pytest.approx(plant.mass_kg, rel=0.03), text
    assert fitted["friction.static_n"] == pytest.approx(plant.static_friction_n, rel=0.05), text
    assert fitted["friction.coulomb_n"] == pytest.approx(plant.coulomb_friction_n, rel=0.05), text
    assert fitted["plant.viscous_friction_n_s_per_m"] == pytest.approx(
        plant.viscous_friction_n_s_per_m, rel=0.1
    )
    assert result.design.accepted
    assert result.design.result.continuous_margins.crossover_rad_s <= 0.2 * math.pi / PERIOD_S
    assert "warning: at 4 ms a breakaway slides about" in text
    for name in ("identified.yaml", "design.yaml", "report.md", "identification.json", "measurements.npz"):
        assert (tmp_path / "out" / name).exists(), name
    assert rig.slave.state == "switch_on_disabled", rig.log[-3:]
