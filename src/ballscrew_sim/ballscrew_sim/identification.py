"""Friction identification from a sinusoidal-current run (§2.3 of the paper).

The paper identified the Tustin parameters "by response experiments with a sinusoidal
input" without giving the method. This module fits Fs, Fc, Fv and the Stribeck velocity
ws by least squares from a recorded run (applied current and encoder position only).

Method
------
With M/Fv ≈ 0.1 ms the table follows a slow current almost statically, so the friction
can be read off the equation of motion, ``Fn = (Kt/R) i - M a``:

1. Velocity and acceleration from the encoder by a local quadratic fit
   (Savitzky–Golay, ``smoothing_window`` samples).
2. Stuck intervals (|v| below ``stick_velocity_m_s``) and sliding intervals are separated.
3. **Fs** from the breakaways: for each stuck interval that ends in motion, the force at
   the period in which the position first leaves the rest position (by more than the
   scatter of the stuck samples) is a breakaway force; Fs is their mean.
4. **Fc, Fv, ws** from the sliding samples (away from stick/slip transitions), fitting
   ``s Fn = Fc + (Fs - Fc) exp(-|v|/ws) + Fv |v|`` by separable least squares: for each
   ws the problem is linear in Fc and Fv; ws minimises the residual (log-spaced grid,
   then a bounded scalar refinement). A second candidate leaves Fs free in this fit.
5. **Output-error refinement** (``refine=True``, the default): the plant kernel is run
   from rest with the recorded current and the four parameters are adjusted by
   nonlinear least squares (``scipy.optimize.least_squares``) until the simulated
   position matches the encoder, starting from the better of the two candidates.

Why two stages: where the friction–velocity curve falls (low speed, Stribeck drop larger
than the viscous rise) no steady sliding exists, so the sliding samples only show the
rising part of the curve and Fs is seen only at breakaway; the breakaway force in turn
lags by the time the motion takes to become visible. Steps 1–4 are quick and close; the
output-error step removes what they cannot (the lag, the smoothing, errors-in-variables),
using the same model that the simulation uses. It needs the run to start at rest.

Excitation (see :func:`recommended_excitation`)
-----------------------------------------------
A zero-mean sine whose force amplitude is about 1.34 Fs visits, in each half period,
sticking (|F| < Fs around the zero crossings), breakaway (|F| = Fs), sliding up to
``(1.34 Fs - Fc)/Fv`` and, while the force falls, the low-speed end of the Stribeck curve
down to the stop. A low frequency (0.5 Hz) gives many samples there; two periods
(4 s) give four breakaways.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Dict, List, Optional, Tuple

import numpy as np
from scipy.optimize import least_squares, minimize_scalar
from scipy.signal import savgol_filter

from ballscrew_sim import kernel
from ballscrew_sim.errors import IdentificationError
from ballscrew_sim.plant import PlantParameters
from hls_common.friction import stribeck_levels

__all__ = ["FrictionEstimate", "identify_friction", "recommended_excitation", "fit_sliding_curve"]

_STRIBECK_BOUNDS_M_S = (1e-6, 1e-1)


@dataclass(frozen=True)
class FrictionEstimate:
    """Identified Tustin parameters and fit diagnostics.

    Attributes
    ----------
    static_n, coulomb_n : float
        Fs and Fc [N].
    viscous_n_s_per_m : float
        Fv [N s/m].
    stribeck_velocity_m_s : float
        ws [m/s].
    breakaway_forces_n : tuple of float
        One breakaway force per detected breakaway [N].
    sliding_samples : int
        Samples used in the curve fit.
    residual_rms_n : float
        RMS residual of the (equation-error) curve fit [N].
    method : str
        ``"output error"`` (refined) or ``"equation error"``.
    position_rms_m : float
        RMS of encoder minus simulated position with the estimate [m].
    equation_error : dict
        The equation-error starting point (same keys as :meth:`to_ros_params`).
    fit_speed_m_s, fit_friction_n : ndarray, shape (sliding_samples,)
        The data of the curve fit: |v| [m/s] and friction along the motion [N].
    """

    static_n: float
    coulomb_n: float
    viscous_n_s_per_m: float
    stribeck_velocity_m_s: float
    breakaway_forces_n: Tuple[float, ...]
    sliding_samples: int
    residual_rms_n: float
    method: str = "equation error"
    position_rms_m: float = math.nan
    equation_error: Dict[str, float] = field(default_factory=dict, compare=False)
    fit_speed_m_s: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False, compare=False)
    fit_friction_n: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False, compare=False)

    def to_ros_params(self) -> Dict[str, float]:
        """The estimate as ``sim_node.yaml`` parameter names."""
        return {
            "friction.static_n": self.static_n,
            "friction.coulomb_n": self.coulomb_n,
            "friction.stribeck_velocity_m_s": self.stribeck_velocity_m_s,
            "plant.viscous_friction_n_s_per_m": self.viscous_n_s_per_m,
        }

    def to_dict(self) -> dict:
        """JSON-ready scalars (the fit data arrays are left out)."""
        data = {f.name: getattr(self, f.name) for f in fields(self) if not f.name.startswith("fit_")}
        data["breakaway_forces_n"] = list(self.breakaway_forces_n)
        return data


def recommended_excitation(params: PlantParameters) -> Dict[str, float]:
    """Sine excitation for :func:`identify_friction` on a plant like ``params``.

    Returns
    -------
    dict
        ``amplitude_a`` (force amplitude 1.34 Fs, i.e. 0.25 A for the defaults),
        ``frequency_rad_s`` (pi, 0.5 Hz) and ``duration_s`` (two periods).
    """
    frequency = math.pi
    return {
        "amplitude_a": 1.336 * params.static_friction_n / params.force_per_ampere_n_per_a,
        "frequency_rad_s": frequency,
        "duration_s": 2 * 2 * math.pi / frequency,
    }


def _runs(mask: np.ndarray) -> List[Tuple[int, int, bool]]:
    """Maximal runs of equal values: (start, stop_exclusive, value)."""
    edges = np.flatnonzero(np.diff(mask.astype(np.int8))) + 1
    starts = np.concatenate(([0], edges))
    stops = np.concatenate((edges, [mask.size]))
    return [(int(a), int(b), bool(mask[a])) for a, b in zip(starts, stops)]


def _check_inputs(time_s, current_a, position_m) -> Tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    arrays = []
    for name, value in (("time_s", time_s), ("current_a", current_a), ("position_m", position_m)):
        array = np.asarray(value, dtype=np.float64)
        if array.ndim != 1:
            raise IdentificationError(f"{name} must be 1-D, got shape {array.shape}")
        if not np.all(np.isfinite(array)):
            raise IdentificationError(f"{name} contains NaN or inf")
        arrays.append(array)
    t, i, y = arrays
    if not (t.size == i.size == y.size):
        raise IdentificationError(
            f"time_s, current_a and position_m must have equal lengths, got {t.size}, {i.size}, {y.size}"
        )
    if t.size < 200:
        raise IdentificationError(f"need at least 200 samples, got {t.size}")
    dt = np.diff(t)
    period = float(np.median(dt))
    if period <= 0 or np.max(np.abs(dt - period)) > 1e-3 * period:
        raise IdentificationError("time_s must be uniformly sampled (equal, increasing steps)")
    return t, i, y, period


def fit_sliding_curve(
    speed_m_s: np.ndarray, friction_n: np.ndarray, static_n: Optional[float] = None
) -> Tuple[float, float, float, float, float]:
    """Fit ``Fc + (Fs - Fc) exp(-v/ws) + Fv v`` to sliding data by separable least squares.

    Parameters
    ----------
    speed_m_s : ndarray, shape (n,)
        |v| of the sliding samples [m/s], > 0.
    friction_n : ndarray, shape (n,)
        Friction along the direction of motion [N].
    static_n : float, optional
        Fs [N] if known (from the breakaways); otherwise fitted too.

    Returns
    -------
    (static_n, coulomb_n, viscous_n_s_per_m, stribeck_velocity_m_s, residual_rms_n)
    """

    def solve(log_ws: float):
        # The Stribeck shape exp(-v/ws): the law's level for Fs = 1, Fc = 0. The model
        # Fc + (Fs - Fc) shape + Fv v is then linear in the remaining coefficients.
        decay = stribeck_levels(speed_m_s, 1.0, 0.0, math.exp(log_ws))
        if static_n is None:
            regressors = np.column_stack((np.ones_like(speed_m_s), decay, speed_m_s))
            target = friction_n
        else:
            regressors = np.column_stack((1.0 - decay, speed_m_s))
            target = friction_n - static_n * decay
        coef, *_ = np.linalg.lstsq(regressors, target, rcond=None)
        residual = target - regressors @ coef
        return float(residual @ residual), coef

    grid = np.linspace(math.log(_STRIBECK_BOUNDS_M_S[0]), math.log(_STRIBECK_BOUNDS_M_S[1]), 41)
    costs = [solve(g)[0] for g in grid]
    best = int(np.argmin(costs))
    lower, upper = grid[max(best - 1, 0)], grid[min(best + 1, grid.size - 1)]
    refined = minimize_scalar(
        lambda g: solve(g)[0], bounds=(lower, upper), method="bounded", options={"xatol": 1e-6}
    )
    log_ws = float(refined.x) if refined.fun <= costs[best] else float(grid[best])
    cost, coef = solve(log_ws)
    if static_n is None:
        coulomb, static, viscous = float(coef[0]), float(coef[0] + coef[1]), float(coef[2])
    else:
        (coulomb, viscous), static = map(float, coef), float(static_n)
    return static, coulomb, viscous, math.exp(log_ws), math.sqrt(cost / speed_m_s.size)


class _OutputError:
    """Simulated-minus-measured position for candidate friction parameters."""

    def __init__(
        self,
        period_s: float,
        current_a: np.ndarray,
        position_m: np.ndarray,
        mass_kg: float,
        force_per_ampere_n_per_a: float,
        substeps: int,
    ) -> None:
        start = float(position_m[0])
        base = PlantParameters(
            mass_kg=mass_kg,
            torque_constant_n_m_per_a=force_per_ampere_n_per_a,
            screw_constant_m_per_rad=1.0,
            static_friction_n=1.0,
            coulomb_friction_n=1.0,
            viscous_friction_n_s_per_m=1.0,
            current_limit_a=float(np.max(np.abs(current_a))) + 1.0,
            travel_min_m=start - 1e3,
            travel_max_m=start + 1e3,
            initial_position_m=start,
            encoder_resolution_m=0.0,
            control_period_s=period_s,
            substeps=max(1, substeps),
        )
        self.p = base.to_array()
        self.state = np.zeros(kernel.STATE_SIZE)
        self.record = np.empty((current_a.size, kernel.RECORD_SIZE))
        self.current = np.ascontiguousarray(current_a, dtype=np.float64)
        self.noise = np.zeros(current_a.size)
        self.measured = position_m
        # The position changes slowly against Ts: every 4th sample carries the information
        # and keeps the least-squares algebra 4x smaller.
        self.decimation = 4

    def residual(self, static_n: float, coulomb_n: float, viscous: float, stribeck: float) -> np.ndarray:
        p = self.p
        p[kernel.P_STATIC], p[kernel.P_COULOMB] = static_n, coulomb_n
        p[kernel.P_VISCOUS], p[kernel.P_STRIBECK] = viscous, stribeck
        kernel.reset_state(self.state, p)
        kernel.run_open_loop(self.state, p, self.current, self.noise, self.record)
        return self.record[:, kernel.R_TRUE_POSITION] - self.measured

    def refine(self, start: Tuple[float, float, float, float], max_evaluations: int):
        static0, coulomb0, viscous0, stribeck0 = start
        scale = np.array([max(coulomb0, 1e-3), max(static0 - coulomb0, 0.05 * static0, 1e-3), viscous0])

        def unpack(z):
            coulomb, drop, viscous = z[:3] * scale
            return coulomb + drop, coulomb, viscous, stribeck0 * math.exp(z[3])

        def residual(z):
            return 1e6 * self.residual(*unpack(z))[:: self.decimation]  # um: well scaled

        z0 = np.array([coulomb0 / scale[0], (static0 - coulomb0) / scale[1], 1.0, 0.0])
        z0[:2] = np.maximum(z0[:2], 0.0)
        log_limits = (
            math.log(_STRIBECK_BOUNDS_M_S[0] / stribeck0),
            math.log(_STRIBECK_BOUNDS_M_S[1] / stribeck0),
        )
        solution = least_squares(
            residual,
            z0,
            bounds=([0.0, 0.0, 1e-3, log_limits[0]], [np.inf, np.inf, np.inf, log_limits[1]]),
            diff_step=1e-3,
            max_nfev=max_evaluations,
            ftol=1e-6,
            xtol=1e-6,
        )
        rms = 1e-6 * math.sqrt(2.0 * solution.cost / solution.fun.size)
        return unpack(solution.x), rms


def _breakaway_forces(
    position_m: np.ndarray,
    force_n: np.ndarray,
    velocity_m_s: np.ndarray,
    runs,
    min_stick_samples: int,
    window: int,
) -> List[float]:
    forces = []
    for index, (start, stop, moving) in enumerate(runs[:-1]):
        if moving or stop - start < min_stick_samples:
            continue
        next_start, next_stop, _ = runs[index + 1]
        if next_stop - next_start < window:
            continue  # a blip, not a breakaway into sliding
        direction = math.copysign(1.0, float(np.median(velocity_m_s[next_start:next_stop])))
        # The rest position is taken from the second half of the stuck interval: its start
        # may still hold the creep into the stop. The smoothed velocity leads the motion by
        # up to half a window, so the raw readings decide when the table left.
        half = start + (stop - start) // 2
        resting = position_m[half : max(stop - window // 2, half + 1)]
        rest = float(np.median(resting))
        scatter = float(np.max(np.abs(resting - rest)))
        search = slice(half, min(next_stop, stop + window))
        departed = np.flatnonzero(direction * (position_m[search] - rest) > scatter)
        if departed.size == 0:
            continue
        first_moving = search.start + int(departed[0])
        # Position k is read at t_k, so the table moved during period k-1: the force of
        # that period is the first one above Fs.
        forces.append(direction * float(force_n[max(first_moving - 1, 0)]))
    return forces


def identify_friction(
    time_s: np.ndarray,
    current_a: np.ndarray,
    position_m: np.ndarray,
    *,
    mass_kg: float,
    force_per_ampere_n_per_a: float,
    smoothing_window: int = 41,
    stick_velocity_m_s: float = 2e-4,
    min_stick_samples: int = 20,
    refine: bool = True,
    substeps: int = 10,
    max_evaluations: int = 60,
) -> FrictionEstimate:
    """Least-squares Tustin parameters from a sinusoidal-current run.

    Parameters
    ----------
    time_s : ndarray, shape (N,)
        Sample times t_k, uniform [s].
    current_a : ndarray, shape (N,)
        Current applied over ``[t_k, t_k+1)`` [A] (saturated, as the plant saw it).
    position_m : ndarray, shape (N,)
        Encoder position at t_k [m].
    mass_kg : float
        Table mass M [kg] (known from Table 1).
    force_per_ampere_n_per_a : float
        Kt/R [N/A].
    smoothing_window : int
        Savitzky–Golay window (odd, >= 5) for velocity and acceleration [samples].
    stick_velocity_m_s : float
        Below this smoothed speed a sample counts as stuck [m/s]; it must be below the
        lowest steady sliding speed and above the velocity noise.
    min_stick_samples : int
        Shortest stuck interval whose end is taken as a breakaway.
    refine : bool
        Run the output-error refinement (the run must start at rest). Without it the
        equation-error candidate whose simulation fits the record better is returned.
    substeps : int
        Kernel sub-steps per period in the refinement.
    max_evaluations : int
        Budget of simulations for the refinement's least squares.

    Returns
    -------
    FrictionEstimate

    Raises
    ------
    IdentificationError
        Bad arrays, or a run without breakaways or with too few sliding samples.
    """
    t, current, position, period = _check_inputs(time_s, current_a, position_m)
    _check_options(
        t.size,
        mass_kg,
        force_per_ampere_n_per_a,
        stick_velocity_m_s,
        smoothing_window,
        substeps,
        max_evaluations,
    )
    force = force_per_ampere_n_per_a * current
    velocity = savgol_filter(position, smoothing_window, 2, deriv=1, delta=period)
    acceleration = savgol_filter(position, smoothing_window, 2, deriv=2, delta=period)
    runs = _runs(np.abs(velocity) > stick_velocity_m_s)
    breakaways = _breakaway_forces(position, force, velocity, runs, min_stick_samples, smoothing_window)
    if not breakaways:
        raise IdentificationError(
            "no breakaway found: the excitation never took the table from "
            "rest into sliding (raise the amplitude above Fs, or lower "
            "stick_velocity_m_s)"
        )
    sliding = _sliding_samples(runs, smoothing_window, t.size)
    # The force over [t_k-1, t_k) and [t_k, t_k+1) both act around the sample t_k.
    force_at_sample = 0.5 * (np.concatenate(([force[0]], force[:-1])) + force)
    direction = np.sign(velocity[sliding])
    speed = np.abs(velocity[sliding])
    friction_along = direction * (force_at_sample[sliding] - mass_kg * acceleration[sliding])

    candidates = [
        fit_sliding_curve(speed, friction_along, float(np.mean(breakaways))),
        fit_sliding_curve(speed, friction_along),
    ]
    candidates = [c for c in candidates if c[0] >= c[1] >= 0.0 and c[2] > 0.0] or candidates[:1]
    # The simulation decides between the candidates (two runs, cheap), refined or not.
    problem = _OutputError(period, current, position, mass_kg, force_per_ampere_n_per_a, substeps)
    costs = [float(np.sum(problem.residual(*c[:4]) ** 2)) for c in candidates]
    chosen = candidates[int(np.argmin(costs))]
    if refine:
        estimate, position_rms = problem.refine(chosen[:4], max_evaluations)
    else:
        estimate, position_rms = chosen[:4], math.sqrt(min(costs) / position.size)
    names = ("static_n", "coulomb_n", "viscous_n_s_per_m", "stribeck_velocity_m_s")
    return FrictionEstimate(
        **dict(zip(names, estimate)),
        breakaway_forces_n=tuple(breakaways),
        sliding_samples=int(speed.size),
        residual_rms_n=chosen[4],
        method="output error" if refine else "equation error",
        position_rms_m=position_rms,
        equation_error=dict(zip(names, chosen[:4])),
        fit_speed_m_s=speed,
        fit_friction_n=friction_along,
    )


def _check_options(
    n_samples,
    mass_kg,
    force_per_ampere_n_per_a,
    stick_velocity_m_s,
    smoothing_window,
    substeps,
    max_evaluations,
) -> None:
    for name, value in (
        ("mass_kg", mass_kg),
        ("force_per_ampere_n_per_a", force_per_ampere_n_per_a),
        ("stick_velocity_m_s", stick_velocity_m_s),
    ):
        if (
            isinstance(value, bool)
            or not isinstance(value, (int, float))
            or not (math.isfinite(value) and value > 0)
        ):
            raise IdentificationError(f"{name} must be finite and > 0, got {value!r}")
    if (
        not isinstance(smoothing_window, (int, np.integer))
        or smoothing_window < 5
        or smoothing_window % 2 == 0
        or smoothing_window > n_samples // 4
    ):
        raise IdentificationError(
            f"smoothing_window must be an odd integer in [5, N/4], got {smoothing_window!r}"
        )
    for name, value in (("substeps", substeps), ("max_evaluations", max_evaluations)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
            raise IdentificationError(f"{name} must be an integer >= 1, got {value!r}")


def _sliding_samples(runs, guard: int, n_samples: int) -> np.ndarray:
    """Sliding samples whose smoothing window lies entirely inside the sliding run."""
    sliding = np.zeros(n_samples, dtype=bool)
    for start, stop, is_moving in runs:
        if is_moving and stop - start > 2 * guard:
            sliding[start + guard : stop - guard] = True
    if np.count_nonzero(sliding) < 50:
        raise IdentificationError(
            f"only {np.count_nonzero(sliding)} usable sliding samples; "
            "lengthen the run or raise the amplitude"
        )
    return sliding


def identify_from_run(run: Dict[str, np.ndarray], params: PlantParameters, **options) -> FrictionEstimate:
    """:func:`identify_friction` on a :func:`~ballscrew_sim.openloop.simulate_open_loop`
    result, with M and Kt/R taken from ``params``."""
    return identify_friction(
        run["time_s"],
        run["applied_current_a"],
        run["position_m"],
        mass_kg=params.mass_kg,
        force_per_ampere_n_per_a=params.force_per_ampere_n_per_a,
        **options,
    )
