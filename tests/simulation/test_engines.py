"""One engine registry: every entry point takes its engines and its default from it."""

import inspect

import pandas as pd
import pytest

from wedgemc import integrate_ensemble, simulate
from wedgemc.errors import ConfigError
from wedgemc.simulation import engines

SHORT = {"transient_periods": 4, "record_periods": 4}


def test_one_default_everywhere():
    assert engines.DEFAULT_ENGINE == "taichi" and set(engines.ENGINES) == {"taichi", "reference"}
    for function in (simulate, integrate_ensemble):
        assert inspect.signature(function).parameters["engine"].default == engines.DEFAULT_ENGINE
    from wedgemc.cli import build_parser

    parser = build_parser()
    for command in ("orbit", "study"):
        engine_option = next(a for a in parser._subparsers._group_actions[0].choices[command]._actions
                             if a.dest == "engine")
        assert tuple(engine_option.choices) == tuple(engines.ENGINES)


def test_an_unknown_engine_is_a_config_error_naming_the_choices():
    with pytest.raises(ConfigError, match="'taichi', 'reference'"):
        integrate_ensemble(pd.DataFrame({"mu": [0.2]}), SHORT, engine="euler")


def test_adding_an_engine_is_one_registration(monkeypatch):
    calls = []

    class Counting(engines.ReferenceEngine):
        name = "counting"

        def run(self, prepared, progress=None, record_events=False):
            calls.append(len(prepared))
            return super().run(prepared, progress, record_events)

    monkeypatch.setitem(engines.ENGINES, "counting", Counting)
    table = pd.DataFrame({"mu": [0.1, 0.5]})
    ours, events, truncated = integrate_ensemble(table, SHORT, engine="counting", record_events=True)
    expected, expected_events, _ = integrate_ensemble(table, SHORT, engine="reference", record_events=True)
    assert calls == [2] and truncated == 0
    pd.testing.assert_frame_equal(ours, expected)
    pd.testing.assert_frame_equal(events, expected_events)
