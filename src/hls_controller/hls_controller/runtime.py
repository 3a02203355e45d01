"""What the controller node does per message, without ROS: references, hold, reset, counters.

:class:`ControllerRuntime` wraps a :class:`~hls_controller.discrete_controller.DiscreteController`
with what the node needs around it: reference validation against the travel, trajectory
following at each measurement stamp, the bumpless start at the first measured position,
hold, reset, and the counters the diagnostics report. One :meth:`ControllerRuntime.step`
per measurement fills the controller-state row and returns the command.
"""

from __future__ import annotations

import array
import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from . import compiled_loop as cl
from . import controller_state as cs
from .discrete_controller import ControllerOptions, DiscreteController
from .errors import ControllerConfigError
from .gains import ControllerGains, check_sample_time
from .hybrid_integrator import HEADER_SIZE as HYBRID_HEADER_SIZE
from .kernel import FF_SIZE
from .trajectory import ReferenceTrajectory, TrajectoryCursor, evaluate_trajectory
from .validation import as_bool, finite_float, positive_float

__all__ = ["ControllerRuntime", "RuntimeCounters"]

_NO_TRAJECTORY = np.zeros(0)


def _load_kernels() -> None:
    """Call the compiled functions :meth:`ControllerRuntime.step` uses once, on scratch
    arrays: numba loads them from its cache (~0.1 s) at the first call, better here than in
    the first update."""
    one, square = np.zeros(1), np.zeros((1, 1))
    cl.runtime_update(
        np.zeros(len(cs.FIELDS)),
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        math.nan,
        0.0,
        0.0,
        one.copy(),
        one.copy(),
        square,
        square,
        square,
        square,
        one,
        np.zeros(FF_SIZE),
        1.0,
        0,
        np.zeros(HYBRID_HEADER_SIZE),
        one.copy(),
    )
    cl.controller_inputs(np.zeros(4), 0.0, 0.0, 0.0, 0.0, 0.0)
    evaluate_trajectory(one, one, _NO_TRAJECTORY, -1, 0.0)


@dataclass
class RuntimeCounters:
    """What the controller node reports in its diagnostics."""

    updates: int = 0
    saturated_updates: int = 0
    no_gains_updates: int = 0
    measurement_faults: int = 0
    rejected_references: int = 0
    ignored_while_holding: int = 0
    switches: int = 0


class ControllerRuntime:
    """Everything the controller node does per message, without ROS.

    Parameters
    ----------
    options : ControllerOptions
    travel_min_m, travel_max_m : float
        Valid position references [m].
    use_reference_velocity : bool
        Use received reference velocities in the velocity error; when false (or none was
        received) the velocity error is ``-y_vel``.
    bumpless : bool
        Bumpless transfer on gain changes (false: the new controller starts at zero state).
    control_period_s : float, optional
        The controller's period [s]. Gains discretised for another sample time are refused
        (:class:`~hls_controller.errors.SampleTimeMismatch`). None accepts any (offline use).

    Notes
    -----
    Before any valid reference arrives, the reference is the first measured position, so
    the table holds where it is (no jump to 0 m). ``hold(True)`` freezes the reference in
    use (velocity 0) and ignores incoming references until ``hold(False)``; the next
    reference received after that applies. ``reset()`` zeroes the controller state and
    forgets the reference, so the next measurement is held again.

    A trajectory (:meth:`set_trajectory`) is evaluated at each measurement stamp in
    :meth:`step` and replaces any Float64 reference; a later :meth:`set_reference` cancels
    it, and so do ``hold(True)`` (which freezes the value last used) and ``reset()``.
    While a trajectory is active, separate velocity references are ignored: the trajectory
    gives the velocity.
    """

    def __init__(
        self,
        options: Optional[ControllerOptions] = None,
        travel_min_m: float = 0.0,
        travel_max_m: float = 0.1,
        use_reference_velocity: bool = True,
        bumpless: bool = True,
        control_period_s: Optional[float] = None,
    ) -> None:
        self._options = options or ControllerOptions()
        #: The controller's period [s]; gains for another sample time are refused. None: any.
        self.control_period_s = (
            None if control_period_s is None else positive_float("control_period_s", control_period_s)
        )
        self.set_travel(travel_min_m, travel_max_m)
        self.use_reference_velocity = as_bool("use_reference_velocity", use_reference_velocity)
        self.bumpless = as_bool("bumpless", bumpless)
        self._controller: Optional[DiscreteController] = None
        # One input vector per layout (gains.INPUT_LAYOUTS), reused every update.
        self._inputs = {m: np.zeros(m) for m in (1, 2, 4)}
        # r0 of a two-degree-of-freedom controller (INPUT_LAYOUTS): None until its first update.
        self._reference_origin: Optional[float] = None
        self.counters = RuntimeCounters()
        # array.array so the node can hand it to Float64MultiArray.data without a copy; the
        # compiled update fills it through a NumPy view of the same memory.
        self.row = array.array("d", bytes(8 * len(cs.FIELDS)))
        self._row_view = np.frombuffer(self.row, dtype=np.float64)
        self._x_next: dict = {}
        _load_kernels()
        self.holding = False
        self._reference: Optional[float] = None
        self._reference_velocity = 0.0
        self._last_command = 0.0
        self._cursor: Optional[TrajectoryCursor] = None
        # Start of the active trajectory in the stamp time base [s]; None until the first
        # measurement after a zero-stamp trajectory arrived.
        self._trajectory_start: Optional[float] = None

    # -- configuration ------------------------------------------------------------------
    def set_travel(self, travel_min_m: float, travel_max_m: float) -> None:
        lo = finite_float("travel_min_m", travel_min_m)
        hi = finite_float("travel_max_m", travel_max_m)
        if lo >= hi:
            raise ControllerConfigError(f"travel_min_m ({lo:g}) must be < travel_max_m ({hi:g})")
        self.travel_min_m, self.travel_max_m = lo, hi

    @property
    def options(self) -> ControllerOptions:
        return self._options

    def set_options(self, options: ControllerOptions) -> None:
        if self._controller is not None:
            self._controller.set_options(options)
        self._options = options

    @property
    def gains(self) -> Optional[ControllerGains]:
        """The latest accepted gains (switched in at the next update), or None."""
        return None if self._controller is None else self._controller.latest_gains

    @property
    def has_gains(self) -> bool:
        return self._controller is not None

    @property
    def controller(self) -> Optional[DiscreteController]:
        return self._controller

    def set_gains(self, gains: ControllerGains) -> None:
        """Install ``gains``; switched at the next update, bumpless unless disabled.

        Gains that arrive before the first update start from the zero state (as the offline
        closed loop does). Gains that arrive while the runtime has been commanding 0 A for
        lack of gains start bumpless from 0 A.

        Raises
        ------
        SampleTimeMismatch
            ``gains`` are discretised for another sample time than :attr:`control_period_s`;
            the gains in force (or none) stay.
        """
        if self.control_period_s is not None:
            check_sample_time(gains, self.control_period_s)
        latest = None if self._controller is None else self._controller.latest_gains
        if gains.n_inputs == 4 and (latest is None or latest.n_inputs != 4):
            self._reference_origin = None  # r0 is the reference when it takes over
        if self._controller is None:
            controller = DiscreteController(gains, self._options)
            if self.counters.updates > 0:
                controller.last_command_a = self._last_command
                controller.switch_gains(gains, bumpless=True)
            self._controller = controller
        else:
            self._controller.switch_gains(gains, bumpless=self.bumpless)
        self.counters.switches += 1

    def clear_gains(self) -> None:
        self._controller = None

    # -- references ---------------------------------------------------------------------
    @property
    def reference_m(self) -> Optional[float]:
        return self._reference

    @property
    def reference_velocity_m_s(self) -> float:
        return self._reference_velocity

    def set_reference(self, reference_m: float) -> Optional[str]:
        """Take a position reference [m]; returns ``None`` or why it was rejected."""
        if not math.isfinite(reference_m) or not (self.travel_min_m <= reference_m <= self.travel_max_m):
            self.counters.rejected_references += 1
            # A moving velocity reference without its position would make the table creep.
            self._reference_velocity = 0.0
            kept = "none yet" if self._reference is None else f"{self._reference:.9g} m"
            return (
                f"reference {reference_m!r} m rejected (must be finite and within "
                f"[{self.travel_min_m:g}, {self.travel_max_m:g}] m); keeping {kept}"
            )
        if self.holding:
            self.counters.ignored_while_holding += 1
            return None
        if self._cursor is not None:
            # The trajectory's velocity belongs to it, not to this position.
            self._cursor = None
            self._reference_velocity = 0.0
        self._reference = reference_m
        return None

    @property
    def trajectory(self) -> Optional[ReferenceTrajectory]:
        """The trajectory in use, or None (Float64 references or holding)."""
        return None if self._cursor is None else self._cursor.trajectory

    def set_trajectory(self, trajectory: ReferenceTrajectory) -> Optional[str]:
        """Follow ``trajectory`` from the next update on; returns ``None`` or why it was rejected.

        ``trajectory`` is validated against the travel in force (it may have been built
        for another one); a rejected trajectory leaves the reference in use unchanged.
        """
        if not isinstance(trajectory, ReferenceTrajectory):
            raise TypeError(f"trajectory must be a ReferenceTrajectory, got {type(trajectory).__name__}")
        lo, hi = self.travel_min_m, self.travel_max_m
        for i, p in enumerate(trajectory.positions_m):
            if not lo <= p <= hi:
                self.counters.rejected_references += 1
                return (
                    f"trajectory rejected: points[{i}] position {p!r} m is outside the travel "
                    f"[{lo:g}, {hi:g}] m; keeping {self._describe_reference()}"
                )
        if self.holding:
            self.counters.ignored_while_holding += 1
            return None
        self._cursor = TrajectoryCursor(trajectory)
        self._trajectory_start = None if trajectory.starts_at_next_measurement else trajectory.start_time_s
        return None

    def _describe_reference(self) -> str:
        if self._cursor is not None:
            return f"the trajectory of {self._cursor.trajectory.n_points} points"
        return "none yet" if self._reference is None else f"{self._reference:.9g} m"

    def set_reference_velocity(self, reference_velocity_m_s: float) -> Optional[str]:
        """Take a velocity reference [m/s]; returns ``None`` or why it was rejected."""
        if not math.isfinite(reference_velocity_m_s):
            self.counters.rejected_references += 1
            return (
                f"reference velocity {reference_velocity_m_s!r} m/s rejected (not finite); "
                f"keeping {self._reference_velocity:.9g} m/s"
            )
        if self.holding or not self.use_reference_velocity or self._cursor is not None:
            return None
        self._reference_velocity = reference_velocity_m_s
        return None

    def hold(self, on: bool) -> None:
        """Freeze (true) or release (false) the reference in use."""
        self.holding = bool(on)
        if self.holding:
            # Freeze the value the trajectory gave last (set by step()).
            self._cursor = None
            self._reference_velocity = 0.0

    def reset(self) -> None:
        """Zero the controller state and the command; hold the next measured position."""
        if self._controller is not None:
            self._controller.reset()
        self._reference_origin = None
        self._cursor = None
        self._reference = None
        self._reference_velocity = 0.0
        self._last_command = 0.0

    def initialise_command(self, command_a: float) -> None:
        """Make the next update continue bumplessly from ``command_a`` (e.g. 0 A after a watchdog stop)."""
        self._last_command = command_a
        if self._controller is not None:
            self._controller.last_command_a = command_a
            self._controller.switch_gains(self._controller.latest_gains, bumpless=True)

    # -- the compiled period (hls_controller.compiled_loop) ---------------------------------
    def export_block(self, ctl: np.ndarray) -> Optional[tuple]:
        """The arguments of a compiled block of :meth:`step` s, or None if the next update
        must run here (no gains, a gain switch pending, no reference yet, a trajectory not
        yet started, a 2-DOF controller's r0 not yet taken).

        Fills ``ctl`` (shape ``(compiled_loop.CTL_SIZE,)``) with the scalars the block
        reads; returns ``(x, x_next, a, b, c, d, l_aw, ff, current_limit_a, anti_windup_code,
        hybrid, error, times, positions, velocities, row)``, ``x`` the controller's live state,
        ``x_next`` its scratch and ``row`` a NumPy view of :attr:`row`. Until
        :meth:`import_block`, nothing else may touch the runtime (the loop holds its lock).
        """
        controller = self._controller
        if controller is None or controller.switch_pending:
            return None
        cursor = self._cursor
        if cursor is None:
            if self._reference is None:
                return None
        elif self._trajectory_start is None:
            return None
        m = controller.n_inputs
        if m == 4 and self._reference_origin is None:
            return None
        ctl[cl.C_REFERENCE_M] = self._reference
        ctl[cl.C_REFERENCE_VELOCITY_M_S] = self._reference_velocity
        ctl[cl.C_LAST_COMMAND_A] = self._last_command
        ctl[cl.C_REFERENCE_ORIGIN_M] = self._origin()
        ctl[cl.C_FOLLOW_TRAJECTORY] = 0.0 if cursor is None else 1.0
        ctl[cl.C_USE_REFERENCE_VELOCITY] = 1.0 if self.use_reference_velocity else 0.0
        ctl[cl.C_DESIGN_REVISION] = float(controller.gains.revision)
        if cursor is None:
            times = positions = velocities = _NO_TRAJECTORY
        else:
            ctl[cl.C_TRAJECTORY_START_S] = self._trajectory_start
            ctl[cl.C_TRAJECTORY_INDEX] = cursor.index
            times, positions, velocities = cursor.arrays()
        x, a, b, c, d, l_aw, ff, limit, anti_windup, hybrid = controller.kernel_arguments()
        return (
            x,
            self._scratch_state(x),
            a,
            b,
            c,
            d,
            l_aw,
            ff,
            limit,
            anti_windup,
            hybrid,
            self._inputs[m],
            times,
            positions,
            velocities,
            self._row_view,
        )

    def import_block(self, ctl: np.ndarray, counters: np.ndarray) -> None:
        """Take back what a compiled block changed: the reference in use, the last command,
        the trajectory's segment (from ``ctl``), and ``counters`` (``compiled_loop.U_*``, the
        block's updates, saturated updates and measurement faults) added to :attr:`counters`."""
        self._reference = float(ctl[cl.C_REFERENCE_M])
        self._reference_velocity = float(ctl[cl.C_REFERENCE_VELOCITY_M_S])
        self._last_command = float(ctl[cl.C_LAST_COMMAND_A])
        assert self._controller is not None, "a compiled block runs on installed gains"
        self._controller.last_command_a = self._last_command
        if self._cursor is not None:
            self._cursor.index = int(ctl[cl.C_TRAJECTORY_INDEX])
        tally = self.counters
        tally.updates += int(counters[cl.U_UPDATES])
        tally.saturated_updates += int(counters[cl.U_SATURATED_UPDATES])
        tally.measurement_faults += int(counters[cl.U_MEASUREMENT_FAULTS])

    def _origin(self) -> float:
        """r0 of a two-degree-of-freedom controller [m] (NaN until taken; unused otherwise)."""
        return math.nan if self._reference_origin is None else self._reference_origin

    def _scratch_state(self, x: np.ndarray) -> np.ndarray:
        """A scratch next state of ``x``'s shape, reused (the kernel allocates nothing)."""
        scratch = self._x_next.get(x.shape[0])
        if scratch is None:
            scratch = self._x_next[x.shape[0]] = np.empty(x.shape[0])
        return scratch

    # -- hot path -----------------------------------------------------------------------
    def step(self, stamp_s: float, position_m: float, velocity_m_s: float) -> float:
        """One update for one measurement; fills :attr:`row` and returns the command [A].

        A non-finite measurement does not advance the controller: the last command is
        held and counted as a fault.
        """
        row = self.row
        counters = self.counters
        counters.updates += 1
        cursor = self._cursor
        if cursor is not None:
            start = self._trajectory_start
            if start is None:
                start = self._trajectory_start = stamp_s
            # A zero start is the stamps' own origin: no subtraction, no rounding.
            r_traj, rv_traj = cursor.evaluate(stamp_s - start if start != 0.0 else stamp_s)
            self._reference = r_traj
            self._reference_velocity = rv_traj if self.use_reference_velocity else 0.0
        elif self._reference is None and math.isfinite(position_m):
            self._reference = min(max(position_m, self.travel_min_m), self.travel_max_m)
        r = self._reference if self._reference is not None else math.nan
        rv = self._reference_velocity
        controller = self._controller
        if controller is None:
            counters.no_gains_updates += 1
            row[cs.STAMP_S] = stamp_s
            row[cs.REFERENCE_M] = r
            row[cs.REFERENCE_VELOCITY_M_S] = rv
            row[cs.POSITION_ERROR_M] = r - position_m
            row[cs.VELOCITY_ERROR_M_S] = rv - velocity_m_s
            row[cs.COMMAND_UNSATURATED_A] = row[cs.COMMAND_A] = row[cs.FEEDFORWARD_A] = 0.0
            row[cs.SATURATED] = 0.0
            row[cs.DESIGN_REVISION] = -1.0
            u_sat = 0.0
        else:
            m = controller.n_inputs
            inputs = self._inputs[m]
            if (
                (controller.switch_pending or (m == 4 and self._reference_origin is None))
                and math.isfinite(r - position_m)
                and (math.isfinite(rv - velocity_m_s) or m == 1)
            ):
                # What an update needs before it runs, once (and only if it runs: a
                # measurement fault holds the command): r0 of a two-degree-of-freedom
                # controller, and a gain switch made bumpless for this update's inputs.
                if m == 4 and self._reference_origin is None:
                    self._reference_origin = r
                if controller.switch_pending:
                    cl.controller_inputs(inputs, r - position_m, rv - velocity_m_s, r, self._origin(), rv)
                    controller.apply_pending_switch(inputs, rv)
            x, a, b, c, d, l_aw, ff, limit, anti_windup, hybrid = controller.kernel_arguments()
            u_sat, saturated, fault = cl.runtime_update(
                self._row_view,
                stamp_s,
                r,
                rv,
                position_m,
                velocity_m_s,
                math.nan if self._reference_origin is None else self._reference_origin,
                self._last_command,
                float(controller.gains.revision),
                x,
                self._scratch_state(x),
                a,
                b,
                c,
                d,
                l_aw,
                ff,
                limit,
                anti_windup,
                hybrid,
                inputs,
            )
            if fault:
                counters.measurement_faults += 1
            else:
                controller.last_command_a = u_sat
            if saturated:
                counters.saturated_updates += 1
        self._last_command = u_sat
        return u_sat
