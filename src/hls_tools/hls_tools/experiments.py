"""The §2 experiments on the command line: ``hls openloop``, ``hls spectrum``, ``hls identify``.

Each ``*_main(argv)`` parses its own arguments and returns an exit code (0 ok, 2 bad
input); the ``hls`` dispatcher of hls_bringup calls them, and
``python -m hls_tools.experiments {openloop,spectrum,identify} ...`` does too. No ROS
needed. The simulation and analysis are ballscrew_sim's (open loop, spectrum,
identification); bags are read with the suite's one reader (:mod:`hls_tools.bag`).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import yaml

from ballscrew_sim.errors import BallscrewSimError, SpectrumError
from ballscrew_sim.params import load_sim_params
from ballscrew_sim.plant import PlantParameters
from hls_common import topics
from hls_common.errors import HlsError
from hls_common.params_file import check_known, parse_ros_value

from .bag import BagError, read_joint_states

__all__ = [
    "openloop_main",
    "spectrum_main",
    "identify_main",
    "main",
    "summarize_open_loop",
    "read_position_bag",
]


def _parse_assignment(text: str) -> tuple:
    name, sep, value = text.partition("=")
    if not sep or not name:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    try:
        return name.strip(), parse_ros_value(value)
    except yaml.YAMLError as exc:
        raise argparse.ArgumentTypeError(f"{name.strip()}: {value!r} is not valid YAML ({exc})") from None


def _add_params_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--params",
        type=Path,
        default=None,
        help="ROS params-file overriding ballscrew_sim's config/sim_node.yaml (may list a subset)",
    )
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        type=_parse_assignment,
        metavar="NAME=VALUE",
        help="override one parameter by its dotted ROS name, e.g. friction.static_n=120.0",
    )


def _plant_from_args(args: argparse.Namespace) -> PlantParameters:
    flat = load_sim_params(args.params)
    check_known([name for name, _ in args.overrides], flat, what="simulator parameter", source="--set")
    for name, value in args.overrides:
        flat[name] = value
    return PlantParameters.from_ros_params(flat, strict=True)


def _fail(prog: str, err: Exception) -> int:
    print(f"{prog}: error: {err}", file=sys.stderr)
    return 2


def _print(data: Dict[str, Any], as_json: bool) -> None:
    if as_json:
        print(json.dumps(data, indent=2, sort_keys=True))
        return
    for key, value in data.items():
        if isinstance(value, float):
            value = f"{value:.6g}"
        print(f"{key:>34}: {value}")


# --- openloop ----------------------------------------------------------------------------
def summarize_open_loop(
    run: Dict[str, np.ndarray], params: PlantParameters, min_frequency_rad_s: float = 0.0
) -> Dict[str, Any]:
    """Headline numbers of an open-loop run (what the paper's §2.4 looks at).

    Returns
    -------
    dict
        ``duration_s``, ``breakaway_time_s`` (first motion, NaN if none),
        ``breakaways`` (number of rest -> motion transitions), ``stuck_fraction``,
        ``final_velocity_m_s``, ``travel_m``, ``limit_hits``, ``dominant_frequency_rad_s``
        of the detrended true position, and the spectrum's resolution.
    """
    from ballscrew_sim.spectrum import dominant_frequency

    t = run["time_s"]
    stuck = run["stuck"]
    moving = ~stuck
    starts = np.flatnonzero(moving[1:] & stuck[:-1]) + 1
    first_motion = np.flatnonzero(moving)
    duration = float(t[-1] + params.control_period_s)
    return {
        "duration_s": duration,
        "samples": int(t.size),
        "breakaway_time_s": float(t[first_motion[0]]) if first_motion.size else math.nan,
        "breakaways": int(starts.size) + int(bool(moving[0])),
        "stuck_fraction": float(np.mean(stuck)),
        "final_velocity_m_s": float(run["true_velocity_m_s"][-1]),
        "peak_velocity_m_s": float(np.max(np.abs(run["true_velocity_m_s"]))),
        "travel_m": float(run["true_position_m"][-1] - run["true_position_m"][0]),
        "limit_hits": int(np.count_nonzero((run["at_limit"][1:] != 0) & (run["at_limit"][:-1] == 0))),
        "dominant_frequency_rad_s": dominant_frequency(t, run["true_position_m"], min_frequency_rad_s),
        "spectrum_resolution_rad_s": 2 * math.pi / duration,
    }


def openloop_main(argv: Optional[Sequence[str]] = None) -> int:
    """``hls openloop``: constant or sinusoidal current, spectrum PNG, summary."""
    parser = argparse.ArgumentParser(
        prog="hls openloop",
        description="Open-loop run of the simulated ball screw (paper §2.4, Fig. 1-2): a constant "
        "current (default 0.4 A) or offset + amplitude*sin(w t). Writes openloop.npz and "
        "openloop_spectrum.png and prints the dominant frequency of the detrended position.",
    )
    _add_params_arguments(parser)
    parser.add_argument("--current-a", type=float, default=0.4, help="constant current [A] (default 0.4)")
    parser.add_argument(
        "--sine-amplitude-a",
        type=float,
        default=None,
        help="amplitude of a sinusoidal current [A]; replaces the constant current",
    )
    parser.add_argument(
        "--sine-frequency-rad-s",
        type=float,
        default=10.0,
        help="angular frequency of the sine [rad/s] (default 10)",
    )
    parser.add_argument("--offset-a", type=float, default=0.0, help="offset added to the sine [A]")
    parser.add_argument("--duration-s", type=float, default=1.0, help="run length [s] (default 1)")
    parser.add_argument(
        "--min-frequency-rad-s",
        type=float,
        default=0.0,
        help="ignore spectral lines at or below this frequency [rad/s]",
    )
    parser.add_argument("--out", type=Path, default=Path("runs/openloop"), help="output directory")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    args = parser.parse_args(argv)
    try:
        from ballscrew_sim.openloop import constant_current, simulate_open_loop, sinusoidal_current
        from ballscrew_sim.spectrum import plot_spectrum

        params = _plant_from_args(args)
        if args.sine_amplitude_a is None:
            current = constant_current(args.current_a, args.duration_s, params.control_period_s)
            label = f"constant {args.current_a:g} A"
        else:
            current = sinusoidal_current(
                args.sine_amplitude_a,
                args.sine_frequency_rad_s,
                args.duration_s,
                params.control_period_s,
                args.offset_a,
            )
            label = f"{args.offset_a:g} + {args.sine_amplitude_a:g} sin({args.sine_frequency_rad_s:g} t) A"
        run = simulate_open_loop(params, current)
        summary = {"input": label, **summarize_open_loop(run, params, args.min_frequency_rad_s)}
        args.out.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(args.out / "openloop.npz", **run)
        png = plot_spectrum(
            run["time_s"],
            run["true_position_m"],
            args.out / "openloop_spectrum.png",
            f"Open loop, {label}",
            args.min_frequency_rad_s,
        )
        summary["npz"] = str(args.out / "openloop.npz")
        summary["png"] = str(png)
    except HlsError as err:
        return _fail("hls openloop", err)
    _print(summary, args.json)
    return 0


# --- spectrum ----------------------------------------------------------------------------
def spectrum_main(argv: Optional[Sequence[str]] = None) -> int:
    """``hls spectrum``: dominant frequency of a recorded position (bag or .npz)."""
    from ballscrew_sim.spectrum import DEFAULT_TOPIC, dominant_frequency, plot_spectrum

    parser = argparse.ArgumentParser(
        prog="hls spectrum",
        description="Spectrum of the linearly detrended position (FFT, single-sided amplitude) of a "
        "rosbag2 recording or an .npz from `hls openloop`; prints the dominant frequency "
        "in rad/s and optionally writes a PNG like the paper's Fig. 1-2.",
    )
    parser.add_argument(
        "input", type=Path, help="rosbag2 directory, or .npz with time_s and a position array"
    )
    parser.add_argument(
        "--topic",
        default=DEFAULT_TOPIC,
        help=f"JointState topic in a bag (default {DEFAULT_TOPIC}; or /ballscrew/joint_states)",
    )
    parser.add_argument(
        "--key", default="true_position_m", help="position array in an .npz (default true_position_m)"
    )
    parser.add_argument(
        "--start-s",
        type=float,
        default=0.0,
        help="analyse only samples at or after this time [s] (skip a transient)",
    )
    parser.add_argument(
        "--min-frequency-rad-s",
        type=float,
        default=0.0,
        help="ignore spectral lines at or below this frequency [rad/s]",
    )
    parser.add_argument("--plot", type=Path, default=None, help="write the figure to this PNG")
    parser.add_argument("--title", default="", help="figure title")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")
    args = parser.parse_args(argv)
    try:
        if args.input.suffix == ".npz":
            try:
                data = np.load(args.input)
            except OSError as err:
                raise BallscrewSimError(f"cannot read {args.input}: {err}") from None
            for key in ("time_s", args.key):
                if key not in data:
                    raise BallscrewSimError(f"{args.input} has no array {key!r} (has {sorted(data)})")
            time_s, position_m = data["time_s"], data[args.key]
            source = f"{args.input}:{args.key}"
        else:
            time_s, position_m = read_position_bag(args.input, args.topic)
            source = f"{args.input}:{args.topic}"
        keep = time_s >= time_s[0] + args.start_s
        time_s, position_m = time_s[keep], position_m[keep]
        frequency = dominant_frequency(time_s, position_m, args.min_frequency_rad_s)
        result = {
            "source": source,
            "samples": int(time_s.size),
            "duration_s": float(time_s[-1] - time_s[0]),
            "dominant_frequency_rad_s": frequency,
            "spectrum_resolution_rad_s": 2 * math.pi / float(time_s[-1] - time_s[0]),
        }
        if args.plot is not None:
            result["png"] = str(
                plot_spectrum(time_s, position_m, args.plot, args.title or source, args.min_frequency_rad_s)
            )
    except HlsError as err:
        return _fail("hls spectrum", err)
    _print(result, args.json)
    return 0


# --- identify ----------------------------------------------------------------------------
def _plot_identification(estimate, truth, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from hls_common.friction import tustin_friction

    speed, friction = estimate.fit_speed_m_s, estimate.fit_friction_n
    grid = np.linspace(1e-6, float(np.max(speed)), 400)
    figure, axis = plt.subplots(figsize=(7.0, 4.5))
    axis.plot(1e3 * speed, friction, ".", ms=1.5, alpha=0.3, label="sliding samples used in the fit")
    fitted = [
        tustin_friction(
            v,
            estimate.static_n,
            estimate.coulomb_n,
            estimate.stribeck_velocity_m_s,
            estimate.viscous_n_s_per_m,
        )
        for v in grid
    ]
    axis.plot(1e3 * grid, fitted, "C3", label="identified Tustin curve")
    if truth is not None:
        true_curve = [
            tustin_friction(
                v,
                truth.static_friction_n,
                truth.coulomb_friction_n,
                truth.stribeck_velocity_m_s,
                truth.viscous_friction_n_s_per_m,
            )
            for v in grid
        ]
        axis.plot(1e3 * grid, true_curve, "k--", lw=0.8, label="true curve (simulation)")
    axis.axhline(
        estimate.static_n, color="C2", lw=0.8, ls=":", label=f"Fs (breakaway) {estimate.static_n:.4g} N"
    )
    axis.set_xlabel("sliding speed |v| [mm/s]")
    axis.set_ylabel("friction along the motion [N]")
    axis.grid(True, alpha=0.3)
    axis.legend()
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def identify_main(argv: Optional[Sequence[str]] = None) -> int:
    """``hls identify``: Tustin parameters from a sinusoidal-current run."""
    parser = argparse.ArgumentParser(
        prog="hls identify",
        description="Least-squares identification of Fs, Fc, Fv and the Stribeck velocity (paper §2.3) "
        "from a sinusoidal-current run: a bag (/ballscrew/joint_states: encoder position and "
        "motor force), an .npz from `hls openloop`, or (default) a simulated run with the "
        "recommended excitation, compared with the simulated truth.",
    )
    _add_params_arguments(parser)
    source = parser.add_mutually_exclusive_group()
    source.add_argument("--bag", type=Path, default=None, help="rosbag2 directory of an open-loop sine run")
    source.add_argument("--npz", type=Path, default=None, help=".npz written by `hls openloop`")
    parser.add_argument(
        "--amplitude-a",
        type=float,
        default=None,
        help="simulated excitation amplitude [A] (default: force amplitude 1.34 Fs)",
    )
    parser.add_argument(
        "--frequency-rad-s",
        type=float,
        default=None,
        help="simulated excitation frequency [rad/s] (default pi)",
    )
    parser.add_argument("--duration-s", type=float, default=None, help="simulated run length [s] (default 4)")
    parser.add_argument("--smoothing-window", type=int, default=41, help="Savitzky-Golay window [samples]")
    parser.add_argument(
        "--stick-velocity-m-s",
        type=float,
        default=2e-4,
        help="speed below which a sample counts as stuck [m/s]",
    )
    parser.add_argument("--plot", type=Path, default=None, help="write friction vs speed to this PNG")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")
    args = parser.parse_args(argv)
    try:
        from ballscrew_sim.identification import identify_friction, recommended_excitation
        from ballscrew_sim.openloop import simulate_open_loop, sinusoidal_current

        params = _plant_from_args(args)
        truth = None
        if args.bag is not None:
            record = read_joint_states(args.bag, topics.JOINT_STATES)
            # effort of sample k+1 is the motor force applied over [t_k, t_k+1).
            time_s = record.stamp_s[:-1]
            position = record.position_m[:-1]
            current = record.effort_n[1:] / params.force_per_ampere_n_per_a
            source_label = f"bag {args.bag}"
        elif args.npz is not None:
            data = np.load(args.npz)
            time_s, position, current = data["time_s"], data["position_m"], data["applied_current_a"]
            source_label = f"npz {args.npz}"
        else:
            excitation = recommended_excitation(params)
            amplitude = args.amplitude_a if args.amplitude_a is not None else excitation["amplitude_a"]
            frequency = (
                args.frequency_rad_s if args.frequency_rad_s is not None else excitation["frequency_rad_s"]
            )
            duration = args.duration_s if args.duration_s is not None else excitation["duration_s"]
            run = simulate_open_loop(
                params, sinusoidal_current(amplitude, frequency, duration, params.control_period_s)
            )
            time_s, position, current = run["time_s"], run["position_m"], run["applied_current_a"]
            truth = params
            source_label = (
                f"simulated {amplitude:.4g} A sin({frequency:.4g} t), {duration:g} s, "
                f"noise {params.noise_std_m:g} m"
            )
        estimate = identify_friction(
            time_s,
            current,
            position,
            mass_kg=params.mass_kg,
            force_per_ampere_n_per_a=params.force_per_ampere_n_per_a,
            smoothing_window=args.smoothing_window,
            stick_velocity_m_s=args.stick_velocity_m_s,
        )
        result: Dict[str, Any] = {"source": source_label, **estimate.to_dict()}
        result["breakaway_forces_n"] = [round(f, 4) for f in estimate.breakaway_forces_n]
        if truth is not None:
            true_values = {
                "static_n": truth.static_friction_n,
                "coulomb_n": truth.coulomb_friction_n,
                "viscous_n_s_per_m": truth.viscous_friction_n_s_per_m,
                "stribeck_velocity_m_s": truth.stribeck_velocity_m_s,
            }
            for key, value in true_values.items():
                result[f"{key}_error_pct"] = 100.0 * (result[key] / value - 1.0)
        if args.plot is not None:
            result["png"] = str(_plot_identification(estimate, truth, args.plot))
    except HlsError as err:
        return _fail("hls identify", err)
    _print(result, args.json)
    return 0


def read_position_bag(
    bag_path: Union[str, Path], topic: str = topics.PLANT_STATE
) -> Tuple[np.ndarray, np.ndarray]:
    """Sample times (header stamps, sim time) [s] and positions [m] of a JointState topic.

    Parameters
    ----------
    bag_path : str or Path
        rosbag2 directory.
    topic : str
        ``/ballscrew/true_state`` (true position) or ``/ballscrew/joint_states``
        (encoder), or any JointState topic; the first joint is used.

    Returns
    -------
    time_s, position_m : ndarray, shape (N,)
        See :func:`hls_tools.bag.read_joint_states` (one sample per stamp).

    Raises
    ------
    SpectrumError
        The bag cannot be read, lacks the topic, or has fewer than 4 samples on it.
    """
    try:
        record = read_joint_states(bag_path, topic)
    except BagError as err:
        raise SpectrumError(str(err)) from None
    if len(record) < 4:
        raise SpectrumError(f"topic {topic!r} in {bag_path} has {len(record)} samples; need >= 4")
    return record.stamp_s, record.position_m


def main(argv: Optional[List[str]] = None) -> int:
    """``python -m hls_tools.experiments {openloop,spectrum,identify} ...``."""
    argv = list(sys.argv[1:] if argv is None else argv)
    commands = {"openloop": openloop_main, "spectrum": spectrum_main, "identify": identify_main}
    if not argv or argv[0] not in commands:
        print(f"usage: python -m hls_tools.experiments {{{','.join(commands)}}} [options]", file=sys.stderr)
        return 2
    return commands[argv[0]](argv[1:])


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
