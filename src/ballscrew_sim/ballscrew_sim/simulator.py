"""The simulator's stepping logic without ROS: lockstep and real-time bookkeeping.

:class:`SimulatorCore` owns a :class:`~ballscrew_sim.plant.BallscrewPlant` and decides,
for each event the node sees (a command, a timer tick, pause/resume, reset, a timeout
check), whether a new measurement is to be published. The node only turns its answers
into messages, so the exact-count guarantees below are tested here without DDS.

Lockstep guarantees
-------------------
* Measurement k is taken at ``t_k = k Ts`` and command k is applied over ``[t_k, t_k+1)``;
  a new measurement is taken only after the command for the previous one arrived.
* With ``stop_time_s > 0`` exactly ``N = round(stop_time_s / Ts)`` measurements
  (k = 0..N-1) are taken and N commands applied; then the core is *finished*.
* A NaN/inf command is rejected (counted) but still completes the step, holding the
  previously applied current, so the loop cannot hang on bad input.
* While paused, a command for the pending measurement is held and applied on resume.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Dict, Mapping, Optional, Tuple

from ballscrew_sim.errors import PlantParameterError
from ballscrew_sim.plant import BallscrewPlant, PlantParameters
from hls_common.realtime import LOOP_QOS_CHOICES, realtime_priority_problem

__all__ = ["SimSettings", "SimulatorCore", "MODES", "EXECUTORS", "Outcome"]

MODES = ("lockstep", "realtime")
EXECUTORS = ("events", "single_threaded")


class Outcome:
    """What the node must do after an event."""

    NOTHING = 0
    MEASURED = 1    # a new measurement was taken: publish /clock, joint_states, true_state
    FINISHED = 2    # the run reached stop_time_s: publish the 'finished' diagnostic


def _finite_number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise PlantParameterError(name, f"must be a number, got {value!r}")
    if not math.isfinite(value):
        raise PlantParameterError(name, f"must be finite, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class SimSettings:
    """Node-level parameters of ``sim_node.yaml`` (everything but the plant).

    Attributes
    ----------
    mode : {'lockstep', 'realtime'}
    start_paused : bool
        Wait for a resume before the first measurement.
    stop_time_s : float
        0: run forever; otherwise stop after ``round(stop_time_s / Ts)`` steps [s].
    lockstep_timeout_s : float
        Wall time without a command before a timeout is reported [s], > 0.
    lockstep_republish : bool
        Re-publish the pending measurement at a lockstep timeout (for a controller that
        joined late). A command carries the stamp of the measurement it answers, so the
        second answer to a re-published measurement is not applied (:attr:`stale_commands`).
    command_timeout_s : float
        Real-time mode: wall time without a valid command after which 0 A is applied
        instead of the last command [s]; 0 disables (holds the last command for ever).
    diagnostics_period_s : float
        Wall period of ``/diagnostics`` [s], > 0.
    executor : {'events', 'single_threaded'}
        Executor ``main()`` spins the node with.
    realtime_priority : int
        0: normal scheduling; 1..99: the node process runs under SCHED_FIFO at this
        priority (real-time mode only; ignored in lockstep, where the loop's pace is the
        point and a FIFO process would take the cores from the recorder).
    loop_qos : {'auto', 'reliable', 'latest'}
        QoS of the command subscription (:mod:`hls_common.qos`); ``auto``: reliable in
        lockstep, latest (best effort, depth 1) in real time.
    publish_clock : bool
        Lockstep only: publish ``/clock`` (sim time). A graph of several axes has one clock
        owner, the first axis's simulator; the others publish none (``hls run --axes``).
    autostart : bool
        The node configures and activates itself at start (``ros2 run``); false: a manager
        (``hls run``, the launch file's supervisor) drives its lifecycle transitions.
    """

    mode: str = "lockstep"
    start_paused: bool = False
    stop_time_s: float = 0.0
    lockstep_timeout_s: float = 1.0
    lockstep_republish: bool = True
    command_timeout_s: float = 0.05
    diagnostics_period_s: float = 1.0
    executor: str = "events"
    realtime_priority: int = 0
    loop_qos: str = "auto"
    publish_clock: bool = True
    autostart: bool = True

    def __post_init__(self) -> None:
        if self.loop_qos not in LOOP_QOS_CHOICES:
            raise PlantParameterError("loop_qos", f"must be one of {LOOP_QOS_CHOICES}, "
                                                  f"got {self.loop_qos!r}")
        problem = realtime_priority_problem(self.realtime_priority)
        if problem is not None:
            raise PlantParameterError("realtime_priority", problem)
        if self.mode not in MODES:
            raise PlantParameterError("mode", f"must be one of {MODES}, got {self.mode!r}")
        if self.executor not in EXECUTORS:
            raise PlantParameterError("executor", f"must be one of {EXECUTORS}, got {self.executor!r}")
        for name in ("start_paused", "lockstep_republish", "publish_clock", "autostart"):
            if not isinstance(getattr(self, name), bool):
                raise PlantParameterError(name, f"must be a bool, got {getattr(self, name)!r}")
        command_timeout = _finite_number("command_timeout_s", self.command_timeout_s)
        if command_timeout < 0:
            raise PlantParameterError("command_timeout_s", f"must be >= 0 (0 = hold), got {command_timeout!r}")
        object.__setattr__(self, "command_timeout_s", command_timeout)
        stop = _finite_number("stop_time_s", self.stop_time_s)
        if stop < 0:
            raise PlantParameterError("stop_time_s", f"must be >= 0 (0 = no end), got {stop!r}")
        for name in ("lockstep_timeout_s", "diagnostics_period_s"):
            value = _finite_number(name, getattr(self, name))
            if value <= 0:
                raise PlantParameterError(name, f"must be > 0, got {value!r}")
            object.__setattr__(self, name, value)
        object.__setattr__(self, "stop_time_s", stop)

    @classmethod
    def from_ros_params(cls, flat: Mapping[str, Any]) -> "SimSettings":
        """Build from the flattened parameters (missing names take the defaults)."""
        names = ("mode", "start_paused", "stop_time_s", "lockstep_timeout_s",
                 "lockstep_republish", "command_timeout_s", "diagnostics_period_s", "executor",
                 "realtime_priority", "loop_qos", "publish_clock", "autostart")
        return cls(**{name: flat[name] for name in names if name in flat})

    def stop_step(self, control_period_s: float) -> int:
        """Number of steps of the run (0: unlimited)."""
        if self.stop_time_s == 0.0:
            return 0
        return max(1, int(round(self.stop_time_s / control_period_s)))


class SimulatorCore:
    """Lockstep/real-time stepping of the plant, with the counters diagnostics report.

    Parameters
    ----------
    params : PlantParameters
    settings : SimSettings
    clock : callable, optional
        Wall clock in seconds (``time.monotonic`` by default; injectable for tests).
    """

    def __init__(self, params: PlantParameters, settings: SimSettings,
                 clock=time.monotonic) -> None:
        self.plant = BallscrewPlant(params)
        self.settings = settings
        self._clock = clock
        self._stop_step = settings.stop_step(params.control_period_s)
        self.paused = settings.start_paused
        self.finished = False
        self.pending = False          # a measurement is out, waiting for its command
        self.measured_step = -1       # step of the last measurement taken
        self.position_m = 0.0         # last measurement
        self.velocity_m_s = 0.0
        self.last_command_a = 0.0     # last finite command received
        self._held: Optional[float] = None
        self._held_valid = False
        self._last_publish_wall = clock()
        self._commands_in_window = 0
        self.rejected_commands = 0
        self.timeouts = 0
        self.late_commands = 0
        self.missed_deadlines = 0
        self.commands_received = 0    # every command that arrived, on time or late
        self.ignored_commands = 0
        #: Lockstep: commands whose stamp is not the pending measurement's (a duplicate or a
        #: late answer to an earlier one): not applied, so one measurement advances one step.
        self.stale_commands = 0
        self.command_timeouts = 0     # real time: times 0 A was applied for lack of commands
        self._last_command_wall = clock()
        self._command_timed_out = False

    # --- measurement -----------------------------------------------------------------
    def _measure(self) -> int:
        self.position_m, self.velocity_m_s = self.plant.measure()
        self.measured_step = self.plant.step
        self.pending = True
        self._last_publish_wall = self._clock()
        return Outcome.MEASURED

    def _step(self, current_a: float) -> int:
        self.plant.advance(current_a)
        self.pending = False
        if self._stop_step and self.plant.step >= self._stop_step:
            self.finished = True
            return Outcome.FINISHED
        return self._measure()

    def _accept(self, current_a: float) -> float:
        """The command value to apply: NaN/inf are rejected and hold the last current."""
        if math.isfinite(current_a):
            self.last_command_a = current_a
            return current_a
        self.rejected_commands += 1
        return math.nan  # the kernel holds the previously applied current

    # --- events ----------------------------------------------------------------------
    def begin(self) -> int:
        """Start of the run: take measurement 0 unless paused."""
        if self.paused or self.finished or self.pending:
            return Outcome.NOTHING
        return self._measure()

    @property
    def measurement_stamp_ns(self) -> int:
        """Stamp of the latest measurement [ns]: ``round(step * Ts)`` in integer nanoseconds."""
        return int(round(self.plant.step * (self.plant.params.control_period_s * 1e9)))

    def on_command(self, current_a: float, stamp_ns: Optional[int] = None) -> int:
        """A command arrived on ``current_command`` [A], answering the measurement stamped
        ``stamp_ns`` [ns] (None: unstamped, taken as an answer to the pending one).

        In lockstep a command whose stamp is not the pending measurement's is counted in
        :attr:`stale_commands` and not applied: exactly one command per measurement.
        """
        if (stamp_ns is not None and self.settings.mode == "lockstep" and self.pending
                and stamp_ns != self.measurement_stamp_ns):
            self.stale_commands += 1
            return Outcome.NOTHING
        value = self._accept(current_a)
        self.commands_received += 1
        if self.settings.mode == "realtime":
            self._commands_in_window += 1
            if math.isfinite(value):
                self._last_command_wall = self._clock()
                self._command_timed_out = False
            return Outcome.NOTHING
        if self.finished or not self.pending:
            self.ignored_commands += 1
            return Outcome.NOTHING
        if self.paused:
            self._held, self._held_valid = value, True
            return Outcome.NOTHING
        return self._step(value)

    def on_tick(self) -> int:
        """Real-time mode: one wall-clock period elapsed."""
        if self.paused or self.finished:
            return Outcome.NOTHING
        if not self.pending:
            return self._measure()
        if self._commands_in_window == 0:
            self.missed_deadlines += 1
        elif self._commands_in_window > 1:
            # Only one command can answer a measurement: the others were late for theirs.
            self.late_commands += self._commands_in_window - 1
        self._commands_in_window = 0
        timeout = self.settings.command_timeout_s
        if (timeout > 0.0 and not self._command_timed_out
                and self._clock() - self._last_command_wall > timeout):
            # No controller: a held current would keep driving the table (safe state: 0 A).
            self._command_timed_out, self.last_command_a = True, 0.0
            self.command_timeouts += 1
        return self._step(self.last_command_a)

    def set_paused(self, paused: bool) -> int:
        """Pause (true) or resume (false); resuming may step or measure at once."""
        self.paused = bool(paused)
        self._last_command_wall = self._clock()
        if self.paused or self.finished:
            return Outcome.NOTHING
        if not self.pending:
            return self._measure()
        if self._held_valid and self.settings.mode == "lockstep":
            value, self._held, self._held_valid = self._held, None, False
            return self._step(value)
        self._last_publish_wall = self._clock()  # do not report the paused time as a timeout
        return Outcome.NOTHING

    def reset(self) -> int:
        """Back to step 0 at the initial position; measures at once unless paused."""
        self.plant.reset()
        self.finished = False
        self.pending = False
        self.measured_step = -1
        self._held, self._held_valid = None, False
        self._commands_in_window = 0
        self.last_command_a = 0.0
        self._last_command_wall = self._clock()
        self._command_timed_out = False
        return self.begin()

    def restart_wait(self) -> None:
        """The pending measurement goes out only now: restart the lockstep timeout and the
        real-time command timeout from here."""
        self._last_publish_wall = self._last_command_wall = self._clock()

    def check_timeout(self) -> bool:
        """Lockstep: true (and counted) when the pending measurement waited too long; the
        caller re-publishes it. The wait restarts, so a dead controller is reported once
        per ``lockstep_timeout_s``."""
        if self.settings.mode != "lockstep" or not self.pending or self.paused or self.finished:
            return False
        now = self._clock()
        if now - self._last_publish_wall < self.settings.lockstep_timeout_s:
            return False
        self.timeouts += 1
        self._last_publish_wall = now
        return True

    # --- parameter changes -----------------------------------------------------------
    def update(self, params: PlantParameters, settings: SimSettings) -> int:
        """Apply validated new parameters; the state is kept.

        A later ``stop_time_s`` resumes a finished run; an earlier one than the current
        step finishes it at once.
        """
        if settings.mode != self.settings.mode:
            raise PlantParameterError("mode", "cannot change while the simulation runs")
        self.plant.set_params(params)
        self.settings = settings
        self._stop_step = settings.stop_step(params.control_period_s)
        if self.finished and (self._stop_step == 0 or self.plant.step < self._stop_step):
            self.finished = False
            return self.begin()
        if self._stop_step and self.plant.step >= self._stop_step and not self.finished:
            self.finished = True
            self.pending = False
            return Outcome.FINISHED
        return Outcome.NOTHING

    # --- read-outs -------------------------------------------------------------------
    @property
    def stop_step(self) -> int:
        return self._stop_step

    @property
    def time_s(self) -> float:
        """Sim time of the current step, ``step * Ts`` [s]."""
        return self.plant.time_s

    def status(self) -> Tuple[str, Dict[str, str]]:
        """Short state word and the key/values diagnostics report."""
        if self.finished:
            word = "finished"
        elif self.paused:
            word = "paused"
        elif self.pending and self.settings.mode == "lockstep":
            word = "waiting for command"
        else:
            word = "running"
        plant = self.plant
        values = {
            "mode": self.settings.mode,
            "step_count": str(plant.step),
            "sim_time_s": f"{plant.time_s:.6f}",
            "stop_step": str(self._stop_step),
            "position_m": f"{plant.position_m:.9f}",
            "velocity_m_s": f"{plant.velocity_m_s:.9f}",
            "friction_n": f"{plant.friction_n:.6g}",
            "applied_current_a": f"{plant.applied_current_a:.6g}",
            "stuck": str(plant.stuck).lower(),
            "at_limit": str(plant.at_limit),
            "limit_hits": str(plant.limit_hits),
            "timeouts": str(self.timeouts),
            "command_timeouts": str(self.command_timeouts),
            "late_commands": str(self.late_commands),
            "commands_received": str(self.commands_received),
            "missed_deadlines": str(self.missed_deadlines),
            "rejected_commands": str(self.rejected_commands),
            "ignored_commands": str(self.ignored_commands),
            "stale_commands": str(self.stale_commands),
            "paused": str(self.paused).lower(),
            "finished": str(self.finished).lower(),
        }
        return word, values
