"""Integration and classification settings (the ``[integrate]`` and ``[classify]`` tables)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from typing import Any

from wedgemc.errors import ConfigError, unknown_key_error

#: Values of ``[integrate] detection``.
DETECTION_METHODS = ("grid", "certified")


@dataclass(frozen=True, kw_only=True)
class IntegrateSettings:
    """How long and how finely each instance is integrated (INTERFACE.md ``[integrate]``).

    Attributes
    ----------
    transient_periods
        Forcing periods integrated before the record window starts (>= 0).
    record_periods
        Forcing periods of the record window (>= 2); period detection needs ``R >= 2 p``.
    steps_per_period
        Detection steps per forcing period (>= 8). Events are located exactly inside a
        step; the step is further refined so that it never exceeds 1/16 of the fastest
        natural period of the instance (needed at very low ``Omega``).
    v_stick_tol
        Capture tolerance on the post-impact relative velocity (MODEL.md §3), > 0.
    max_events_per_period
        Event budget per forcing period; exceeding it ends the run as ``unconverged``.
    detection
        How events are searched between two of them: ``"grid"`` (every detection step is
        scanned) or ``"certified"`` (stretches proven free of events by a derivative bound
        are jumped; README, *Certified event detection*). The reference integrator honours
        both; the Taichi kernel scans the grid for now.
    """

    transient_periods: int = 200
    record_periods: int = 32
    steps_per_period: int = 256
    v_stick_tol: float = 1e-5
    max_events_per_period: int = 20000
    detection: str = "grid"

    def __post_init__(self) -> None:
        _check_int(self, "integrate", "transient_periods", 0)
        _check_int(self, "integrate", "record_periods", 2)
        _check_int(self, "integrate", "steps_per_period", 8)
        _check_int(self, "integrate", "max_events_per_period", 1)
        tol = self.v_stick_tol
        if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not math.isfinite(tol) or tol <= 0:
            raise ConfigError("integrate.v_stick_tol", tol, "a finite velocity tolerance > 0 (default 1e-5)")
        object.__setattr__(self, "v_stick_tol", float(tol))
        if not isinstance(self.detection, str) or self.detection not in DETECTION_METHODS:
            raise ConfigError("integrate.detection", self.detection,
                              " or ".join(f'"{name}"' for name in DETECTION_METHODS) + ' (default "grid")')

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any] | None) -> "IntegrateSettings":
        """From an ``[integrate]`` table; unknown keys are errors."""
        return _from_mapping(cls, "integrate", values)

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True, kw_only=True)
class ClassifySettings:
    """Attractor classification settings (INTERFACE.md ``[classify]``).

    Attributes
    ----------
    max_period
        Largest period (in forcing periods) that is searched for (>= 1).
    periodicity_tol
        Relative tolerance of the stroboscopic comparison (MODEL.md §7: 1e-6).
    refine
        Newton refinement and stability of periodic attractors (issue 5); off by default.
    """

    max_period: int = 16
    periodicity_tol: float = 1e-6
    refine: bool = False

    def __post_init__(self) -> None:
        _check_int(self, "classify", "max_period", 1)
        tol = self.periodicity_tol
        if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not (0 < tol < 1):
            raise ConfigError("classify.periodicity_tol", tol, "a relative tolerance in (0, 1) (default 1e-6)")
        object.__setattr__(self, "periodicity_tol", float(tol))
        if not isinstance(self.refine, bool):
            raise ConfigError("classify.refine", self.refine, "true or false")

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any] | None) -> "ClassifySettings":
        """From a ``[classify]`` table; unknown keys are errors."""
        return _from_mapping(cls, "classify", values)

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def coerce_settings(kind: type, value: Any) -> Any:
    """``kind()`` for ``None``, ``value`` if it is already a ``kind``, else ``kind.from_mapping(value)``."""
    if value is None:
        return kind()
    if isinstance(value, kind):
        return value
    return kind.from_mapping(value)


def _check_int(obj: object, table: str, name: str, minimum: int) -> None:
    value = getattr(obj, name)
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ConfigError(f"{table}.{name}", value, f"an integer >= {minimum}")


def _from_mapping(cls: type, table: str, values: Mapping[str, Any] | None):
    values = dict(values or {})
    valid = [f.name for f in fields(cls)]
    for key in values:
        if key not in valid:
            raise unknown_key_error(table, key, valid)
    return cls(**values)
