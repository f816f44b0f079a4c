"""Sobol' indices (Saltelli's design): ``sample`` and ``analyze``, the face of every method here.

``sample`` gives the unit-cube design the study integrates; ``analyze`` turns one output
column over that design into index rows of ``indices.parquet``
(:data:`wedgemc.contract.columns.SENSITIVITY_INDICES`).
"""

from __future__ import annotations

import math

import numpy as np

from wedgemc.study.sampling import saltelli_design as sample

__all__ = ["analyze", "sample"]

NAME = "sobol"


def analyze(problem: dict, design: np.ndarray | None, y: np.ndarray, *, second_order: bool, resamples: int,
            conf_level: float, seed: int, with_conf: bool, **_: object) -> list[dict]:
    """First- and total-order (and, with ``second_order``, second-order) rows per parameter.

    ``design`` is not needed (Saltelli's estimator reads the design from the row order).
    """
    from SALib.analyze import sobol as sobol_analyze

    si = sobol_analyze.analyze(problem, y, calc_second_order=second_order, num_resamples=resamples,
                               conf_level=conf_level, seed=seed)
    names = problem["names"]
    rows = []
    for j, name in enumerate(names):
        row = {"parameter": name}
        for key in ("S1", "S1_conf", "ST", "ST_conf"):
            row[key] = float(si[key][j]) if with_conf or not key.endswith("_conf") else math.nan
        rows.append(row)
    if second_order:
        for j, k in zip(*np.triu_indices(len(names), 1)):
            rows.append({"parameter": names[j], "parameter_2": names[k], "S2": float(si["S2"][j, k]),
                         "S2_conf": float(si["S2_conf"][j, k]) if with_conf else math.nan})
    return rows
