"""``[adaptive]`` studies end to end: deterministic, batch-size independent, resumable after kill -9,
within budget and depth; bad tables are ConfigErrors."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from tests.support.study_kit import ENGINE, instance_table, write_config
from wedgemc.errors import ConfigError
from wedgemc.study.adaptive import read_leaves
from wedgemc.study.config import load_config, parse_config
from wedgemc.study.manifest import MANIFEST_NAME
from wedgemc.commands.study import run_study

ROOT = Path(__file__).resolve().parents[2]


def adaptive_data(**changes) -> dict:
    """Low-frequency generic set over theta x mu: a stuck-prone region and a stuck-free one."""
    data = {
        "study": {"name": "adaptive", "seed": 5, "instances": 64, "sampler": "sobol"},
        "model": {"preset": "generic", "Omega": 1.35},
        "vary": {"theta_deg": {"low": 45, "high": 75}, "mu": {"low": 0.05, "high": 0.35}},
        "integrate": {"transient_periods": 20, "record_periods": 8, "steps_per_period": 64},
        "classify": {"max_period": 4},
        "atlas": {"axes": ["theta", "mu"], "bins": [2, 2]},
        "adaptive": {"budget": 420, "rounds": 3, "max_depth": 2, "instances_per_cell": 8},
        "execution": {"batch_size": 32},
    }
    for table, values in changes.items():
        data[table] = values if values is None else {**data.get(table, {}), **values}
    return {k: v for k, v in data.items() if v is not None}


def leaves_of(folder: Path) -> pd.DataFrame:
    found = read_leaves(folder)
    assert found is not None
    return found[0]


def sorted_instances(folder: Path) -> pd.DataFrame:
    return instance_table(folder).sort_values("instance_id").reset_index(drop=True)


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    """The same adaptive study with two batch sizes."""
    base = tmp_path_factory.mktemp("adaptive")
    outs = []
    for batch in (32, 50):
        out = base / f"batch{batch}"
        summary = run_study(parse_config(adaptive_data(execution={"batch_size": batch})), output=out, engine=ENGINE,
                            quiet=True)
        outs.append((summary, out))
    return outs


def test_same_seed_and_any_batch_size_give_the_same_leaves_and_instances(two_runs):
    (first, a), (second, b) = two_runs
    assert first.complete and second.complete
    pd.testing.assert_frame_equal(leaves_of(a), leaves_of(b))
    pd.testing.assert_frame_equal(sorted_instances(a), sorted_instances(b))
    rounds = json.loads((a / MANIFEST_NAME).read_text())["adaptive"]["rounds"]
    assert len(rounds) >= 2 and rounds[0] == {**rounds[0], "start": 0, "stop": 64}
    assert all(r["start"] == p["stop"] for p, r in zip(rounds, rounds[1:]))  # contiguous instance ids


def test_leaves_tile_the_box_within_budget_and_depth(two_runs):
    summary, out = two_runs[0]
    leaves = leaves_of(out)
    assert summary.instances_done <= 420 and summary.instances_done > 64
    assert leaves["depth"].max() == 2 and leaves["depth"].min() >= 0  # refined, never past max_depth
    assert leaves["count"].sum() == summary.instances_done
    theta = np.radians([45, 75])
    area = ((leaves["theta_high"] - leaves["theta_low"]) * (leaves["mu_high"] - leaves["mu_low"])).sum()
    assert area == pytest.approx((theta[1] - theta[0]) * 0.3)
    width = (theta[1] - theta[0]) / (2 * 2 ** leaves["depth"])
    assert np.allclose(leaves["theta_high"] - leaves["theta_low"], width)
    assert set(leaves["verdict"].dropna()) <= {"stuck_free", "stuck_prone", "undetermined"}
    instances = sorted_instances(out)
    assert instances["instance_id"].tolist() == list(range(summary.instances_done))
    assert (out / "atlas" / "atlas.parquet").is_file()  # the root grid atlas is still written


def test_refinement_goes_only_to_open_or_boundary_leaves(two_runs):
    """Every split parent was undetermined or on a verdict boundary in the round before: checked by
    replaying round 1's plan against the root leaves of the first pass."""
    from wedgemc.atlas.leaves import leaves_to_refine
    from wedgemc.study.adaptive import leaf_table, study_leaf_grid

    _, out = two_runs[0]
    config = parse_config(adaptive_data())
    grid = study_leaf_grid(config)
    first_pass = [out / "instances" / "part-00000.parquet", out / "instances" / "part-00001.parquet"]
    roots = grid.roots()
    marked = leaves_to_refine(grid, roots, leaf_table(config, grid, roots, first_pass)["verdict"].tolist())
    leaves = leaves_of(out)
    refined_roots = {(int(t) >> int(d), int(m) >> int(d)) for t, m, d in
                     zip(leaves["theta_cell"], leaves["mu_cell"], leaves["depth"]) if d > 0}
    marked_roots = {tuple(c) for c in roots.coords[marked].tolist()}
    assert refined_roots and refined_roots <= marked_roots


def test_budget_equal_to_the_first_pass_refines_nothing(tmp_path):
    data = adaptive_data(adaptive={"budget": 64})
    summary = run_study(parse_config(data), output=tmp_path / "out", engine=ENGINE, quiet=True)
    assert summary.instances_done == 64
    assert (leaves_of(tmp_path / "out")["depth"] == 0).all()
    assert json.loads((tmp_path / "out" / MANIFEST_NAME).read_text())["adaptive"]["stopped"] in ("budget", "decided")


def test_resume_after_kill_9_equals_an_uninterrupted_run(tmp_path, two_runs):
    config = write_config(tmp_path / "kill.toml", adaptive_data(execution={"batch_size": 8}))
    out = tmp_path / "killed"
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    process = subprocess.Popen([sys.executable, "-m", "wedgemc.cli", "study", str(config), "--output", str(out),
                                "--engine", ENGINE, "--quiet"], cwd=tmp_path, env=env,
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline, at_kill = time.monotonic() + 300, None
    try:
        while time.monotonic() < deadline and process.poll() is None:
            try:
                manifest = json.loads((out / MANIFEST_NAME).read_text())
                at_kill = (len(manifest["adaptive"]["rounds"]), len(manifest["shards"]))
            except (OSError, ValueError, KeyError, TypeError):
                at_kill = None
            # Kill inside the first refinement round, after a shard of it is on disk.
            if at_kill is not None and at_kill[0] >= 2 and at_kill[1] >= 64 // 8 + 1:
                process.send_signal(signal.SIGKILL)
                break
            time.sleep(0.005)
    finally:
        if process.poll() is None:
            process.kill()
        stderr = process.communicate()[1]
    assert process.returncode == -signal.SIGKILL, stderr.decode()[-2000:]
    summary = run_study(load_config(config), output=out, resume=True, engine=ENGINE, quiet=True)
    assert summary.complete and summary.shards_kept >= 9
    _, fresh = two_runs[0]  # the same study, batch size 32, uninterrupted
    pd.testing.assert_frame_equal(leaves_of(out), leaves_of(fresh))
    pd.testing.assert_frame_equal(sorted_instances(out), sorted_instances(fresh))


@pytest.mark.parametrize("changes, key", [
    ({"adaptive": {"rounds": 2}}, "adaptive.budget"),
    ({"adaptive": {"budget": 10}}, "adaptive.budget"),
    ({"adaptive": {"budget": 100, "rounds": 0}}, "adaptive.rounds"),
    ({"adaptive": {"budget": 100, "max_depth": -1}}, "adaptive.max_depth"),
    ({"adaptive": {"budget": 100, "max_depth": 13}}, "adaptive.max_depth"),
    ({"adaptive": {"budget": 100, "max_depth": 2.0}}, "adaptive.max_depth"),
    ({"adaptive": {"budget": 100, "instances_per_cell": 0}}, "adaptive.instances_per_cell"),
    ({"adaptive": {"budget": 100, "families": "yes"}}, "adaptive.families"),
    ({"adaptive": {"budget": 100, "max_dpeth": 2}}, "adaptive.max_dpeth"),
    ({"adaptive": {"budget": 100, "max_depth": 12}, "atlas": {"bins": [64, 64]}}, "adaptive.max_depth"),
    ({"atlas": None}, "adaptive"),
    ({"study": {"sampler": "grid", "instances": None},
      "vary": {"theta_deg": {"low": 15, "high": 75, "n": 8}, "mu": {"low": 0.05, "high": 0.6, "n": 8}}},
     "study.sampler"),
    ({"vary": {"theta_deg": {"dist": "normal", "mean": 45, "std": 5}, "mu": {"low": 0.05, "high": 0.6}}},
     "atlas.axes"),
    ({"execution": {"backend": "dask"}}, "execution.backend"),
])
def test_bad_adaptive_tables_are_config_errors(changes, key):
    data = adaptive_data()
    for table, values in changes.items():
        if values is None:
            data.pop(table)
        elif table in ("adaptive", "vary"):
            data[table] = values if table == "vary" else {**values}
        else:
            data[table] = {k: v for k, v in {**data[table], **values}.items() if v is not None}
    with pytest.raises(ConfigError) as error:
        parse_config(data)
    assert error.value.key == key


def test_report_draws_the_refined_boundary(two_runs):
    from wedgemc.report.build import build_report

    _, out = two_runs[0]
    report = build_report(out)
    assert (out / "report" / "atlas_leaves.png").is_file()
    assert "Adaptive refinement" in report.index.read_text()


def test_adaptive_table_round_trips_and_is_part_of_the_hash():
    config = parse_config(adaptive_data(adaptive={"families": True}))
    again = parse_config(config.resolved())
    assert again == config and again.adaptive.families and again.adaptive.instances_per_cell == 8
    other = parse_config(adaptive_data(adaptive={"budget": 421}))
    assert other.sha256() != config.sha256()  # a resumed study refuses another budget


def test_runner_refuses_an_adaptive_config_and_points_to_the_adaptive_driver(tmp_path):
    from wedgemc.study import runner

    with pytest.raises(ConfigError, match="run_adaptive_study"):
        runner.run_study(parse_config(adaptive_data()), output=tmp_path / "out", engine=ENGINE, quiet=True)
    assert not (tmp_path / "out").exists()


# --------------------------------------------------------------------------- with [basins]
def basins_adaptive_data() -> dict:
    """The adaptive study with K = 2 initial states per point: budget and cells count points."""
    return adaptive_data(study={"instances": 16}, basins={"initial_states": 2},
                         integrate={"transient_periods": 12, "record_periods": 8, "steps_per_period": 64},
                         adaptive={"budget": 64, "rounds": 2, "max_depth": 1, "instances_per_cell": 6},
                         execution={"batch_size": 20})


@pytest.fixture(scope="module")
def basins_runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("adaptive_basins")
    outs = []
    for name in ("a", "b"):
        summary = run_study(parse_config(basins_adaptive_data()), output=base / name, engine=ENGINE, quiet=True)
        outs.append((summary, base / name))
    return outs


def test_adaptive_basins_expands_points_deterministically_and_counts_leaves_in_points(basins_runs):
    from wedgemc.atlas.basins import read_basins, point_leaf_rows
    from wedgemc.atlas.leaves import LEAF_ROW_COLUMNS

    (first, a), (second, b) = basins_runs
    assert first.complete and second.complete
    pd.testing.assert_frame_equal(sorted_instances(a), sorted_instances(b))
    pd.testing.assert_frame_equal(leaves_of(a), leaves_of(b))
    runs = sorted_instances(a)
    k = 2
    assert len(runs) % k == 0 and len(runs) // k <= 64  # the budget counts points
    assert len(runs) > 16 * k  # the refinement added points
    # The K states of a point share every parameter and differ in their initial state.
    point = runs["instance_id"] // k
    assert (runs.groupby(point)[["theta", "mu", "Omega"]].nunique() == 1).all().all()
    assert (runs.groupby(point)["x1_0"].nunique() == k).all()
    # basins/ has a row for every point, refined rounds included.
    basins = read_basins(a)
    assert sorted(basins["point_id"].unique()) == sorted(point.unique())
    # Leaf counts are points, and a point is stuck-prone when any of its states is.
    leaves = leaves_of(a)
    assert leaves["count"].sum() == len(runs) // k
    per_point = point_leaf_rows(runs, k, list(dict.fromkeys(["theta", "mu", *LEAF_ROW_COLUMNS])))
    assert len(per_point) == len(runs) // k
    assert per_point["stuck_prone"].tolist() == runs.groupby(point)["stuck_prone"].any().tolist()
    stuck_points = (leaves["count"] * leaves["stuck_prone_fraction"].fillna(0)).round().sum()
    assert stuck_points == per_point["stuck_prone"].sum()
