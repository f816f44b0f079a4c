"""``[integrate] max_steps_per_period``: instances whose detection grid is over the cap are
decided up front, identically by the Taichi kernel and the reference integrator."""

from __future__ import annotations

import math
import re

import numpy as np
import pandas as pd
import pytest

from tests.support.study_kit import ENGINE, instance_table, make_config
from wedgemc import integrate_ensemble, simulate
from wedgemc.contract.settings import IntegrateSettings
from wedgemc.engine.layout import grid_steps
from wedgemc.errors import ConfigError
from wedgemc.model.coefficients import Coefficients
from wedgemc.model.params import Parameters
from wedgemc.reference.integrator import detection_step
from wedgemc.simulation.ensemble import prepare_table
from wedgemc.study.runner import run_study

CAP = 1024
INTEGRATE = {"transient_periods": 6, "record_periods": 4, "steps_per_period": 64, "max_steps_per_period": CAP}
CLASSIFY = {"max_period": 2}
REASON = re.compile(r"^detection grid needs (\d+) steps per period > max_steps_per_period = (\d+)$")
MEASURED = ("n_impacts", "stuck_fraction", "stick_fraction", "x1_min", "x1_max", "accel1_min", "accel1_max",
            "friction_work_up", "friction_work_down", "contraction", "strobe_x1", "strobe_y1", "strobe_x2",
            "strobe_y2")


def mixed_table() -> pd.DataFrame:
    """Generic instances at Omega = 6 (a 64-step grid), some made stiff or slowly forced (over the cap)."""
    return pd.DataFrame({"mu": [0.2, 0.4, 0.3, 0.5, 0.1, 0.35], "Omega": [6.0, 6.0, 0.01, 6.0, 6.0, 0.05],
                         "k1": [20.0, 1e7, 20.0, 20.0, 2e4, 20.0]})


def reference_steps(row: pd.Series) -> int:
    params = Parameters.from_preset("generic", **{k: float(row[k]) for k in ("mu", "Omega", "k1")})
    return detection_step(params, Coefficients.from_params(params), INTEGRATE["steps_per_period"])[1]


@pytest.fixture(scope="module")
def both_engines():
    table = mixed_table()
    return table, {engine: integrate_ensemble(table, INTEGRATE, CLASSIFY, engine=engine)
                   for engine in ("taichi", "reference")}


def test_both_engines_cap_the_same_rows_with_the_same_columns(both_engines):
    table, runs = both_engines
    kernel, reference = runs["taichi"], runs["reference"]
    needed = np.array([reference_steps(row) for _, row in table.iterrows()])
    capped = needed > CAP
    assert capped.tolist() == [False, True, True, False, False, True]  # a mixed batch, both kinds of cap
    for frame in (kernel, reference):
        assert (frame["status"][capped] == "unconverged").all()
        assert frame["status_reason"][capped].tolist() == [
            f"detection grid needs {n} steps per period > max_steps_per_period = {CAP}" for n in needed[capped]]
        assert not frame["status_reason"][~capped].str.contains("max_steps_per_period").any()
        assert frame.loc[capped, list(MEASURED)].isna().all().all()
        assert (frame.loc[capped, "period"] == 0).all() and (frame.loc[capped, "transient_used"] == 0).all()
        assert not frame.loc[capped, "stuck_prone"].any()
    # Capped rows are identical; the integrated rows agree as kernel and reference do.
    pd.testing.assert_frame_equal(kernel[capped], reference[capped])
    assert kernel["status"].tolist() == reference["status"].tolist()
    assert kernel["structure"][~capped].tolist() == reference["structure"][~capped].tolist()
    np.testing.assert_allclose(kernel["n_impacts"][~capped], reference["n_impacts"][~capped], rtol=1e-9)


def test_the_kernel_counts_the_grid_as_the_reference_does(both_engines):
    table, _ = both_engines
    kernel = grid_steps(prepare_table(table), IntegrateSettings(**INTEGRATE))
    assert kernel.tolist() == [reference_steps(row) for _, row in table.iterrows()]


def test_a_grid_of_exactly_the_cap_is_integrated():
    params = Parameters.from_preset("generic", k1=2e4)
    needed = detection_step(params, Coefficients.from_params(params), 64)[1]
    assert needed > 64
    at_cap = {**INTEGRATE, "max_steps_per_period": needed}
    below = {**INTEGRATE, "max_steps_per_period": needed - 1}
    for engine in ("taichi", "reference"):
        integrated = simulate(params, integrate=at_cap, classify=CLASSIFY, engine=engine)
        assert "max_steps_per_period" not in integrated.summary["status_reason"]
        assert math.isfinite(integrated.summary["n_impacts"])
        capped = simulate(params, periods=2, integrate=below, classify=CLASSIFY, engine=engine)
        assert capped.summary["status"] == "unconverged" and capped.events.empty
        match = REASON.match(capped.summary["status_reason"])
        assert match and (int(match[1]), int(match[2])) == (needed, needed - 1)


@pytest.mark.parametrize("value", [100, 0, -5, 1.5, 4096.0, True, "65536", None])
def test_bad_caps_are_config_errors_naming_key_value_and_bound(value):
    with pytest.raises(ConfigError) as info:
        IntegrateSettings(max_steps_per_period=value)
    text = str(info.value)
    assert "`integrate.max_steps_per_period`" in text and repr(value) in text
    assert "an integer >= steps_per_period = 256" in text


def test_the_cap_follows_steps_per_period():
    assert IntegrateSettings(steps_per_period=512, max_steps_per_period=512).max_steps_per_period == 512
    with pytest.raises(ConfigError, match="steps_per_period = 32768"):
        IntegrateSettings(steps_per_period=32768)  # over the default cap: both must be raised


def test_a_study_with_capped_rows_writes_parquet_and_counts_them_unconverged(tmp_path):
    config = make_config(vary={"k1": {"dist": "loguniform", "low": 1.0, "high": 1e7},
                               "mu": {"low": 0.05, "high": 0.6}},
                         integrate={"max_steps_per_period": 256}, atlas={"axes": ["k1", "mu"], "bins": [2, 2]})
    summary = run_study(config, output=tmp_path / "out", engine=ENGINE, quiet=True)
    table = instance_table(tmp_path / "out")
    capped = table["status_reason"].str.startswith("detection grid needs")
    assert 0 < capped.sum() < len(table)  # some rows capped, some integrated
    assert (table.loc[capped, "status"] == "unconverged").all()
    assert summary.counts["unconverged"] >= int(capped.sum())
    atlas = pd.read_parquet(tmp_path / "out" / "atlas" / "atlas.parquet")
    assert atlas["count"].sum() == len(table)
    unconverged = (atlas["share_unconverged"] * atlas["count"]).sum()
    assert round(unconverged) == int((table["status"] == "unconverged").sum())
