"""Switching-point shards (wedgemc.study.switching): content, engines, resume and sharding."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from tests.support import report_kit as kit
from wedgemc.simulation.ensemble import integrate_ensemble
from wedgemc.study.sampling import sample_instances
from wedgemc.study.switching import (
    SWITCHING_COLUMNS, read_switching, read_switching_identity, switching_path,
)
from wedgemc.study.config import parse_config

DATA = {
    "study": {"name": "switching", "seed": 11, "instances": 24},
    "model": {"preset": "generic", "Omega": 1.35},
    "vary": {"theta": {"low": 0.5, "high": 1.2}, "mu": {"low": 0.1, "high": 0.4}},
    "integrate": kit.SHORT, "output": {"switching": True}, "execution": {"batch_size": 10},
}


def _events(folder) -> pd.DataFrame:
    return read_switching(folder).sort_values(["instance_id", "t"], kind="stable").reset_index(drop=True)


@pytest.fixture(scope="module")
def study():
    return kit.run(DATA, "switching-base")


def test_switching_shards_hold_the_record_window_events(study):
    folder = study.output
    events = _events(folder)
    assert tuple(read_switching(folder).columns) == SWITCHING_COLUMNS
    instances = pd.read_parquet(folder / "instances")
    assert set(events["instance_id"]) == set(instances["instance_id"])  # every instance moves at Omega 1.35
    record = DATA["integrate"]["record_periods"]
    assert events["period"].between(0, record - 1).all()
    assert ((events["phase"] >= 0) & (events["phase"] < 2 * math.pi)).all()
    merged = events.merge(instances[["instance_id", "t0", "Omega"]], on="instance_id")
    t_ref = merged["t0"] + DATA["integrate"]["transient_periods"] * 2 * np.pi / merged["Omega"]
    assert (merged["t"] >= t_ref - 1e-9).all()  # only the record window
    np.testing.assert_allclose(np.mod(merged["Omega"] * merged["t"], 2 * np.pi), merged["phase"], atol=1e-6)
    manifest = json.loads((folder / "manifest.json").read_text())
    for shard in manifest["shards"]:
        identity = read_switching_identity(folder / shard["switching"])
        assert identity["rows"] == shard["switching_events"]
        assert (identity["start"], identity["stop"], identity["truncated_instances"]) == (shard["start"],
                                                                                           shard["stop"], 0)


def test_switching_points_do_not_depend_on_the_batch_size(study):
    other = kit.run({**DATA, "execution": {"batch_size": 24}}, "switching-one-shard")
    pd.testing.assert_frame_equal(_events(study.output), _events(other.output))


def test_resume_recomputes_a_shard_whose_switching_file_is_missing_or_foreign(study):
    folder = kit.run(DATA, "switching-resume").output
    before = _events(folder)
    switching_path(folder, 1).unlink()                                          # lost
    switching_path(folder, 0).write_bytes(switching_path(folder, 2).read_bytes())  # not this shard's
    orphan = switching_path(folder, 7)
    orphan.write_bytes(switching_path(folder, 2).read_bytes())                  # no such shard
    summary = kit.run_study_resume(DATA, folder)
    assert summary.shards_computed == 2 and summary.shards_kept == 1
    assert not orphan.exists()
    pd.testing.assert_frame_equal(before, _events(folder))


def test_taichi_and_reference_engines_record_the_same_switching_points():
    config = parse_config({**DATA, "study": {**DATA["study"], "instances": 2}})
    samples = sample_instances(config, 0, 2)
    table_t, events_t, _ = integrate_ensemble(samples, config.integrate, config.classify, engine="taichi",
                                              record_events=True)
    table_r, events_r, _ = integrate_ensemble(samples, config.integrate, config.classify, engine="reference",
                                              record_events=True)
    assert table_t["structure"].tolist() == table_r["structure"].tolist()
    assert events_t[["instance_id", "event", "label", "period"]].equals(events_r[["instance_id", "event", "label",
                                                                                 "period"]])
    for column in ("t", "phase", "x1", "y1", "x2", "y2"):
        np.testing.assert_allclose(events_t[column], events_r[column], atol=1e-8)
