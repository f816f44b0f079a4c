"""Synthetic instance shards for atlas tests: the instance schema with random outcomes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from wedgemc.atlas.shards import shard_path, write_shard
from wedgemc.simulation.ensemble import INSTANCE_TABLE_COLUMNS

STATUSES = np.array(["periodic", "aperiodic", "no_motion", "diverged", "unconverged"], dtype=object)
FAMILIES = np.array(["P_{5}", "P_{65^n 430}", "P_{210}", "P_{5^3}", "P_{2010}"], dtype=object)


def synthetic_instances(rng: np.random.Generator, start: int, n: int) -> pd.DataFrame:
    """``n`` rows with theta, mu, Omega drawn and plausible, consistent outcome columns."""
    frame = pd.DataFrame({name: np.zeros(n) for name in INSTANCE_TABLE_COLUMNS})
    frame["instance_id"] = np.arange(start, start + n, dtype=np.int64)
    frame["theta"] = rng.uniform(0.2, 1.4, n)
    frame["mu"] = rng.uniform(0.05, 0.6, n)
    frame["Omega"] = np.exp(rng.uniform(np.log(0.5), np.log(20.0), n))
    status = STATUSES[rng.choice(5, n, p=[0.6, 0.15, 0.1, 0.05, 0.1])]
    family = FAMILIES[rng.integers(0, len(FAMILIES), n)].copy()
    family[status == "no_motion"] = "NM"
    for label in ("aperiodic", "unconverged", "diverged"):
        family[status == label] = label
    frame["status"] = status
    frame["status_reason"] = status  # any string: the atlas never reads it
    frame["transient_used"] = np.full(n, 200, np.int32)
    frame["contraction"] = np.nan
    frame["structure"] = family
    frame["structure_family"] = family
    frame["period"] = np.where(status == "periodic", 1, 0).astype(np.int32)
    frame["stuck_prone"] = rng.random(n) < 0.3
    frame["self_locking"] = False
    stuck = rng.random(n)
    stuck[rng.random(n) < 0.05] = np.nan  # NaN must be skipped by the means
    frame["stuck_fraction"] = stuck
    frame["stick_fraction"] = rng.random(n)
    frame["n_impacts"] = rng.integers(0, 20, n).astype(float)
    return frame


def write_synthetic_shards(folder: Path, n_rows: int, rows_per_shard: int, seed: int = 0) -> list[Path]:
    """Write ``n_rows`` synthetic rows as shards of ``rows_per_shard``; return the paths."""
    rng = np.random.default_rng(seed)
    paths = []
    for index, start in enumerate(range(0, n_rows, rows_per_shard)):
        n = min(rows_per_shard, n_rows - start)
        paths.append(write_shard(synthetic_instances(rng, start, n), shard_path(folder, index),
                                 {"index": index, "start": start, "stop": start + n}))
    return paths
