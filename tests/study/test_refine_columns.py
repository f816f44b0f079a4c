"""`[classify] refine = true` adds Newton refinement and stability columns to the shards
(studies on the default engine, Taichi; the refinement itself runs on the exact flow)."""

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
    summary = run_study(config, output=tmp_path / "out", quiet=True)  # the default engine, taichi
    assert summary.complete and summary.engine == "taichi"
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


def test_refinement_starts_from_the_configured_initial_mode(tmp_path, monkeypatch):
    """`[initial] mode = "stick"` reaches the refinement step too: every refined instance is
    integrated from the forced stick start, as the engine integrated it."""
    from wedgemc.simulation import refinement

    seen = []
    real = refinement.refine_instance

    def spy(params, initial=None, integrate=None, classify=None, **kwargs):
        seen.append(initial.mode)
        return real(params, initial, integrate, classify, **kwargs)

    monkeypatch.setattr(refinement, "refine_instance", spy)
    config = parse_config({
        "study": {"name": "refined-stick", "seed": 3, "instances": 1, "sampler": "random"},
        "model": {"preset": "generic"},
        "vary": {"Omega": {"dist": "choice", "values": [1.35]}},
        "initial": {"t0": 0.0, "x1": 0.0, "y1": 0.5, "x2": 0.0, "y2": 0.1, "mode": "stick"},
        "integrate": {"transient_periods": 200, "record_periods": 8, "steps_per_period": 128},
        "classify": {"refine": True, "max_period": 4},
    })
    summary = run_study(config, output=tmp_path / "out", quiet=True)
    table = pd.concat([pq.read_table(p).to_pandas() for p in (tmp_path / "out" / "instances").glob("*.parquet")])
    assert summary.complete and (table["status"] == "periodic").sum() == len(seen) >= 1
    assert set(seen) == {"stick"}
