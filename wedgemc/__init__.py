"""wedgemc: where in parameter space a friction-wedge freight-car suspension gets stuck.

The public API (README, *Python API*):

- :func:`load_config` — a study TOML file -> validated :class:`StudyConfig`;
- :func:`simulate` — one instance -> :class:`OrbitResult` (events, mappings, summary);
- :func:`integrate_ensemble` — a DataFrame of instances -> the instance table;
- :func:`run_study` — a study config -> a study folder (shards, manifest, atlas, report);
- :class:`Parameters`, :class:`InitialState`, :class:`IntegrateSettings`,
  :class:`ClassifySettings` — the model and settings records;
- :class:`ConfigError` — raised for every bad input, naming key, value and what is allowed.

Importing wedgemc does not start Taichi (and never needs CUDA); the first Taichi-engine
call does.
"""

# First: its import time is where a ``wedgemc study`` time split starts (imports are start-up).
from wedgemc.contract import timing as _timing  # noqa: F401

from wedgemc.contract.version import __version__

from wedgemc.simulation.ensemble import INSTANCE_TABLE_COLUMNS, integrate_ensemble
from wedgemc.errors import ConfigError, WedgemcError
from wedgemc.model.initial import InitialState, static_equilibrium
from wedgemc.model.params import PARAMETER_NAMES, PRESETS, Parameters
from wedgemc.simulation.api import simulate
from wedgemc.simulation.orbit import OrbitResult
from wedgemc.contract.settings import ClassifySettings, IntegrateSettings
from wedgemc.study.config import StudyConfig, load_config

__all__ = [
    "INSTANCE_TABLE_COLUMNS", "PARAMETER_NAMES", "PRESETS", "ClassifySettings", "ConfigError",
    "InitialState", "IntegrateSettings", "OrbitResult", "Parameters", "StudyConfig", "WedgemcError",
    "integrate_ensemble", "load_config", "run_study", "simulate", "static_equilibrium",
]


def __getattr__(name: str):
    # run_study lives with the study pipeline; import it lazily so `import wedgemc` stays light.
    if name == "run_study":
        from wedgemc.commands.study import run_study

        return run_study
    raise AttributeError(f"module 'wedgemc' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
