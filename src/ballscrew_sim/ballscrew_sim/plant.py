"""Plant parameters and the stepwise plant used by the simulator node.

:class:`PlantParameters` is the validated, typed view of the ``plant.*``, ``friction.*``,
``encoder.*``, ``control_period_s`` and ``substeps`` parameters of
``config/sim_node.yaml``; :meth:`PlantParameters.to_array` gives the kernel's parameter
vector. :class:`BallscrewPlant` wraps the compiled kernel for one-step-at-a-time use.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, Mapping, Optional, Tuple, Union

import numpy as np

from ballscrew_sim import kernel
from ballscrew_sim.errors import PlantParameterError
from ballscrew_sim.params import load_sim_params
from hls_common import plant_constants
from hls_common.params_file import check_known
from hls_common.validation import finite_real, integer

__all__ = [
    "PlantParameters",
    "BallscrewPlant",
    "new_state",
    "noise_sequence",
    "ROS_NAMES",
    "VELOCITY_SOURCES",
    "FRICTION_MODELS",
]

VELOCITY_SOURCES = ("encoder", "ideal")
#: Values of ``friction.model`` (ballscrew_sim.kernel: the switch model and LuGre).
FRICTION_MODELS = ("switch", "lugre")

#: Field of :class:`PlantParameters` -> dotted ROS parameter name.
ROS_NAMES: Dict[str, str] = {
    "mass_kg": plant_constants.MASS,
    "torque_constant_n_m_per_a": plant_constants.TORQUE_CONSTANT,
    "screw_constant_m_per_rad": plant_constants.SCREW_CONSTANT,
    "viscous_friction_n_s_per_m": plant_constants.VISCOUS_FRICTION,
    "current_limit_a": "plant.current_limit_a",
    "initial_position_m": "plant.initial_position_m",
    "travel_min_m": "plant.travel_min_m",
    "travel_max_m": "plant.travel_max_m",
    "static_friction_n": "friction.static_n",
    "coulomb_friction_n": "friction.coulomb_n",
    "stribeck_velocity_m_s": "friction.stribeck_velocity_m_s",
    "friction_model": "friction.model",
    "lugre_stiffness_n_per_m": "friction.lugre_stiffness_n_per_m",
    "lugre_damping_n_s_per_m": "friction.lugre_damping_n_s_per_m",
    "encoder_resolution_m": "encoder.resolution_m",
    "velocity_source": "encoder.velocity_source",
    "noise_std_m": "encoder.noise_std_m",
    "noise_seed": "encoder.noise_seed",
    "control_period_s": "control_period_s",
    "substeps": "substeps",
    "current_loop_bandwidth_hz": "plant.current_loop_bandwidth_hz",
    "compliance_enabled": "compliance.enabled",
    "motor_mass_kg": "compliance.motor_mass_kg",
    "stiffness_n_per_m": "compliance.stiffness_n_per_m",
    "damping_n_s_per_m": "compliance.damping_n_s_per_m",
}

_INTEGER_FIELDS = ("noise_seed", "substeps")
_STRING_FIELDS = ("velocity_source", "friction_model")
_BOOL_FIELDS = ("compliance_enabled",)


def _real(name: str, value: Any) -> float:
    return finite_real(name, value, error=PlantParameterError)


def _integer(name: str, value: Any) -> int:
    return integer(name, value, error=PlantParameterError)


@dataclass(frozen=True)
class PlantParameters:
    """Physical, friction, encoder and timing parameters of the simulated ball screw.

    Defaults are Table 1 of the paper plus the project's friction decisions (see the
    package README); the node takes its defaults from ``config/sim_node.yaml`` instead,
    which carries the same values. Construction validates every field and raises
    :class:`PlantParameterError` naming the ROS parameter.

    Attributes
    ----------
    mass_kg : float
        Table mass M [kg], > 0.
    torque_constant_n_m_per_a : float
        Motor torque constant Kt [N m/A], > 0.
    screw_constant_m_per_rad : float
        Ball-screw constant R [m/rad], > 0. Motor force per ampere is Kt/R [N/A].
    viscous_friction_n_s_per_m : float
        Fv [N s/m], > 0: Eq. 1's viscous term, the same one as in Eq. 3.
    static_friction_n, coulomb_friction_n : float
        Fs >= Fc >= 0 [N].
    stribeck_velocity_m_s : float
        Stribeck velocity ws [m/s], > 0.
    friction_model : {'switch', 'lugre'}
        Stick/slip by events (the table sticks exactly below Fs), or LuGre's bristles
        (pre-sliding of about Fs/σ0): :mod:`ballscrew_sim.kernel`.
    lugre_stiffness_n_per_m, lugre_damping_n_s_per_m : float
        LuGre's σ0 [N/m] and σ1 [N s/m], > 0 and >= 0 (unused by the switch model).
    current_limit_a : float
        Saturation of the applied current [A], > 0.
    travel_min_m, travel_max_m : float
        End stops [m], min < max.
    initial_position_m : float
        Position after reset [m], within the travel.
    encoder_resolution_m : float
        Quantisation step [m], >= 0 (0: none).
    velocity_source : {'encoder', 'ideal'}
        Measured velocity: differenced encoder readings, or the true velocity.
    noise_std_m : float
        Standard deviation of Gaussian position noise added before quantisation [m], >= 0.
    noise_seed : int
        Seed of ``numpy.random.default_rng`` for the noise, >= 0.
    control_period_s : float
        Control period Ts [s], > 0.
    substeps : int
        Integration sub-steps per period, >= 1, with ``Ts/substeps <= M/Fv``.
    current_loop_bandwidth_hz : float
        Bandwidth of the drive's current loop, a first-order lag from the command to the
        current [Hz], >= 0; 0 is an ideal loop (the command at once).
    compliance_enabled : bool
        The compliant two-mass table (:func:`~ballscrew_sim.kernel.advance_period_drive`):
        the motor side ``motor_mass_kg`` and the table ``mass_kg - motor_mass_kg``, which
        carries the friction and the encoder, coupled by ``stiffness_n_per_m`` and
        ``damping_n_s_per_m``. False: the rigid table of Eq. 1.
    motor_mass_kg : float
        Rotor and screw inertia reflected to the table, J/R² [kg], > 0 and, with
        compliance, < ``mass_kg``.
    stiffness_n_per_m : float
        Axial stiffness between motor side and table (screw, nut, bearings) [N/m], > 0.
    damping_n_s_per_m : float
        Damping of that stiffness [N·s/m], >= 0.
    """

    mass_kg: float = 0.49
    torque_constant_n_m_per_a: float = 0.34
    screw_constant_m_per_rad: float = 6.37e-4
    viscous_friction_n_s_per_m: float = 5.0e3
    static_friction_n: float = 100.0
    coulomb_friction_n: float = 80.0
    stribeck_velocity_m_s: float = 1.0e-3
    friction_model: str = "switch"
    lugre_stiffness_n_per_m: float = 1.0e8
    lugre_damping_n_s_per_m: float = 1.0e4
    current_limit_a: float = 2.0
    travel_min_m: float = 0.0
    travel_max_m: float = 0.1
    initial_position_m: float = 0.05
    encoder_resolution_m: float = 1.0e-7
    velocity_source: str = "encoder"
    noise_std_m: float = 0.0
    noise_seed: int = 0
    control_period_s: float = 1.0e-4
    substeps: int = 10
    current_loop_bandwidth_hz: float = 0.0
    compliance_enabled: bool = False
    motor_mass_kg: float = 0.2
    stiffness_n_per_m: float = 7.0e5
    damping_n_s_per_m: float = 10.0

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            name = ROS_NAMES[field.name]
            value = getattr(self, field.name)
            if field.name in _BOOL_FIELDS:
                if not isinstance(value, (bool, np.bool_)):
                    raise PlantParameterError(name, f"must be true or false, got {value!r}")
                coerced: Any = bool(value)
            elif field.name in _INTEGER_FIELDS:
                coerced = _integer(name, value)
            elif field.name in _STRING_FIELDS:
                if not isinstance(value, str):
                    raise PlantParameterError(name, f"must be a string, got {value!r}")
                coerced = value
            else:
                coerced = _real(name, value)
            object.__setattr__(self, field.name, coerced)
        self._check_physics()

    def _check_physics(self) -> None:
        positive = (
            "mass_kg",
            "torque_constant_n_m_per_a",
            "screw_constant_m_per_rad",
            "viscous_friction_n_s_per_m",
            "stribeck_velocity_m_s",
            "current_limit_a",
            "control_period_s",
            "lugre_stiffness_n_per_m",
            "motor_mass_kg",
            "stiffness_n_per_m",
        )
        for field in positive:
            if getattr(self, field) <= 0.0:
                raise PlantParameterError(ROS_NAMES[field], f"must be > 0, got {getattr(self, field)!r}")
        for field in (
            "coulomb_friction_n",
            "encoder_resolution_m",
            "noise_std_m",
            "lugre_damping_n_s_per_m",
            "current_loop_bandwidth_hz",
            "damping_n_s_per_m",
        ):
            if getattr(self, field) < 0.0:
                raise PlantParameterError(ROS_NAMES[field], f"must be >= 0, got {getattr(self, field)!r}")
        if self.static_friction_n < self.coulomb_friction_n:
            raise PlantParameterError(
                ROS_NAMES["static_friction_n"],
                f"static friction Fs = {self.static_friction_n!r} N must be >= the Coulomb "
                f"friction Fc = {self.coulomb_friction_n!r} N",
            )
        if self.travel_min_m >= self.travel_max_m:
            raise PlantParameterError(
                ROS_NAMES["travel_min_m"],
                f"travel_min_m = {self.travel_min_m!r} must be < travel_max_m = {self.travel_max_m!r}",
            )
        if not self.travel_min_m <= self.initial_position_m <= self.travel_max_m:
            raise PlantParameterError(
                ROS_NAMES["initial_position_m"],
                f"{self.initial_position_m!r} m is outside the travel "
                f"[{self.travel_min_m!r}, {self.travel_max_m!r}] m",
            )
        if self.friction_model not in FRICTION_MODELS:
            raise PlantParameterError(
                ROS_NAMES["friction_model"],
                f"must be one of {'|'.join(FRICTION_MODELS)}, got {self.friction_model!r}",
            )
        if self.velocity_source not in VELOCITY_SOURCES:
            raise PlantParameterError(
                ROS_NAMES["velocity_source"],
                f"must be one of {VELOCITY_SOURCES}, got {self.velocity_source!r}",
            )
        if self.noise_seed < 0:
            raise PlantParameterError(ROS_NAMES["noise_seed"], f"must be >= 0, got {self.noise_seed!r}")
        if self.substeps < 1:
            raise PlantParameterError(
                ROS_NAMES["substeps"],
                f"must be >= 1 (a sub-step cannot be longer than the control period), got {self.substeps!r}",
            )
        if self.friction_model == "lugre" and (
            self.compliance_enabled or self.current_loop_bandwidth_hz > 0.0
        ):
            raise PlantParameterError(
                ROS_NAMES["friction_model"],
                "lugre is integrated for the rigid table with an ideal current loop only: "
                "set compliance.enabled false and plant.current_loop_bandwidth_hz 0, or the "
                "friction model to switch",
            )
        if self.compliance_enabled and self.motor_mass_kg >= self.mass_kg:
            raise PlantParameterError(
                ROS_NAMES["motor_mass_kg"],
                f"the motor side's {self.motor_mass_kg!r} kg must be less than the whole mass "
                f"plant.mass_kg = {self.mass_kg!r} kg (the table carries the rest)",
            )
        tau = self.mechanical_time_constant_s
        if self.substep_s > tau * (1.0 + 1e-12):
            needed = math.ceil(self.control_period_s / tau)
            raise PlantParameterError(
                ROS_NAMES["substeps"],
                f"sub-step Ts/substeps = {self.substep_s:.3g} s is longer than the mechanical time "
                f"constant M/Fv = {tau:.3g} s; use substeps >= {needed}",
            )

    # --- derived quantities ----------------------------------------------------------
    @property
    def force_per_ampere_n_per_a(self) -> float:
        """Motor force per ampere, Kt/R [N/A]."""
        return plant_constants.force_per_ampere(self.torque_constant_n_m_per_a, self.screw_constant_m_per_rad)

    @property
    def mechanical_time_constant_s(self) -> float:
        """M/Fv [s]."""
        return self.mass_kg / self.viscous_friction_n_s_per_m

    @property
    def substep_s(self) -> float:
        """Integration sub-step Ts/substeps [s]."""
        return self.control_period_s / self.substeps

    @property
    def table_mass_kg(self) -> float:
        """The table's share of the mass in the compliant mode, ``M - m1`` [kg]."""
        return self.mass_kg - self.motor_mass_kg

    @property
    def current_loop_time_constant_s(self) -> float:
        """``1 / (2 pi f_bw)`` of the current loop [s]; 0 for an ideal one."""
        f = self.current_loop_bandwidth_hz
        return 0.0 if f == 0.0 else 1.0 / (2.0 * math.pi * f)

    def two_mass_matrices(self) -> Tuple[np.ndarray, np.ndarray]:
        """``(A, B)`` of the sliding two-mass table, linear part (the friction level an input).

        States ``[x_motor, v_motor, x_table, v_table]`` [m, m/s]; inputs ``[motor force,
        friction force on the table]`` [N]. A is 4x4, B 4x2.
        """
        m1, m2 = self.motor_mass_kg, self.table_mass_kg
        k, c, fv = self.stiffness_n_per_m, self.damping_n_s_per_m, self.viscous_friction_n_s_per_m
        a = np.array(
            [
                [0.0, 1.0, 0.0, 0.0],
                [-k / m1, -c / m1, k / m1, c / m1],
                [0.0, 0.0, 0.0, 1.0],
                [k / m2, c / m2, -k / m2, -(c + fv) / m2],
            ]
        )
        b = np.array([[0.0, 0.0], [1.0 / m1, 0.0], [0.0, 0.0], [0.0, 1.0 / m2]])
        return a, b

    @property
    def resonance_hz(self) -> float:
        """Natural frequency of the two-mass table's complex pole pair [Hz] (its first
        resonance; NaN when the mode is overdamped), whether or not compliance is on."""
        poles = np.linalg.eigvals(self.two_mass_matrices()[0])
        pair = poles[np.abs(poles.imag) > 0.0]
        return float(np.abs(pair[0]) / (2.0 * math.pi)) if pair.size else math.nan

    @property
    def breakaway_current_a(self) -> float:
        """Current whose force equals the static friction, Fs/(Kt/R) [A]."""
        return self.static_friction_n / self.force_per_ampere_n_per_a

    # --- conversions -----------------------------------------------------------------
    def to_array(self) -> np.ndarray:
        """Kernel parameter vector, shape ``(kernel.PARAM_SIZE,)`` (layout in ``kernel``)."""
        p = np.zeros(kernel.PARAM_SIZE, dtype=np.float64)
        p[kernel.P_MASS] = self.mass_kg
        p[kernel.P_FORCE_PER_AMPERE] = self.force_per_ampere_n_per_a
        p[kernel.P_VISCOUS] = self.viscous_friction_n_s_per_m
        p[kernel.P_STATIC] = self.static_friction_n
        p[kernel.P_COULOMB] = self.coulomb_friction_n
        p[kernel.P_STRIBECK] = self.stribeck_velocity_m_s
        p[kernel.P_CURRENT_LIMIT] = self.current_limit_a
        p[kernel.P_TRAVEL_MIN] = self.travel_min_m
        p[kernel.P_TRAVEL_MAX] = self.travel_max_m
        p[kernel.P_INITIAL_POSITION] = self.initial_position_m
        p[kernel.P_RESOLUTION] = self.encoder_resolution_m
        p[kernel.P_VELOCITY_SOURCE] = (
            kernel.VELOCITY_IDEAL if self.velocity_source == "ideal" else kernel.VELOCITY_ENCODER
        )
        p[kernel.P_CONTROL_PERIOD] = self.control_period_s
        p[kernel.P_SUBSTEPS] = float(self.substeps)
        p[kernel.P_FRICTION_MODEL] = (
            kernel.FRICTION_LUGRE if self.friction_model == "lugre" else kernel.FRICTION_SWITCH
        )
        p[kernel.P_LUGRE_STIFFNESS] = self.lugre_stiffness_n_per_m
        p[kernel.P_LUGRE_DAMPING] = self.lugre_damping_n_s_per_m
        h = self.substep_s
        tau_i = self.current_loop_time_constant_s
        p[kernel.P_CURRENT_TAU] = tau_i
        p[kernel.P_CURRENT_DECAY] = math.exp(-h / tau_i) if tau_i > 0.0 else 0.0
        if self.compliance_enabled:
            p[kernel.P_COMPLIANT] = 1.0
            p[kernel.P_MOTOR_MASS] = self.motor_mass_kg
            p[kernel.P_STIFFNESS] = self.stiffness_n_per_m
            p[kernel.P_DAMPING] = self.damping_n_s_per_m
            a, b = self.two_mass_matrices()
            phi, gamma = _exact_step(a, b, h)
            p[kernel.P_SLIP_PHI : kernel.P_SLIP_PHI + 16] = phi.ravel()
            p[kernel.P_SLIP_GAMMA : kernel.P_SLIP_GAMMA + 8] = gamma.ravel()
            # Table at rest: the motor side alone, in e = x_motor - x_table.
            m1, k, c = self.motor_mass_kg, self.stiffness_n_per_m, self.damping_n_s_per_m
            phi, gamma = _exact_step(
                np.array([[0.0, 1.0], [-k / m1, -c / m1]]), np.array([[0.0], [1.0 / m1]]), h
            )
            p[kernel.P_STUCK_PHI : kernel.P_STUCK_PHI + 4] = phi.ravel()
            p[kernel.P_STUCK_GAMMA : kernel.P_STUCK_GAMMA + 2] = gamma.ravel()
        return p

    def to_ros_params(self) -> Dict[str, Any]:
        """Dotted ROS parameter names -> values."""
        return {ROS_NAMES[f.name]: getattr(self, f.name) for f in dataclasses.fields(self)}

    @classmethod
    def from_ros_params(cls, flat: Mapping[str, Any], *, strict: bool = False) -> "PlantParameters":
        """Build from dotted ROS names (e.g. the flattened ``sim_node.yaml``).

        Parameters
        ----------
        flat : mapping
            ``{"plant.mass_kg": 0.49, ...}``. Names that are not plant parameters (the
            node's ``mode``, ``stop_time_s``, ...) are ignored; missing ones take the
            dataclass defaults unless ``strict``.
        strict : bool
            Require every plant parameter to be present.

        Raises
        ------
        PlantParameterError
            A value is missing (strict), of the wrong type or non-physical.
        """
        kwargs: Dict[str, Any] = {}
        for field, ros_name in ROS_NAMES.items():
            if ros_name in flat:
                kwargs[field] = flat[ros_name]
            elif strict:
                raise PlantParameterError(ros_name, "missing")
        return cls(**kwargs)

    @classmethod
    def from_file(
        cls, path: Union[str, Path, None] = None, overrides: Optional[Mapping[str, Any]] = None
    ) -> "PlantParameters":
        """The package's ``config/sim_node.yaml``, overlaid by the params-file ``path`` (which
        may list a subset) and then by dotted-name ``overrides``."""
        flat = load_sim_params(path)
        check_known(overrides or {}, flat, what="simulator parameter")
        flat.update(overrides or {})
        return cls.from_ros_params(flat, strict=True)

    def replace(self, **changes: Any) -> "PlantParameters":
        """A validated copy with some fields changed."""
        return dataclasses.replace(self, **changes)


def _exact_step(a: np.ndarray, b: np.ndarray, h_s: float) -> Tuple[np.ndarray, np.ndarray]:
    """``(exp(A h), integral_0^h exp(A t) dt B)``: one step of ``x' = A x + B u`` with ``u``
    held, exactly (the exponential of the augmented matrix ``[[A, B], [0, 0]] h``)."""
    from scipy.linalg import expm

    n, m = b.shape
    augmented = np.zeros((n + m, n + m))
    augmented[:n, :n], augmented[:n, n:] = a * h_s, b * h_s
    step = expm(augmented)
    return step[:n, :n], step[:n, n:]


def new_state(params: PlantParameters) -> np.ndarray:
    """Fresh plant state, shape ``(kernel.STATE_SIZE,)``: at rest at the initial position."""
    state = np.zeros(kernel.STATE_SIZE, dtype=np.float64)
    kernel.reset_state(state, params.to_array())
    return state


def noise_sequence(params: PlantParameters, n_steps: int) -> np.ndarray:
    """The position noise of the first ``n_steps`` measurements after a reset [m].

    Drawn in one batch from ``numpy.random.default_rng(noise_seed)``; this is the same
    sequence :class:`BallscrewPlant` draws one value per measurement.
    """
    if params.noise_std_m == 0.0:
        return np.zeros(n_steps)
    return np.random.default_rng(params.noise_seed).normal(0.0, params.noise_std_m, n_steps)


class BallscrewPlant:
    """The simulated table, one control period at a time (the node's core).

    Parameters
    ----------
    params : PlantParameters
        Validated parameters.
    arrays : (ndarray, ndarray), optional
        Float64 arrays of shape ``(kernel.STATE_SIZE,)`` and ``(kernel.PARAM_SIZE,)`` to keep
        the state and the parameter vector in (views of a compiled drive's state, which
        :mod:`ballscrew_sim.drive_kernel` advances in place); new arrays by default.

    Notes
    -----
    Call :meth:`measure` once per step, at ``t_k``, then :meth:`advance` with the command
    for ``[t_k, t_k+1)``. Sim time is ``step * control_period_s``.
    """

    def __init__(
        self, params: PlantParameters, arrays: Optional[Tuple[np.ndarray, np.ndarray]] = None
    ) -> None:
        self._params = params
        if arrays is None:
            arrays = (np.zeros(kernel.STATE_SIZE), np.zeros(kernel.PARAM_SIZE))
        self.state, self._p = arrays
        if self.state.shape != (kernel.STATE_SIZE,) or self._p.shape != (kernel.PARAM_SIZE,):
            raise ValueError(
                f"arrays must have shapes ({kernel.STATE_SIZE},) and "
                f"({kernel.PARAM_SIZE},), got {self.state.shape} and {self._p.shape}"
            )
        self._p[:] = params.to_array()
        self.reset()
        # numba loads a kernel from its cache at the first call (~0.1 s): here, on a scratch
        # copy of the state, rather than in the first control period of a run.
        scratch = self.state.copy()
        kernel.measure(scratch, self._p, 0.0)
        kernel.advance_period(scratch, 0.0, self._p)

    @property
    def params(self) -> PlantParameters:
        return self._params

    @property
    def param_array(self) -> np.ndarray:
        """The kernel parameter vector in use (do not modify)."""
        return self._p

    def set_params(self, params: PlantParameters) -> None:
        """Use new parameters from the next period on; the state is kept.

        The control period cannot change (sim time would jump); the noise seed takes
        effect at the next :meth:`reset`.
        """
        if params.control_period_s != self._params.control_period_s:
            raise PlantParameterError(
                ROS_NAMES["control_period_s"], "cannot change while the simulation runs"
            )
        self._params = params
        self._p[:] = params.to_array()

    def reset(self) -> None:
        """Back to rest at the initial position, step 0, noise generator re-seeded."""
        kernel.reset_state(self.state, self._p)
        self._rng = np.random.default_rng(self._params.noise_seed)

    def measure(self) -> Tuple[float, float]:
        """Encoder position [m] and measured velocity [m/s] at the current step."""
        std = self._params.noise_std_m
        noise = float(self._rng.normal(0.0, std)) if std > 0.0 else 0.0
        return kernel.measure(self.state, self._p, noise)

    def advance(self, current_a: float) -> float:
        """Apply ``current_a`` [A] over one period; returns the saturated current applied.

        A non-finite command holds the previously applied current.
        """
        return kernel.advance_period(self.state, current_a, self._p)

    # --- read-outs -------------------------------------------------------------------
    @property
    def step(self) -> int:
        return int(self.state[kernel.S_STEP])

    @property
    def time_s(self) -> float:
        return self.state[kernel.S_STEP] * self._p[kernel.P_CONTROL_PERIOD]

    @property
    def position_m(self) -> float:
        return float(self.state[kernel.S_POSITION])

    @property
    def velocity_m_s(self) -> float:
        return float(self.state[kernel.S_VELOCITY])

    @property
    def friction_n(self) -> float:
        return float(self.state[kernel.S_FRICTION])

    @property
    def motor_force_n(self) -> float:
        return float(self.state[kernel.S_MOTOR_FORCE])

    @property
    def applied_current_a(self) -> float:
        return float(self.state[kernel.S_CURRENT])

    @property
    def stuck(self) -> bool:
        """True while the table is at rest (``velocity == 0`` exactly)."""
        return bool(self.state[kernel.S_VELOCITY] == 0.0)

    @property
    def at_limit(self) -> int:
        """-1 at the lower end stop, +1 at the upper one, 0 in between."""
        return int(self.state[kernel.S_AT_LIMIT])

    @property
    def limit_hits(self) -> int:
        return int(self.state[kernel.S_LIMIT_HITS])
