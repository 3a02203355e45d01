"""Benchmark 4: design time, and a parameter change reaching the running controller.

* Stages of ``hls_design.design.design`` timed one by one (median of N, default inputs of
  ``config/design_node.yaml``), in the order ``design()`` runs them: synthesis (plant,
  weight, shaped plant, ncf synthesis), reduction (balanced truncation, final controller,
  closed-loop pole checks), discretisation (c2d, sampled plant), analysis (ncf margins,
  loop margins, sampled closed loop); then the whole ``design_from_params`` and the JSON
  the node serves. The baseline is the whole ``design_from_params``.
* The whole design of each weight preset (``case2`` the default, ``eq9`` the paper's slowest
  case, ``case1``) against two baselines: Octave's ``ncfsyn`` alone on the same problem
  (:mod:`bench.octave_ncfsyn`: one ``octave-cli`` kept running, one call per round in the
  same interleaved rounds, timed by Octave's ``tic``/``toc``, when Octave with the control
  package is installed: ``make bench-deps``; else the constant :data:`OCTAVE_NCFSYN_MS`
  measured once for the project, so labelled), and the synthesis alone measured in the same
  run; and the loop
  margins (both loops of one design) against the former margin algorithm, kept in
  ``bench.margins_reference``, timed in the same rounds. All of these are timed in
  interleaved rounds (one call of each per round), so that a load change on a shared
  machine hits each alike; the figure is the median, the best is in ``extra``.
* Change to controller: ``design_node`` and ``controller_node`` run as processes on wall
  time; the benchmark publishes a measurement every 1 ms (standing in for the simulator)
  and, N times, sends ``SetParameters(gamma_factor)`` to ``design_node``; the time counted
  is from sending the request to the first ``/ballscrew/controller_state`` whose
  ``design_revision`` field carries the new revision (a controller update computed with the
  new gains). The SetParameters answer time (which includes the redesign) is reported too.
"""

from __future__ import annotations

import shutil
import statistics
import tempfile
import time
from pathlib import Path
from typing import Callable, Dict, List, Optional

import numpy as np

from . import Figure, Processes, machine_load, print_figure
from . import octave_ncfsyn
from .octave_ncfsyn import NcfsynProblem, OctaveSession

__all__ = ["run", "stage_times"]

COMMAND = "python -m bench design"

#: Octave's ``ncfsyn`` (control package) alone on the design's shaped plant, as measured for
#: the project (6.2-6.4 ms; the lower end is the bar): the fallback when Octave is not
#: installed. A documented constant: absolute, from another machine.
OCTAVE_NCFSYN_MS = 6.2

#: Presets timed whole (``weight.preset``): the default, the paper's eq. 9 and case 1.
PRESETS = ("case2", "eq9", "case1")


def interleaved_times(
    functions: Dict[str, Callable[[], object]],
    rounds: int,
    self_timed: Optional[Dict[str, Callable[[], float]]] = None,
) -> Dict[str, List[float]]:
    """Wall times [ms] of each function, one call of each per round, over ``rounds``.

    Parameters
    ----------
    functions : dict of str to callable
        Called without arguments, in the dict's order within each round.
    rounds : int
    self_timed : dict of str to callable, optional
        Called after ``functions`` in each round; each returns its own time [ms] (Octave's
        ``tic``/``toc``, without the pipe to it).

    Returns
    -------
    dict of str to list of float
        ``rounds`` times per name [ms].
    """
    self_timed = self_timed or {}
    times: Dict[str, List[float]] = {name: [] for name in [*functions, *self_timed]}
    for _ in range(rounds):
        for name, function in functions.items():
            start = time.perf_counter()
            function()
            times[name].append((time.perf_counter() - start) * 1e3)
        for name, timed in self_timed.items():
            times[name].append(timed())
    return times


def preset_times(rounds: int, octave: Optional[OctaveSession] = None) -> Dict[str, List[float]]:
    """Interleaved times [ms]: each preset's design, its synthesis, its margins old and new,
    and Octave's ``ncfsyn`` on the same problem when an ``octave`` session is given.

    Keys ``design:<preset>``, ``synthesis:<preset>`` (plant, weight, shaped plant, ncf
    synthesis: what Octave's ``ncfsyn`` does), ``margins:<preset>`` and
    ``margins_reference:<preset>`` (continuous and sampled loop margins of that design,
    with :func:`hls_design.analysis.loop_margins` and with ``bench.margins_reference``),
    ``octave:<preset>``, and ``closed_loop_norm:<preset>`` (one value: ‖N‖∞ = 1 / the
    design's ``ncf_margin``) with ``octave_closed_loop_norm:<preset>`` (Octave's).
    """
    import importlib

    from . import margins_reference

    d = importlib.import_module("hls_design.design")
    from hls_design import analysis

    times: Dict[str, List[float]] = {}
    for preset in PRESETS:
        functions: Dict[str, Callable[[], object]] = {}
        params = {"weight.preset": preset}
        result = d.design_from_params(params)
        spec = result.spec

        def synthesise(spec=spec):
            p = d.ballscrew_plant(spec.plant)
            s = d.shaped_plant(p, spec.weight.system(), spec.q_sqrt)
            return d.ncf_synthesis(
                s, spec.gamma_factor, input_parameter=spec.weight_parameter, output_parameter="q_sqrt"
            )

        def margins(module, result=result):
            plant, sampled = result.plant, result.sampled_plant
            feedback, discrete = result.feedback_continuous, result.feedback_discrete
            module_loop = module.loop_gain_function
            module_margins = module.loop_margins
            return (
                module_margins(module_loop(feedback, plant), analysis.frequency_grid(plant, feedback)),
                module_margins(module_loop(discrete, sampled), analysis.frequency_grid(sampled, discrete)),
            )

        # ‖N‖∞ of the full-order loop, checked against Octave's norm(N, inf)
        times[f"closed_loop_norm:{preset}"] = [1.0 / float(result.ncf_margin)]
        functions[f"design:{preset}"] = lambda params=params: d.design_from_params(params)
        functions[f"synthesis:{preset}"] = synthesise
        functions[f"margins:{preset}"] = lambda margins=margins: margins(analysis)
        functions[f"margins_reference:{preset}"] = lambda margins=margins: margins(margins_reference)
        self_timed = {}
        if octave is not None:
            self_timed[f"octave:{preset}"] = lambda preset=preset: octave.time_ms(preset)
            times[f"octave_closed_loop_norm:{preset}"] = [octave.closed_loop_norm(preset)]
        for function in functions.values():  # warm caches (imports, LAPACK work sizes)
            function()
        # Rounds per preset: the four functions of one design alternate, each preset in
        # turn (twelve functions in one rotation would time cold caches, not the design).
        times.update(interleaved_times(functions, rounds, self_timed))
    return times


def ncfsyn_problems() -> Dict[str, NcfsynProblem]:
    """Each preset's ``ncfsyn(P, W, Q^½, gamma_factor)`` problem, from its design spec."""
    import importlib

    d = importlib.import_module("hls_design.design")
    problems = {}
    for preset in PRESETS:
        spec = d.design_from_params({"weight.preset": preset}).spec
        plant, weight = d.ballscrew_plant(spec.plant), spec.weight.system()
        problems[preset] = NcfsynProblem(
            tuple(np.asarray(m, dtype=float) for m in (plant.A, plant.B, plant.C, plant.D)),
            tuple(np.asarray(m, dtype=float) for m in (weight.A, weight.B, weight.C, weight.D)),
            np.asarray(spec.q_sqrt, dtype=float),
            float(spec.gamma_factor),
        )
    return problems


def _median_ms(function: Callable[[], object], n: int) -> float:
    times = []
    for _ in range(n):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return statistics.median(times) * 1e3


def stage_times(n: int) -> Dict[str, float]:
    """Median wall time [ms] of each design stage over ``n`` runs (default inputs)."""
    import importlib

    from hls_design.params import default_params

    # The package exports the function ``design``, which shadows the module's name.
    d = importlib.import_module("hls_design.design")

    spec = d.DesignSpec.from_params(default_params())
    plant = d.ballscrew_plant(spec.plant)
    weight = spec.weight.system()
    shaped = d.shaped_plant(plant, weight, spec.q_sqrt)
    synthesis = d.ncf_synthesis(
        shaped, spec.gamma_factor, input_parameter=spec.weight_parameter, output_parameter="q_sqrt"
    )
    reduction = d.balanced_truncation(synthesis.controller, spec.reduced_order)
    controller = d.final_controller(reduction.system, weight, spec.q_sqrt)
    discrete = d.discretise(controller, spec.sample_time, spec.discretisation)
    sampled = d.sample_plant(plant, spec.sample_time)

    def synthesise():
        p = d.ballscrew_plant(spec.plant)
        s = d.shaped_plant(p, spec.weight.system(), spec.q_sqrt)
        return d.ncf_synthesis(
            s, spec.gamma_factor, input_parameter=spec.weight_parameter, output_parameter="q_sqrt"
        )

    def reduce():
        r = d.balanced_truncation(synthesis.controller, spec.reduced_order)
        d.closed_loop_poles(shaped, r.system, +1)
        c = d.final_controller(r.system, weight, spec.q_sqrt)
        return d.closed_loop_poles(plant, c, -1)

    def discretise():
        return d.discretise(controller, spec.sample_time, spec.discretisation), d.sample_plant(
            plant, spec.sample_time
        )

    def analyse():
        d.ncf_margin(shaped, synthesis.controller)
        d.ncf_margin(shaped, reduction.system)
        d.loop_margins(d.loop_gain_function(controller, plant), d.frequency_grid(plant, controller))
        d.closed_loop_poles(sampled, discrete, -1)
        return d.loop_margins(d.loop_gain_function(discrete, sampled), d.frequency_grid(sampled, discrete))

    result = d.design_from_params({})
    return {
        "synthesis_ms": _median_ms(synthesise, n),
        "reduction_ms": _median_ms(reduce, n),
        "discretisation_ms": _median_ms(discretise, n),
        "analysis_ms": _median_ms(analyse, n),
        "design_from_params_ms": _median_ms(lambda: d.design_from_params({}), n),
        "serve_json_ms": _median_ms(result.to_json, n),
    }


def _change_to_controller(work: Path, changes: int) -> Dict[str, List[float]]:
    """Times [ms] from SetParameters on design_node to the controller using the new gains."""
    import rclpy
    from rcl_interfaces.msg import Parameter as ParameterMsg
    from rcl_interfaces.msg import ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from hls_interfaces.msg import ControllerState
    from hls_common.qos import DATA_QOS
    from hls_bringup.ros2run import resolve_executable

    procs = Processes(work / "logs")
    env = {"RMW_FASTRTPS_PUBLICATION_MODE": "SYNCHRONOUS", "HLS_EXECUTOR": "events"}
    procs.start(
        "design_node",
        [str(resolve_executable("hls_design", "design_node")), "--ros-args", "-p", "use_sim_time:=false"],
        env,
    )
    procs.start(
        "hls_controller",
        [
            str(resolve_executable("hls_controller", "controller_node")),
            "--ros-args",
            "-p",
            "use_sim_time:=false",
            "-p",
            "watchdog_timeout_s:=0.0",
        ],
        env,
    )
    rclpy.init()
    node = rclpy.create_node("bench_design_change")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    revision = {"value": -1}

    def on_state(msg: ControllerState) -> None:
        revision["value"] = int(msg.design_revision)

    node.create_subscription(ControllerState, "/ballscrew/controller_state", on_state, DATA_QOS)
    publisher = node.create_publisher(JointState, "/ballscrew/joint_states", DATA_QOS)
    client = node.create_client(SetParameters, "/ballscrew/design_node/set_parameters")
    measurement = JointState(name=["ballscrew"], position=[0.05], velocity=[0.0], effort=[0.0])
    next_publish = time.monotonic()

    def spin_until(predicate, timeout_s: float) -> bool:
        nonlocal next_publish
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            now = time.monotonic()
            if now >= next_publish:
                publisher.publish(measurement)
                next_publish = max(next_publish + 1e-3, now)
            executor.spin_once(timeout_sec=max(0.0, min(next_publish - time.monotonic(), 5e-4)))
            if predicate():
                return True
            procs.check_alive()
        return predicate()

    totals, answers = [], []
    try:
        if not spin_until(lambda: revision["value"] >= 1 and client.service_is_ready(), 60.0):
            raise RuntimeError(f"controller never ran on design revision 1:\n{procs.tail('hls_controller')}")
        for i in range(changes):
            target = revision["value"] + 1
            factor = 1.2 if i % 2 == 0 else 1.1
            request = SetParameters.Request(
                parameters=[
                    ParameterMsg(
                        name="gamma_factor",
                        value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=factor),
                    )
                ]
            )
            start = time.perf_counter()
            future = client.call_async(request)
            answered = []
            future.add_done_callback(lambda _f: answered.append(time.perf_counter()))
            if not spin_until(lambda: revision["value"] >= target, 10.0):
                raise RuntimeError(f"design revision {target} never reached the controller")
            totals.append((time.perf_counter() - start) * 1e3)
            spin_until(lambda: bool(answered), 5.0)
            if not future.result().results[0].successful:
                raise RuntimeError(f"gamma_factor {factor} rejected: {future.result().results[0].reason}")
            answers.append((answered[0] - start) * 1e3)
            spin_until(lambda: False, 0.1)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown()
        procs.stop()
    return {"to_controller_ms": totals, "set_parameters_answer_ms": answers}


def run(quick: bool = False, out_dir: Optional[Path] = None) -> List[Figure]:
    """Run benchmark 4 (N = 20 designs, 10 changes; ``quick``: 5 and 3)."""
    from hls_design.blas import limit_blas_threads

    limit_blas_threads(1)  # as design_node does
    n, changes = (5, 3) if quick else (20, 10)
    stages = stage_times(n)
    total = stages["design_from_params_ms"]
    figures = [
        Figure(
            "design",
            f"design_from_params (default), median of {n}",
            total,
            "ms",
            target="<= 50",
            met=total <= 50,
            command=COMMAND,
        )
    ]
    for key, label in (
        ("synthesis_ms", "synthesis"),
        ("reduction_ms", "reduction"),
        ("discretisation_ms", "discretisation"),
        ("analysis_ms", "analysis"),
        ("serve_json_ms", "DesignResult.to_json (served)"),
    ):
        figures.append(
            Figure(
                "design",
                f"  {label}",
                stages[key],
                "ms",
                baseline="of the whole design",
                ratio=stages[key] / total,
            )
        )
    rounds = 7 if quick else 30
    if octave_ncfsyn.available():
        with OctaveSession(ncfsyn_problems()) as octave:
            times = preset_times(rounds, octave)
        version = octave.version
        print(f"  Octave {version}: K = ncfsyn(P, W, Q, factor) timed in the same rounds")
    else:
        print(
            "  Octave: octave-cli not found (make bench-deps installs it); the baseline is "
            f"the constant {OCTAVE_NCFSYN_MS:g} ms"
        )
        times = preset_times(rounds)
    load = machine_load()
    for preset in PRESETS:
        if f"octave:{preset}" in times:
            octave_times = times[f"octave:{preset}"]
            octave_ms = statistics.median(octave_times)
            octave_label = "Octave ncfsyn alone (same run)"
            ours, theirs = (
                times[f"closed_loop_norm:{preset}"][0],
                times[f"octave_closed_loop_norm:{preset}"][0],
            )
            octave_extra = {
                "octave_ncfsyn_ms": octave_ms,
                "octave_ncfsyn_best_ms": min(octave_times),
                # the same problem solved: Octave's norm(N, inf) = 1 / ncf_margin
                "octave_closed_loop_norm": theirs,
                "closed_loop_norm": ours,
                "closed_loop_norm_relative_difference": abs(theirs / ours - 1.0),
                "octave_version": version,
            }
        else:
            octave_ms, octave_label = OCTAVE_NCFSYN_MS, "Octave ncfsyn alone (constant)"
            octave_extra = {"octave_ncfsyn_ms": OCTAVE_NCFSYN_MS}
        design_ms = statistics.median(times[f"design:{preset}"])
        synthesis_ms = statistics.median(times[f"synthesis:{preset}"])
        margins_ms = statistics.median(times[f"margins:{preset}"])
        reference_ms = statistics.median(times[f"margins_reference:{preset}"])
        best = {
            key.split(":")[0] + "_best_ms": min(values)
            for key, values in times.items()
            if key.endswith(f":{preset}")
        }
        figures += [
            Figure(
                "design",
                f"design {preset} (whole), median of {rounds} interleaved",
                design_ms,
                "ms",
                target=f"<= {octave_ms:.3g} ({octave_label})",
                met=design_ms <= octave_ms,
                baseline=octave_label,
                ratio=design_ms / octave_ms,
                command=COMMAND,
                extra={**octave_extra, "synthesis_ms": synthesis_ms, "rounds": rounds, "load": load, **best},
            ),
            Figure(
                "design",
                f"  design {preset} against its synthesis alone (same run)",
                design_ms,
                "ms",
                baseline="synthesis alone (same run)",
                ratio=design_ms / synthesis_ms,
                extra={"synthesis_ms": synthesis_ms, "design_ms": design_ms},
            ),
            Figure(
                "design",
                f"  margins {preset} (both loops)",
                margins_ms,
                "ms",
                baseline="former margin algorithm",
                ratio=margins_ms / reference_ms,
                extra={"reference_ms": reference_ms},
            ),
        ]
    print(f"  (interleaved rounds; {load})")
    for figure in figures:
        print_figure(figure)
    work = Path(tempfile.mkdtemp(prefix="hls_bench_design_"))
    try:
        times = _change_to_controller(work, changes)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    more = [
        Figure(
            "design",
            f"SetParameters -> controller on new gains, median of {changes}",
            statistics.median(times["to_controller_ms"]),
            "ms",
            target="<= 200",
            met=statistics.median(times["to_controller_ms"]) <= 200,
            command=COMMAND,
            extra={"all_ms": times["to_controller_ms"]},
        ),
        Figure(
            "design",
            "  max",
            max(times["to_controller_ms"]),
            "ms",
            target="<= 200",
            met=max(times["to_controller_ms"]) <= 200,
        ),
        Figure(
            "design",
            "  SetParameters answered (redesign included), median",
            statistics.median(times["set_parameters_answer_ms"]),
            "ms",
            extra={"all_ms": times["set_parameters_answer_ms"]},
        ),
    ]
    for figure in more:
        print_figure(figure)
    return figures + more
