"""The drive loop's periods compiled off the interpreter (``hls_controller.compiled_loop``).

Each scenario runs the loop on the wall clock at 10 kHz in phases, with changes of the
runtime between them (a reference, a trajectory, hold, reset, new gains), and replays the
periods that ran (skipped ones included: the drive holds its current through them) with a
plain loop of ``BallscrewPlant`` and a fresh ``ControllerRuntime`` in Python: every
recorded value must be equal bit for bit, and most periods must have run compiled.
"""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from ballscrew_sim.drive import SimulatedDrive
from ballscrew_sim.plant import BallscrewPlant, PlantParameters
from hls_controller import controller_state as cs
from hls_controller.discrete_controller import ControllerOptions
from hls_controller.drive import load_drive
from hls_controller.gains import ControllerGains
from hls_controller.hybrid_integrator import HybridIntegrator
from hls_controller.realtime_loop import LoopSamples, RealtimeLoop, RuntimeLock
from hls_controller.runtime import ControllerRuntime
from hls_controller.trajectory import ReferenceTrajectory
from tests.hls_controller.helpers import R0_M, SAMPLE_TIME_S, gains

PHASE_PERIODS = 2000
# From the next measurement on, with velocities.
RAMP = ReferenceTrajectory.from_points(
    ["ballscrew"],
    0.0,
    [0.0, 0.1, 0.2],
    [[R0_M], [R0_M + 2e-4], [R0_M + 3e-4]],
    [[0.0], [4e-3], [0.0]],
    0.0,
    0.1,
)
# From 0.1 s of the loop's time on (mid-phase), the segment slopes as velocities.
SLOPE_ONLY = ReferenceTrajectory.from_points(
    ["ballscrew"], 0.1, [0.0, 0.05, 0.3], [[R0_M], [R0_M - 1e-4], [R0_M]], [[], [], []], 0.0, 0.1
)

# Changes made between phases: (method, argument).
SCENARIOS = {
    "reference, then a ramp trajectory with velocities, then hold": [
        [],
        [("set_reference", R0_M + 1e-4)],
        [("set_trajectory", RAMP)],
        [("hold", True)],
    ],
    "a trajectory without velocities, reset, a new reference": [
        [("set_trajectory", SLOPE_ONLY)],
        [("reset", None)],
        [("set_reference", R0_M + 5e-5)],
    ],
    "new gains switched bumplessly mid-move": [
        [("set_reference", R0_M + 1e-4)],
        [("set_gains", "case1")],
        [("set_gains", "case2")],
    ],
    "a two-degree-of-freedom controller (4 inputs)": [
        [("set_gains", "2dof"), ("set_trajectory", RAMP)],
        [("set_reference", R0_M)],
    ],
    "the hybrid integrator on at a step and a ramp, then off": [
        [("hybrid_integrator", True), ("set_reference", R0_M + 1e-4)],
        [("set_trajectory", RAMP)],
        [("hybrid_integrator", False), ("set_reference", R0_M)],
    ],
}


def _gains(name: str) -> ControllerGains:
    if name != "2dof":
        return gains(name)
    # Case 2 with reference columns: r - r0 and r_vel enter as exogenous inputs.
    g = gains()
    return ControllerGains(
        a=g.a,
        b=np.hstack([g.b, 0.5 * g.b]),
        c=g.c,
        d=np.hstack([g.d, 0.5 * g.d]),
        sample_time_s=g.sample_time_s,
        revision=7,
        source="test",
    )


def _apply(runtime: ControllerRuntime, changes) -> None:
    for method, argument in changes:
        if method == "set_gains":
            runtime.set_gains(_gains(argument))
        elif method == "hybrid_integrator":
            runtime.set_options(ControllerOptions(hybrid_integrator=HybridIntegrator(enabled=argument)))
        elif method == "reset":
            runtime.reset()
        else:
            assert getattr(runtime, method)(argument) is None


def _runtime() -> ControllerRuntime:
    runtime = ControllerRuntime(travel_min_m=0.0, travel_max_m=0.1, control_period_s=SAMPLE_TIME_S)
    runtime.set_gains(gains())
    return runtime


def _replay(params: PlantParameters, phases, ran_periods):
    """The same periods stepped by a plain loop: measurement, true position, command."""
    plant, runtime = BallscrewPlant(params), _runtime()
    rows = []
    held = 0.0
    for changes, periods in zip(phases, ran_periods):
        _apply(runtime, changes)
        for k in periods:
            while plant.step < k:
                plant.advance(held)
            position, velocity = plant.measure()
            true_position = plant.position_m
            command = runtime.step(k * SAMPLE_TIME_S, position, velocity)
            if np.isfinite(command):
                held = command
            plant.advance(command)
            rows.append(
                (
                    position,
                    velocity,
                    true_position,
                    runtime.row[cs.REFERENCE_M],
                    command,
                    runtime.row[cs.COMMAND_UNSATURATED_A],
                )
            )
    return np.array(rows), runtime


@pytest.mark.parametrize("noise_std_m", [0.0, 2e-8], ids=["no noise", "encoder noise"])
@pytest.mark.parametrize("scenario", list(SCENARIOS))
def test_compiled_periods_equal_the_python_loop_bit_for_bit(scenario, noise_std_m):
    params = PlantParameters.from_file(None).replace(control_period_s=SAMPLE_TIME_S, noise_std_m=noise_std_m)
    drive = SimulatedDrive(params)
    runtime = _runtime()
    samples = LoopSamples(PHASE_PERIODS * 5)
    lock = RuntimeLock()
    loop = RealtimeLoop(drive, runtime, samples, lock, compiled=True)
    phases = SCENARIOS[scenario]
    ran_periods = []
    for changes in phases:
        with lock:
            _apply(runtime, changes)
        loop.run(
            threading.Event(),
            max_periods=PHASE_PERIODS,
            first_period=loop.next_period,
            start_ns=loop.start_ns,
        )
        ran_periods.append(samples.take())
    taken = {name: np.concatenate([phase[name] for phase in ran_periods]) for name in ran_periods[0]}
    expected, offline = _replay(params, phases, [p["period"].astype(np.int64) for p in ran_periods])

    assert taken["period"].size == PHASE_PERIODS * len(phases) == loop.timing.periods
    assert np.all(np.diff(taken["period"].astype(np.int64)) >= 1)
    got = np.column_stack(
        [
            taken[name]
            for name in (
                "position_m",
                "velocity_m_s",
                "true_position_m",
                "reference_m",
                "command_a",
                "command_unsaturated_a",
            )
        ]
    )
    np.testing.assert_array_equal(got, expected)
    # The runtime got back what the blocks did: counters, reference, controller state.
    assert runtime.counters == offline.counters
    assert runtime.reference_m == offline.reference_m
    np.testing.assert_array_equal(runtime.controller.state, offline.controller.state)
    # Python ran only the first period after each change (and after a reset, the one that
    # takes the reference from the measurement); the rest ran compiled.
    assert loop.compiled_periods >= loop.timing.periods - 2 * len(phases)
    assert loop.timing.skipped_periods == int(taken["period"][-1]) + 1 - taken["period"].size


def test_a_drive_without_c_functions_runs_in_python_and_a_plain_lock_is_refused():
    class PythonOnly:
        joint_name = "ballscrew"
        control_period_s = SAMPLE_TIME_S

        def __init__(self):
            self.inner = load_drive("simulated", control_period_s=SAMPLE_TIME_S)

        def read(self, period):
            return self.inner.read(period)

        def write(self, current_a):
            self.inner.write(current_a)

        def hold(self):
            self.inner.hold()

        def true_state(self):
            return self.inner.true_state()

        def enable(self):
            self.inner.enable()

        def disable(self):
            self.inner.disable()

        def fault_reset(self):
            self.inner.fault_reset()

        def status(self):
            return self.inner.status()

    runtime = _runtime()
    runtime.set_reference(R0_M)
    loop = RealtimeLoop(PythonOnly(), runtime, LoopSamples(100), RuntimeLock(), compiled=True)
    loop.run(threading.Event(), max_periods=50)
    assert loop.compiled_io is None and loop.compiled_periods == 0 and loop.timing.periods == 50
    with pytest.raises(TypeError, match="RuntimeLock"):
        RealtimeLoop(
            load_drive("simulated", control_period_s=SAMPLE_TIME_S),
            _runtime(),
            LoopSamples(10),
            threading.Lock(),
            compiled=True,
        )


@pytest.mark.serial
def test_whoever_changes_the_runtime_waits_about_a_period_not_a_block():
    """A compiled block holds the runtime for up to BLOCK_PERIODS (1 s at 10 kHz); one who
    asks for it gets it after the period in which it asked; the change applies from the next
    period, and the loop goes on compiled. The counters are live meanwhile, and a stop
    request ends the block at once."""
    drive = load_drive("simulated", control_period_s=SAMPLE_TIME_S)
    runtime = _runtime()
    samples = LoopSamples(100_000)
    lock = RuntimeLock()
    loop = RealtimeLoop(drive, runtime, samples, lock, compiled=True)
    stop = threading.Event()
    thread = threading.Thread(target=loop.run, args=(stop,))
    thread.start()
    waits, changes = [], []
    try:
        time.sleep(0.2)
        periods_before = loop.timing.periods
        time.sleep(0.02)
        assert loop.timing.periods > periods_before  # live, within a block
        for i in range(10):
            asked = time.perf_counter()
            with lock:
                waits.append(time.perf_counter() - asked)
                runtime.set_reference(R0_M + (i + 1) * 1e-5)
                changes.append(samples.written)  # the first period with the new reference
            time.sleep(0.03)
    finally:
        stop.set()
        loop.request_stop()  # as DriveLoop.stop: the block ends after its period
        joined = time.perf_counter()
        thread.join(5.0)
        join_s = time.perf_counter() - joined
    assert not thread.is_alive() and join_s < 0.1
    reference = samples.columns["reference_m"]
    bounds = changes + [samples.written]
    for i in range(10):
        assert np.all(reference[bounds[i] : bounds[i + 1]] == R0_M + (i + 1) * 1e-5)
    assert float(np.median(waits)) < 0.01, waits  # a period or a few, not a block (1 s)
    assert loop.compiled_periods > 0.9 * loop.timing.periods


#: Positive feedback on the position error, u = +4000 A/m x (y - r), saturated at 2 A: the
#: table runs away from its reference at full current.
#: At 1 kHz, as a CANopen drive runs: fewer periods skipped on a busy machine.
SOFT_PERIOD_S = 1e-3
DESTABILISING = ControllerGains(
    a=np.zeros((1, 1)),
    b=np.zeros((1, 2)),
    c=np.zeros((1, 1)),
    d=np.array([[-4000.0, 0.0]]),
    sample_time_s=SOFT_PERIOD_S,
    revision=3,
    source="test",
)


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "python"])
def test_the_soft_limits_stop_a_destabilising_drive_loop_before_them(compiled):
    from hls_common.soft_limits import SoftLimits

    from hls_controller import compiled_loop as cl

    params = PlantParameters.from_file(None).replace(control_period_s=SOFT_PERIOD_S, substeps=20)
    per_ampere = params.torque_constant_n_m_per_a / (params.screw_constant_m_per_rad * params.mass_kg)
    limits = SoftLimits(True, 0.002, 0.098, per_ampere)
    drive = SimulatedDrive(params)
    runtime = ControllerRuntime(travel_min_m=0.0, travel_max_m=0.1, control_period_s=SOFT_PERIOD_S)
    runtime.set_gains(DESTABILISING)
    runtime.set_reference(R0_M - 1e-3)  # y > r: pushed up, towards the upper limit
    samples = LoopSamples(400)
    loop = RealtimeLoop(drive, runtime, samples, RuntimeLock(), compiled=compiled, soft_limits=limits)
    loop.run(threading.Event(), max_periods=400)
    taken = samples.take()
    true_position = taken["true_position_m"]

    # It ran to the upper soft limit and stopped before it, far from the stroke's end. A
    # period the loop woke too late for is skipped, and the drive holds the last command
    # through it, which the envelope's one-period margin does not cover: then the table may
    # pass the limit (a loaded machine), but not reach the drive's own limit 1 mm further.
    overshoot = true_position.max() - limits.upper_m
    assert true_position.max() > 0.0975, true_position.max()
    assert overshoot <= (1e-6 if loop.timing.skipped_periods == 0 else 1e-3), (
        overshoot,
        loop.timing.skipped_periods,
    )
    assert drive.plant.limit_hits == 0
    assert loop.timing.soft_limit_cuts > 0
    # ... and what was written is the envelope's cut of the runtime's saturated push.
    cut = taken["command_a"] < taken["command_unsaturated_a"].clip(-2.0, 2.0)
    assert cut.sum() == loop.timing.soft_limit_cuts
    if compiled:
        assert loop.compiled_periods >= loop.timing.periods - 2
    # The periods replayed in Python with the same cut are the loop's, bit for bit.
    plant, offline = (
        BallscrewPlant(params),
        ControllerRuntime(travel_min_m=0.0, travel_max_m=0.1, control_period_s=SOFT_PERIOD_S),
    )
    offline.set_gains(DESTABILISING)
    offline.set_reference(R0_M - 1e-3)
    soft = cl.soft_vector(limits)
    held, commands = 0.0, []
    for k in taken["period"].astype(np.int64):
        while plant.step < k:
            plant.advance(held)
        position, velocity = plant.measure()
        command = cl.soft_limit_cut(
            soft, offline.step(k * SOFT_PERIOD_S, position, velocity), position, velocity, 2.0, SOFT_PERIOD_S
        )
        held = command
        plant.advance(command)
        commands.append(command)
    np.testing.assert_array_equal(taken["command_a"], np.array(commands))


def test_a_period_without_a_measurement_is_cut_from_the_last_one_advanced():
    from hls_common.soft_limits import SoftLimits, braking_cut

    from hls_controller import compiled_loop as cl

    limits = SoftLimits(True, 0.002, 0.098, 1089.3)
    soft = cl.soft_vector(limits)
    # Nothing measured yet: nothing to cut from.
    assert cl.soft_limit_cut(soft, 2.0, np.nan, np.nan, 2.0, 1e-3) == 2.0
    # Moving up at 1 m/s, 10 mm short of the limit: a full push is allowed...
    assert cl.soft_limit_cut(soft, 2.0, 0.088, 1.0, 2.0, 1e-3) == 2.0
    # ... but 9 periods later without a measurement the table is 9 mm further: cut.
    for _ in range(8):
        cl.soft_limit_cut(soft, 2.0, np.nan, np.nan, 2.0, 1e-3)
    held = cl.soft_limit_cut(soft, 2.0, np.nan, np.nan, 2.0, 1e-3)
    assert held == braking_cut(2.0, 0.088 + 9 * 1.0e-3, 1.0, 0.002, 0.098, 1089.3, 2.0, 1e-3)
    assert held < 2.0
    # Off: never cut.
    assert cl.soft_limit_cut(cl.soft_vector(None), 2.0, 0.0979, 1.0, 2.0, 1e-3) == 2.0
