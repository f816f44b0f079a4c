"""The settling columns of kernel records (README, *Settling: the auto transient*).

Shared by the ensemble engine (:mod:`wedgemc.simulation.engines`) and the one-instance
Taichi path (:mod:`wedgemc.simulation.taichi_orbit`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from wedgemc.contract.settings import ClassifySettings, IntegrateSettings

__all__ = ["kernel_verdicts", "transient_used"]


def transient_used(records: Any, integrate: IntegrateSettings) -> np.ndarray:
    """Forcing periods before each row's record window (fixed or settled)."""
    from wedgemc.contract.records import SettlingField

    if records.settling is None:
        return np.full(records.n, integrate.transient_periods, np.int64)
    return records.settling.fields[:, SettlingField.TRANSIENT_USED].astype(np.int64)


def kernel_verdicts(records: Any, statuses: list, periods: list, integrate: IntegrateSettings,
                    classify: ClassifySettings) -> list[dict[str, Any]]:
    """The settling columns (:func:`wedgemc.classify.verdict.settling_columns`) of every row of
    a kernel batch: from the settling record of an ``"auto"`` transient, else the fixed one."""
    from wedgemc.classify.verdict import settling_columns
    from wedgemc.contract.records import KernelFlag

    overflow = records.flags[:records.n, KernelFlag.OVERFLOW].astype(bool).tolist()
    if records.settling is None:
        return [settling_columns(status, period, integrate.transient_periods, auto=False, event_overflow=flag,
                                 max_period=classify.max_period)
                for status, period, flag in zip(statuses, periods, overflow)]
    from wedgemc.engine.ensemble import settling_rule
    from wedgemc.engine.records import settling_outcomes

    out = settling_outcomes(records.settling, settling_rule(integrate, classify))
    return [settling_columns(status, period, int(used), auto=True, event_overflow=flag,
                             max_period=classify.max_period, settled=bool(settled), contraction=float(factor),
                             periods_needed=int(needed))
            for status, period, flag, used, settled, factor, needed in zip(
                statuses, periods, overflow, out["transient_used"], out["settled"], out["contraction"],
                out["periods_needed"])]
