"""A simulated CiA 402 drive and the canopen_cia402 master on one in-process virtual bus."""

from __future__ import annotations

import itertools
import time
from typing import Callable, Dict, Iterator, Optional

import pytest

_CHANNELS = itertools.count()
PERIOD_S = 1.0e-3


class Rig:
    """The simulated drive on a ``virtual`` bus and what a test needs around it."""

    def __init__(
        self, tmp_path, slave_class=None, plant_overrides: Optional[Dict] = None, sync_timeout_s: float = 0.1
    ) -> None:
        import can
        import canopen

        from ballscrew_sim.cia402_slave import Cia402Slave
        from ballscrew_sim.plant import PlantParameters

        self.tmp_path = tmp_path
        self.channel = f"hls_canopen_test_{next(_CHANNELS)}"
        self.network = canopen.Network(can.Bus(interface="virtual", channel=self.channel))
        self.network.connect()
        self.log = []
        cls = slave_class or Cia402Slave
        self.slave = cls(
            self.network,
            2,
            PlantParameters(substeps=11, **(plant_overrides or {})),
            sync_timeout_s=sync_timeout_s,
            log=self.log.append,
        )
        self.slave.start()
        self.drives = []

    def params_file(self, **overrides) -> str:
        from hls_common.params_file import dump_params_file

        values = {
            "eds_path": "package://ballscrew_sim/config/cia402_drive.eds",
            "bus.interface": "virtual",
            "bus.channel": self.channel,
            **overrides,
        }
        return str(
            dump_params_file(
                {"/**/canopen_cia402": values}, self.tmp_path / f"canopen_{len(self.drives)}.yaml"
            )
        )

    def master(self, period_s: float = PERIOD_S, **overrides):
        from hls_canopen.drive import canopen_cia402

        drive = canopen_cia402(control_period_s=period_s, params_file=self.params_file(**overrides))
        self.drives.append(drive)
        return drive

    def close(self) -> None:
        for drive in self.drives:
            drive.close()
        self.slave.close()
        self.network.disconnect()


@pytest.fixture
def rig_factory(tmp_path) -> Iterator[Callable[..., Rig]]:
    import sys

    rigs = []
    # Master, drive and the bus's threads in one process hand the interpreter on several
    # times a period (what drive.gil_switch_interval_s sets in a node).
    saved = sys.getswitchinterval()
    sys.setswitchinterval(1e-4)
    # SCHED_FIFO for this thread and the bus threads it starts (as the nodes run them), so
    # that the period's deadline is the software's, not a busy machine's; normal afterwards.
    import os

    fifo = False
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(40))
        fifo = True
    except (OSError, AttributeError):
        pass

    def make(**kwargs) -> Rig:
        rig = Rig(tmp_path, **kwargs)
        rigs.append(rig)
        return rig

    yield make
    for rig in rigs:
        rig.close()
    sys.setswitchinterval(saved)
    if fifo:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))


@pytest.fixture
def rig(rig_factory) -> Rig:
    return rig_factory()


class Cycler:
    """The loop a controller runs, at the period, with a hold-position law: ``run(n)``."""

    def __init__(self, drive, period_s: float = PERIOD_S, current_a: Optional[float] = None) -> None:
        self.drive = drive
        self.current_a = current_a  # a constant current instead of the hold law
        #: (period, position [m], the SYNC it answered: the drive's cycle count after the read)
        self.syncs = []
        self.period_s = period_s
        self.k = 0
        self.target_m: Optional[float] = None
        self.measurements = []
        self.due = time.monotonic()

    def run(self, periods: int, on_period: Optional[Callable[[int], None]] = None) -> None:
        """``periods`` periods; a DriveError propagates (after the period's ``k`` is kept)."""
        import math

        for _ in range(periods):
            self.due += self.period_s
            pause = self.due - time.monotonic()
            if pause > 0:
                time.sleep(pause)
            else:
                self.due = time.monotonic()
            if on_period is not None:
                on_period(self.k)
            position, velocity = self.drive.read(self.k)
            self.measurements.append((self.k, position))
            self.syncs.append((self.k, position, int(self.drive._counts["cycles"])))
            current = 0.0
            if self.current_a is not None:
                current = self.current_a
            elif math.isfinite(position):
                if self.target_m is None:
                    self.target_m = position
                current = 3000.0 * (self.target_m - position) - 30.0 * velocity
            self.drive.write(current)
            self.k += 1
