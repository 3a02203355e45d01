"""Stage 2, friction: breakaway ramps and constant-velocity passes, and the Stribeck fit.

Under the holding loop (no integral action) the table runs at the reference's speed with a
constant lag, so over the measured part of a pass the mean current times ``Kt/R`` is the
friction at that speed. The passes go both ways over log-spaced speeds. Where the friction
curve falls faster than the loop can hold (the Stribeck drop, below about ``ws ln((Fs -
Fc)/(ws Fv))``) a pass stick-slips; it is recognised (the table goes less than
half the reference's way in ``STICK_PERIODS`` periods, or the speed misses the reference's)
and left out of the curve.
Static friction comes from breakaway ramps: the reference moves off slowly while the table
sticks, the loop's current rises, and the current just before the encoder moves is ``Fs``.

The fit (:func:`fit_friction`) is weighted least squares of the suite's one friction law
(:mod:`hls_common.friction`) plus a constant force ``F0`` (gravity on an inclined axis, a
cable), over the passes and the breakaways at once::

    F(v) = sgn(v) (Fc + (Fs - Fc) exp(-|v|/ws)) + Fv v + F0,    F(breakaway) = sgn Fs + F0

Its 95 % confidence intervals are those of the linearised problem
(``cov = s² (JᵀJ)⁻¹``, ``s²`` the residual variance, Student's t), with ``ws`` fitted in
logarithm and its interval mapped back.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Dict, List, Tuple

import numpy as np
from scipy import optimize, stats

from hls_common.axis import Axis
from hls_common.friction import stribeck_levels

from .envelope import SafetyEnvelope
from .holding import HoldingLoop
from .plans import Plan, PlanBuilder
from .runner import StageRecord

__all__ = [
    "FrictionData",
    "FrictionFit",
    "STICK_PERIODS",
    "analyse_friction",
    "fit_friction",
    "friction_plan",
    "pass_speeds",
]

#: A pass stuck when over this many periods the table went less than half its way.
STICK_PERIODS = 20
_REST_S = 5e-3  # a breakaway ramp's first part [s]: the table at rest
#: Periods at most between the last reading at rest and the first that moved, for a
#: breakaway to count (more unread periods between them: the current is too uncertain).
MAX_BREAKAWAY_BRACKET_PERIODS = 3


def rest_periods(period_s: float) -> int:
    """The periods of a breakaway ramp's rest (:data:`_REST_S`), 5 at least: enough to
    tell the encoder's noise at rest, at any period (5 ms is 50 at 10 kHz, 1.25 at 4 ms)."""
    return max(5, int(round(_REST_S / period_s)))


_SPEED_TOLERANCE = 0.05  # a steady pass runs within 5 % of its reference's speed
_BATCHES = 10  # batch means for the standard error of a pass's mean current
_MEASURED_SHARE = 0.9  # a pass is used when at least this share of its periods measured
_FLYING_START_RATIO = 4.0  # the run-up of a pass: this many times its speed ...
_FLYING_START_S = 0.01  # ... for this long [s]

#: The fitted parameters, in order, with their axis names (F0 has none: it is reported).
FIT_NAMES = (
    "friction.static_n",
    "friction.coulomb_n",
    "friction.stribeck_velocity_m_s",
    "plant.viscous_friction_n_s_per_m",
    "offset_n",
)


def pass_speeds(axis: Axis, envelope: SafetyEnvelope, holding: HoldingLoop, settings) -> np.ndarray:
    """The log-spaced speeds of the passes [m/s], slowest first."""
    k_f = axis.force_per_ampere_n_per_a
    slowest = settings["friction.min_speed_ratio"] * axis["friction.stribeck_velocity_m_s"]
    fastest = settings["friction.max_speed_m_s"]
    if fastest == 0.0:
        by_current = ((envelope.current_a / 3.0) * k_f - axis["friction.coulomb_n"]) / axis[
            "plant.viscous_friction_n_s_per_m"
        ]
        duration = settings["friction.settle_s"] + settings["friction.measure_s"]
        by_travel = 0.2 * envelope.width_m / duration
        fastest = min(0.8 * envelope.velocity_m_s, by_current, by_travel)
    if fastest <= slowest * 2.0:
        fastest = slowest * 2.0
    return np.geomspace(slowest, fastest, settings["friction.speeds"])


def friction_plan(
    start_m: float, axis: Axis, envelope: SafetyEnvelope, holding: HoldingLoop, settings, period_s: float
) -> Plan:
    """Breakaway ramps both ways, then a pass each way at every speed, back to ``start_m``."""
    builder = PlanBuilder("friction", start_m, period_s)
    k_f = axis.force_per_ampere_n_per_a
    ramp_speed = settings["friction.breakaway_speed_ratio"] * axis["friction.stribeck_velocity_m_s"]
    # Long enough for the loop's current to pass twice the guessed breakaway current.
    rise_s = 2.0 * axis["friction.static_n"] / k_f / (holding.proportional_a_per_m * ramp_speed)
    for repeat in range(settings["friction.breakaway_repeats"]):
        for direction in (1.0, -1.0):
            builder.dwell(0.05)
            builder.ramp(
                direction * ramp_speed,
                rise_s + 0.02 + rest_periods(period_s) * period_s,
                "breakaway",
                direction=direction,
                repeat=repeat,
            )
            builder.move_to(start_m, 3.0 * ramp_speed)
    settle, measure = settings["friction.settle_s"], settings["friction.measure_s"]
    speeds = pass_speeds(axis, envelope, holding, settings)
    for speed in speeds:
        run_up = min(_FLYING_START_RATIO * speed, float(speeds[-1]))
        for direction in (1.0, -1.0):
            builder.dwell(0.02)
            # A flying start: the table breaks away at a few times the speed and slows down
            # to it sliding, so that a speed where sliding is stable is not entered from a
            # stick-slip cycle that the breakaway would start.
            builder.ramp(direction * run_up, _FLYING_START_S)
            builder.ramp(
                direction * speed,
                settle + measure,
                "pass",
                speed_m_s=float(speed),
                direction=direction,
                settle_periods=int(round(settle / period_s)),
            )
        builder.move_to(start_m, float(speed))
    builder.dwell(0.05)
    return builder.build()


@dataclass
class FrictionData:
    """What the friction stage measured.

    Attributes
    ----------
    velocity_m_s, force_n, force_std_n : ndarray, shape (p,)
        Per steady pass: the measured speed (signed), the mean friction force (Kt/R times
        the mean current) and its standard error.
    breakaway_direction, breakaway_n : ndarray, shape (b,)
        Per breakaway: its direction (+1/-1) and the force just before the table moved
        (signed).
    rejected : list of dict
        Passes left out, with the reason (``stick-slip``, ``speed``).
    """

    velocity_m_s: np.ndarray
    force_n: np.ndarray
    force_std_n: np.ndarray
    breakaway_direction: np.ndarray
    breakaway_n: np.ndarray
    rejected: List[Dict[str, float]] = field(default_factory=list)


def analyse_friction(
    record: StageRecord, force_per_ampere_n_per_a: float, period_s: float, resolution_m: float
) -> FrictionData:
    """Cut the record by its plan's parts: steady passes and breakaways (``resolution_m``:
    the encoder's count)."""
    c = record.columns
    velocities, forces, stds, rejected = [], [], [], []
    for part in record.plan.parts_labelled("pass"):
        start = part.start + part.info["settle_periods"]
        window = slice(start, part.stop)
        position = c["position_m"][window]
        # A period the clock skipped or the drive gave no measurement for is left out; a
        # pass that lost more than a tenth of its periods is.
        measured = np.isfinite(position)
        if position.size < 2 * _BATCHES or np.count_nonzero(measured) < _MEASURED_SHARE * position.size:
            rejected.append(
                {
                    "speed_m_s": part.info["speed_m_s"],
                    "direction": part.info["direction"],
                    "reason": "not run",
                }
            )
            continue
        periods = c["period"][window][measured]
        time_s = (periods - periods[0]) * period_s
        slope = float(np.polyfit(time_s, position[measured], 1)[0])
        current = c["command_a"][window][measured]
        wanted = part.info["velocity_m_s"]
        # Stuck for a while: over some STICK_PERIODS periods the table went less than half
        # the reference's way (robust to encoder noise, unlike equal readings).
        travelled = np.abs(position[STICK_PERIODS:] - position[:-STICK_PERIODS])
        stuck = bool(np.nanmin(travelled) < 0.5 * abs(wanted) * STICK_PERIODS * period_s)
        if stuck or abs(slope - wanted) > _SPEED_TOLERANCE * abs(wanted):
            rejected.append(
                {
                    "speed_m_s": part.info["speed_m_s"],
                    "direction": part.info["direction"],
                    "reason": "stick-slip" if stuck else "speed",
                    "measured_speed_m_s": slope,
                }
            )
            continue
        force = force_per_ampere_n_per_a * current
        batches = np.array([b.mean() for b in np.array_split(force, _BATCHES)])
        velocities.append(slope)
        forces.append(float(force.mean()))
        stds.append(float(batches.std(ddof=1) / math.sqrt(_BATCHES)))
    directions, breakaways = [], []
    for part in record.plan.parts_labelled("breakaway"):
        position = c["position_m"][part.start : part.stop]
        current = c["command_a"][part.start : part.stop]
        at_rest = rest_periods(period_s)
        rest = position[:at_rest][np.isfinite(position[:at_rest])]
        if position.size < 3 or rest.size < 3:
            continue
        # At rest, the encoder reads its rest position give or take its noise: the table
        # moved when it reads further from it than that noise could take it. A period
        # without a measurement (NaN) is neither.
        threshold = 3.0 * resolution_m + 8.0 * float(np.std(rest))
        with np.errstate(invalid="ignore"):
            moved = np.flatnonzero(np.abs(position - np.median(rest)) > threshold)
        if moved.size == 0 or moved[0] < at_rest:
            continue
        # The table broke away after the last period the encoder read it at rest, under a
        # current between that period's and the one before the first it read it moved.
        still = np.flatnonzero(np.isfinite(position[: moved[0]]))[-1]
        if moved[0] - still > MAX_BREAKAWAY_BRACKET_PERIODS:
            continue  # too many periods unread to say under which current
        lowest = still if still < moved[0] - 1 else moved[0] - 2
        directions.append(part.info["direction"])
        breakaways.append(float(force_per_ampere_n_per_a * 0.5 * (current[moved[0] - 1] + current[lowest])))
    return FrictionData(
        np.array(velocities),
        np.array(forces),
        np.array(stds),
        np.array(directions),
        np.array(breakaways),
        rejected,
    )


@dataclass(frozen=True)
class FrictionFit:
    """The Stribeck curve fitted to the friction stage.

    Attributes
    ----------
    values : dict
        ``friction.static_n``, ``friction.coulomb_n``, ``friction.stribeck_velocity_m_s``,
        ``plant.viscous_friction_n_s_per_m`` (the axis file's names) and ``offset_n`` (F0).
    interval : dict
        The same names -> (low, high) 95 % confidence interval.
    residual_rms_n : float
    points : int
        Passes and breakaways fitted.
    """

    values: Dict[str, float]
    interval: Dict[str, Tuple[float, float]]
    residual_rms_n: float
    points: int

    def curve_n(self, velocity_m_s: np.ndarray) -> np.ndarray:
        """The fitted friction force at signed speeds (offset included) [N]."""
        return _curve(
            np.asarray(velocity_m_s, dtype=float),
            self.values["friction.static_n"],
            self.values["friction.coulomb_n"],
            self.values["friction.stribeck_velocity_m_s"],
            self.values["plant.viscous_friction_n_s_per_m"],
            self.values["offset_n"],
        )


def _curve(v: np.ndarray, fs: float, fc: float, ws: float, fv: float, f0: float) -> np.ndarray:
    return np.sign(v) * stribeck_levels(np.abs(v), fs, fc, ws) + fv * v + f0


def fit_friction(data: FrictionData, initial: Axis) -> FrictionFit:
    """Weighted least squares of the friction law to ``data`` (module docstring).

    Raises
    ------
    ValueError
        Too few steady passes (fewer than 5) or no breakaway.
    """
    if data.velocity_m_s.size < 5 or data.breakaway_n.size < 1:
        raise ValueError(
            f"{data.velocity_m_s.size} steady passes and {data.breakaway_n.size} "
            "breakaways: too few to fit the Stribeck curve (5 and 1 needed)"
        )
    scale = max(1.0, float(np.median(np.abs(data.force_n))))
    # The scatter of a mean current underrates what a pass of another length would give;
    # a floor of 0.1 % keeps one very quiet pass from outweighing the rest.
    sigma = np.maximum(data.force_std_n, 1e-3 * np.abs(data.force_n) + 1e-3)
    sigma_break = np.full(
        data.breakaway_n.size, max(1e-3 * scale, float(np.std(np.abs(data.breakaway_n))) + 1e-3)
    )

    def residuals(theta: np.ndarray) -> np.ndarray:
        fs, fc, log_ws, fv, f0 = theta
        curve = _curve(data.velocity_m_s, fs, fc, math.exp(log_ws), fv, f0)
        breakaway = data.breakaway_direction * fs + f0
        return np.concatenate([(curve - data.force_n) / sigma, (breakaway - data.breakaway_n) / sigma_break])

    theta0 = np.array(
        [
            initial["friction.static_n"],
            initial["friction.coulomb_n"],
            math.log(initial["friction.stribeck_velocity_m_s"]),
            initial["plant.viscous_friction_n_s_per_m"],
            0.0,
        ]
    )
    # Fs from the breakaways and Fc from the fastest passes are better starts than guesses.
    theta0[0] = float(np.mean(np.abs(data.breakaway_n)))
    solution = optimize.least_squares(residuals, theta0, x_scale="jac", method="lm")
    theta = solution.x
    jac = solution.jac
    dof = max(1, jac.shape[0] - jac.shape[1])
    s2 = float(np.sum(solution.fun**2)) / dof
    covariance = np.linalg.pinv(jac.T @ jac) * s2
    half = stats.t.ppf(0.975, dof) * np.sqrt(np.diag(covariance))
    fs, fc, log_ws, fv, f0 = theta
    values = {
        "friction.static_n": float(fs),
        "friction.coulomb_n": float(fc),
        "friction.stribeck_velocity_m_s": float(math.exp(log_ws)),
        "plant.viscous_friction_n_s_per_m": float(fv),
        "offset_n": float(f0),
    }
    interval = {
        "friction.static_n": (fs - half[0], fs + half[0]),
        "friction.coulomb_n": (fc - half[1], fc + half[1]),
        "friction.stribeck_velocity_m_s": (math.exp(log_ws - half[2]), math.exp(log_ws + half[2])),
        "plant.viscous_friction_n_s_per_m": (fv - half[3], fv + half[3]),
        "offset_n": (f0 - half[4], f0 + half[4]),
    }
    fitted = _curve(data.velocity_m_s, fs, fc, math.exp(log_ws), fv, f0)
    rms = float(np.sqrt(np.mean((fitted - data.force_n) ** 2)))
    return FrictionFit(
        values,
        {k: (float(a), float(b)) for k, (a, b) in interval.items()},
        rms,
        int(data.velocity_m_s.size + data.breakaway_n.size),
    )
