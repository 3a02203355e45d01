"""The commissioning file: an axis (:mod:`hls_common.axis`) and the run's settings.

``hls commission --params my_axis.yaml`` reads one YAML file with the top-level mappings
``axis`` (what is known of the axis: datasheet values and first guesses, the drive, the
safety envelope) and, optionally, ``commission`` (how to run: any subset of
``config/commission.yaml``, whose comments describe each setting).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, Mapping, Tuple, Union

from hls_common.ament import package_config
from hls_common.axis import Axis, axis_from_document
from hls_common.errors import ParameterError
from hls_common.params_file import check_known, flatten_parameters, read_yaml_mapping
from hls_common.realtime import realtime_priority_problem

__all__ = [
    "COMMISSION_KEY",
    "CLOCKS",
    "RESONANCE_MODELS",
    "CommissionError",
    "Settings",
    "default_settings_path",
    "load_commission_file",
]

COMMISSION_KEY = "commission"
CLOCKS = ("wall", "drive")
RESONANCE_MODELS = ("auto", "rigid", "two_mass")
_PRESETS = ("eq9", "case2", "case1")


class CommissionError(ParameterError):
    """A commissioning setting, or a request of the run, that cannot be carried out (named)."""


def default_settings_path() -> Path:
    """``config/commission.yaml`` of this package."""
    return package_config("hls_commission", "commission.yaml")


def _defaults() -> Dict[str, Any]:
    document = read_yaml_mapping(default_settings_path())
    return flatten_parameters(document[COMMISSION_KEY], str(default_settings_path()))


@dataclass(frozen=True)
class Settings(Mapping[str, Any]):
    """The run's settings, ``settings["frf.periods"]`` (dotted names of ``commission.yaml``)."""

    values: Mapping[str, Any]

    def __getitem__(self, name: str) -> Any:
        return self.values[name]

    def __iter__(self):
        return iter(self.values)

    def __len__(self) -> int:
        return len(self.values)

    @classmethod
    def from_flat(cls, given: Mapping[str, Any], source: str = "") -> "Settings":
        """The defaults overlaid by ``given``, typed like the defaults and checked.

        Raises
        ------
        CommissionError
            An unknown name (with the closest one), a wrong type or a value out of range.
        """
        defaults = _defaults()
        prefix = f"{source}:{COMMISSION_KEY}" if source else COMMISSION_KEY
        check_known(
            [f"{COMMISSION_KEY}.{name}" for name in given],
            [f"{COMMISSION_KEY}.{name}" for name in defaults],
            what="commissioning setting",
            source=source,
            error=CommissionError,
        )
        values = dict(defaults)
        for name, value in given.items():
            default = defaults[name]
            where = f"{prefix}.{name}"
            if isinstance(default, bool) or isinstance(default, str):
                if type(value) is not type(default):
                    raise CommissionError(where, f"must be a {type(default).__name__}, got {value!r}")
            elif isinstance(default, int):
                if isinstance(value, bool) or not isinstance(value, int):
                    raise CommissionError(where, f"must be an integer, got {value!r}")
            elif isinstance(value, bool) or not isinstance(value, (int, float)):
                raise CommissionError(where, f"must be a number, got {value!r}")
            else:
                value = float(value)
            values[name] = value
        settings = cls(values)
        settings._check(prefix)
        return settings

    def _check(self, prefix: str) -> None:
        v = self.values

        def bad(name: str, text: str) -> CommissionError:
            return CommissionError(f"{prefix}.{name}", f"{text}, got {v[name]!r}")

        if v["clock"] not in CLOCKS:
            raise bad("clock", f"must be one of {'|'.join(CLOCKS)}")
        problem = realtime_priority_problem(v["realtime.priority"])
        if problem is not None:
            raise CommissionError(f"{prefix}.realtime.priority", problem)
        if v["model.resonance"] not in RESONANCE_MODELS:
            raise bad("model.resonance", f"must be one of {'|'.join(RESONANCE_MODELS)}")
        if v["design.preset"] not in _PRESETS:
            raise bad("design.preset", f"must be one of {'|'.join(_PRESETS)}")
        for name in (
            "holding.crossover_rad_s",
            "holding.lowpass_ratio",
            "friction.min_speed_ratio",
            "friction.settle_s",
            "friction.measure_s",
            "friction.breakaway_speed_ratio",
            "frf.min_frequency_hz",
            "design.min_crossover_rad_s",
            "twin_step.amplitude_m",
            "design.min_phase_margin_deg",
            "design.min_gain_margin_db",
            "twin_step.duration_s",
            "hybrid_integrator.slowest_ramp_a_per_s",
            "realtime.gil_switch_interval_s",
        ):
            if not v[name] > 0.0:
                raise bad(name, "must be > 0")
        if v["hybrid_integrator.breakaway_brake_a"] < 0.0:
            raise bad("hybrid_integrator.breakaway_brake_a", "must be >= 0 (0: no brake)")
        for name in ("friction.max_speed_m_s", "frf.amplitude_a", "frf.speed_m_s", "design.crossover_rad_s"):
            if v[name] < 0.0:
                raise bad(name, "must be >= 0 (0: planned)")
        if not 0.0 < v["frf.max_frequency_fraction"] < 1.0:
            raise bad("frf.max_frequency_fraction", "must be in (0, 1)")
        for name, least in (
            ("friction.speeds", 4),
            ("friction.breakaway_repeats", 1),
            ("frf.period_samples", 256),
            ("frf.periods", 2),
            ("frf.lines", 4),
            ("model.max_delay_periods", 0),
            ("frf.seed", 0),
            ("hybrid_integrator.ramps", 1),
        ):
            if v[name] < least:
                raise bad(name, f"must be >= {least}")

    def replace(self, changes: Mapping[str, Any]) -> "Settings":
        """A checked copy with some settings changed (dotted names)."""
        return Settings.from_flat({**self.values, **changes})


def load_commission_file(path: Union[str, Path]) -> Tuple[Axis, Settings]:
    """The axis and the settings of a commissioning file.

    Raises
    ------
    ParameterFileError
        Unreadable or not YAML.
    AxisError, CommissionError
        A field or setting that is unknown (with the closest known one), mistyped or out of
        range, named ``<file>:axis.<name>`` / ``<file>:commission.<name>``.
    """
    source = str(path)
    document = read_yaml_mapping(path)
    unknown = sorted(str(key) for key in document if key not in ("axis", COMMISSION_KEY))
    if unknown:
        raise CommissionError(
            f"{source}:{unknown[0]}", "is not a section of a commissioning file (axis, commission)"
        )
    axis = axis_from_document(document, source)
    body = document.get(COMMISSION_KEY) or {}
    if not isinstance(body, Mapping):
        raise CommissionError(f"{source}:{COMMISSION_KEY}", "must be a mapping of settings")
    given = flatten_parameters(body, source) if body else {}
    return axis, Settings.from_flat(given, source)
