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

The stamp rule (both modes, :mod:`hls_common.command_stamps`)
-------------------------------------------------------------
A command applies only if its stamp is one of the last ``command_window`` measurements,
taken within ``command_timeout_s`` (sim time in lockstep, wall time in real time), and newer
than the last one applied; stale, future and foreign stamps are refused and counted. In
lockstep only the pending measurement is unanswered, so exactly one command per measurement
is applied, as before.

The claim and the soft limits
-----------------------------
The node tells the core whether the command topic's claim is faulted
(:mod:`hls_common.command_claim`): then every command is refused and 0 A applied (unless
``command_claim.on_intruder`` is ``report_only``). Every applied command passes the drive's
soft limits (:mod:`hls_common.soft_limits`), cut by the braking envelope near them.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Dict, Mapping, Optional, Tuple

from ballscrew_sim.errors import PlantParameterError
from ballscrew_sim.plant import BallscrewPlant, PlantParameters
from hls_common import command_stamps
from hls_common.command_claim import ON_INTRUDER_CHOICES
from hls_common.command_stamps import AnswerWindow
from hls_common.observation_batch import MAX_BATCH_STEPS
from hls_common.realtime import LOOP_QOS_CHOICES, realtime_priority_problem
from hls_common.soft_limits import SoftLimits
from hls_common.validation import finite_real, integer

__all__ = ["SimSettings", "SimulatorCore", "MODES", "EXECUTORS", "Outcome", "drive_soft_limits"]

MODES = ("lockstep", "realtime")
EXECUTORS = ("events", "single_threaded")


class Outcome:
    """What the node must do after an event."""

    NOTHING = 0
    MEASURED = 1  # a new measurement was taken: publish /clock, joint_states, true_state
    FINISHED = 2  # the run reached stop_time_s: publish the 'finished' diagnostic


def _finite_number(name: str, value: Any) -> float:
    return finite_real(name, value, error=PlantParameterError)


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
    observation_batch_steps : int
        1: ``true_state`` goes out every step; N in 2 .. 10,000: every N steps as one
        ``true_state_batch`` (:mod:`hls_common.observation_batch`) instead, off the loop's path.
    command_window : int
        A command applies only if it answers one of the last ``command_window``
        measurements (:mod:`hls_common.command_stamps`), >= 1.
    claim_controller : str
        The node whose publisher may hold the claim on the command topic (relative names
        resolve in the node's namespace).
    on_intruder : {'zero_current', 'report_only'}
        What a claim fault does: 0 A until the intruder is gone, or report only.
    claim_check_period_s : float
        Wall period of the look at the command topic's publishers [s], > 0 (looked at again
        whenever the reader's matched publishers change).
    soft_limits_enabled : bool
    soft_limit_min_m, soft_limit_max_m : float
        The drive's software position limits [m], inside the travel
        (:func:`drive_soft_limits`).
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
    observation_batch_steps: int = 1
    command_window: int = 10
    claim_controller: str = "hls_controller"
    on_intruder: str = "zero_current"
    claim_check_period_s: float = 0.1
    soft_limits_enabled: bool = True
    soft_limit_min_m: float = 0.001
    soft_limit_max_m: float = 0.099

    def __post_init__(self) -> None:
        if self.loop_qos not in LOOP_QOS_CHOICES:
            raise PlantParameterError("loop_qos", f"must be one of {LOOP_QOS_CHOICES}, got {self.loop_qos!r}")
        problem = realtime_priority_problem(self.realtime_priority)
        if problem is not None:
            raise PlantParameterError("realtime_priority", problem)
        if self.mode not in MODES:
            raise PlantParameterError("mode", f"must be one of {MODES}, got {self.mode!r}")
        if self.executor not in EXECUTORS:
            raise PlantParameterError("executor", f"must be one of {EXECUTORS}, got {self.executor!r}")
        window = self.command_window
        integer("command_window", window, minimum=1, error=PlantParameterError)
        integer(
            "observation_batch_steps",
            self.observation_batch_steps,
            minimum=1,
            maximum=MAX_BATCH_STEPS,
            error=PlantParameterError,
        )
        if not isinstance(self.claim_controller, str) or not self.claim_controller.strip("/ "):
            raise PlantParameterError(
                "command_claim.controller", f"must name the controller node, got {self.claim_controller!r}"
            )
        if self.on_intruder not in ON_INTRUDER_CHOICES:
            raise PlantParameterError(
                "command_claim.on_intruder", f"must be one of {ON_INTRUDER_CHOICES}, got {self.on_intruder!r}"
            )
        claim_period = _finite_number("command_claim.check_period_s", self.claim_check_period_s)
        if claim_period <= 0.0:
            raise PlantParameterError("command_claim.check_period_s", f"must be > 0, got {claim_period!r}")
        object.__setattr__(self, "claim_check_period_s", claim_period)
        for name, ros_name in (
            ("soft_limit_min_m", "soft_limits.min_m"),
            ("soft_limit_max_m", "soft_limits.max_m"),
        ):
            object.__setattr__(self, name, _finite_number(ros_name, getattr(self, name)))
        if not isinstance(self.soft_limits_enabled, bool):
            raise PlantParameterError(
                "soft_limits.enabled", f"must be a bool, got {self.soft_limits_enabled!r}"
            )
        for name in ("start_paused", "lockstep_republish", "publish_clock", "autostart"):
            if not isinstance(getattr(self, name), bool):
                raise PlantParameterError(name, f"must be a bool, got {getattr(self, name)!r}")
        command_timeout = _finite_number("command_timeout_s", self.command_timeout_s)
        if command_timeout < 0:
            raise PlantParameterError(
                "command_timeout_s", f"must be >= 0 (0 = hold), got {command_timeout!r}"
            )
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
        names = (
            "mode",
            "start_paused",
            "stop_time_s",
            "lockstep_timeout_s",
            "lockstep_republish",
            "command_timeout_s",
            "diagnostics_period_s",
            "executor",
            "realtime_priority",
            "loop_qos",
            "publish_clock",
            "autostart",
            "observation_batch_steps",
            "command_window",
        )
        values = {name: flat[name] for name in names if name in flat}
        values.update(
            {field: flat[ros_name] for field, ros_name in _NESTED_SETTINGS.items() if ros_name in flat}
        )
        return cls(**values)

    def stop_step(self, control_period_s: float) -> int:
        """Number of steps of the run (0: unlimited)."""
        if self.stop_time_s == 0.0:
            return 0
        return max(1, int(round(self.stop_time_s / control_period_s)))


#: SimSettings field -> its dotted ROS name, for the settings in a group of sim_node.yaml.
_NESTED_SETTINGS = {
    "claim_controller": "command_claim.controller",
    "on_intruder": "command_claim.on_intruder",
    "claim_check_period_s": "command_claim.check_period_s",
    "soft_limits_enabled": "soft_limits.enabled",
    "soft_limit_min_m": "soft_limits.min_m",
    "soft_limit_max_m": "soft_limits.max_m",
}


def drive_soft_limits(params: PlantParameters, settings: SimSettings) -> SoftLimits:
    """The simulator's soft limits, checked against its travel; the envelope brakes at the
    deceleration its current limit gives, ``Kt/(R M)`` per ampere.

    Raises
    ------
    PlantParameterError
        The limits are not inside ``[plant.travel_min_m, plant.travel_max_m]``.
    """
    return SoftLimits.from_params(
        {
            "soft_limits.enabled": settings.soft_limits_enabled,
            "soft_limits.min_m": settings.soft_limit_min_m,
            "soft_limits.max_m": settings.soft_limit_max_m,
        },
        (params.travel_min_m, params.travel_max_m),
        acceleration_per_ampere=params.force_per_ampere_n_per_a / params.mass_kg,
        error=PlantParameterError,
    )


class SimulatorCore:
    """Lockstep/real-time stepping of the plant, with the counters diagnostics report.

    Parameters
    ----------
    params : PlantParameters
    settings : SimSettings
    clock : callable, optional
        Wall clock in seconds (``time.monotonic`` by default; injectable for tests).
    """

    def __init__(self, params: PlantParameters, settings: SimSettings, clock=time.monotonic) -> None:
        self.soft_limits = drive_soft_limits(params, settings)
        self.plant = BallscrewPlant(params)
        self.settings = settings
        self._clock = clock
        self._stop_step = settings.stop_step(params.control_period_s)
        self.paused = settings.start_paused
        self.finished = False
        self.pending = False  # a measurement is out, waiting for its command
        self.measured_step = -1  # step of the last measurement taken
        self.position_m = 0.0  # last measurement
        self.velocity_m_s = 0.0
        self.last_command_a = 0.0  # last finite command received
        self._held: Optional[float] = None
        self._held_valid = False
        self._last_publish_wall = clock()
        self._commands_in_window = 0
        self.rejected_commands = 0
        self.timeouts = 0
        self.late_commands = 0
        self.missed_deadlines = 0
        self.commands_received = (
            0  # commands that passed the stamp rule (0 A in their place at a claim fault)
        )
        self.ignored_commands = 0
        #: Commands answering a measurement answered already or too old (a duplicate, a late
        #: answer): not applied, so in lockstep one measurement advances one step.
        self.stale_commands = 0
        self.command_timeouts = 0  # real time: times 0 A was applied for lack of commands
        self._last_command_wall = clock()
        self._command_timed_out = False
        #: The stamp rule: the measurements a command may answer (:mod:`hls_common.command_stamps`).
        self.window = AnswerWindow(settings.command_window, settings.command_timeout_s)
        self.future_commands = 0  # stamped after the newest measurement
        self.foreign_commands = 0  # stamped with none of this simulator's measurements
        #: Set by the node: another publisher than the claimed controller is on the topic.
        self.claim_fault = False
        self.claim_refused_commands = 0  # commands that arrived while the claim was faulted
        self.soft_limit_cuts = 0  # periods whose command the soft limits cut
        self.soft_limited = False  # the last period's command was cut

    # --- measurement -----------------------------------------------------------------
    def _measure(self) -> int:
        self.position_m, self.velocity_m_s = self.plant.measure()
        self.measured_step = self.plant.step
        self.pending = True
        self._last_publish_wall = self._clock()
        stamp = self.measurement_stamp_ns
        # The stamp rule's clock: sim time in lockstep (the pending measurement is the newest
        # and has no age), the wall clock in real time.
        self.window.measured(
            stamp, self._last_publish_wall if self.settings.mode == "realtime" else stamp * 1e-9
        )
        return Outcome.MEASURED

    def _rule_time(self) -> float:
        """Now on the stamp rule's clock (see :meth:`_measure`)."""
        if self.settings.mode == "realtime":
            return self._clock()
        newest = self.window.newest_stamp_ns
        return 0.0 if newest is None else newest * 1e-9

    def _step(self, current_a: float) -> int:
        current_a = self._soft_cut(current_a)
        self.plant.advance(current_a)
        self.pending = False
        if self._stop_step and self.plant.step >= self._stop_step:
            self.finished = True
            return Outcome.FINISHED
        return self._measure()

    def _soft_cut(self, current_a: float) -> float:
        """The command after the drive's soft limits, at the measured position and velocity
        it is applied at (a NaN holds the applied current, which is cut like a command)."""
        limits = self.soft_limits
        if not limits.enabled:
            self.soft_limited = False
            return current_a
        plant = self.plant
        held = plant.applied_current_a if math.isnan(current_a) else current_a
        cut = limits.cut(
            held,
            self.position_m,
            self.velocity_m_s,
            plant.params.current_limit_a,
            plant.params.control_period_s,
        )
        self.soft_limited = cut != held and not (math.isnan(cut) and math.isnan(held))
        if self.soft_limited:
            self.soft_limit_cuts += 1
            return cut
        return current_a

    def set_claim_fault(self, faulted: bool) -> None:
        """The node's verdict on the command topic's claim. A fault that begins drops the last
        command, so that none from before it is applied after it."""
        if faulted and not self.claim_fault:
            self.last_command_a = 0.0
        self.claim_fault = bool(faulted)

    def _refuses_for_claim(self) -> bool:
        return self.claim_fault and self.settings.on_intruder == "zero_current"

    def _accept(self, current_a: float) -> float:
        """The command value to apply: NaN/inf are rejected and hold the last current."""
        if math.isfinite(current_a):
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

    def on_command(self, current_a: float, stamp_ns: Optional[int] = None, claimed: bool = True) -> int:
        """A command arrived on ``current_command`` [A], answering the measurement stamped
        ``stamp_ns`` [ns] (None: unstamped, not checked; for callers without stamps).

        A non-finite value is counted in :attr:`rejected_commands` whatever its stamp. The
        stamp rule (:mod:`hls_common.command_stamps`) refuses stale, future and foreign
        stamps (counted in :attr:`stale_commands`, :attr:`future_commands`,
        :attr:`foreign_commands`). ``claimed`` false (the command topic has an intruder, or
        the reader is matched to more than the claim's writer) refuses the command
        (:attr:`claim_refused_commands`): 0 A is applied instead, unless
        ``on_intruder`` is ``report_only``.
        """
        lockstep = self.settings.mode == "lockstep"
        if lockstep and (self.finished or not self.pending):
            self.ignored_commands += 1
            return Outcome.NOTHING
        value = self._accept(current_a)  # a non-finite one is counted whatever its stamp
        if stamp_ns is not None:
            verdict = self.window.classify(stamp_ns, self._rule_time())
            if verdict != command_stamps.APPLY:
                if not math.isfinite(value):
                    return Outcome.NOTHING
                if verdict == command_stamps.STALE:
                    self.stale_commands += 1
                elif verdict == command_stamps.FUTURE:
                    self.future_commands += 1
                else:
                    self.foreign_commands += 1
                return Outcome.NOTHING
        if not claimed or self.claim_fault:
            self.claim_refused_commands += 1
            if self.settings.on_intruder == "zero_current":
                value = 0.0
        self.commands_received += 1
        if stamp_ns is not None:
            self.window.answer(stamp_ns)
        if math.isfinite(value):
            self.last_command_a = value
        if not lockstep:
            self._commands_in_window += 1
            if math.isfinite(value):
                self._last_command_wall = self._clock()
                self._command_timed_out = False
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
        if (
            timeout > 0.0
            and not self._command_timed_out
            and self._clock() - self._last_command_wall > timeout
        ):
            # No controller: a held current would keep driving the table (safe state: 0 A).
            self._command_timed_out, self.last_command_a = True, 0.0
            self.command_timeouts += 1
        return self._step(0.0 if self._refuses_for_claim() else self.last_command_a)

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
        self.window.clear()  # stamps start again from 0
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
        soft_limits = drive_soft_limits(params, settings)
        self.plant.set_params(params)
        self.soft_limits = soft_limits
        if (settings.command_window, settings.command_timeout_s) != (self.window.size, self.window.max_age_s):
            self.window = self.window.resized(settings.command_window, settings.command_timeout_s)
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
            "future_commands": str(self.future_commands),
            "foreign_commands": str(self.foreign_commands),
            "claim_refused_commands": str(self.claim_refused_commands),
            "soft_limits": (
                f"[{self.soft_limits.lower_m:g}, {self.soft_limits.upper_m:g}] m"
                if self.soft_limits.enabled
                else "off"
            ),
            "soft_limit_cuts": str(self.soft_limit_cuts),
            "paused": str(self.paused).lower(),
            "finished": str(self.finished).lower(),
        }
        return word, values
