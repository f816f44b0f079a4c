"""Batches of instances through the Taichi kernel, and the kernel's records to rows.

This module owns the host side of the engine: it packs a prepared instance table into
the constant matrix (:mod:`wedgemc.engine.layout`), allocates the output buffers of
one batch (memory is bounded by ``batch_size``), launches the kernel (compiled once per
process and reused for every batch), and turns the fixed-size records into instance
columns with the shared classifier (:mod:`wedgemc.classify`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pandas as pd

from wedgemc.classify import classify_instance, label_histogram
from wedgemc.classify.batch import classify_records
from wedgemc.classify.verdict import settling_columns
from wedgemc.engine import layout
from wedgemc.engine.runtime import ensure_taichi
from wedgemc.ensemble import RESULT_COLUMNS
from wedgemc.errors import ConfigError
from wedgemc.settings import ClassifySettings, IntegrateSettings
from wedgemc.status import Status

#: Result columns produced per instance (besides the parameters and initial values).
_RESULT_KEYS = RESULT_COLUMNS


def mapping_capacity(classify: ClassifySettings) -> int:
    """Mappings remembered per instance: enough for the words of chatter-heavy attractors."""
    return int(min(4096, max(256, 32 * classify.max_period)))


@dataclass
class BatchRecords:
    """The kernel's raw output for one batch (NumPy views, first ``n`` rows valid)."""

    n: int
    strobe_mode: np.ndarray
    strobe_state: np.ndarray
    accumulators: np.ndarray
    extremes: np.ndarray
    flags: np.ndarray
    mappings: np.ndarray
    histogram: np.ndarray
    events: np.ndarray


class TaichiEngine:
    """Compiled kernel plus reusable buffers for batches of up to ``batch_size`` instances."""

    def __init__(self, integrate: IntegrateSettings, classify: ClassifySettings, arch: str = "cpu",
                 batch_size: int = 65536, event_capacity: int = 0) -> None:
        require_fixed_transient(integrate)
        ensure_taichi(arch)
        from wedgemc.engine import kernels

        self.kernels = kernels
        self.integrate = integrate
        self.classify = classify
        self.batch_size = batch_size
        self.event_capacity = max(1, event_capacity)
        self.record_events = event_capacity > 0
        R = integrate.record_periods
        B = batch_size
        self._buffers = dict(
            strobe_mode=np.zeros((B, R + 1), np.int32), strobe_state=np.zeros((B, R + 1, 4)),
            accumulators=np.zeros((B, R, kernels.N_ACC)), extremes=np.zeros((B, 4)),
            flags=np.zeros((B, kernels.N_FLAGS), np.int32),
            mappings=np.zeros((B, mapping_capacity(classify)), np.int32),
            histogram=np.zeros((B, 8), np.int32),
            events=np.zeros((B, self.event_capacity, kernels.N_EVENT_FIELDS)),
        )

    def run_batch(self, prepared: pd.DataFrame, initial_mode: str = "auto") -> BatchRecords:
        """Integrate up to ``batch_size`` prepared rows; returns views into the buffers."""
        n = len(prepared)
        if n > self.batch_size:
            raise ValueError(f"batch of {n} rows exceeds batch_size = {self.batch_size}")
        consts = np.ascontiguousarray(layout.pack_instances(prepared, self.integrate, initial_mode))
        if n:
            b = self._buffers
            self.kernels.integrate_instances(
                n, self.integrate.transient_periods, self.integrate.record_periods,
                self.integrate.max_events_per_period, consts, b["strobe_mode"], b["strobe_state"],
                b["accumulators"], b["extremes"], b["flags"], b["mappings"], b["histogram"], b["events"])
        return BatchRecords(n=n, **{name: array[:n] for name, array in self._buffers.items()})

    def classify_batch(self, records: BatchRecords, prepared: pd.DataFrame) -> dict[str, list]:
        """Instance columns of every row of a batch, vectorised over the rows.

        Same values as :func:`classify_row` row by row (see
        :func:`wedgemc.classify.batch.classify_records`), at a fraction of the cost.
        """
        periods = (2.0 * np.pi / prepared["Omega"].to_numpy(float))
        self_locking = (np.tan(prepared["theta"].to_numpy(float)) <= prepared["mu"].to_numpy(float))
        columns = classify_records(records, self.integrate.record_periods, periods, self.classify, self.kernels)
        columns["self_locking"] = self_locking[:records.n].tolist()
        overflow = records.flags[:, self.kernels.FLAG_OVERFLOW].astype(bool).tolist()
        verdicts = [fixed_transient_columns(status, period, flag, self.integrate, self.classify)
                    for status, period, flag in zip(columns["status"], columns["period"], overflow)]
        for key in ("transient_used", "contraction", "status_reason"):
            columns[key] = [v[key] for v in verdicts]
        return {key: columns[key] for key in _RESULT_KEYS}


def require_fixed_transient(integrate: IntegrateSettings) -> None:
    """The Taichi kernel runs fixed transients only: refuse ``transient_periods = "auto"``."""
    if integrate.auto_transient:
        raise ConfigError("integrate.transient_periods", integrate.transient_periods,
                          "an integer number of periods with the Taichi engine (the 'auto' transient is "
                          "implemented by the reference engine: engine = 'reference' / --engine reference)")


def fixed_transient_columns(status: str, period: int, event_overflow: bool, integrate: IntegrateSettings,
                            classify: ClassifySettings) -> dict:
    """``transient_used``, ``contraction`` (NaN) and ``status_reason`` of a fixed-transient row."""
    return settling_columns(status, period, integrate.transient_periods, auto=False,
                            event_overflow=event_overflow, max_period=classify.max_period)


def window_mappings(records: BatchRecords, row: int, capacity: int) -> tuple[np.ndarray, np.ndarray, bool]:
    """Labels and window periods of the remembered mappings that start in the window.

    Returns ``(labels, periods, complete)``; ``complete`` is False when the ring has
    forgotten window mappings (more mappings than its capacity).
    """
    count = int(records.flags[row, 3])
    kept = min(count, capacity)
    slots = (np.arange(count - kept, count) % capacity) if kept else np.zeros(0, np.int64)
    packed = records.mappings[row, slots]
    periods = packed // 16 - 1
    labels = packed % 16
    in_window = periods >= 0
    complete = count <= capacity or (kept > 0 and periods[0] < 0)
    return labels[in_window].astype(np.int64), periods[in_window].astype(np.int64), complete


def classify_row(records: BatchRecords, row: int, record_periods: int, capacity: int, period: float,
                 classify: ClassifySettings, kernels) -> dict:
    """Classify one instance of a batch from its kernel records."""
    labels, starts, complete = window_mappings(records, row, capacity)
    acc = records.accumulators[row]
    extremes = records.extremes[row]
    flags = records.flags[row]
    stuck_whole = bool(records.strobe_mode[row, 0] == 2 and len(labels) == 0 and complete
                       and flags[kernels.FLAG_WINDOW_LABEL] == 0)
    summary = classify_instance(
        records.strobe_mode[row], records.strobe_state[row], labels, starts,
        acc[:, kernels.ACC_STUCK], acc[:, kernels.ACC_STICK], acc[:, kernels.ACC_IMPACTS],
        acc[:, kernels.ACC_WORK_UP], acc[:, kernels.ACC_WORK_DOWN],
        float(extremes[0]), float(extremes[1]), float(extremes[2]), float(extremes[3]),
        diverged=bool(flags[kernels.FLAG_DIVERGED]), event_overflow=bool(flags[kernels.FLAG_OVERFLOW]),
        stuck_whole_window=stuck_whole, max_period=classify.max_period,
        periodicity_tol=classify.periodicity_tol, record_periods=record_periods,
        forcing_period=period, label_at_window_start=int(flags[kernels.FLAG_WINDOW_LABEL]),
    )
    counts = records.histogram[row]
    if summary["status"] not in (Status.PERIODIC.label, Status.NO_MOTION.label):
        # The histogram of all window mappings comes from the kernel's counters, which,
        # unlike the mapping ring, never forget.
        summary["structure"] = label_histogram(np.repeat(np.arange(8), counts))
        summary["stuck_prone"] = bool(counts[0] > 0)
    elif summary["status"] == Status.PERIODIC.label and not _word_complete(starts, complete, summary, record_periods):
        summary.update(status=Status.UNCONVERGED.label, period=0, structure_family=Status.UNCONVERGED.label,
                       structure=label_histogram(np.repeat(np.arange(8), counts)), word=())
    return summary


def _word_complete(starts: np.ndarray, complete: bool, summary: dict, record_periods: int) -> bool:
    """Whether the ring still holds every mapping of the attractor's last period."""
    if complete:
        return True
    block_start = record_periods - int(summary["period"])
    return len(starts) > 0 and int(starts[0]) < block_start


def run_taichi_ensemble(prepared: pd.DataFrame, integrate: IntegrateSettings, classify: ClassifySettings,
                        arch: str = "cpu", batch_size: int = 65536,
                        progress: Callable[[int], None] | None = None,
                        initial_mode: str = "auto") -> dict[str, list]:
    """Result columns for a prepared table, integrated in batches of ``batch_size``."""
    engine = TaichiEngine(integrate, classify, arch=arch, batch_size=min(batch_size, max(1, len(prepared))))
    out: dict[str, list] = {key: [] for key in _RESULT_KEYS}
    for start in range(0, len(prepared), engine.batch_size):
        batch = prepared.iloc[start:start + engine.batch_size]
        records = engine.run_batch(batch, initial_mode)
        columns = engine.classify_batch(records, batch)
        for key in _RESULT_KEYS:
            out[key].extend(columns[key])
        if progress is not None:
            progress(len(batch))
    return out
