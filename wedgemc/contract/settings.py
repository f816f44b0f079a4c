"""Integration and classification settings (the ``[integrate]`` and ``[classify]`` tables)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from typing import Any

from wedgemc.errors import ConfigError, unknown_key_error

#: The value of ``[integrate] transient_periods`` that selects the settling rule.
AUTO_TRANSIENT = "auto"
#: Values of ``[integrate] detection``.
DETECTION_METHODS = ("grid", "certified")


@dataclass(frozen=True, kw_only=True)
class IntegrateSettings:
    """How long and how finely each instance is integrated (README, *Configuration*, ``[integrate]``).

    Attributes
    ----------
    transient_periods
        Forcing periods integrated before the record window starts: an integer >= 0 (a
        fixed transient), or ``"auto"``: integrate period by period until the
        stroboscopic states repeat (README, *Settling: the auto transient*;
        :mod:`wedgemc.reference.settling`), at most ``max_periods``; the default. Both
        engines implement it.
    max_periods
        Cap of the ``"auto"`` transient, in forcing periods (>= 1, default 5000); an
        instance that has not settled by then is recorded from there (status
        ``converging`` or ``aperiodic``). Unused with an integer transient.
    record_periods
        Forcing periods of the record window (>= 2); period detection needs ``R >= 2 p``.
    steps_per_period
        Detection steps per forcing period (>= 8). Events are located exactly inside a
        step; the step is further refined so that it never exceeds 1/16 of the fastest
        natural period of the instance (needed at very low ``Omega``).
    max_steps_per_period
        Bound of the work per instance (an integer >= ``steps_per_period``, default
        16384): an instance whose refined detection grid would need more steps per
        forcing period is not integrated; it ends ``unconverged`` with a
        ``status_reason`` naming the cap and the steps it needed (README,
        *Configuration*). Decided from the grid size before any integration, identically
        in both engines. The default is met by no instance of the shipped studies or of
        the random generic/field mixes (at most 5120 steps there, at ``steps_per_period
        = 1024``) and by the stiff, light or slowly forced instances of extreme ranges
        that would otherwise cost minutes each.
    v_stick_tol
        Capture tolerance on the post-impact relative velocity (README, *Events and transitions*), > 0.
    max_events_per_period
        Event budget per forcing period; exceeding it ends the run as ``unconverged``.
    detection
        How events are searched between two of them: ``"certified"`` (the default:
        stretches proven free of events by a derivative bound are jumped, and steps the
        bound cannot prove are walked, which also finds grazing impacts, zero velocities
        and separations inside one step; README, *Certified event detection*) or
        ``"grid"`` (every detection step is scanned
        by the end values and slopes alone). Both engines honour both.
    """

    transient_periods: int | str = AUTO_TRANSIENT
    max_periods: int = 5000
    record_periods: int = 32
    steps_per_period: int = 256
    max_steps_per_period: int = 16384
    v_stick_tol: float = 1e-5
    max_events_per_period: int = 20000
    detection: str = "certified"

    def __post_init__(self) -> None:
        if self.transient_periods != AUTO_TRANSIENT:
            value = self.transient_periods
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ConfigError("integrate.transient_periods", value,
                                  f"an integer >= 0 (a fixed transient) or {AUTO_TRANSIENT!r}")
        _check_int(self, "integrate", "max_periods", 1)
        _check_int(self, "integrate", "record_periods", 2)
        _check_int(self, "integrate", "steps_per_period", 8)
        _check_int(self, "integrate", "max_events_per_period", 1)
        cap = self.max_steps_per_period
        if isinstance(cap, bool) or not isinstance(cap, int) or cap < self.steps_per_period:
            raise ConfigError("integrate.max_steps_per_period", cap,
                              f"an integer >= steps_per_period = {self.steps_per_period} (default 16384)",
                              "Raise max_steps_per_period together with steps_per_period.")
        tol = self.v_stick_tol
        if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not math.isfinite(tol) or tol <= 0:
            raise ConfigError("integrate.v_stick_tol", tol, "a finite velocity tolerance > 0 (default 1e-5)")
        object.__setattr__(self, "v_stick_tol", float(tol))
        if not isinstance(self.detection, str) or self.detection not in DETECTION_METHODS:
            raise ConfigError("integrate.detection", self.detection,
                              " or ".join(f'"{name}"' for name in DETECTION_METHODS) + ' (default "certified")')

    @property
    def auto_transient(self) -> bool:
        """Whether the transient ends by the settling rule (``transient_periods = "auto"``)."""
        return self.transient_periods == AUTO_TRANSIENT

    def grid_capped(self, steps_needed: float) -> bool:
        """Whether a detection grid of ``steps_needed`` steps per period exceeds ``max_steps_per_period``."""
        return steps_needed > self.max_steps_per_period

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any] | None) -> "IntegrateSettings":
        """From an ``[integrate]`` table; unknown keys are errors."""
        return _from_mapping(cls, "integrate", values)

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True, kw_only=True)
class ClassifySettings:
    """Attractor classification settings (README, *Configuration*, ``[classify]``).

    Attributes
    ----------
    max_period
        Largest period (in forcing periods) that is searched for (>= 1).
    periodicity_tol
        Relative tolerance of the stroboscopic comparison (README, *Statuses and structures*: 1e-6).
    refine
        Newton refinement and stability of periodic attractors; off by default.
    accelerate
        Hand a ``converging`` instance (``"auto"`` transient that reached ``max_periods``
        while its mismatch still decayed) to the Newton refinement; if that converges to a
        stable orbit with the same word that closes after one more period, the row becomes
        ``periodic`` (README, *Settling: the auto transient*). Off by default.
    """

    max_period: int = 16
    periodicity_tol: float = 1e-6
    refine: bool = False
    accelerate: bool = False

    def __post_init__(self) -> None:
        _check_int(self, "classify", "max_period", 1)
        tol = self.periodicity_tol
        if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not (0 < tol < 1):
            raise ConfigError("classify.periodicity_tol", tol, "a relative tolerance in (0, 1) (default 1e-6)")
        object.__setattr__(self, "periodicity_tol", float(tol))
        if not isinstance(self.refine, bool):
            raise ConfigError("classify.refine", self.refine, "true or false")
        if not isinstance(self.accelerate, bool):
            raise ConfigError("classify.accelerate", self.accelerate, "true or false")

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
