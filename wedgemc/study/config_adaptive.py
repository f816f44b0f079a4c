"""The ``[adaptive]`` table: refine the atlas where the answer is still open (README, *Adaptive refinement*).

After the study's own design (the first pass), each round splits the leaf cells whose
verdict is undetermined or that lie on a boundary between verdicts (optionally between
dominant structure families) and samples new instances in them, until every leaf is
decided, ``budget`` instances are spent or ``rounds`` rounds are done
(:mod:`wedgemc.study.adaptive`). Rules that need other tables (``[atlas]`` axes that are
uniform or loguniform ``[vary]`` tables, the budget against ``[study] instances``) are
checked by :meth:`AdaptiveSection.check_study`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from wedgemc.errors import ConfigError
from wedgemc.study.config_types import check_bool, check_int, check_keys, check_table, missing

__all__ = ["AdaptiveSection", "DEFAULT_MAX_DEPTH", "DEFAULT_ROUNDS", "MAX_FINE_CELLS", "MAX_MAX_DEPTH"]

#: Refinement rounds after the first pass when ``rounds`` is absent.
DEFAULT_ROUNDS = 8
#: Splits of a root cell (an ``[atlas]`` bin) when ``max_depth`` is absent: leaves of 1/8 of a bin.
DEFAULT_MAX_DEPTH = 3
#: Largest ``max_depth`` accepted (a leaf of 2**-12 of a bin is far below any useful resolution).
MAX_MAX_DEPTH = 12
#: Cells of the finest grid (bins * 2**max_depth per axis, multiplied): the refinement paints
#: leaf ids on it, so it bounds the memory (2**24 cells: 128 MiB of int64).
MAX_FINE_CELLS = 2**24


@dataclass(frozen=True, kw_only=True)
class AdaptiveSection:
    """The ``[adaptive]`` table.

    Attributes
    ----------
    budget
        Total instances of the study (parameter points with ``[basins]``), first pass
        included (>= ``[study] instances``); the refinement never exceeds it.
    rounds
        Refinement rounds after the first pass (>= 1, default :data:`DEFAULT_ROUNDS`).
    max_depth
        Times a root cell (one ``[atlas]`` bin) may be halved along every atlas axis
        (0 .. :data:`MAX_MAX_DEPTH`, default :data:`DEFAULT_MAX_DEPTH`): the finest leaf is
        ``1 / (bins * 2**max_depth)`` of each axis.
    instances_per_cell
        Instances a new leaf is brought up to (the instances of its parent that fall in
        it count), and the instances added to an undetermined leaf at ``max_depth`` per
        round. Absent: the fewest instances that can certify a cell stuck-free at the
        study's threshold and confidence (:func:`wedgemc.atlas.verdicts.fewest_to_certify`).
    families
        Also split leaves whose dominant structure family differs from a neighbour's
        (default false: only verdict boundaries and undetermined leaves are refined).
    """

    budget: int
    rounds: int = DEFAULT_ROUNDS
    max_depth: int = DEFAULT_MAX_DEPTH
    instances_per_cell: int | None = None
    families: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "budget", check_int("adaptive.budget", self.budget, 1))
        object.__setattr__(self, "rounds", check_int("adaptive.rounds", self.rounds, 1))
        depth = check_int("adaptive.max_depth", self.max_depth, 0)
        if depth > MAX_MAX_DEPTH:
            raise ConfigError("adaptive.max_depth", depth, f"an integer in 0..{MAX_MAX_DEPTH}")
        object.__setattr__(self, "max_depth", depth)
        if self.instances_per_cell is not None:
            check_int("adaptive.instances_per_cell", self.instances_per_cell, 1)
        check_bool("adaptive.families", self.families)

    @classmethod
    def from_table(cls, values: Mapping[str, Any] | None) -> "AdaptiveSection":
        """From an ``[adaptive]`` table (``budget`` required)."""
        values = check_table("adaptive", values if values is not None else {})
        check_keys("adaptive", values, [f.name for f in fields(cls)])
        if "budget" not in values:
            raise missing("adaptive.budget", "the total number of instances, first pass included")
        return cls(**values)

    def as_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"budget": self.budget, "rounds": self.rounds, "max_depth": self.max_depth,
                               "families": self.families}
        if self.instances_per_cell is not None:
            out["instances_per_cell"] = self.instances_per_cell
        return out

    def check_study(self, config: Any) -> None:
        """The rules that span tables of a :class:`wedgemc.study.config.StudyConfig` (which imports
        this module); a :class:`ConfigError` names the first one broken."""
        if config.atlas is None:
            raise ConfigError("adaptive", "(no [atlas] table)", "an [atlas] table: its axes and bins are the "
                              "root cells that the refinement splits")
        if config.study.sampler in ("grid", "table"):
            raise ConfigError("study.sampler", config.study.sampler, "'random', 'sobol' or 'lhs' with [adaptive] "
                              "(the refinement samples new points inside cells)")
        if config.sensitivity is not None:
            raise ConfigError("adaptive", "(with [sensitivity])", "no [sensitivity] table with [adaptive]: the "
                              "estimators need the method's design, which refinement would distort")
        if config.execution.backend != "local":
            raise ConfigError("execution.backend", config.execution.backend, "'local' with [adaptive] (rounds "
                              "depend on each other; a Dask backend is not supported for them yet)")
        by_name = {spec.name: spec for spec in config.vary}
        for axis in config.atlas.axes:
            spec = by_name.get(axis)
            if spec is None or spec.dist not in ("uniform", "loguniform") or spec.n is not None:
                raise ConfigError("atlas.axes", axis, "with [adaptive], axes varied as uniform or loguniform "
                                  "[vary] tables without `n` (a cell must be a box of the sampled range)")
        first = config.study.instances or 0
        if self.budget < first:
            raise ConfigError("adaptive.budget", self.budget, f"at least [study] instances = {first} (the budget "
                              "includes the first pass)")
        fine = math.prod(b * 2**self.max_depth for b in config.atlas.bins)
        if fine > MAX_FINE_CELLS:
            raise ConfigError("adaptive.max_depth", self.max_depth, f"a depth at which the finest grid (bins * "
                              f"2**max_depth per axis = {fine} cells) has at most {MAX_FINE_CELLS} cells")
