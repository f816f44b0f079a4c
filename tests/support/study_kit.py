"""Small, fast study configs and helpers shared by the study tests.

The engine is the Taichi kernel, the default of every command, unless
``WEDGEMC_TEST_ENGINE=reference``: the tests make no engine-specific assertion, so they
pass with either.
"""

from __future__ import annotations

import copy
import os
from pathlib import Path
from typing import Any

import pandas as pd

from wedgemc.atlas.shards import list_shards, read_instances
from wedgemc.study.config import StudyConfig, dumps_toml, parse_config

ENGINE = os.environ.get("WEDGEMC_TEST_ENGINE", "taichi")

#: Short integration: an instance at Omega = 6 takes ~30 ms on the reference engine.
SMALL_INTEGRATE = {"transient_periods": 20, "record_periods": 8, "steps_per_period": 64}

BASE: dict[str, Any] = {
    "study": {"name": "small", "seed": 11, "instances": 20},
    "model": {"preset": "generic", "Omega": 6.0},
    "vary": {"theta": {"low": 0.3, "high": 1.3}, "mu": {"low": 0.05, "high": 0.6}},
    "integrate": SMALL_INTEGRATE,
    "atlas": {"axes": ["theta", "mu"], "bins": [4, 3]},
    "execution": {"batch_size": 7},
}


def study_data(**tables: dict[str, Any]) -> dict[str, Any]:
    """:data:`BASE` with some keys of some tables changed, e.g. ``study_data(execution={"batch_size": 1})``.

    A table given as ``None`` is removed; ``vary`` replaces every ``[vary]`` table.
    """
    data = copy.deepcopy(BASE)
    for name, values in tables.items():
        if values is None:
            data.pop(name, None)
        elif name == "vary":
            data["vary"] = copy.deepcopy(values)
        else:
            data.setdefault(name, {}).update(copy.deepcopy(values))
    return data


def make_config(**tables: dict[str, Any]) -> StudyConfig:
    return parse_config(study_data(**tables))


def write_config(path: Path, data: dict[str, Any]) -> Path:
    path.write_text(dumps_toml(data))
    return path


def instance_table(folder: Path) -> pd.DataFrame:
    """Every shard of a study folder, concatenated in shard order."""
    return read_instances(list(list_shards(folder).values()))
