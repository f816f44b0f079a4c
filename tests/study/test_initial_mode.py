"""`[initial] mode` reaches every instance of a study (both engines), as it does in `orbit`."""

import pandas as pd
import pytest

from wedgemc.atlas.shards import read_instances
from wedgemc.model.initial import InitialState
from wedgemc.model.params import Parameters
from wedgemc.simulation.api import simulate
from wedgemc.study.config import parse_config
from wedgemc.study.runner import run_study

SHORT = {"transient_periods": 20, "record_periods": 8, "steps_per_period": 64}


@pytest.mark.parametrize("engine", ["reference", "taichi"])
def test_forced_stick_start_is_used_by_the_study(tmp_path, engine):
    """Generic set from contact with the bolster moving away (y1 = 0.5 > y2 = 0.1): "auto"
    reads it as separating (README, *Initial states*), "stick" joins the bodies at the momentum-average
    velocity first; the trajectories differ, and each instance matches `simulate`."""
    results = {}
    for mode in ("auto", "stick"):
        config = parse_config({
            "study": {"name": f"mode-{mode}", "seed": 1, "instances": 3, "sampler": "random"},
            "model": {"preset": "generic"},
            "vary": {"Omega": {"low": 1.0, "high": 2.0}},
            "initial": {"t0": 0.0, "x1": 0.0, "y1": 0.5, "x2": 0.0, "y2": 0.1, "mode": mode},
            "integrate": SHORT,
        })
        run_study(config, output=tmp_path / mode, engine=engine, quiet=True)
        table = read_instances(sorted((tmp_path / mode / "instances").glob("part-*.parquet")))
        results[mode] = table
        for _, row in table.iterrows():
            params = Parameters.from_preset("generic", Omega=float(row["Omega"]))
            expected = simulate(params, InitialState(t0=0.0, x1=0.0, y1=0.5, x2=0.0, y2=0.1, mode=mode),
                                engine="reference", integrate=SHORT).summary
            assert row["structure"] == expected["structure"]
            assert row["x1_max"] == pytest.approx(expected["x1_max"], rel=1e-9, abs=1e-12)
    assert not results["auto"]["x1_max"].equals(results["stick"]["x1_max"])
