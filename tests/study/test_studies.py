"""The example studies in studies/: documented, valid, and runnable end to end (reduced)."""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd
import pytest

from tests.support.study_kit import ENGINE
from wedgemc.atlas.verdicts import fewest_to_certify
from wedgemc.study.config import load_config
from wedgemc.study.runner import run_study

STUDIES = Path(__file__).resolve().parents[2] / "studies"
NAMES = ["quickstart", "generic_frequency_sweep", "field_wedge_angle", "field_stuck_atlas"]
#: A few instances with a short integration: checks the whole pipeline, not the physics.
REDUCED = {"instances": 4, "integrate.transient_periods": 5, "integrate.record_periods": 4,
           "integrate.steps_per_period": 32, "execution.batch_size": 2}


@pytest.mark.parametrize("name", NAMES)
def test_study_is_documented_and_valid(name):
    path = STUDIES / f"{name}.toml"
    text = path.read_text()
    header = [line for line in text.splitlines()[:40] if line.startswith("#")]
    assert len(header) >= 5 and "Question" in "\n".join(header)
    assert f"wedgemc study studies/{name}.toml" in text
    config = load_config(path)
    assert config.atlas is not None and config.study.instances >= 1000


def test_quickstart_is_the_theta_mu_atlas_of_the_generic_set_at_omega_1_35():
    config = load_config(STUDIES / "quickstart.toml")
    assert config.model_table["preset"] == "generic" and config.params.Omega == 1.35
    assert config.varied == ("theta", "mu") and config.atlas.axes == ("theta", "mu")
    assert 1000 <= config.study.instances <= 10000
    # Enough instances per cell for a cell without stuck-prone instances to be certified stuck-free.
    per_cell = config.study.instances / math.prod(config.atlas.bins)
    assert per_cell >= fewest_to_certify(config.report.stuck_free_threshold, config.atlas.confidence)


def test_study_specific_contents():
    sweep = load_config(STUDIES / "generic_frequency_sweep.toml")
    omega = next(spec for spec in sweep.vary if spec.name == "Omega")
    assert omega.values[0] == 0.5 and omega.values[-1] == 21.5 and len(omega.values) == 211
    assert {"x1_0", "y1_0", "x2_0", "y2_0"} <= set(sweep.varied)
    wedge = load_config(STUDIES / "field_wedge_angle.toml")
    assert wedge.model_table["preset"] == "field" and wedge.varied == ("theta",)
    assert (wedge.vary[0].low, wedge.vary[0].high) == (0.2, 1.5)
    stuck = load_config(STUDIES / "field_stuck_atlas.toml")
    assert stuck.model_table["preset"] == "field" and stuck.atlas.axes == ("theta", "mu", "B0")


@pytest.mark.parametrize("name", NAMES)
def test_reduced_study_runs_end_to_end(name, tmp_path):
    config = load_config(STUDIES / f"{name}.toml", overrides=REDUCED)
    summary = run_study(config, output=tmp_path / "out", engine=ENGINE, quiet=True)
    assert summary.complete and summary.instances_done == 4
    atlas = pd.read_parquet(summary.atlas)
    assert atlas["count"].sum() == 4 and len(atlas) == math.prod(config.atlas.bins)
