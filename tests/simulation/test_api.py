"""The public Python API: what README's examples use is exported, and it has the commands' defaults."""

from __future__ import annotations

import inspect

import wedgemc


def test_readme_names_are_exported():
    for name in ("simulate", "integrate_ensemble", "load_config", "run_study", "Parameters", "InitialState"):
        assert name in wedgemc.__all__ and name in dir(wedgemc), name
        assert getattr(wedgemc, name) is not None
    namespace: dict = {}
    exec("from wedgemc import *", namespace)
    from wedgemc.commands.study import run_study

    assert namespace["run_study"] is run_study


def test_one_default_engine_everywhere():
    from wedgemc.simulation.engines import DEFAULT_ENGINE

    assert inspect.signature(wedgemc.simulate).parameters["engine"].default == "taichi"
    assert inspect.signature(wedgemc.integrate_ensemble).parameters["engine"].default == "taichi"
    assert DEFAULT_ENGINE == "taichi"
    params = wedgemc.Parameters.from_preset("generic", Omega=6.0)
    result = wedgemc.simulate(params, integrate={"transient_periods": 5, "record_periods": 2})
    assert result.engine == "taichi"
