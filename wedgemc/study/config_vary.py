"""``[vary.NAME]`` tables: one randomised (or grid) model parameter or initial value.

A :class:`VarySpec` is validated at construction against the *domain* of its parameter
(README, *State and parameters*): a range that could produce an invalid instance is a config error, caught
before anything runs, instead of thousands of failed instances later.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from wedgemc.errors import ConfigError, unknown_key_error
from wedgemc.model.params import PARAMETER_NAMES
from wedgemc.study.config_types import check_choice, check_int, check_number, check_table, missing, toml_type

#: Initial values that may be varied, by their instance-table column names.
INITIAL_NAMES: tuple[str, ...] = ("t0", "x1_0", "y1_0", "x2_0", "y2_0")

#: Every name a :class:`VarySpec` (and an atlas axis) can have.
VARY_NAMES: tuple[str, ...] = PARAMETER_NAMES + INITIAL_NAMES

#: ``[vary.x1]`` is ``[vary.x1_0]``: the ``[initial]`` table spells them without ``_0``.
INITIAL_ALIASES: dict[str, str] = {"x1": "x1_0", "y1": "y1_0", "x2": "x2_0", "y2": "y2_0"}

#: Names accepted for atlas axes besides :data:`VARY_NAMES`; ``theta_deg`` bins ``theta``.
AXIS_ALIASES: dict[str, str] = {**INITIAL_ALIASES, "theta_deg": "theta"}

#: Names accepted as ``[vary.NAME]``.
VARY_TABLE_NAMES: tuple[str, ...] = VARY_NAMES + tuple(INITIAL_ALIASES) + ("theta_deg",)

#: Distributions and the keys each one takes.
DISTRIBUTIONS: dict[str, tuple[str, ...]] = {
    "uniform": ("low", "high"),
    "loguniform": ("low", "high"),
    "normal": ("mean", "std"),
    "choice": ("values",),
}

#: Keys of a ``[vary.NAME]`` table.
VARY_KEYS: tuple[str, ...] = ("dist", "low", "high", "mean", "std", "values", "n")


@dataclass(frozen=True)
class Domain:
    """Allowed values of one parameter: an interval with open or closed ends."""

    low: float = -math.inf
    high: float = math.inf
    low_open: bool = True
    high_open: bool = True
    text: str = "any finite number"

    def __contains__(self, x: float) -> bool:
        if not math.isfinite(x):
            return False
        above = x > self.low if self.low_open else x >= self.low
        below = x < self.high if self.high_open else x <= self.high
        return above and below


_POSITIVE = {"low": 0.0, "low_open": True}
_NON_NEGATIVE = {"low": 0.0, "low_open": False}

#: Domain of every variable name (the same rules as :class:`wedgemc.model.params.Parameters`).
DOMAINS: dict[str, Domain] = {
    **{name: Domain(**_POSITIVE, text="> 0 (a mass)") for name in ("m1", "m2")},
    **{name: Domain(**_POSITIVE, text="> 0 (a stiffness)") for name in ("k1", "k2")},
    **{name: Domain(**_NON_NEGATIVE, text=">= 0 (a damping)") for name in ("r1", "r2")},
    "Omega": Domain(**_POSITIVE, text="> 0 (a frequency, rad/s)"),
    "mu": Domain(**_NON_NEGATIVE, text=">= 0 (a friction coefficient)"),
    "theta": Domain(0.0, math.pi / 2, text="in (0, pi/2) radians"),
    "e": Domain(0.0, 1.0, False, False, text="in [0, 1] (a restitution coefficient)"),
    **{name: Domain() for name in ("A0", "B0", "g", *INITIAL_NAMES)},
}

#: ``[vary.theta_deg]`` is checked in degrees, so that messages use the user's unit.
THETA_DEG_DOMAIN = Domain(0.0, 90.0, text="in (0, 90) degrees")


@dataclass(frozen=True, kw_only=True)
class VarySpec:
    """How one variable is drawn per instance.

    Attributes
    ----------
    name
        Normalised name: a model parameter (``theta`` in radians) or an initial value
        ``t0 x1_0 y1_0 x2_0 y2_0``.
    dist
        ``"uniform"`` (``low``, ``high``), ``"loguniform"`` (``low > 0``, ``high``),
        ``"normal"`` (``mean``, ``std > 0``) or ``"choice"`` (``values``).
    low, high
        Bounds, ``low < high``, both inside the parameter's domain.
    mean, std
        Normal distribution. Only the mean can be checked against the domain; draws outside
        it are the sampler's to reject.
    values
        Choice: non-empty finite values inside the domain (repeats weight a value).
    n
        Grid points on this axis (``sampler = "grid"`` only): ``linspace(low, high, n)``
        for uniform, ``geomspace(low, high, n)`` for loguniform.
    table
        The table as the user wrote it (``"vary.x1"``, ``"vary.theta_deg"``), used in
        messages only.
    """

    name: str
    dist: str = "uniform"
    low: float | None = None
    high: float | None = None
    mean: float | None = None
    std: float | None = None
    values: tuple[float, ...] | None = None
    n: int | None = None
    table: str = field(default="", compare=False, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or self.name not in VARY_NAMES:
            raise unknown_key_error("vary", str(self.name), VARY_NAMES)
        if not self.table:
            object.__setattr__(self, "table", f"vary.{self.name}")
        checked = check_distribution(self.table, DOMAINS[self.name], self.name, self.dist,
                                     low=self.low, high=self.high, mean=self.mean, std=self.std,
                                     values=self.values)
        for key, value in checked.items():
            object.__setattr__(self, key, value)
        if self.n is not None:
            check_int(f"{self.table}.n", self.n, 1)

    @classmethod
    def from_table(cls, name: str, values: Mapping[str, Any]) -> "VarySpec":
        """From ``[vary.NAME]``: normalise aliases, convert ``theta_deg`` to radians."""
        table = f"vary.{name}"
        if name not in VARY_TABLE_NAMES:
            raise unknown_key_error("vary", name, VARY_TABLE_NAMES)
        values = dict(check_table(table, values))
        for key in values:
            if key not in VARY_KEYS:
                raise unknown_key_error(table, key, VARY_KEYS)
        if name == "theta_deg":
            dist = values.get("dist", "uniform")
            # Validate in degrees first: "high = 95" must be reported as a degree value.
            checked = check_distribution(table, THETA_DEG_DOMAIN, name, dist, **_dist_keys(values))
            for key, value in checked.items():
                if key in ("low", "high", "mean", "std") and value is not None:
                    values[key] = math.radians(value)
                elif key == "values" and value is not None:
                    values[key] = tuple(math.radians(v) for v in value)
            name = "theta"
        return cls(name=INITIAL_ALIASES.get(name, name), table=table, **values)

    @property
    def support(self) -> tuple[float, float] | None:
        """Smallest and largest value a draw can take, or ``None`` when unbounded (normal)."""
        if self.dist in ("uniform", "loguniform"):
            return (self.low, self.high)  # type: ignore[return-value]
        if self.dist == "choice":
            return (min(self.values), max(self.values))  # type: ignore[arg-type]
        return None

    def grid_axis(self) -> "Any":
        """The grid points of this axis (``n`` required; uniform or loguniform)."""
        import numpy as np

        if self.n is None or self.dist not in ("uniform", "loguniform"):
            raise ConfigError(f"{self.table}.n", self.n, "an integer >= 1 with dist 'uniform' or 'loguniform'")
        space = np.linspace if self.dist == "uniform" else np.geomspace
        return space(self.low, self.high, self.n)

    def as_dict(self) -> dict[str, Any]:
        """Plain TOML-able data: ``dist``, its keys, and ``n`` when given."""
        out: dict[str, Any] = {"dist": self.dist}
        for key in DISTRIBUTIONS[self.dist]:
            value = getattr(self, key)
            out[key] = list(value) if key == "values" else value
        if self.n is not None:
            out["n"] = self.n
        return out


def _dist_keys(values: Mapping[str, Any]) -> dict[str, Any]:
    return {key: values.get(key) for key in ("low", "high", "mean", "std", "values")}


def check_distribution(table: str, domain: Domain, name: str, dist: object, **given: Any) -> dict[str, Any]:
    """Check the keys of one distribution against ``domain``; return them converted.

    ``given`` holds ``low high mean std values`` (``None`` when absent). Keys that the
    distribution does not take must be absent.
    """
    dist = check_choice(f"{table}.dist", dist, tuple(DISTRIBUTIONS))
    takes = DISTRIBUTIONS[dist]
    for key, value in given.items():
        if value is not None and key not in takes:
            raise ConfigError(f"{table}.{key}", value,
                              f"no `{key}` with dist = {dist!r} (it takes " + ", ".join(takes) + ")")
    for key in takes:
        if given.get(key) is None:
            raise missing(f"{table}.{key}", f"a value (dist = {dist!r} needs " + " and ".join(takes) + ")")
    in_domain = f"a number {domain.text}, the domain of `{name}`"
    out: dict[str, Any] = {}
    if dist in ("uniform", "loguniform"):
        low = check_number(f"{table}.low", given["low"], in_domain)
        high = check_number(f"{table}.high", given["high"], in_domain)
        if low not in domain:
            raise ConfigError(f"{table}.low", low, in_domain)
        if high not in domain:
            raise ConfigError(f"{table}.high", high, in_domain)
        if not low < high:
            raise ConfigError(f"{table}.low", low, f"a number < high = {high!r}")
        if dist == "loguniform" and low <= 0:
            raise ConfigError(f"{table}.low", low, "a number > 0 (loguniform draws log(x) uniformly)")
        out.update(low=low, high=high)
    elif dist == "normal":
        mean = check_number(f"{table}.mean", given["mean"], in_domain)
        if mean not in domain:
            raise ConfigError(f"{table}.mean", mean, in_domain)
        std = check_number(f"{table}.std", given["std"], "a number > 0")
        if std <= 0:
            raise ConfigError(f"{table}.std", std, "a number > 0")
        out.update(mean=mean, std=std)
    else:
        values = given["values"]
        if not isinstance(values, (list, tuple)) or not values:
            raise ConfigError(f"{table}.values", values, f"a non-empty array of numbers, got {toml_type(values)}")
        converted = []
        for i, value in enumerate(values):
            value = check_number(f"{table}.values[{i}]", value, in_domain)
            if value not in domain:
                raise ConfigError(f"{table}.values[{i}]", value, in_domain)
            converted.append(value)
        out["values"] = tuple(converted)
    out["dist"] = dist
    return out
