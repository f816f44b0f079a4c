"""Model parameters of the friction-wedge suspension (README, *State and parameters*).

``Parameters`` is a frozen, validated record of the thirteen physical constants of
one suspension instance. Construct it with :func:`Parameters.from_preset` or
:func:`Parameters.from_mapping` (which also accept ``theta_deg``); the constructor
itself validates every field, so an invalid instance can never exist.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

from wedgemc.errors import ConfigError, unknown_key_error

#: Names of the model parameters, in the column order of the instance table.
PARAMETER_NAMES: tuple[str, ...] = (
    "m1", "m2", "r1", "r2", "k1", "k2", "A0", "B0", "mu", "theta", "e", "Omega", "g",
)

#: The two reference sets of the dissertation (README, *State and parameters*). ``Omega`` of the generic
#: set is the dissertation's Sec. 5.5 value; ``theta`` of the field set is the
#: industry wedge angle 37.5 deg.
PRESETS: dict[str, dict[str, float]] = {
    "generic": dict(
        m1=3.0, m2=1.0, r1=0.1, r2=0.1, k1=20.0, k2=20.0, A0=20.0, B0=0.0, g=0.0,
        mu=0.4, theta=math.radians(37.5), e=0.6, Omega=6.0,
    ),
    "field": dict(
        m1=50000.0, m2=100.0, r1=0.1, r2=0.1, k1=367747.3, k2=367747.3, A0=50000.0,
        B0=-100000.0, g=0.0, mu=0.2, theta=math.radians(37.5), e=0.6, Omega=3.14,
    ),
}


@dataclass(frozen=True, kw_only=True)
class Parameters:
    """Physical constants of one suspension instance (SI units for the field set).

    Attributes
    ----------
    m1, m2
        Bolster mass and the mass of *each* of the two wedges (> 0).
    r1, r2
        Damping of the bolster and of each wedge (>= 0).
    k1, k2
        Stiffness of each of the four bolster springs and of each wedge spring (> 0).
    A0, B0
        Excitation amplitude ``A0 cos(Omega t)`` and constant load on the bolster.
    mu
        Wall friction coefficient (>= 0).
    theta
        Wedge angle in radians, ``0 < theta < pi/2``.
    e
        Restitution coefficient of the bolster-wedge impact, ``0 <= e <= 1``.
    Omega
        Excitation frequency in rad/s (> 0).
    g
        Gravity; 0 by default because displacements are measured from the static
        equilibrium (README, *Conventions*).
    """

    m1: float
    m2: float
    r1: float
    r2: float
    k1: float
    k2: float
    A0: float
    B0: float
    mu: float
    theta: float
    e: float
    Omega: float
    g: float = 0.0

    def __post_init__(self) -> None:
        for field in fields(self):
            value = getattr(self, field.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ConfigError(f"model.{field.name}", value, "a real number")
            if not math.isfinite(value):
                raise ConfigError(f"model.{field.name}", value, "a finite number")
            object.__setattr__(self, field.name, float(value))
        _require(self.m1 > 0, "m1", self.m1, "a mass > 0")
        _require(self.m2 > 0, "m2", self.m2, "a mass > 0")
        _require(self.k1 > 0, "k1", self.k1, "a stiffness > 0")
        _require(self.k2 > 0, "k2", self.k2, "a stiffness > 0")
        _require(self.r1 >= 0, "r1", self.r1, "a damping >= 0")
        _require(self.r2 >= 0, "r2", self.r2, "a damping >= 0")
        _require(0 < self.theta < math.pi / 2, "theta", self.theta,
                 "an angle in radians with 0 < theta < pi/2 (= 1.5707963...)")
        _require(self.mu >= 0, "mu", self.mu, "a friction coefficient >= 0")
        _require(0 <= self.e <= 1, "e", self.e, "a restitution coefficient in [0, 1]")
        _require(self.Omega > 0, "Omega", self.Omega, "a frequency > 0 (rad/s)")

    # ----------------------------------------------------------------- builders
    @classmethod
    def from_preset(cls, preset: str = "generic", **overrides: float) -> "Parameters":
        """A preset set (README, *State and parameters*) with ``overrides`` applied (``theta_deg`` allowed)."""
        # isinstance first: a TOML list or inline table is unhashable and would make the
        # dict lookup raise TypeError instead of a ConfigError.
        if not isinstance(preset, str) or preset not in PRESETS:
            raise ConfigError("model.preset", preset, "one of " + ", ".join(map(repr, PRESETS)))
        return cls.from_mapping({"preset": preset, **overrides})

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any], table: str = "model") -> "Parameters":
        """Build from a ``[model]``-style mapping.

        ``preset`` (default ``"generic"``) gives the base set; the other keys override it.
        ``theta_deg`` may replace ``theta``; giving both is an error.
        """
        values = dict(values)
        preset = values.pop("preset", "generic")
        if not isinstance(preset, str) or preset not in PRESETS:
            raise ConfigError(f"{table}.preset", preset, "one of " + ", ".join(map(repr, PRESETS)))
        if "theta" in values and "theta_deg" in values:
            raise ConfigError(f"{table}.theta_deg", values["theta_deg"],
                              "either `theta` (radians) or `theta_deg`, not both")
        if "theta_deg" in values:
            theta_deg = values.pop("theta_deg")
            if isinstance(theta_deg, bool) or not isinstance(theta_deg, (int, float)):
                raise ConfigError(f"{table}.theta_deg", theta_deg, "a real number of degrees in (0, 90)")
            if not 0 < theta_deg < 90:
                raise ConfigError(f"{table}.theta_deg", theta_deg, "an angle in degrees with 0 < theta_deg < 90")
            values["theta"] = math.radians(theta_deg)
        merged = dict(PRESETS[preset])
        for key, value in values.items():
            if key not in merged:
                raise unknown_key_error(table, key, [*PARAMETER_NAMES, "theta_deg", "preset"])
            merged[key] = value
        try:
            return cls(**merged)
        except ConfigError as error:
            if table != "model":
                raise ConfigError(error.key.replace("model.", f"{table}.", 1), error.value,
                                  error.allowed, error.hint) from None
            raise

    # ----------------------------------------------------------------- derived
    def replace(self, **changes: float) -> "Parameters":
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)

    def as_dict(self) -> dict[str, float]:
        """The parameters as a plain dict in ``PARAMETER_NAMES`` order."""
        values = asdict(self)
        return {name: values[name] for name in PARAMETER_NAMES}

    @property
    def period(self) -> float:
        """Forcing period ``T = 2 pi / Omega``."""
        return 2.0 * math.pi / self.Omega

    @property
    def self_locking(self) -> bool:
        """``tan(theta) <= mu``: the wedge cannot slide down (README, *Events and transitions*)."""
        return math.tan(self.theta) <= self.mu


def _require(condition: bool, name: str, value: float, allowed: str) -> None:
    if not condition:
        raise ConfigError(f"model.{name}", value, allowed)
