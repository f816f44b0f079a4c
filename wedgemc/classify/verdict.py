"""The settling columns of an instance row: final status, ``status_reason``, ``transient_used``, ``contraction``.

The classifier (:mod:`wedgemc.classify.attractors`) judges the record window; how the
transient ended (fixed count, or the settling rule of the ``"auto"`` transient,
README *Settling: the auto transient*) adds to it:

- an ``"auto"`` instance that did not settle by ``max_periods`` but whose mismatch decays
  geometrically becomes ``converging`` (instead of ``aperiodic`` or ``unconverged``);
- every row gets one short ``status_reason``.

Pure functions of plain values, shared by every engine (a fixed transient passes
``auto=False`` and gets ``contraction`` NaN).
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Any

from wedgemc.contract.status import Status

__all__ = ["SETTLING_COLUMNS", "grid_cap_reason", "grid_capped_columns", "settling_columns"]

#: Columns added by :func:`settling_columns` (besides a possibly changed ``status``).
SETTLING_COLUMNS: tuple[str, ...] = ("transient_used", "contraction", "status_reason")


def settling_columns(
    status: str,
    period: int,
    transient_used: int,
    *,
    auto: bool,
    event_overflow: bool = False,
    max_period: int = 16,
    settled: bool = False,
    contraction: float = math.nan,
    periods_needed: int = 0,
) -> dict[str, Any]:
    """Final ``status`` and the settling columns of one row.

    Parameters
    ----------
    status, period
        The classifier's verdict on the record window.
    transient_used
        Forcing periods integrated before the window.
    auto
        Whether the transient was ``"auto"`` (else fixed).
    event_overflow
        The event budget was exceeded (an ``unconverged`` row).
    max_period
        ``classify.max_period`` (named in the reason of an aperiodic fixed-transient row).
    settled, contraction, periods_needed
        The settling rule's outcome (``"auto"`` only): settled before the window; the
        per-period decay factor of the mismatch (NaN: none seen); further periods it
        would have needed.

    Returns
    -------
    dict
        ``status`` (``converging`` where it applies, else unchanged), ``transient_used``,
        ``contraction`` (NaN with a fixed transient) and ``status_reason``.
    """
    contraction = float(contraction) if auto else math.nan
    decaying = auto and not settled and math.isfinite(contraction)
    if decaying and status in (Status.APERIODIC.label, Status.UNCONVERGED.label) and not event_overflow:
        status = Status.CONVERGING.label
    reason = _reason(status, int(period), int(transient_used), auto, bool(event_overflow), int(max_period),
                     bool(settled), contraction, int(periods_needed))
    return {"status": status, "transient_used": int(transient_used), "contraction": contraction,
            "status_reason": reason}


@lru_cache(maxsize=4096)
def _reason(status: str, period: int, used: int, auto: bool, overflow: bool, max_period: int, settled: bool,
            contraction: float, needed: int) -> str:
    if status == Status.DIVERGED.label:
        return "state diverged (non-finite or unbounded)"
    if overflow:
        return "event budget exceeded"
    if status == Status.NO_MOTION.label:
        return "stuck for the whole record window"
    if status == Status.CONVERGING.label:
        return f"mismatch decaying x{contraction:.4g}/period, ~{needed} more periods needed"
    if not auto:
        if status == Status.PERIODIC.label:
            return f"period {period} after a fixed transient of {used} periods"
        if status == Status.UNCONVERGED.label:
            return f"last state repeats an earlier one, window not periodic (fixed transient of {used} periods)"
        return f"no period <= {max_period} after a fixed transient of {used} periods"
    if settled:
        if status == Status.PERIODIC.label:
            return f"settled on period {period} after {used} periods"
        return f"settled after {used} periods, but the record window is {status}"
    if status == Status.PERIODIC.label:
        return f"periodic in the record window after {used} unsettled periods"
    if status == Status.UNCONVERGED.label:
        return f"last state repeats an earlier one, no decay within {used} periods"
    return f"no decay within {used} periods"


def grid_cap_reason(steps_needed: float, max_steps: int) -> str:
    """``status_reason`` of an instance not integrated because its detection grid exceeds the cap."""
    return f"detection grid needs {int(steps_needed)} steps per period > max_steps_per_period = {int(max_steps)}"


def grid_capped_columns(steps_needed: float, max_steps: int, self_locking: bool) -> dict[str, Any]:
    """Every result column of an instance over ``[integrate] max_steps_per_period``.

    Such an instance is never integrated (README, *Configuration*, ``[integrate]``): it is
    ``unconverged`` with period 0, no mapping (structure ``"{}"``), NaN for every measured
    quantity, ``transient_used`` 0 and :func:`grid_cap_reason`. Shared by both engines so
    their rows are identical.
    """
    nan = math.nan
    return {
        "status": Status.UNCONVERGED.label, "period": 0, "structure": "{}",
        "structure_family": Status.UNCONVERGED.label, "n_impacts": nan, "stuck_fraction": nan,
        "stick_fraction": nan, "stuck_prone": False, "self_locking": bool(self_locking),
        "x1_min": nan, "x1_max": nan, "accel1_min": nan, "accel1_max": nan,
        "friction_work_up": nan, "friction_work_down": nan, "transient_used": 0, "contraction": nan,
        "status_reason": grid_cap_reason(steps_needed, max_steps), "strobe_x1": nan, "strobe_y1": nan,
        "strobe_x2": nan, "strobe_y2": nan, "word": (),
    }
