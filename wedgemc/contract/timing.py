"""Wall time per phase of a study: where the time goes (README, *Commands*, ``wedgemc study``).

The engines and the study runner add the seconds of their phases to one process-wide
:data:`CLOCK`; the runner reads the differences around each shard
(:func:`wedgemc.study.runner.compute_shard`) and reports the split of a run
(:data:`SPLIT_KEYS`). A measure nested in another one (a reference re-run inside the
Taichi engine's classification) counts for the outer phase only, so no second is counted
twice; each thread has its own nesting.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

#: ``perf_counter`` when wedgemc was imported (``wedgemc/__init__`` imports this module first).
IMPORTED_AT = time.perf_counter()

__all__ = ["CLOCK", "IMPORTED_AT", "MEASURED_PHASES", "PhaseClock", "SPLIT_KEYS"]

#: Phases measured inside a shard (engine launches, classification, shard files).
MEASURED_PHASES: tuple[str, ...] = ("kernel", "classification", "io")
#: Keys of a run's time split, in the order they are printed; ``total`` is the run's wall time
#: and ``other`` what the named phases leave of it (sampling, packing, aggregation of the atlas...).
SPLIT_KEYS: tuple[str, ...] = ("startup", "compile", "kernel", "classification", "io", "report", "other", "total")


class PhaseClock:
    """Seconds per phase, accumulated with :meth:`measure` (``time.perf_counter``)."""

    def __init__(self) -> None:
        self._totals = dict.fromkeys(MEASURED_PHASES, 0.0)
        self._nesting = threading.local()
        self._lock = threading.Lock()
        self._start_mark: float | None = None

    @contextmanager
    def measure(self, phase: str) -> Iterator[None]:
        """Add the wall time of the ``with`` block to ``phase`` (unless nested in another measure)."""
        if phase not in self._totals:
            raise ValueError(f"unknown phase {phase!r}: one of {', '.join(MEASURED_PHASES)}")
        depth = getattr(self._nesting, "depth", 0)
        self._nesting.depth = depth + 1
        started = time.perf_counter()
        try:
            yield
        finally:
            self._nesting.depth = depth
            if depth == 0:
                with self._lock:
                    self._totals[phase] += time.perf_counter() - started

    def snapshot(self) -> dict[str, float]:
        """Seconds so far per phase of :data:`MEASURED_PHASES`."""
        with self._lock:
            return dict(self._totals)

    def since(self, before: dict[str, float]) -> dict[str, float]:
        """Seconds per phase since ``before`` (a :meth:`snapshot`)."""
        now = self.snapshot()
        return {phase: now[phase] - before.get(phase, 0.0) for phase in MEASURED_PHASES}

    def mark_start(self, at: float | None = None) -> None:
        """Remember ``at`` (``perf_counter`` seconds; default now) as the start of a command: the
        CLI marks the import of its module, so imports count as a study's start-up."""
        self._start_mark = time.perf_counter() if at is None else at

    def take_start_mark(self) -> float | None:
        """The mark of :meth:`mark_start` (``perf_counter`` seconds), once; ``None`` without one."""
        mark, self._start_mark = self._start_mark, None
        return mark


#: The process-wide clock.
CLOCK = PhaseClock()
