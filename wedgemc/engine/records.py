"""The kernel's event records decoded by name, next to the kernel that writes them.

The other records of a batch (:class:`wedgemc.contract.records.WindowRecords`) are
already in the contract's layout; only the event records need turning into columns.
"""

from __future__ import annotations

import numpy as np

from wedgemc.contract.records import EventField, KernelFlag, WindowRecords
from wedgemc.contract.status import EventKind

__all__ = ["EVENT_KIND_LABELS", "event_columns", "event_phase"]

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
                transient_periods: int) -> np.ndarray:
    """Forcing phase of events, from the time inside their forcing period as the kernel computes it."""
    period = 2.0 * np.pi / omega
    local = t - t0 - (transient_periods + window_period) * period
    return np.mod(np.fmod(omega * t0, 2.0 * np.pi) + omega * local, 2.0 * np.pi)
