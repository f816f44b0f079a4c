"""Batches of instances through the Taichi kernel, into the contract's record layout.

This module owns the host side of the engine: it packs a prepared instance table into
the constant matrix (:mod:`wedgemc.engine.layout`), allocates the output buffers of
one batch (memory is bounded by ``batch_size``), and launches the kernel (compiled once
per process and reused for every batch). What it returns is a
:class:`~wedgemc.contract.records.WindowRecords`; classifying it is the caller's job
(:mod:`wedgemc.simulation.engines`).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from wedgemc.contract import records as R
from wedgemc.contract.settings import ClassifySettings, IntegrateSettings
from wedgemc.engine import layout
from wedgemc.engine.runtime import ensure_taichi
from wedgemc.errors import ConfigError

#: The records of one batch (the contract's layout); kept under its old name.
BatchRecords = R.WindowRecords


def mapping_capacity(classify: ClassifySettings) -> int:
    """Mappings remembered per instance: enough for the words of chatter-heavy attractors."""
    return int(min(4096, max(256, 32 * classify.max_period)))


def require_fixed_transient(integrate: IntegrateSettings) -> None:
    """The kernel runs fixed transients only: refuse ``transient_periods = "auto"``."""
    if integrate.auto_transient:
        raise ConfigError("integrate.transient_periods", integrate.transient_periods,
                          "an integer number of periods with the Taichi engine (the 'auto' transient is "
                          "implemented by the reference engine: engine = 'reference' / --engine reference)")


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
        periods = integrate.record_periods
        B = batch_size
        self._buffers = dict(
            strobe_mode=np.zeros((B, periods + 1), np.int32), strobe_state=np.zeros((B, periods + 1, 4)),
            accumulators=np.zeros((B, periods, R.N_ACCUMULATORS)), extremes=np.zeros((B, R.N_EXTREMES)),
            flags=np.zeros((B, R.N_FLAGS), np.int32),
            mappings=np.zeros((B, mapping_capacity(classify)), np.int32),
            histogram=np.zeros((B, R.N_LABELS), np.int32),
            events=np.zeros((B, self.event_capacity, R.N_EVENT_FIELDS)),
        )

    def run_batch(self, prepared: pd.DataFrame, initial_mode: str = "auto") -> R.WindowRecords:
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
        return R.WindowRecords(n=n, **{name: array[:n] for name, array in self._buffers.items()})
