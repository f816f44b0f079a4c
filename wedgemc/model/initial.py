"""Initial states (README, *Initial states*): fixed switching points or the static equilibrium."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

from wedgemc.contract.tolerances import CONTACT_TOL
from wedgemc.errors import ConfigError, unknown_key_error
from wedgemc.model.params import Parameters

#: Allowed values of ``[initial] mode``.
INITIAL_MODES = ("auto", "free", "stick")



@dataclass(frozen=True, kw_only=True)
class InitialState:
    """State ``(t0, x1, y1, x2, y2)`` at which an integration starts, and how to read it.

    ``mode = "auto"`` reads the state as a switching point (README, *Initial states*); ``"free"`` and
    ``"stick"`` force the mode (``"stick"`` requires ``x1 == x2``).
    """

    t0: float = 0.0
    x1: float = 0.0
    y1: float = 0.0
    x2: float = 0.0
    y2: float = 0.0
    mode: str = "auto"

    def __post_init__(self) -> None:
        for name in ("t0", "x1", "y1", "x2", "y2"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ConfigError(f"initial.{name}", value, "a finite real number")
            object.__setattr__(self, name, float(value))
        if self.mode not in INITIAL_MODES:
            raise ConfigError("initial.mode", self.mode, "one of " + ", ".join(map(repr, INITIAL_MODES)))

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any] | None, params: Parameters) -> "InitialState":
        """From an ``[initial]`` table; ``None`` or ``{}`` gives :func:`static_equilibrium`.

        Keys that are left out default to the static equilibrium's values.
        """
        values = dict(values or {})
        valid = ["t0", "x1", "y1", "x2", "y2", "mode"]
        for key in values:
            if key not in valid:
                raise unknown_key_error("initial", key, valid)
        base = asdict(static_equilibrium(params))
        base.update(values)
        state = cls(**base)
        state.check_against(params)
        return state

    def check_against(self, params: Parameters) -> None:
        """Reject penetrating states (z < 0) and a forced stick with z != 0."""
        tol = contact_tolerance(params)
        z = self.x1 - self.x2
        if z < -tol:
            raise ConfigError(
                "initial.x2", self.x2,
                f"x2 <= x1 = {self.x1!r}: z = x1 - x2 = {z:.6g} < 0 means the bolster penetrates the wedges",
            )
        if self.mode == "stick" and abs(z) > tol:
            raise ConfigError("initial.mode", self.mode, f"'free' or 'auto' when x1 != x2 (z = {z:.6g})")

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def contact_tolerance(params: Parameters) -> float:
    """Absolute tolerance on z for 'in contact', scaled to the static deflection."""
    scale = (abs(params.A0) + abs(params.B0) + (params.m1 + 2 * params.m2) * abs(params.g)) / (4 * params.k1)
    return CONTACT_TOL * (scale if scale > 0 else 1.0)


def static_equilibrium(params: Parameters) -> InitialState:
    """Rest at ``t0 = 0`` at the static equilibrium (README, *Initial states*).

    The FREE equilibria ``x1 = (B0 - m1 g)/(4 k1)``, ``x2 = -m2 g / k2`` when they do not
    penetrate, otherwise the frictionless contact equilibrium
    ``x1 = x2 = (B0 - (m1 + 2 m2) g)/(4 k1 + 2 k2)``.
    """
    p = params
    x1 = (p.B0 - p.m1 * p.g) / (4 * p.k1)
    x2 = 0.0 - p.m2 * p.g / p.k2  # 0.0 - ... avoids a -0.0 when g = 0
    if x1 - x2 >= -contact_tolerance(p):
        return InitialState(t0=0.0, x1=x1, y1=0.0, x2=x2, y2=0.0, mode="auto")
    x = (p.B0 - (p.m1 + 2 * p.m2) * p.g) / (4 * p.k1 + 2 * p.k2)
    return InitialState(t0=0.0, x1=x, y1=0.0, x2=x, y2=0.0, mode="auto")
