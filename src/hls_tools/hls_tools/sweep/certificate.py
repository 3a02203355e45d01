"""The ν-gap certificate of a case: is the loop stable for this plant, by linear theory alone?

Vinnicombe's theorem: a controller K that stabilises P0 with the normalised coprime factor
margin ``b(P0, K)`` stabilises every plant P1 with ``δν(P0, P1) < b(P0, K)``
(:mod:`hls_design.nu_gap`). Both numbers depend on how the plants' inputs and outputs are
scaled, so they are taken in one set of coordinates:

* **H∞ loop-shaping designs** in the shaped coordinates of the design itself, as Vinnicombe
  and Skogestad & Postlethwaite do: ``Ps = Q^½ P W`` for the nominal plant of the design and
  for the case's plant (the same W and Q^½), and ``b(Ps0, C∞,r)`` of the reduced controller
  that runs (``DesignResult.ncf_margin_reduced``; positive feedback, as in Eq. 7).
* **The PID** in the output scaling of the design it is tuned beside (W = I): ``Q^½ P`` and
  the PID as a positive-feedback controller on those outputs, ``K = -C_pid(s) Q^-½``.

The case's linear plant is Eq. 1 with the simulator's mass, viscous friction, torque and
screw constants. What lies outside the certificate: the friction law (nonlinear), the
current limit, the encoder's quantisation and the sampling (the margins are continuous-time;
the design checks the sampled loop separately). So a certified case can still stick-slip or
overshoot, and an uncertified one may well be stable: the summary counts both.
"""

from __future__ import annotations

from typing import Any, Dict, Tuple

import numpy as np

__all__ = ["hinf_certificate", "pid_certificate", "nu_gap_certificate", "linear_plant"]


def _matrices(system) -> Dict[str, Any]:
    return {
        key: np.asarray(getattr(system, key.upper()), dtype=float).tolist() for key in ("a", "b", "c", "d")
    }


def _system(matrices: Dict[str, Any]):
    import control as ct

    d = np.atleast_2d(np.asarray(matrices["d"], dtype=float))
    a = np.asarray(matrices["a"], dtype=float)
    if a.size == 0:  # a static gain
        n = 0
        a, b, c = np.zeros((0, 0)), np.zeros((0, d.shape[1])), np.zeros((d.shape[0], 0))
    else:
        n = a.shape[0]
        b = np.asarray(matrices["b"], dtype=float).reshape(n, -1)
        c = np.asarray(matrices["c"], dtype=float).reshape(-1, n)
    return ct.ss(a, b, c, d) if n else ct.ss([], [], [], d)


def _nominal(result) -> Dict[str, Any]:
    plant = result.spec.plant
    return {
        "mass_kg": plant.mass_kg,
        "viscous_friction_n_s_per_m": plant.viscous_friction_n_s_per_m,
        "torque_constant_n_m_per_a": plant.torque_constant_n_m_per_a,
        "screw_constant_m_per_rad": plant.screw_constant_m_per_rad,
        "outputs": plant.outputs,
    }


def hinf_certificate(result) -> Tuple[float, Dict[str, Any]]:
    """``(b(Ps0, C∞,r), certificate data)`` of an :class:`hls_design.DesignResult`."""
    return float(result.ncf_margin_reduced), {
        "coordinates": "shaped",
        "nominal": _nominal(result),
        "weight": _matrices(result.weight),
        "q_sqrt": np.asarray(result.spec.q_sqrt).tolist(),
    }


def pid_certificate(result, pid) -> Tuple[float, Dict[str, Any]]:
    """``(b(Q^½P0, -C_pid Q^-½), certificate data)`` of a PID tuned beside ``result``."""
    import control as ct

    from hls_controller.pid import pid_state_space
    from hls_design.analysis import ncf_margin
    from hls_design.plant import ballscrew_plant

    q = np.asarray(result.spec.q_sqrt, dtype=float)
    a, b, c, d = pid_state_space(pid, velocity_input=result.spec.plant.n_outputs == 2)
    q_inv = np.linalg.inv(q)
    controller = ct.ss(a, b @ q_inv, -c, -d @ q_inv)
    nominal = ballscrew_plant(result.spec.plant)
    scaled = ct.ss(nominal.A, nominal.B, q @ nominal.C, q @ nominal.D)
    identity = {"a": [], "b": [], "c": [], "d": [[1.0]]}
    return float(ncf_margin(scaled, controller)), {
        "coordinates": "output-scaled",
        "nominal": _nominal(result),
        "weight": identity,
        "q_sqrt": q.tolist(),
    }


def linear_plant(
    certificate: Dict[str, Any],
    mass_kg: float,
    viscous_friction_n_s_per_m: float,
    torque_constant_n_m_per_a: float,
    screw_constant_m_per_rad: float,
):
    """The plant of Eq. 1 in the certificate's coordinates (``Q^½ P W``), ct.StateSpace."""
    from hls_design.plant import NominalPlant, ballscrew_plant
    from hls_design.synthesis import shaped_plant

    plant = ballscrew_plant(
        NominalPlant(
            torque_constant_n_m_per_a=torque_constant_n_m_per_a,
            viscous_friction_n_s_per_m=viscous_friction_n_s_per_m,
            mass_kg=mass_kg,
            screw_constant_m_per_rad=screw_constant_m_per_rad,
            outputs=certificate["nominal"]["outputs"],
        )
    )
    return shaped_plant(plant, _system(certificate["weight"]), np.asarray(certificate["q_sqrt"], dtype=float))


#: δν per (design, linear plant) in this process: a chunk's cases often share the plant.
_GAPS: Dict[Tuple[Any, ...], float] = {}


def nu_gap_certificate(design, plant) -> float:
    """``δν(P0, P1)`` of a :class:`~hls_tools.sweep.case.CaseDesign` and the case's
    :class:`ballscrew_sim.plant.PlantParameters`, in the design's certificate coordinates."""
    from hls_design.nu_gap import nu_gap

    key = (
        design.key,
        plant.mass_kg,
        plant.viscous_friction_n_s_per_m,
        plant.torque_constant_n_m_per_a,
        plant.screw_constant_m_per_rad,
    )
    gap = _GAPS.get(key)
    if gap is None:
        certificate = design.certificate
        nominal = {k: v for k, v in certificate["nominal"].items() if k != "outputs"}
        p0 = linear_plant(certificate, **nominal)
        p1 = linear_plant(certificate, key[1], key[2], key[3], key[4])
        gap = _GAPS[key] = float(nu_gap(p0, p1).value)
        if len(_GAPS) > 100_000:
            _GAPS.clear()
    return gap
