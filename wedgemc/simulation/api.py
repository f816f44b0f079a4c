"""``simulate``: one instance through a registered engine (the simulation API)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from wedgemc.contract.settings import ClassifySettings, IntegrateSettings, coerce_settings
from wedgemc.model.initial import InitialState, static_equilibrium
from wedgemc.model.params import Parameters
from wedgemc.simulation.engines import DEFAULT_ENGINE, engine_class
from wedgemc.simulation.orbit import OrbitResult

__all__ = ["simulate"]


def simulate(
    params: Parameters,
    initial: InitialState | None = None,
    periods: int | str | None = None,
    engine: str = DEFAULT_ENGINE,
    integrate: IntegrateSettings | Mapping[str, Any] | None = None,
    classify: ClassifySettings | Mapping[str, Any] | None = None,
    samples_per_period: int = 400,
) -> OrbitResult:
    """Integrate and classify one instance (README, *Python API*).

    Parameters
    ----------
    params
        Model parameters.
    initial
        Initial state; ``None`` is the static equilibrium (README, *The model*).
    periods
        Forcing periods at the end of the record window to sample densely into
        ``timeseries``: an int, ``"auto"`` (two attractor periods, at least 2) or ``None``
        (no dense output).
    engine
        A registered engine (:data:`wedgemc.simulation.engines.ENGINES`): ``"taichi"``
        (default, the ensemble engine for one instance) or ``"reference"`` (the
        pure-Python integrator).
    integrate, classify
        ``[integrate]`` / ``[classify]`` settings, as objects or dicts of their keys.
    samples_per_period
        Density of the time series.

    Returns
    -------
    OrbitResult
    """
    integrate = coerce_settings(IntegrateSettings, integrate)
    classify = coerce_settings(ClassifySettings, classify)
    initial = initial if initial is not None else static_equilibrium(params)
    return engine_class(engine).simulate(params, initial, periods, integrate, classify, samples_per_period)
