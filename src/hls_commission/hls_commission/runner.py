"""Runs a stage's plan through a drive: read, check, hold-loop + injection, check, write.

Only the controller's :class:`~hls_controller.drive.Drive` interface is used, so a stage runs
the same on the ``simulated`` drive, a CANopen drive or a machine's own. Per period ``k``:

1. ``drive.read(k)`` -> position, velocity;
2. the :class:`~hls_commission.envelope.SafetyEnvelope` checks the measurement;
3. the holding loop (:mod:`hls_commission.holding`) plus the plan's injected current gives
   the command, which the envelope checks;
4. ``drive.write(command)``; the period is recorded.

A period without a measurement (the drive's read is NaN: a CANopen drive whose TPDO came
too late) keeps the last command, as the controller does, and is recorded with a NaN
position and counted; more than :data:`MAX_MISSING_MEASUREMENTS` of them in a row is a
breach (the drive's own limit usually faults first).

Clocks: ``wall`` runs period ``k`` at ``t_0 + k T`` (sleep, then spin the last 0.2 ms); a
period the loop wakes up to :data:`CATCH_UP_PERIODS` periods late for runs at once, and
the next ones follow as soon as each is done until the loop is on time again (a stall of
the machine costs timing, not data: each period is still one SYNC, one measurement and one
command); a period later than that is skipped (not recorded; the drive holds its current)
and counted. ``drive`` runs each period as soon as the last is done: for a drive that
advances its plant on each write (the ``simulated`` one), the same numbers, faster.

Whatever ends a stage early (an envelope breach, a drive fault, Ctrl-C) leaves the drive at
0 A and disabled, and the periods run so far recorded (:attr:`StageRunner.records`) before
the exception goes on. Between stages the drive holds 0 A, enabled, the table at rest.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass
from typing import Callable, Dict, List, Optional, TypeVar

import numpy as np

from hls_common.realtime import normal_scheduling
from hls_controller.drive import Drive

from .envelope import SafetyEnvelope
from .holding import HoldingLoop
from .plans import Plan, PlanBuilder

T = TypeVar("T")
#: How long each holding plan between stages lasts [s] (the work's end is seen this often).
_HOLD_SLICE_S = 0.05

__all__ = ["CATCH_UP_PERIODS", "MAX_MISSING_MEASUREMENTS", "RECORD_FIELDS", "StageRecord", "StageRunner"]

#: Columns of a stage's record (one row per period of its plan; NaN where not run).
RECORD_FIELDS = ("period", "position_m", "velocity_m_s", "reference_m", "command_a", "injection_a")

#: Periods in a row without a measurement before a stage is stopped.
MAX_MISSING_MEASUREMENTS = 10
#: How late [periods] the wall clock may wake for a period and still run it (module docstring).
CATCH_UP_PERIODS = 3
_SPIN_S = 2e-4  # the wall clock spins this long before each due time
_PROGRESS_PERIOD_S = 0.5


@dataclass
class StageRecord:
    """What one stage measured.

    Attributes
    ----------
    plan : Plan
    columns : dict of str to ndarray, shape (plan.periods,)
        :data:`RECORD_FIELDS`; a row that did not run is NaN (``period`` too).
    completed : bool
        The whole plan ran.
    skipped_periods : int
        Periods the wall clock woke too late for.
    missing_measurements : int
        Periods the drive gave no measurement for (NaN; the last command held).
    ended_by : str
        "" when completed, else why it stopped.
    """

    plan: Plan
    columns: Dict[str, np.ndarray]
    completed: bool = False
    skipped_periods: int = 0
    missing_measurements: int = 0
    ended_by: str = ""

    @property
    def ran(self) -> np.ndarray:
        """Boolean mask of the periods that ran."""
        return np.isfinite(self.columns["period"])


class StageRunner:
    """The loop of every stage (module docstring).

    Parameters
    ----------
    drive : Drive
    envelope : SafetyEnvelope
    holding : HoldingLoop
    clock : {'wall', 'drive'}
    progress : callable(str, float), optional
        Called with the stage's name and the fraction done, about twice a second.
    """

    def __init__(
        self,
        drive: Drive,
        envelope: SafetyEnvelope,
        holding: HoldingLoop,
        clock: str,
        progress: Optional[Callable[[str, float], None]] = None,
    ) -> None:
        if clock not in ("wall", "drive"):
            raise ValueError(f"clock must be wall or drive, got {clock!r}")
        self.drive = drive
        self.envelope = envelope
        self.holding = holding
        self.clock = clock
        self.period_s = float(drive.control_period_s)
        self.progress = progress or (lambda _name, _fraction: None)
        #: The next period number (periods count on across stages).
        self.next_period = 0
        #: Every stage run so far, the last one possibly incomplete.
        self.records: List[StageRecord] = []
        self._enabled = False

    def measure_position(self) -> float:
        """The drive's position [m] at 0 A: the first period that measures one (up to
        :data:`MAX_MISSING_MEASUREMENTS` + 1 periods, each counted)."""
        for _attempt in range(MAX_MISSING_MEASUREMENTS + 1):
            position, _velocity = self.drive.read(self.next_period)
            breach = self.envelope.measurement_breach(self.next_period, position, 0.0)
            self.drive.write(0.0)
            self.next_period += 1
            if math.isfinite(position):
                break
            if self.clock == "wall":
                time.sleep(self.period_s)
        if breach is not None:
            self._safe_state()
            raise breach
        return position

    def _safe_state(self) -> None:
        try:
            self.drive.hold()
        finally:
            self.drive.disable()
            self._enabled = False

    def stop(self) -> None:
        """0 A and the drive disabled (the end of a run)."""
        self._safe_state()

    def hold_during(self, work: Callable[[], T], margin_m: float) -> T:
        """``work()`` (the analysis between two stages), with the drive's cycle kept going.

        On the wall clock a real drive supervises its cycle (a CiA 402 drive faults when its
        SYNC stops for longer than its timeout) and the analysis can take longer: ``work``
        runs in a thread while this one holds the table where it is, in plans of
        :data:`_HOLD_SLICE_S` labelled ``hold`` (recorded like every stage). On the drive's
        clock, or with the drive not enabled, ``work()`` runs here.
        """
        if self.clock != "wall" or not self._enabled:
            return work()
        outcome: Dict[str, object] = {}

        def run_work() -> None:
            normal_scheduling()  # not at the loop's priority, which it inherits
            try:
                outcome["value"] = work()
            except BaseException as exc:  # noqa: BLE001 - raised again in this thread
                outcome["error"] = exc

        thread = threading.Thread(target=run_work, name="commission analysis", daemon=True)
        thread.start()
        position = self.measure_position()
        while thread.is_alive():
            builder = PlanBuilder("hold", position, self.period_s)
            builder.dwell(_HOLD_SLICE_S, "hold")
            self.run(builder.build(), margin_m)
        thread.join()
        if "error" in outcome:
            raise outcome["error"]  # type: ignore[misc]
        return outcome["value"]  # type: ignore[return-value]

    def run(self, plan: Plan, margin_m: float) -> StageRecord:
        """Run ``plan`` (the envelope checks its reference with ``margin_m`` first).

        Raises
        ------
        EnvelopeBreach
            The plan leaves the window (nothing ran), or a period breached the envelope.
        DriveError
            The drive faulted.
        KeyboardInterrupt
            Ctrl-C; the drive is at 0 A and disabled, the record kept.
        """
        self.envelope.check_plan(plan.name, plan.reference_m, margin_m)
        n = plan.periods
        columns = {name: np.full(n, np.nan) for name in RECORD_FIELDS}
        record = StageRecord(plan, columns)
        self.records.append(record)
        if not self._enabled:
            self.drive.enable()
            self._enabled = True
        try:
            self._loop(plan, record)
        except BaseException as exc:
            self._safe_state()
            record.ended_by = str(exc) if not isinstance(exc, KeyboardInterrupt) else "interrupted (Ctrl-C)"
            raise
        self.drive.hold()
        record.completed = True
        return record

    def _loop(self, plan: Plan, record: StageRecord) -> None:
        drive, envelope = self.drive, self.envelope
        kp = self.holding.proportional_a_per_m
        decay = self.holding.lowpass_decay
        gain = (1.0 - decay) * kp
        reference = plan.reference_m.tolist()
        injection = plan.injection_a.tolist()
        c = record.columns
        c_period, c_pos, c_vel = c["period"], c["position_m"], c["velocity_m_s"]
        c_ref, c_cmd, c_inj = c["reference_m"], c["command_a"], c["injection_a"]
        n = plan.periods
        first = self.next_period
        wall = self.clock == "wall"
        period_ns = int(round(self.period_s * 1e9))
        start_ns = time.monotonic_ns() + period_ns
        next_progress = time.monotonic() + _PROGRESS_PERIOD_S
        state = 0.0
        command = 0.0
        missing = 0
        j = 0
        try:
            while j < n:
                if wall:
                    due = start_ns + j * period_ns
                    now = time.monotonic_ns()
                    if now >= due + CATCH_UP_PERIODS * period_ns:
                        newest = min(n - 1, (now - start_ns) // period_ns)
                        record.skipped_periods += newest - j
                        j = newest
                        due = start_ns + j * period_ns
                    else:
                        wait = (due - now) * 1e-9 - _SPIN_S
                        if wait > 0.0:
                            time.sleep(wait)
                        while time.monotonic_ns() < due:
                            pass
                k = first + j
                position, velocity = drive.read(k)
                if math.isnan(position) and missing < MAX_MISSING_MEASUREMENTS:
                    # No measurement this period: the last command is held (module docstring).
                    missing += 1
                    record.missing_measurements += 1
                    drive.write(command)
                    c_period[j] = k
                    c_ref[j] = reference[j]
                    c_cmd[j] = command
                    c_inj[j] = injection[j]
                    j += 1
                    continue
                missing = 0
                if (
                    position < envelope.travel_min_m
                    or position > envelope.travel_max_m
                    or abs(velocity) > envelope.velocity_m_s
                    or not math.isfinite(position)
                    or not math.isfinite(velocity)
                ):
                    raise envelope.measurement_breach(k, position, velocity)
                state = decay * state + gain * (reference[j] - position)
                command = state + injection[j]
                if not abs(command) <= envelope.current_a:
                    raise envelope.command_breach(k, command)
                drive.write(command)
                c_period[j] = k
                c_pos[j] = position
                c_vel[j] = velocity
                c_ref[j] = reference[j]
                c_cmd[j] = command
                c_inj[j] = injection[j]
                j += 1
                if (j & 1023) == 0 and time.monotonic() >= next_progress:
                    next_progress = time.monotonic() + _PROGRESS_PERIOD_S
                    self.progress(plan.name, j / n)
        finally:
            self.next_period = first + j
        self.progress(plan.name, 1.0)
