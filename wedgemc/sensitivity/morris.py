"""Morris elementary effects: ``sample`` (trajectories) and ``analyze``, the face of :mod:`.sobol`."""

from __future__ import annotations

import math

import numpy as np

from wedgemc.study.sampling import morris_design as sample

__all__ = ["analyze", "sample"]

NAME = "morris"


def analyze(problem: dict, design: np.ndarray | None, y: np.ndarray, *, num_levels: int, resamples: int,
            conf_level: float, seed: int, with_conf: bool, **_: object) -> list[dict]:
    """``mu_star`` (with its interval), ``mu`` and ``sigma`` rows per parameter over ``design``."""
    from SALib.analyze import morris as morris_analyze

    si = morris_analyze.analyze(problem, design, y, num_resamples=resamples, conf_level=conf_level,
                                num_levels=num_levels, seed=seed)
    rows = []
    for j, name in enumerate(problem["names"]):
        row = {"parameter": name}
        for key in ("mu_star", "mu_star_conf", "mu", "sigma"):
            row[key] = float(si[key][j]) if with_conf or not key.endswith("_conf") else math.nan
        rows.append(row)
    return rows
