"""[basins]: initial states per parameter point, attractor identification, basin fractions."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from tests.support.study_kit import ENGINE
from wedgemc.atlas.basins import identify_attractors, match_along_sweep, point_attractors, read_basins
from wedgemc.errors import ConfigError
from wedgemc.study.config import load_config, parse_config
from wedgemc.study.runner import run_study
from wedgemc.study.sampling import sample_instances, study_size

STUDY = Path(__file__).resolve().parents[2] / "studies" / "generic_basins_omega.toml"

#: The generic set at Omega = 6.0: P_{5} and P_{5^3} coexist (found by a run of the example study).
TWO_ATTRACTORS = {"study.seed": 7, "vary.Omega.low": 5.99, "vary.Omega.high": 6.01, "vary.Omega.n": 2,
                  "basins.initial_states": 16, "integrate.transient_periods": 800, "integrate.record_periods": 32,
                  "integrate.steps_per_period": 128, "classify.max_period": 16, "execution.batch_size": 12}


def _run(family: str, state: tuple[float, ...], instance: int, x1_range: float = 1.0) -> dict:
    return {"instance_id": instance, "structure": family, "structure_family": family, "stuck_prone": False,
            "status": "periodic", "x1_min": 0.0, "x1_max": x1_range,
            **dict(zip(("strobe_x1", "strobe_y1", "strobe_x2", "strobe_y2"), state)),
            "Omega": 1.0, "A0": 20.0, "B0": 0.0, "g": 0.0, "m1": 3.0, "m2": 1.0, "k1": 20.0}


# --------------------------------------------------------------------------- identification
def test_same_family_at_a_different_state_is_a_second_attractor():
    rows = pd.DataFrame([_run("P_{5^2}", (0.0, 0.0, 0.0, 0.0), 0), _run("P_{5^2}", (0.5, 0.0, 0.0, 0.0), 1),
                         _run("P_{5^2}", (0.001, 0.0, 0.0, 0.0), 2)])
    assert identify_attractors(rows, 0.02).tolist() == [0, 1, 0]


def test_a_different_family_at_the_same_state_is_a_second_attractor():
    rows = pd.DataFrame([_run("P_{5}", (0.1, 0.2, 0.0, 0.0), 0), _run("P_{5^3}", (0.1, 0.2, 0.0, 0.0), 1)])
    assert identify_attractors(rows, 0.02).tolist() == [0, 1]


def test_a_period_shifted_cycle_is_one_attractor():
    # Stroboscopic states of a period-3 orbit; runs that end on different points of the cycle.
    cycle = np.array([[0.3, -0.1, 0.0, 0.2], [-0.2, 0.4, -0.1, 0.0], [0.1, 0.0, 0.05, -0.3]])
    from wedgemc.classify.attractors import strobe_centroid

    runs = []
    for shift in range(3):
        window = np.vstack([np.roll(cycle, -shift, axis=0)] * 4)  # 12 states, R = 11
        runs.append(_run("P_{5^3}", tuple(strobe_centroid(window, 3)), shift))
    assert identify_attractors(pd.DataFrame(runs), 1e-6).tolist() == [0, 0, 0]


def test_unsettled_runs_are_listed_but_not_counted():
    runs = [_run("P_{5}", (0.0,) * 4, 0), {**_run("unconverged", (0.3,) * 4, 1), "status": "unconverged"}]
    table = point_attractors(pd.DataFrame(runs), 2, 0.02, 0.95)
    assert table["settled"].tolist() == [True, False] and table["n_attractors"].tolist() == [1, 1]


def test_example_study_is_documented():
    text = STUDY.read_text()
    header = [line for line in text.splitlines()[:20] if line.startswith("#")]
    assert len(header) >= 5 and "Question" in "\n".join(header)
    assert "wedgemc study studies/generic_basins_omega.toml" in text
    config = load_config(STUDY)
    assert config.basins is not None and config.basins.initial_states >= 16 and config.atlas is not None


def test_basin_fractions_and_sweep_labels():
    runs = [_run("P_{5}", (0.0,) * 4, i) for i in range(3)] + [_run("P_{5^3}", (1.0, 0, 0, 0), 3)]
    runs += [_run("P_{5}", (0.01, 0, 0, 0), 4 + i) for i in range(4)]
    table = point_attractors(pd.DataFrame(runs), 4, 0.02, 0.95)
    assert table["n_attractors"].tolist() == [2, 2, 1]
    assert table["basin_fraction"].tolist() == [0.75, 0.25, 1.0]
    assert (table["basin_fraction_low"] <= table["basin_fraction"]).all()
    assert (table["basin_fraction"] <= table["basin_fraction_high"]).all()
    # P_{5} continues from point 0 to point 1; P_{5^3} disappears.
    assert match_along_sweep(table).tolist() == [0, 1, 0]


# --------------------------------------------------------------------------- config
@pytest.mark.parametrize(("extra", "key"), [
    ({"basins": {}}, "basins.initial_states"),
    ({"basins": {"initial_states": 1}}, "basins.initial_states"),
    ({"basins": {"initial_states": 4, "spread": 0}}, "basins.spread"),
    ({"basins": {"initial_states": 4, "state_tol": 1.5}}, "basins.state_tol"),
    ({"basins": {"initial_states": 4, "bogus": 1}}, "basins.bogus"),
    ({"basins": {"initial_states": 4, "vary": {"mu": {"low": 0, "high": 1}}}}, "basins.vary.mu"),
    ({"basins": {"initial_states": 4, "vary": {"x1": {"low": 0, "high": 1, "n": 3}}}}, "basins.vary.x1.n"),
    ({"basins": {"initial_states": 4}, "initial": {"x1": 0.0, "x2": 0.0}}, "initial"),
    ({"basins": {"initial_states": 4}, "vary": {"mu": {"low": 0.1, "high": 0.5}, "x1": {"low": 0, "high": 1}}},
     "vary.x1"),
])
def test_bad_basins_tables_are_config_errors(extra, key):
    data = {"study": {"name": "b", "instances": 3, "seed": 1}, "vary": {"mu": {"low": 0.1, "high": 0.5}}, **extra}
    with pytest.raises(ConfigError) as caught:
        parse_config(data)
    assert caught.value.key.startswith(key), caught.value.key


def test_instances_are_points_times_states_and_deterministic():
    data = {"study": {"name": "b", "instances": 3, "seed": 4}, "vary": {"mu": {"low": 0.1, "high": 0.5}},
            "basins": {"initial_states": 5, "vary": {"y1": {"low": -1.0, "high": 1.0}}}}
    config = parse_config(data)
    assert study_size(config) == 15
    whole = sample_instances(config, 0, 15)
    assert whole["mu"].nunique() == 3 and (whole.groupby(whole["instance_id"] // 5)["mu"].nunique() == 1).all()
    assert whole["y1_0"].between(-1.0, 1.0).all() and whole["y1_0"].nunique() == 15
    assert (whole["x2_0"] <= whole["x1_0"]).all()
    # Any cut of the range gives the same rows (shards and resume).
    pd.testing.assert_frame_equal(pd.concat([sample_instances(config, 0, 7), sample_instances(config, 7, 15)],
                                            ignore_index=True), whole)
    assert load_config  # the resolved config round-trips through TOML
    assert parse_config(__import__("tomllib").loads(config.to_toml())) == config


# --------------------------------------------------------------------------- end to end
def test_two_coexisting_attractors_at_omega_6_and_resume(tmp_path):
    config = load_config(STUDY, overrides=TWO_ATTRACTORS)
    summary = run_study(config, output=tmp_path / "out", engine=ENGINE, quiet=True)
    assert summary.complete and summary.instances_done == 32
    basins = read_basins(tmp_path / "out")
    for omega in (5.99, 6.01):
        point = basins[np.isclose(basins["Omega"], omega)]
        assert {"P_{5}", "P_{5^3}"} <= set(point["structure"]), point
        for structure in ("P_{5}", "P_{5^3}"):
            share = point.loc[point["structure"] == structure, "basin_fraction"].sum()
            assert 0.1 <= share <= 0.9, (omega, structure, share)
        assert math.isclose(point["basin_fraction"].sum(), 1.0)
    # Each family keeps its global label from one Omega to the next.
    labels = basins.groupby("structure")["global_attractor"].nunique()
    assert labels["P_{5}"] == 1 and labels["P_{5^3}"] == 1
    # The atlas aggregates per point: both Omega cells are multistable.
    atlas = pd.read_parquet(summary.atlas)
    assert atlas["max_attractors"].tolist() == [2, 2] and atlas["share_multistable"].tolist() == [1.0, 1.0]
    assert (atlas["share_multistable_low"] < 1.0).all() and atlas["points"].tolist() == [1, 1]
    from wedgemc.report.build import build_report

    report = build_report(tmp_path / "out")
    names = {p.name for p in report.figures}
    assert {"basin_fractions.png", "atlas_share_multistable.png"} <= names
    assert "several coexisting attractor families" not in report.index.read_text()
    # Kill after the first shard, resume: the same basins table.
    import shutil

    shutil.rmtree(tmp_path / "out" / "basins")
    (tmp_path / "out" / "instances" / "part-00001.parquet").unlink()
    manifest = (tmp_path / "out" / "manifest.json")
    import json

    data = json.loads(manifest.read_text())
    data["shards"] = [s for s in data["shards"] if s["index"] != 1] if isinstance(data["shards"], list) else {
        k: v for k, v in data["shards"].items() if str(k) != "1"}
    manifest.write_text(json.dumps(data))
    again = run_study(config, output=tmp_path / "out", engine=ENGINE, quiet=True, resume=True)
    assert again.complete and again.shards_computed == 1
    pd.testing.assert_frame_equal(read_basins(tmp_path / "out"), basins)
