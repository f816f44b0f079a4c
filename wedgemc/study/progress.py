"""A dependency-free progress bar for long studies: instances/s and ETA on stderr.

Progress is shown on long work, off when stderr is not a terminal or with
``--quiet``. The bar redraws at most ten times a second (a study can finish thousands of
instances per second; redrawing per update would cost more than the work).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from typing import TextIO

ProgressArgument = bool | Callable[[int], None] | None


def format_duration(seconds: float) -> str:
    """``H:MM:SS`` (or ``M:SS`` under an hour); ``--:--`` when unknown."""
    if not math.isfinite(seconds) or seconds < 0:
        return "--:--"
    seconds = int(round(seconds))
    hours, rest = divmod(seconds, 3600)
    minutes, secs = divmod(rest, 60)
    return f"{hours}:{minutes:02d}:{secs:02d}" if hours else f"{minutes}:{secs:02d}"


def format_progress(done: int, total: int, rate: float, width: int = 24) -> str:
    """One progress line, e.g. ``[#######.......]  300/1000  30.0%  125 inst/s  ETA 0:06``."""
    fraction = done / total if total else 1.0
    filled = min(width, int(fraction * width))
    eta = (total - done) / rate if rate > 0 else math.inf
    rate_text = f"{rate:,.0f}" if rate >= 10 else f"{rate:.2g}"
    return (f"[{'#' * filled}{'.' * (width - filled)}] {done}/{total} {100 * fraction:5.1f}%  "
            f"{rate_text} inst/s  ETA {format_duration(eta)}")


class ProgressBar:
    """Progress of ``total`` instances, ``initial`` of them already done (a resumed study).

    Parameters
    ----------
    total
        Instances of the whole study.
    initial
        Instances finished before this run; they count towards the bar, not the rate.
    enabled
        ``None``: on when ``stream`` is a terminal. ``False`` makes every call a no-op.
    stream
        Where to draw (default ``sys.stderr``).
    label
        Text before the bar.
    min_interval
        Seconds between redraws.
    """

    def __init__(self, total: int, *, initial: int = 0, enabled: bool | None = None,
                 stream: TextIO | None = None, label: str = "", min_interval: float = 0.1) -> None:
        self.total = total
        self.done = initial
        self.initial = initial
        self.stream = stream if stream is not None else sys.stderr
        if enabled is None:
            isatty = getattr(self.stream, "isatty", None)
            enabled = bool(isatty and isatty())
        self.enabled = enabled
        self.label = label
        self.min_interval = min_interval
        self._start = time.perf_counter()
        self._last_draw = -math.inf
        self._width = 0

    @property
    def rate(self) -> float:
        """Instances per second finished in this run."""
        elapsed = time.perf_counter() - self._start
        return (self.done - self.initial) / elapsed if elapsed > 0 else 0.0

    def update(self, n: int = 1) -> None:
        """``n`` more instances finished."""
        self.done = min(self.total, self.done + n)
        now = time.perf_counter()
        if self.enabled and (now - self._last_draw >= self.min_interval or self.done >= self.total):
            self._draw()
            self._last_draw = now

    __call__ = update

    def _draw(self) -> None:
        line = (f"{self.label} " if self.label else "") + format_progress(self.done, self.total, self.rate)
        padding = " " * max(0, self._width - len(line))  # wipe a longer previous line
        self._width = len(line)
        self.stream.write("\r" + line + padding)
        self.stream.flush()

    def close(self) -> None:
        """Finish the line (the terminal cursor moves on)."""
        if self.enabled and self._width:
            self._draw()
            self.stream.write("\n")
            self.stream.flush()
            self._width = 0

    def __enter__(self) -> "ProgressBar":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class CallbackProgress(ProgressBar):
    """Forwards every update to a user callback (``run_study(progress=callable)``), no drawing."""

    def __init__(self, total: int, callback: Callable[[int], None], *, initial: int = 0) -> None:
        super().__init__(total, initial=initial, enabled=False)
        self._callback = callback

    def update(self, n: int = 1) -> None:
        super().update(n)
        self._callback(n)

    __call__ = update


def make_progress(total: int, initial: int, progress: ProgressArgument, quiet: bool,
                  label: str = "") -> ProgressBar:
    """The progress object of :func:`wedgemc.study.runner.run_study`'s ``progress`` argument.

    ``None``: a bar when stderr is a terminal and not ``quiet``; ``True``/``False``: on/off;
    a callable: called with each increment.
    """
    if callable(progress):
        return CallbackProgress(total, progress, initial=initial)
    enabled = False if quiet else progress
    return ProgressBar(total, initial=initial, enabled=enabled, label=label)


__all__ = ["CallbackProgress", "ProgressBar", "format_duration", "format_progress", "make_progress"]
