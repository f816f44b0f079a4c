"""`[classify] refine = true` adds Newton refinement and stability columns to the shards."""

import pandas as pd
import pyarrow.parquet as pq
import pytest

from wedgemc.atlas.shards import REFINED_INSTANCE_SCHEMA, read_shard_identity
from wedgemc.study.config import parse_config
from wedgemc.study.runner import run_study


def test_refined_study_columns(tmp_path):
    config = parse_config({
        "study": {"name": "refined", "seed": 3, "instances": 6, "sampler": "random"},
        "model": {"preset": "generic"},
        "vary": {"Omega": {"dist": "choice", "values": [1.35, 3.2356]}},
        "initial": {"t0": 0.0, "x1": 0.0, "y1": 0.0, "x2": 0.0, "y2": 0.0},
        "integrate": {"transient_periods": 200, "record_periods": 8, "steps_per_period": 128},
        "classify": {"refine": True, "max_period": 4},
        "execution": {"batch_size": 3},
    })
    summary = run_study(config, output=tmp_path / "out", engine="reference", quiet=True)
    assert summary.complete
    shards = sorted((tmp_path / "out" / "instances").glob("part-*.parquet"))
    assert len(shards) == 2 and all(read_shard_identity(p) is not None for p in shards)
    table = pd.concat([pq.read_table(p).to_pandas() for p in shards], ignore_index=True)
    assert pq.read_schema(shards[0]).remove_metadata() == REFINED_INSTANCE_SCHEMA
    periodic = table[table["status"] == "periodic"]
    assert len(periodic) >= 1
    assert periodic["refined"].all() and (periodic["residual"] < 1e-10).all()
    for _, row in periodic.iterrows():
        moduli = [abs(complex(re, im)) for re, im in zip(row["eig_re"], row["eig_im"])]
        assert row["eig_abs_max"] == pytest.approx(max(moduli))
        assert row["stable"] == (row["eig_abs_max"] < 1)
    others = table[table["status"] != "periodic"]
    assert not others["refined"].any()
