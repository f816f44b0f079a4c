"""Dask backend: a two-worker LocalCluster gives the local backend's outputs; retries; failures."""

from __future__ import annotations

import json

import pandas as pd
import pytest

pytest.importorskip("dask.distributed")

from tests.support.study_kit import ENGINE, instance_table, make_config, study_data, write_config  # noqa: E402
from wedgemc.cli import main  # noqa: E402
from wedgemc.study import runner  # noqa: E402
from wedgemc.study.manifest import MANIFEST_NAME  # noqa: E402
from wedgemc.study.runner import StudyError, run_study  # noqa: E402


def test_local_cluster_gives_the_local_backend_result(tmp_path, capsys):
    """Through the CLI: ``--backend dask`` without a scheduler starts a two-worker LocalCluster."""
    local = run_study(make_config(), output=tmp_path / "local", engine=ENGINE, quiet=True)
    config = write_config(tmp_path / "small.toml", study_data())
    assert main(["study", str(config), "--output", str(tmp_path / "dask"), "--backend", "dask", "--engine", ENGINE,
                 "--quiet", "--json"]) == 0
    dask = json.loads(capsys.readouterr().out)
    assert dask["complete"] and dask["backend"] == "dask" and dask["shards_computed"] == local.shards_computed == 3
    assert dask["counts"] == local.counts
    pd.testing.assert_frame_equal(instance_table(tmp_path / "dask"), instance_table(tmp_path / "local"))
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "dask" / "atlas" / "atlas.parquet"),
                                  pd.read_parquet(tmp_path / "local" / "atlas" / "atlas.parquet"))
    manifest = json.loads((tmp_path / "dask" / MANIFEST_NAME).read_text())
    assert [s["index"] for s in manifest["shards"]] == [0, 1, 2]
    assert manifest["config_sha256"] == json.loads((tmp_path / "local" / MANIFEST_NAME).read_text())["config_sha256"]


@pytest.fixture
def in_process_scheduler():
    """A one-worker cluster in this process, so that monkeypatching reaches the worker."""
    from dask.distributed import LocalCluster

    cluster = LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None)
    try:
        yield cluster.scheduler_address
    finally:
        cluster.close()


def test_failed_tasks_are_retried_then_reported(tmp_path, monkeypatch, in_process_scheduler):
    real = runner.compute_shard
    attempts: dict[int, int] = {}

    def flaky(config, folder, shard, **kwargs):
        attempts[shard.index] = attempts.get(shard.index, 0) + 1
        if shard.index == 1 and attempts[1] == 1:
            raise OSError("transient NFS hiccup")  # the first attempt only: a retry succeeds
        if shard.index == 2:
            raise ValueError("always broken")
        return real(config, folder, shard, **kwargs)

    monkeypatch.setattr(runner, "compute_shard", flaky)
    config = make_config(execution={"backend": "dask", "scheduler": in_process_scheduler})
    with pytest.raises(StudyError, match=r"shard 2 \(instances 14\.\.19\) failed: ValueError: always broken"):
        run_study(config, output=tmp_path / "out", engine=ENGINE, quiet=True)
    assert attempts[1] == 2 and attempts[2] == 3  # DEFAULT_RETRIES = 2 extra attempts
    manifest = json.loads((tmp_path / "out" / MANIFEST_NAME).read_text())
    assert {s["index"] for s in manifest["shards"]} <= {0, 1}
    assert [f["index"] for f in manifest["failed_shards"]] == [2]
