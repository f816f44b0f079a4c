"""Progress bar: instances/s and ETA on a terminal, silent otherwise."""

from __future__ import annotations

import io

from wedgemc.study.progress import ProgressBar, format_duration, format_progress, make_progress


class FakeTerminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_format_progress_shows_counts_rate_and_eta():
    line = format_progress(300, 1000, 125.0)
    assert "300/1000" in line and "30.0%" in line and "125 inst/s" in line and "ETA 0:06" in line
    assert "ETA --:--" in format_progress(0, 10, 0.0)
    assert format_duration(3725) == "1:02:05" and format_duration(65) == "1:05"


def test_bar_draws_on_a_terminal_and_ends_the_line():
    stream = FakeTerminal()
    with ProgressBar(10, initial=4, stream=stream, label="atlas", min_interval=0.0) as bar:
        for _ in range(6):
            bar.update(1)
    text = stream.getvalue()
    assert text.startswith("\ratlas [") and "10/10" in text and "inst/s" in text and text.endswith("\n")


def test_bar_is_silent_when_not_a_terminal_or_quiet():
    stream = io.StringIO()
    bar = ProgressBar(5, stream=stream)
    bar.update(5)
    bar.close()
    assert stream.getvalue() == "" and not bar.enabled
    assert not make_progress(5, 0, None, quiet=True).enabled
    assert not make_progress(5, 0, True, quiet=True).enabled
    assert make_progress(5, 0, True, quiet=False).enabled
    seen = []
    callback = make_progress(5, 0, seen.append, quiet=False)
    callback.update(2)
    callback(3)
    assert seen == [2, 3] and callback.done == 5
