"""Classification of one row of engine records (:class:`wedgemc.contract.records.WindowRecords`).

The per-row twin of :func:`wedgemc.classify.batch.classify_records` (the batch path is
tested bit-identical to this one); it reads the records by the contract's names only.
"""

from __future__ import annotations

import numpy as np

from wedgemc.classify.attractors import STROBE_COLUMNS, classify_instance, strobe_centroid
from wedgemc.classify.words import label_histogram
from wedgemc.contract.records import (
    Accumulator, Extreme, KernelFlag, MappingLabel, N_LABELS, WindowRecords, mapping_label, mapping_period,
)
from wedgemc.contract.settings import ClassifySettings
from wedgemc.contract.status import Mode, Status

__all__ = ["classify_row", "window_mappings"]


def window_mappings(records: WindowRecords, row: int, capacity: int) -> tuple[np.ndarray, np.ndarray, bool]:
    """Labels and window periods of the remembered mappings that start in the window.

    Returns ``(labels, periods, complete)``; ``complete`` is False when the ring has
    forgotten window mappings (more mappings than its capacity).
    """
    count = int(records.flags[row, KernelFlag.MAPPINGS])
    kept = min(count, capacity)
    slots = (np.arange(count - kept, count) % capacity) if kept else np.zeros(0, np.int64)
    packed = records.mappings[row, slots]
    periods = mapping_period(packed)
    labels = mapping_label(packed)
    in_window = periods >= 0
    complete = count <= capacity or (kept > 0 and periods[0] < 0)
    return labels[in_window].astype(np.int64), periods[in_window].astype(np.int64), complete


def classify_row(records: WindowRecords, row: int, record_periods: int, capacity: int, period: float,
                 classify: ClassifySettings) -> dict:
    """Classify one instance of a batch from its records."""
    labels, starts, complete = window_mappings(records, row, capacity)
    acc = records.accumulators[row]
    extremes = records.extremes[row]
    flags = records.flags[row]
    stuck_whole = bool(records.strobe_mode[row, 0] == Mode.STUCK and len(labels) == 0 and complete
                       and flags[KernelFlag.WINDOW_LABEL] == 0)
    summary = classify_instance(
        records.strobe_mode[row], records.strobe_state[row], labels, starts,
        acc[:, Accumulator.STUCK], acc[:, Accumulator.STICK], acc[:, Accumulator.IMPACTS],
        acc[:, Accumulator.WORK_UP], acc[:, Accumulator.WORK_DOWN],
        float(extremes[Extreme.X1_MIN]), float(extremes[Extreme.X1_MAX]),
        float(extremes[Extreme.ACCEL1_MIN]), float(extremes[Extreme.ACCEL1_MAX]),
        diverged=bool(flags[KernelFlag.DIVERGED]), event_overflow=bool(flags[KernelFlag.OVERFLOW]),
        stuck_whole_window=stuck_whole, max_period=classify.max_period,
        periodicity_tol=classify.periodicity_tol, record_periods=record_periods,
        forcing_period=period, label_at_window_start=int(flags[KernelFlag.WINDOW_LABEL]),
    )
    counts = records.histogram[row]
    if summary["status"] not in (Status.PERIODIC.label, Status.NO_MOTION.label):
        # The histogram of all window mappings comes from the engine's counters, which,
        # unlike the mapping ring, never forget.
        summary["structure"] = label_histogram(np.repeat(np.arange(N_LABELS), counts))
        summary["stuck_prone"] = bool(counts[MappingLabel.STUCK] > 0)
    elif summary["status"] == Status.PERIODIC.label and not _word_complete(starts, complete, summary, record_periods):
        summary.update(status=Status.UNCONVERGED.label, period=0, structure_family=Status.UNCONVERGED.label,
                       structure=label_histogram(np.repeat(np.arange(N_LABELS), counts)), word=())
        # No longer periodic: the representative state is the window's mean, as in the batch path.
        centroid = strobe_centroid(records.strobe_state[row], record_periods)
        summary.update(zip(STROBE_COLUMNS, centroid.tolist()))
    return summary


def _word_complete(starts: np.ndarray, complete: bool, summary: dict, record_periods: int) -> bool:
    """Whether the ring still holds every mapping of the attractor's last period."""
    if complete:
        return True
    block_start = record_periods - int(summary["period"])
    return len(starts) > 0 and int(starts[0]) < block_start
