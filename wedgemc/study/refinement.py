"""``[classify] refine = true``: Newton refinement and stability columns for a study.

Every periodic row of a shard is refined to machine precision by
:mod:`wedgemc.orbits` (the exact flow of the reference integrator) and gets its
Floquet multipliers; other rows get ``refined = False`` and NaN. The columns are
those of :data:`wedgemc.atlas.shards.REFINE_FIELDS`. This costs a reference
integration per periodic row, which is why it is opt-in.
"""

from __future__ import annotations

import math

import pandas as pd

from wedgemc.simulation.ensemble import INITIAL_COLUMNS, iter_parameters
from wedgemc.model.initial import InitialState
from wedgemc.contract.settings import ClassifySettings, IntegrateSettings

REFINE_COLUMNS = ("refined", "residual", "newton_iterations", "eig_abs_max", "eig_re", "eig_im", "stable")


def add_refinement_columns(table: pd.DataFrame, integrate: IntegrateSettings,
                           classify: ClassifySettings, initial_mode: str = "auto") -> pd.DataFrame:
    """``table`` (instance columns) with the refinement columns appended.

    ``initial_mode`` is the study's ``[initial] mode``: each periodic row is integrated
    again from the same start as in the engine, forced mode included.
    """
    from wedgemc.simulation.refinement import instance_columns, refine_instance

    rows = []
    initial_values = table[list(INITIAL_COLUMNS)].to_numpy(float)
    for params, status, (t0, x1, y1, x2, y2) in zip(iter_parameters(table), table["status"], initial_values):
        if status != "periodic":
            rows.append({"refined": False, "residual": math.nan, "newton_iterations": 0,
                         "eig_abs_max": math.nan, "eig_re": [], "eig_im": [], "stable": False})
            continue
        initial = InitialState(t0=t0, x1=x1, y1=y1, x2=x2, y2=y2, mode=initial_mode)
        rows.append(instance_columns(refine_instance(params, initial, integrate, classify)))
    extra = pd.DataFrame(rows, columns=list(REFINE_COLUMNS), index=table.index)
    out = pd.concat([table, extra], axis=1)
    return out.astype({"refined": bool, "stable": bool, "newton_iterations": "int32"})
