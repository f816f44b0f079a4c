"""The kernel's event records decoded by name, next to the kernel that writes them.

The other records of a batch (:class:`wedgemc.contract.records.WindowRecords`) are
already in the contract's layout; only the event records need turning into columns, and
the settling record of an ``"auto"`` transient into the rule's verdict.
"""

from __future__ import annotations

import numpy as np

from wedgemc.contract.records import EventField, KernelFlag, PerPeriodField, SettlingField, SettlingRecords, WindowRecords
from wedgemc.contract.status import EventKind
# The rule's constants and its confirmation window (a NumPy-only module, the rule the kernel transcribes).
from wedgemc.reference.settling import (
    MIN_BLOCK_DECAY_SHARE, MIN_TOTAL_DECAY, SETTLE_FRACTION, SettlingRule, confirmation_periods,
)

__all__ = ["EVENT_KIND_LABELS", "event_columns", "event_phase", "settling_outcomes"]

#: ``event`` strings by :class:`EventKind` code.
EVENT_KIND_LABELS = np.array([kind.label for kind in EventKind], dtype=object)


def event_columns(records: WindowRecords, capacity: int) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The recorded window events of a batch, instance by instance in time order.

    Returns ``(owner, columns)``: ``owner[k]`` is the batch row of event ``k``; ``columns``
    holds every :data:`~wedgemc.contract.records.EVENT_FIELDS` field by name (``kind`` and
    ``label`` and ``period`` as integers).
    """
    counts = np.minimum(records.flags[:records.n, KernelFlag.EVENTS], capacity).astype(np.int64)
    raw = records.events[:records.n]
    keep = np.arange(raw.shape[1])[None, :] < counts[:, None]
    rows = raw[keep]  # row-major: instance by instance, each in time order
    owner = np.repeat(np.arange(len(counts)), counts)
    columns = {field.name.lower(): rows[:, field.value] for field in EventField}
    for name in ("kind", "label", "period"):
        columns[name] = columns[name].astype(np.int64)
    return owner, columns


def event_phase(t: np.ndarray, window_period: np.ndarray, omega: np.ndarray, t0: np.ndarray,
                transient_periods: int | np.ndarray) -> np.ndarray:
    """Forcing phase of events, from the time inside their forcing period as the kernel computes it."""
    period = 2.0 * np.pi / omega
    local = t - t0 - (transient_periods + window_period) * period
    return np.mod(np.fmod(omega * t0, 2.0 * np.pi) + omega * local, 2.0 * np.pi)


def settling_outcomes(settling: SettlingRecords, rule: SettlingRule) -> dict[str, np.ndarray]:
    """The settling rule's verdict per instance from the kernel's settling record.

    Row by row the same as :meth:`wedgemc.reference.settling.SettlingTracker.outcome`
    (vectorised over the rows): ``settled``, ``period``, ``transient_used``,
    ``contraction`` (NaN: no geometric decay), ``best_period`` and ``periods_needed``.
    """
    fields = settling.fields
    n = len(fields)
    period = fields[:, SettlingField.SETTLED_PERIOD].astype(np.int64)
    settled = period > 0
    states_seen = fields[:, SettlingField.STATES_SEEN].astype(np.int64)
    since = states_seen - fields[:, SettlingField.BLOCKS].astype(np.int64) * rule.block_length
    best_q = np.zeros(n, np.int64)
    best_factor = np.full(n, np.nan)
    best_needed = np.zeros(n, np.int64)
    for q in range(1, rule.max_period + 1):
        candidate = ~settled | (period == q)
        ratio, last = _geometric_decay_rows(settling.per_period[:, q, PerPeriodField.HISTORY:])
        ok = candidate & np.isfinite(ratio)
        if not ok.any():
            continue
        with np.errstate(divide="ignore", invalid="ignore"):
            factor = ratio ** (1.0 / rule.block_length)
            steps = np.ceil(np.log(SETTLE_FRACTION * rule.tol / last) / np.log(factor))
        needed = np.zeros(n, np.int64)
        needed[ok] = np.maximum(0, steps[ok].astype(np.int64) - since[ok]) + confirmation_periods(q)
        better = ok & ((best_q == 0) | (needed < best_needed))
        best_q[better], best_factor[better], best_needed[better] = q, factor[better], needed[better]
    return {
        "settled": settled, "period": period,
        "transient_used": np.maximum(fields[:, SettlingField.TRANSIENT_USED].astype(np.int64), 0),
        "contraction": best_factor, "best_period": np.where(best_q > 0, best_q, period),
        "periods_needed": np.where(settled, 0, best_needed),
    }


def _geometric_decay_rows(history: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`wedgemc.reference.settling.geometric_decay` of every row's positive block
    maxima (NaN where none), and each row's last positive maximum."""
    valid = history > 0.0  # NaN (no block yet) and 0 (no comparison at q) drop out, as in the reference
    order = np.argsort(~valid, axis=1, kind="stable")
    m = np.take_along_axis(np.where(valid, history, np.nan), order, axis=1)  # valid first, in time order
    count = valid.sum(axis=1)
    rows = np.arange(len(history))
    first = m[:, 0]
    last = m[rows, np.maximum(count - 1, 0)]
    with np.errstate(divide="ignore", invalid="ignore"):
        ratios = m[:, 1:] / m[:, :-1]
        total = last / first
        mean_ratio = total ** (1.0 / np.maximum(count - 1, 1))
        in_range = np.arange(ratios.shape[1])[None, :] < (count - 1)[:, None]
        falls = np.where(in_range, ratios < 1.0, True).all(axis=1)
        steady = np.where(in_range, ratios <= (mean_ratio ** MIN_BLOCK_DECAY_SHARE)[:, None], True).all(axis=1)
    finite = np.where(valid, np.isfinite(history), True).all(axis=1)
    ok = (count >= 3) & finite & falls & (total <= MIN_TOTAL_DECAY) & steady
    return np.where(ok, mean_ratio, np.nan), last
