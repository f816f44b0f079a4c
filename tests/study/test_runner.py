"""run_study end to end on small studies: outputs, determinism, refusals, failures, resume."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from tests.support.study_kit import ENGINE, instance_table, make_config
from wedgemc.atlas.shards import INSTANCE_SCHEMA, list_shards, shard_path
from wedgemc.simulation.ensemble import INSTANCE_TABLE_COLUMNS, integrate_ensemble
from wedgemc.errors import ConfigError
from wedgemc.study import runner
from wedgemc.study.manifest import MANIFEST_NAME, STATUS_LABELS
from wedgemc.study.runner import StudyError, format_summary, run_study
from wedgemc.study.sampling import sample_instances


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """One uninterrupted run of the small study (batch 7, 20 instances): folder and table."""
    folder = tmp_path_factory.mktemp("uninterrupted") / "out"
    summary = run_study(make_config(), output=folder, engine=ENGINE, quiet=True)
    return folder, summary, instance_table(folder)


def manifest_of(folder):
    return json.loads((folder / MANIFEST_NAME).read_text())


def test_study_writes_shards_manifest_and_atlas(uninterrupted):
    folder, summary, table = uninterrupted
    config = make_config()
    assert summary.complete and summary.instances == summary.instances_done == 20
    assert (summary.n_shards, summary.shards_computed, summary.shards_kept) == (3, 3, 0)
    assert sum(summary.counts.values()) == 20 and summary.instances_per_second > 0
    assert sorted(list_shards(folder)) == [0, 1, 2]
    for path in list_shards(folder).values():
        assert pq.read_schema(path).remove_metadata() == INSTANCE_SCHEMA
    # The study is integrate_ensemble of the samples, nothing more.
    direct = integrate_ensemble(sample_instances(config, 0, 20), config.integrate, config.classify, engine=ENGINE)
    pd.testing.assert_frame_equal(table, direct[list(INSTANCE_TABLE_COLUMNS)], check_dtype=False)
    assert table["instance_id"].tolist() == list(range(20))

    manifest = manifest_of(folder)
    assert manifest["config_sha256"] == config.sha256() and manifest["seed"] == 11
    assert manifest["config"]["study"]["name"] == "small" and manifest["config"]["model"]["Omega"] == 6.0
    assert set(manifest["versions"]) >= {"wedgemc", "taichi", "numpy"}
    assert manifest["started"] and manifest["finished"] and manifest["state"] == "complete"
    assert manifest["counts"] == {label: int((table["status"] == label).sum()) for label in STATUS_LABELS}
    assert [(s["start"], s["stop"], s["rows"]) for s in manifest["shards"]] == [(0, 7, 7), (7, 14, 7), (14, 20, 6)]
    assert manifest["failed_shards"] == [] and manifest["atlas"] == "atlas/atlas.parquet"

    atlas = pd.read_parquet(folder / "atlas" / "atlas.parquet")
    assert len(atlas) == 12 and atlas["count"].sum() == 20
    assert {"theta", "theta_low", "theta_high", "mu", "count", "stuck_prone_fraction", "mean_stuck_fraction",
            "dominant_structure", "dominant_structure_share", "n_structures", "share_periodic"} <= set(atlas.columns)
    text = format_summary(summary)
    assert "20 of 20 instances" in text and str(folder) in text and "stuck-prone" in text


@pytest.mark.parametrize("batch_size", [1, 64])
def test_instance_table_does_not_depend_on_the_batch_size(uninterrupted, tmp_path, batch_size):
    _, _, expected = uninterrupted
    run_study(make_config(execution={"batch_size": batch_size}), output=tmp_path / "out", engine=ENGINE,
              quiet=True)
    pd.testing.assert_frame_equal(instance_table(tmp_path / "out"), expected)


def test_the_reference_engine_runs_the_same_study(tmp_path):
    """Cross-check of the pipeline on both engines: same instances, same columns, and the
    same attractor wherever both engines settled it (periodic rows; a longer transient)."""
    config = make_config(study={"instances": 10}, integrate={"transient_periods": 300})
    for engine in ("taichi", "reference"):
        summary = run_study(config, output=tmp_path / engine, engine=engine, quiet=True)
        assert summary.complete and summary.engine == engine
    table, expected = instance_table(tmp_path / "reference"), instance_table(tmp_path / "taichi")
    assert list(table.columns) == list(expected.columns)
    pd.testing.assert_frame_equal(table[["instance_id", "theta", "mu"]], expected[["instance_id", "theta", "mu"]])
    settled = (table["status"] == "periodic") & (expected["status"] == "periodic")
    assert settled.sum() >= 5, (table["status"].tolist(), expected["status"].tolist())
    assert table.loc[settled, "structure"].tolist() == expected.loc[settled, "structure"].tolist()
    np.testing.assert_allclose(table.loc[settled, "x1_max"], expected.loc[settled, "x1_max"], rtol=1e-6, atol=1e-9)


def test_progress_callback_sees_every_instance(tmp_path):
    seen = []
    run_study(make_config(study={"instances": 5}), output=tmp_path / "out", engine=ENGINE, progress=seen.append)
    assert sum(seen) == 5


# --------------------------------------------------------------------------- refusals
def test_non_empty_folder_needs_resume_or_force(uninterrupted, tmp_path):
    folder, _, _ = uninterrupted
    with pytest.raises(ConfigError, match="--resume.*--force"):
        run_study(make_config(), output=folder, engine=ENGINE, quiet=True)
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "thesis.tex").write_text("precious")
    with pytest.raises(ConfigError, match="empty or new folder"):
        run_study(make_config(), output=foreign, engine=ENGINE, quiet=True)
    with pytest.raises(ConfigError, match="Refusing to delete"):
        run_study(make_config(), output=foreign, force=True, engine=ENGINE, quiet=True)
    with pytest.raises(ConfigError, match="no study to resume"):
        run_study(make_config(), output=foreign, resume=True, engine=ENGINE, quiet=True)
    (foreign / MANIFEST_NAME).write_text('{"not": "ours"}')  # a file of that name is not enough
    with pytest.raises(ConfigError, match="Refusing to delete"):
        run_study(make_config(), output=foreign, force=True, engine=ENGINE, quiet=True)
    (foreign / MANIFEST_NAME).unlink()
    assert [p.name for p in foreign.iterdir()] == ["thesis.tex"]
    with pytest.raises(ConfigError, match="not both"):
        run_study(make_config(), output=foreign, resume=True, force=True, engine=ENGINE, quiet=True)
    (tmp_path / "file").write_text("")
    with pytest.raises(ConfigError, match="is a file"):
        run_study(make_config(), output=tmp_path / "file", engine=ENGINE, quiet=True)


def test_resume_refuses_a_changed_config_or_engine(uninterrupted):
    folder, _, _ = uninterrupted
    before = (folder / MANIFEST_NAME).read_bytes()
    with pytest.raises(ConfigError, match="config changed.*sha256"):
        run_study(make_config(study={"seed": 12}), output=folder, resume=True, engine=ENGINE, quiet=True)
    with pytest.raises(ConfigError, match="engine the study started with"):
        run_study(make_config(), output=folder, resume=True, engine="taichi" if ENGINE == "reference" else "reference",
                  quiet=True)
    assert (folder / MANIFEST_NAME).read_bytes() == before


def test_bad_sampled_state_stops_before_anything_is_written(tmp_path):
    config = make_config(study={"instances": 400}, vary={"x2": {"dist": "normal", "mean": -0.1, "std": 0.05}},
                         atlas=None)
    with pytest.raises(ConfigError, match="penetrate"):
        run_study(config, output=tmp_path / "out", engine=ENGINE, quiet=True)
    assert not (tmp_path / "out").exists()


def test_force_replaces_only_what_wedgemc_wrote(tmp_path):
    folder = tmp_path / "out"
    run_study(make_config(study={"instances": 4}, execution={"batch_size": 2}), output=folder, engine=ENGINE,
              quiet=True)
    (folder / "notes.txt").write_text("mine")
    (folder / "instances" / "README").write_text("mine too")
    summary = run_study(make_config(study={"instances": 3}), output=folder, force=True, engine=ENGINE, quiet=True)
    assert summary.complete and summary.instances == 3
    assert (folder / "notes.txt").read_text() == "mine" and (folder / "instances" / "README").exists()
    assert sorted(list_shards(folder)) == [0] and len(instance_table(folder)) == 3


def test_table_sampler_study_bins_the_observed_range(tmp_path):
    from wedgemc.study.config import parse_config

    pd.DataFrame({"theta": [0.4, 0.5, 0.7, 0.9, 1.2], "mu": [0.1, 0.2, 0.3, 0.4, 0.5]}).to_csv(
        tmp_path / "rows.csv", index=False)
    config = parse_config({"study": {"name": "tab", "seed": 0, "sampler": "table", "table": "rows.csv"},
                           "model": {"Omega": 6.0}, "integrate": make_config().integrate.as_dict(),
                           "atlas": {"axes": ["theta", "Omega"], "bins": [4, 5]}}, base_dir=tmp_path)
    summary = run_study(config, output=tmp_path / "out", engine=ENGINE, quiet=True)
    assert summary.complete and summary.instances == 5
    atlas = pd.read_parquet(summary.atlas)
    assert len(atlas) == 4 and atlas["count"].tolist() == [2, 1, 1, 1]  # Omega is constant: one bin
    assert (atlas["theta_low"].min(), atlas["theta_high"].max()) == (0.4, 1.2)
    assert instance_table(tmp_path / "out")["theta"].tolist() == [0.4, 0.5, 0.7, 0.9, 1.2]


# --------------------------------------------------------------------------- resume
def test_resume_after_a_crash_gives_the_uninterrupted_result(uninterrupted, tmp_path):
    import shutil

    source, _, expected = uninterrupted
    folder = tmp_path / "out"
    shutil.copytree(source, folder)
    manifest = manifest_of(folder)
    # The state a crash can leave: shard 1 never written, shard 2 written but not yet in the
    # manifest, a temporary file of an interrupted write, and the atlas not built.
    shard_path(folder, 1).unlink()
    manifest["shards"] = [s for s in manifest["shards"] if s["index"] == 0]
    manifest["state"], manifest["finished"] = "running", None
    (folder / MANIFEST_NAME).write_text(json.dumps(manifest))
    stray = folder / "instances" / ".part-00001.parquet.tmp-4d2-0badc0de"
    stray.write_bytes(b"PAR1 half a file")
    shutil.rmtree(folder / "atlas")
    summary = run_study(make_config(), output=folder, resume=True, engine=ENGINE, quiet=True)
    assert summary.complete and (summary.shards_kept, summary.shards_computed) == (2, 1)
    assert not stray.exists()
    pd.testing.assert_frame_equal(instance_table(folder), expected)
    pd.testing.assert_frame_equal(pd.read_parquet(folder / "atlas" / "atlas.parquet"),
                                  pd.read_parquet(source / "atlas" / "atlas.parquet"))
    manifest = manifest_of(folder)
    assert [s["index"] for s in manifest["shards"]] == [0, 1, 2] and manifest["state"] == "complete"
    assert len(manifest["runs"]) == 2 and manifest["runs"][1]["resumed"]


def test_resume_recomputes_damaged_or_foreign_shards(uninterrupted, tmp_path):
    import shutil

    source, _, expected = uninterrupted
    folder = tmp_path / "out"
    shutil.copytree(source, folder)
    shard_path(folder, 0).write_bytes(b"garbage, not parquet")      # listed, but damaged
    shutil.copy(shard_path(folder, 2), shard_path(folder, 1))      # valid file, wrong identity
    shutil.copy(shard_path(folder, 2), shard_path(folder, 7))      # an index the study does not have
    summary = run_study(make_config(), output=folder, resume=True, engine=ENGINE, quiet=True)
    assert (summary.shards_kept, summary.shards_computed) == (1, 2)
    assert sorted(list_shards(folder)) == [0, 1, 2]
    pd.testing.assert_frame_equal(instance_table(folder), expected)


def test_resume_accepts_settings_that_cannot_change_results(uninterrupted, tmp_path):
    """Batch size, architecture, backend, scheduler, threads and the shard-error policy do
    not change an instance: resuming with other values continues the same study (in its
    shard layout), and the manifest records what each run used."""
    import shutil

    from wedgemc.study.manifest import open_study_folder

    source, _, expected = uninterrupted
    folder = tmp_path / "out"
    shutil.copytree(source, folder)
    manifest = manifest_of(folder)
    shard_path(folder, 2).unlink()
    manifest["shards"] = manifest["shards"][:2]
    (folder / MANIFEST_NAME).write_text(json.dumps(manifest))
    changed = make_config(execution={"batch_size": 3, "cpu_threads": 1, "on_shard_error": "continue"})
    elsewhere = changed.with_overrides(arch="cuda", backend="dask", scheduler="tcp://cluster:8786")
    assert changed.sha256() == elsewhere.sha256() == make_config().sha256()
    open_study_folder(folder, elsewhere, engine=ENGINE, total=20, resume=True)  # not refused
    summary = run_study(changed, output=folder, resume=True, engine=ENGINE, quiet=True)
    assert summary.complete and (summary.shards_kept, summary.shards_computed) == (2, 1)
    pd.testing.assert_frame_equal(instance_table(folder), expected)
    manifest = manifest_of(folder)
    assert manifest["batch_size"] == 7 and [s["stop"] for s in manifest["shards"]] == [7, 14, 20]
    assert manifest["config_sha256"] == make_config().sha256()
    assert [run["execution"]["batch_size"] for run in manifest["runs"]] == [7, 3]
    assert manifest["runs"][1]["execution"]["on_shard_error"] == "continue"


def test_resume_of_a_finished_study_recomputes_nothing(uninterrupted, tmp_path):
    import shutil

    source, _, expected = uninterrupted
    shutil.copytree(source, tmp_path / "out")
    summary = run_study(make_config(), output=tmp_path / "out", resume=True, engine=ENGINE, quiet=True)
    assert summary.complete and summary.shards_computed == 0 and summary.computed_instances == 0
    pd.testing.assert_frame_equal(instance_table(tmp_path / "out"), expected)


def test_resume_of_an_empty_folder_starts_the_study(tmp_path):
    summary = run_study(make_config(study={"instances": 3}), output=tmp_path / "new", resume=True, engine=ENGINE,
                        quiet=True)
    assert summary.complete and summary.shards_computed == 1


def test_a_kill_before_the_first_manifest_leaves_a_reusable_folder(tmp_path):
    folder = tmp_path / "out"
    folder.mkdir()
    stray = folder / ".manifest.json.tmp-1f-00c0ffee"  # all that a kill at that moment leaves
    stray.write_text('{"format": ')
    summary = run_study(make_config(study={"instances": 3}), output=folder, engine=ENGINE, quiet=True)
    assert summary.complete and not stray.exists()


# --------------------------------------------------------------------------- failing shards
def failing_shard(monkeypatch, index: int):
    real = runner.compute_shard

    def compute(config, folder, shard, **kwargs):
        if shard.index == index:
            raise FloatingPointError("engine blew up")
        return real(config, folder, shard, **kwargs)

    monkeypatch.setattr(runner, "compute_shard", compute)


def test_failed_shard_stops_the_study_and_keeps_finished_shards(uninterrupted, tmp_path, monkeypatch, capsys):
    _, _, expected = uninterrupted
    folder = tmp_path / "out"
    failing_shard(monkeypatch, 1)
    with pytest.raises(StudyError, match=r"shard 1 \(instances 7\.\.13\) failed: FloatingPointError") as error:
        run_study(make_config(), output=folder, engine=ENGINE, quiet=True)
    assert "shard 1 (instances 7..13)" in capsys.readouterr().err
    assert error.value.summary is not None and not error.value.summary.complete
    manifest = manifest_of(folder)
    assert [s["index"] for s in manifest["shards"]] == [0] and manifest["state"] == "failed"
    assert manifest["failed_shards"][0]["start"] == 7 and "engine blew up" in manifest["failed_shards"][0]["error"]
    assert sorted(list_shards(folder)) == [0]
    monkeypatch.undo()
    summary = run_study(make_config(), output=folder, resume=True, engine=ENGINE, quiet=True)
    assert summary.complete and manifest_of(folder)["failed_shards"] == []
    pd.testing.assert_frame_equal(instance_table(folder), expected)


def test_failed_shard_with_continue_goes_on(uninterrupted, tmp_path, monkeypatch):
    _, _, expected = uninterrupted
    folder = tmp_path / "out"
    failing_shard(monkeypatch, 1)
    config = make_config(execution={"on_shard_error": "continue"})
    summary = run_study(config, output=folder, engine=ENGINE, quiet=True)
    assert not summary.complete and summary.instances_done == 13
    assert [f["index"] for f in summary.failed_shards] == [1]
    assert "FAILED" in format_summary(summary) and "--resume" in format_summary(summary)
    manifest = manifest_of(folder)
    assert [s["index"] for s in manifest["shards"]] == [0, 2] and manifest["state"] == "failed"
    monkeypatch.undo()
    # on_shard_error is not part of the config hash: resuming with "stop" is the same study.
    summary = run_study(make_config(), output=folder, resume=True, engine=ENGINE, quiet=True)
    assert summary.complete and summary.shards_computed == 1
    pd.testing.assert_frame_equal(instance_table(folder), expected)
    assert math.isclose(summary.stuck_prone_share, expected["stuck_prone"].mean())
    assert np.array_equal(sorted(list_shards(folder)), [0, 1, 2])
