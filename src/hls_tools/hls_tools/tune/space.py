"""The tuner's search space: named design choices and how each writes the design node's
parameters.

A tunable is one of

* ``weight.gain``, ``weight.zero_rad_s``, ``weight.rolloff_s``: the loop-shaping weight

  .. math:: W(s) = k \\, \\frac{s + z}{s\\,(\\tau s + 1)}

  with gain :math:`k`, zero :math:`z` [rad/s] and roll-off time constant :math:`\\tau` [s]
  (Case 2 is k = 5, z = 2, τ = 0.01). The ones not tuned keep the base design's value, read
  off its W; W becomes ``weight.preset: custom`` with ``numerator [k, k z]`` and
  ``denominator [τ, 1, 0]``;
* ``q_sqrt[i]``: entry ``i`` of the design's ``q_sqrt`` list;
* any other numeric design node parameter under its dotted name (``gamma_factor``,
  ``two_dof.rho``, ``two_dof.reference_model.natural_frequency_rad_s``, ...).

Ranges are ``{uniform: [low, high]}``, ``{loguniform: [low, high]}`` (low > 0) or
``{int: [low, high]}``, sampled by the optimiser (:mod:`hls_tools.tune.study`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Dict, List, Mapping, Tuple

from hls_common.params_file import check_known

from .errors import TuneSpecError

__all__ = [
    "RANGE_KINDS",
    "WEIGHT_TUNABLES",
    "Tunable",
    "parse_tunables",
    "weight_factors",
    "design_overrides",
]

RANGE_KINDS = ("uniform", "loguniform", "int")
#: The factors of W(s) = k (s + z) / (s (τ s + 1)).
WEIGHT_TUNABLES = ("weight.gain", "weight.zero_rad_s", "weight.rolloff_s")
_Q_PREFIX = "q_sqrt["


@dataclass(frozen=True)
class Tunable:
    """One design choice the tuner makes.

    Attributes
    ----------
    name : str
        ``weight.gain``, ``q_sqrt[0]``, ``two_dof.rho``, ...
    kind : str
        One of :data:`RANGE_KINDS`.
    low, high : float
        The range, inclusive.
    """

    name: str
    kind: str
    low: float
    high: float


def parse_tunables(block: Any, design_params: Mapping[str, Any], source: str) -> List[Tunable]:
    """The spec's ``parameters`` block, checked against the base design's parameters.

    Raises
    ------
    TuneSpecError
        A name that is not a design parameter (with "did you mean"), a non-numeric one, or a
        range that is malformed.
    """
    where = f"{source}:parameters"
    if not isinstance(block, Mapping) or not block:
        raise TuneSpecError(
            where,
            f"must name at least one design parameter with its range, "
            f"e.g. {{two_dof.rho: {{uniform: [0.5, 4.0]}}}}, got {block!r}",
        )
    out: List[Tunable] = []
    for name, value in block.items():
        name = str(name)
        key = f"{where}.{name}"
        _check_name(name, design_params, key)
        if not isinstance(value, Mapping) or len(value) != 1:
            raise TuneSpecError(key, f"must be one range, e.g. {{uniform: [1.0, 2.0]}}, got {value!r}")
        ((kind, args),) = value.items()
        if kind not in RANGE_KINDS:
            check_known([kind], RANGE_KINDS, what="range", source=key, error=TuneSpecError)
        if (
            not isinstance(args, list)
            or len(args) != 2
            or not all(
                isinstance(a, (int, float)) and not isinstance(a, bool) and math.isfinite(a) for a in args
            )
        ):
            raise TuneSpecError(f"{key}.{kind}", f"takes two finite numbers, got {args!r}")
        low, high = float(args[0]), float(args[1])
        if not low < high:
            raise TuneSpecError(f"{key}.{kind}", f"needs low < high, got {args!r}")
        if kind == "loguniform" and low <= 0.0:
            raise TuneSpecError(f"{key}.{kind}", f"needs low > 0, got {args!r}")
        if kind == "int" and not (low.is_integer() and high.is_integer()):
            raise TuneSpecError(f"{key}.{kind}", f"takes integers, got {args!r}")
        out.append(Tunable(name, str(kind), low, high))
    return out


def _check_name(name: str, design_params: Mapping[str, Any], key: str) -> None:
    if name in WEIGHT_TUNABLES:
        return
    if name.startswith(_Q_PREFIX):
        index = name[len(_Q_PREFIX) : -1]
        entries = design_params.get("q_sqrt", [])
        if not (name.endswith("]") and index.isdigit() and int(index) < len(entries)):
            raise TuneSpecError(
                key,
                f"must be q_sqrt[i] with 0 <= i < {len(entries)} "
                f"(the base design's q_sqrt has {len(entries)} entries)",
            )
        return
    known = sorted([*design_params, *WEIGHT_TUNABLES])
    check_known([name], known, what="design parameter", source=key, error=TuneSpecError)
    default = design_params[name]
    if isinstance(default, bool) or not isinstance(default, (int, float)):
        raise TuneSpecError(key, f"is not a number (its value is {default!r}) and cannot be tuned")


def weight_factors(design_params: Mapping[str, Any]) -> Tuple[float, float, float]:
    """``(k, z, τ)`` of the base design's W(s) = k (s + z) / (s (τ s + 1)).

    Raises
    ------
    TuneSpecError
        W is not of that form (Case 1's 10/s, say): name all three factors then.
    """
    from hls_design.weights import WeightSpec

    weight = WeightSpec.from_params(design_params)
    numerator, denominator = weight.numerator, weight.denominator
    if (
        len(numerator) == 2
        and len(denominator) == 3
        and denominator[2] == 0.0
        and denominator[1] != 0.0
        and numerator[0] != 0.0
    ):
        scale = denominator[1]
        k, z = numerator[0] / scale, numerator[1] / numerator[0]
        return k, z, denominator[0] / scale
    raise TuneSpecError(
        "parameters.weight",
        f"the base W(s) = {list(numerator)}/{list(denominator)} "
        "is not k (s + z) / (s (τ s + 1)); tune weight.gain, weight.zero_rad_s and "
        "weight.rolloff_s together",
    )


def design_overrides(values: Mapping[str, float], design_params: Mapping[str, Any]) -> Dict[str, Any]:
    """The design node parameters that a trial's ``values`` set.

    Parameters
    ----------
    values : mapping of {str: float}
        ``{tunable name: value}``.
    design_params : mapping
        The base design node's complete flat parameters.

    Returns
    -------
    dict
        ``{dotted design parameter: value}``, to layer on top of ``design_params``.
    """
    out: Dict[str, Any] = {}
    weight = {name: values[name] for name in WEIGHT_TUNABLES if name in values}
    if weight:
        base = (
            dict(zip(WEIGHT_TUNABLES, weight_factors(design_params)))
            if len(weight) < len(WEIGHT_TUNABLES)
            else {}
        )
        k, z, tau = (float(weight.get(name, base.get(name, math.nan))) for name in WEIGHT_TUNABLES)
        out.update(
            {"weight.preset": "custom", "weight.numerator": [k, k * z], "weight.denominator": [tau, 1.0, 0.0]}
        )
    q_sqrt = None
    for name, value in values.items():
        if name in WEIGHT_TUNABLES:
            continue
        if name.startswith(_Q_PREFIX):
            if q_sqrt is None:
                q_sqrt = [float(v) for v in design_params["q_sqrt"]]
            q_sqrt[int(name[len(_Q_PREFIX) : -1])] = float(value)
            continue
        default = design_params[name]
        out[name] = int(value) if isinstance(default, int) else float(value)
    if q_sqrt is not None:
        out["q_sqrt"] = q_sqrt
    return out
