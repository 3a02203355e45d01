"""Benchmark 4: design time, and a parameter change reaching the running controller.

* Stages of ``hls_design.design.design`` timed one by one (median of N, default inputs of
  ``config/design_node.yaml``), in the order ``design()`` runs them: synthesis (plant,
  weight, shaped plant, ncf synthesis), reduction (balanced truncation, final controller,
  closed-loop pole checks), discretisation (c2d, sampled plant), analysis (ncf margins,
  loop margins, sampled closed loop); then the whole ``design_from_params`` and the JSON
  the node serves. The baseline is the whole ``design_from_params``.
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

from . import Figure, Processes, print_figure

__all__ = ["run", "stage_times"]

COMMAND = "python -m bench design"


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
    synthesis = d.ncf_synthesis(shaped, spec.gamma_factor, input_parameter=spec.weight_parameter,
                                output_parameter="q_sqrt")
    reduction = d.balanced_truncation(synthesis.controller, spec.reduced_order)
    controller = d.final_controller(reduction.system, weight, spec.q_sqrt)
    discrete = d.discretise(controller, spec.sample_time, spec.discretisation)
    sampled = d.sample_plant(plant, spec.sample_time)

    def synthesise():
        p = d.ballscrew_plant(spec.plant)
        s = d.shaped_plant(p, spec.weight.system(), spec.q_sqrt)
        return d.ncf_synthesis(s, spec.gamma_factor, input_parameter=spec.weight_parameter,
                               output_parameter="q_sqrt")

    def reduce():
        r = d.balanced_truncation(synthesis.controller, spec.reduced_order)
        d.closed_loop_poles(shaped, r.system, +1)
        c = d.final_controller(r.system, weight, spec.q_sqrt)
        return d.closed_loop_poles(plant, c, -1)

    def discretise():
        return d.discretise(controller, spec.sample_time, spec.discretisation), \
            d.sample_plant(plant, spec.sample_time)

    def analyse():
        d.ncf_margin(shaped, synthesis.controller)
        d.ncf_margin(shaped, reduction.system)
        d.loop_margins(d.loop_gain_function(controller, plant), d.frequency_grid(plant, controller))
        d.closed_loop_poles(sampled, discrete, -1)
        return d.loop_margins(d.loop_gain_function(discrete, sampled),
                              d.frequency_grid(sampled, discrete))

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
    procs.start("design_node", [str(resolve_executable("hls_design", "design_node")),
                                "--ros-args", "-p", "use_sim_time:=false"], env)
    procs.start("hls_controller", [str(resolve_executable("hls_controller", "controller_node")),
                                   "--ros-args", "-p", "use_sim_time:=false",
                                   "-p", "watchdog_timeout_s:=0.0"], env)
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
            raise RuntimeError("controller never ran on design revision 1:\n"
                               f"{procs.tail('hls_controller')}")
        for i in range(changes):
            target = revision["value"] + 1
            factor = 1.2 if i % 2 == 0 else 1.1
            request = SetParameters.Request(parameters=[ParameterMsg(
                name="gamma_factor", value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                                          double_value=factor))])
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
    figures = [Figure("design", f"design_from_params (default), median of {n}", total, "ms",
                      target="<= 50", met=total <= 50, command=COMMAND)]
    for key, label in (("synthesis_ms", "synthesis"), ("reduction_ms", "reduction"),
                       ("discretisation_ms", "discretisation"), ("analysis_ms", "analysis"),
                       ("serve_json_ms", "DesignResult.to_json (served)")):
        figures.append(Figure("design", f"  {label}", stages[key], "ms",
                              baseline="of the whole design", ratio=stages[key] / total))
    for figure in figures:
        print_figure(figure)
    work = Path(tempfile.mkdtemp(prefix="hls_bench_design_"))
    try:
        times = _change_to_controller(work, changes)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    more = [
        Figure("design", f"SetParameters -> controller on new gains, median of {changes}",
               statistics.median(times["to_controller_ms"]), "ms", target="<= 200",
               met=statistics.median(times["to_controller_ms"]) <= 200, command=COMMAND,
               extra={"all_ms": times["to_controller_ms"]}),
        Figure("design", "  max", max(times["to_controller_ms"]), "ms", target="<= 200",
               met=max(times["to_controller_ms"]) <= 200),
        Figure("design", "  SetParameters answered (redesign included), median",
               statistics.median(times["set_parameters_answer_ms"]), "ms",
               extra={"all_ms": times["set_parameters_answer_ms"]}),
    ]
    for figure in more:
        print_figure(figure)
    return figures + more
