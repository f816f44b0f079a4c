"""Atlases: the instance shards on disk and their out-of-core aggregation onto a grid.

:mod:`wedgemc.atlas.shards` owns the Parquet schema of the instance table and the atomic
shard writer; :mod:`wedgemc.atlas.aggregate` streams the shards into
``atlas/atlas.parquet`` (README, *Commands*, `wedgemc study`).
"""

from wedgemc.atlas.aggregate import (
    ATLAS_DIR, ATLAS_FILE, AtlasAxis, aggregate_atlas, atlas_axes, build_atlas, write_atlas,
)
from wedgemc.atlas.shards import (
    INSTANCE_SCHEMA, atomic_write, list_shards, read_instances, read_shard_identity, shard_path, write_shard,
)

__all__ = ["ATLAS_DIR", "ATLAS_FILE", "INSTANCE_SCHEMA", "AtlasAxis", "aggregate_atlas", "atlas_axes",
           "atomic_write", "build_atlas", "list_shards", "read_instances", "read_shard_identity", "shard_path",
           "write_atlas", "write_shard"]
