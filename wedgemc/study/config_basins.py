"""The ``[basins]`` table: every parameter point integrated from several initial states (README, *Basins*).

With ``[basins] initial_states = K`` the study's ``instances`` (or its grid) are parameter
*points*; each point is integrated from ``K`` initial states, so the instance table holds
``points * K`` rows: instance ``i`` is state ``i % K`` of point ``i // K``. The states are
drawn from ``[basins.vary.NAME]`` tables (``NAME`` one of ``t0 x1_0 y1_0 x2_0 y2_0``, or
``x1 y1 x2 y2``; any ``[vary]`` distribution) and, for the values without a table, from the
default spread around the static equilibrium (:func:`wedgemc.study.basin_states.default_states`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from wedgemc.errors import ConfigError, unknown_key_error
from wedgemc.study.config_types import check_int, check_keys, check_number, check_table, missing
from wedgemc.study.config_vary import INITIAL_ALIASES, INITIAL_NAMES, VARY_KEYS, VarySpec

#: Keys of ``[basins]`` besides its ``vary`` sub-tables.
BASINS_KEYS: tuple[str, ...] = ("initial_states", "spread", "state_tol", "vary")

#: Default half-width of the initial-state box, in natural length / velocity scales.
DEFAULT_SPREAD = 1.0

#: Default tolerance of attractor identification, relative to the attractor's size.
DEFAULT_STATE_TOL = 0.02


@dataclass(frozen=True, kw_only=True)
class BasinsSection:
    """``[basins]``: initial states per parameter point and how attractors are told apart.

    Attributes
    ----------
    initial_states
        ``K >= 2`` initial states per parameter point.
    spread
        Half-width (> 0) of the default box of initial states, in units of the point's
        natural length ``L`` (positions) and ``L * Omega`` (velocities).
    state_tol
        Two runs with the same structure family are one attractor when their representative
        stroboscopic states differ by at most ``state_tol`` times the attractor's size, per
        coordinate (in (0, 1)).
    vary
        ``[basins.vary.NAME]`` distributions of initial values; a value without one takes
        the default spread.
    """

    initial_states: int
    spread: float = DEFAULT_SPREAD
    state_tol: float = DEFAULT_STATE_TOL
    vary: tuple[VarySpec, ...] = ()

    def __post_init__(self) -> None:
        check_int("basins.initial_states", self.initial_states, 2)
        spread = check_number("basins.spread", self.spread, "a number > 0, e.g. 1.0")
        if not spread > 0:
            raise ConfigError("basins.spread", spread, "a number > 0 (the half-width of the box of initial "
                              "states, in natural length and velocity scales)")
        tol = check_number("basins.state_tol", self.state_tol, "a number in (0, 1), e.g. 0.02")
        if not 0 < tol < 1:
            raise ConfigError("basins.state_tol", tol, "a number strictly between 0 and 1, e.g. 0.02")
        object.__setattr__(self, "spread", spread)
        object.__setattr__(self, "state_tol", tol)
        object.__setattr__(self, "vary", tuple(self.vary))

    @classmethod
    def from_table(cls, values: Mapping[str, Any] | None) -> "BasinsSection":
        """From a ``[basins]`` table (``initial_states`` required)."""
        values = dict(check_table("basins", values if values is not None else {}))
        check_keys("basins", values, BASINS_KEYS)
        if "initial_states" not in values:
            raise missing("basins.initial_states", "an integer >= 2: initial states per parameter point")
        vary_tables = check_table("basins.vary", values.pop("vary", {}))
        specs = []
        for name, spec in vary_tables.items():
            table = f"basins.vary.{name}"
            if name not in INITIAL_NAMES and name not in INITIAL_ALIASES:
                raise unknown_key_error("basins.vary", name, INITIAL_NAMES)
            spec = dict(check_table(table, spec))
            for key in spec:
                if key not in VARY_KEYS or key == "n":
                    raise unknown_key_error(table, key, tuple(k for k in VARY_KEYS if k != "n"))
            specs.append(VarySpec(name=INITIAL_ALIASES.get(name, name), table=table, **spec))
        names = [s.name for s in specs]
        for name in names:
            if names.count(name) > 1:
                raise ConfigError("basins.vary", name, "each initial value once (`x1` and `x1_0` are the same)")
        return cls(vary=tuple(specs), **values)

    def as_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"initial_states": self.initial_states, "spread": self.spread,
                               "state_tol": self.state_tol}
        if self.vary:
            out["vary"] = {spec.name: spec.as_dict() for spec in self.vary}
        return out


__all__ = ["BASINS_KEYS", "BasinsSection", "DEFAULT_SPREAD", "DEFAULT_STATE_TOL"]
