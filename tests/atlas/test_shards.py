"""Shard files: schema, atomic writes, identity metadata and listing."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.support.synthetic_atlas import synthetic_instances
from wedgemc.atlas.shards import (
    INSTANCE_SCHEMA, atomic_write, atomic_write_text, list_shards, read_instances, read_shard_identity, shard_index,
    shard_name, shard_path, stray_temporary_files, write_shard,
)
from wedgemc.simulation.ensemble import INSTANCE_TABLE_COLUMNS


def test_schema_lists_every_instance_column_with_interface_types():
    assert INSTANCE_SCHEMA.names == list(INSTANCE_TABLE_COLUMNS)
    assert INSTANCE_SCHEMA.field("instance_id").type == pa.int64()
    assert INSTANCE_SCHEMA.field("period").type == pa.int32()
    for name in ("status", "structure", "structure_family"):
        assert INSTANCE_SCHEMA.field(name).type == pa.string()
    for name in ("stuck_prone", "self_locking"):
        assert INSTANCE_SCHEMA.field(name).type == pa.bool_()
    for name in ("m1", "theta", "g", "t0", "y2_0", "n_impacts", "friction_work_down"):
        assert INSTANCE_SCHEMA.field(name).type == pa.float64()


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(0, 40))
def test_shard_round_trip_is_exact(tmp_path_factory, seed, n):
    folder = tmp_path_factory.mktemp("shard")
    frame = synthetic_instances(np.random.default_rng(seed), 10, n)
    frame.loc[frame.index[:1], "x1_min"] = np.nan  # NaN stays NaN (not null)
    path = write_shard(frame, shard_path(folder, 3), {"index": 3, "start": 10, "stop": 10 + n})
    assert pq.read_schema(path).remove_metadata() == INSTANCE_SCHEMA
    back = read_instances([path])
    pd.testing.assert_frame_equal(back, frame[list(INSTANCE_TABLE_COLUMNS)].astype(back.dtypes.to_dict()),
                                  check_dtype=False)
    assert back["period"].dtype == np.int32 and back["stuck_prone"].dtype == bool
    assert read_shard_identity(path) == {"index": 3, "start": 10, "stop": 10 + n, "rows": n}


def test_shard_names_and_listing_ignore_temporary_files(tmp_path):
    assert shard_name(7) == "part-00007.parquet" and shard_index("part-123456.parquet") == 123456
    assert shard_index("notes.parquet") is None
    frame = synthetic_instances(np.random.default_rng(0), 0, 3)
    write_shard(frame, shard_path(tmp_path, 1), {})
    write_shard(frame, shard_path(tmp_path, 0), {})
    stray = tmp_path / "instances" / ".part-00002.parquet.tmp-1a2b-deadbeef"
    stray.write_bytes(b"PAR1 truncated")
    assert list(list_shards(tmp_path)) == [0, 1]
    assert stray_temporary_files(tmp_path / "instances") == [stray]


def test_atomic_write_leaves_nothing_when_the_writer_fails(tmp_path):
    target = tmp_path / "sub" / "file.bin"

    def broken(stream):
        stream.write(b"half")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        atomic_write(target, broken)
    assert not target.exists() and list((tmp_path / "sub").iterdir()) == []
    atomic_write_text(target, "old")
    with pytest.raises(RuntimeError):
        atomic_write(target, broken)
    assert target.read_text() == "old"  # the previous version survives a failed rewrite


def test_identity_of_damaged_or_foreign_files_is_none(tmp_path):
    garbage = tmp_path / "part-00000.parquet"
    garbage.write_bytes(b"not parquet at all")
    assert read_shard_identity(garbage) is None
    foreign = tmp_path / "part-00001.parquet"
    pq.write_table(pa.table({"x": [1, 2]}), foreign)
    assert read_shard_identity(foreign) is None
    assert read_shard_identity(tmp_path / "missing.parquet") is None
